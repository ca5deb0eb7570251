// FlatParameters: moves every parameter of a module into one contiguous values buffer and
// points every gradient into one contiguous gradients buffer (llm.c's layout). Zeroing,
// clipping, the optimizer update and export are then single loops over flat memory, and the
// backward pass accumulates weight gradients straight into their final place.
#pragma once

#include <string>
#include <vector>

#include "libcore/nn/module.hpp"

namespace histpol::nn {

class FlatParameters {
 public:
  struct Entry {
    std::string name;
    int64_t offset = 0;  // in elements, into values() and grads()
    Shape shape;
    Var* var = nullptr;
  };

  // Rebinds each parameter's data to a view of the flat buffer (values are copied over).
  // The module must outlive this object. All parameters must share one dtype.
  explicit FlatParameters(Module& module);

  Tensor& values() { return values_; }
  Tensor& grads() { return grads_; }
  const std::vector<Entry>& entries() const { return entries_; }
  int64_t size() const { return values_.numel(); }
  void zero_grad() { grads_.fill(0.0); }

 private:
  Tensor values_, grads_;
  std::vector<Entry> entries_;
};

}  // namespace histpol::nn
