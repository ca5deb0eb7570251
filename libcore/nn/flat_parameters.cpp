// Packing a module's parameters and gradients into two flat buffers.
#include "libcore/nn/flat_parameters.hpp"

namespace histpol::nn {

FlatParameters::FlatParameters(Module& module) {
  int64_t total = 0;
  DType dtype = DType::kF32;
  auto named = module.named_parameters();
  for (size_t i = 0; i < named.size(); ++i) {
    auto& [name, var] = named[i];
    if (i == 0) dtype = var->dtype();
    if (var->dtype() != dtype) throw Error("FlatParameters: parameter " + name + " has another dtype");
    entries_.push_back(Entry{name, total, var->shape(), var});
    total += var->numel();
  }
  values_ = Tensor::empty({total}, dtype);
  grads_ = Tensor::zeros({total}, dtype);
  for (Entry& e : entries_) {
    Tensor view = values_.flat_view(e.offset, e.shape);
    view.copy_from(e.var->data());
    e.var->data() = view;
    e.var->set_grad_buffer(grads_.flat_view(e.offset, e.shape));
  }
}

}  // namespace histpol::nn
