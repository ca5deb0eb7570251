// Tensor: a contiguous, row-major block of one dtype with a shape. Tensors share storage on copy
// (like torch.Tensor); views (reshape, flat sub-ranges) alias it. Autograd lives one level up,
// in variable.hpp.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <memory>
#include <string>
#include <vector>

#include "libcore/autograd/dtype.hpp"
#include "libcore/autograd/shape.hpp"
#include "libcore/autograd/storage.hpp"

namespace histpol::ag {

int64_t shape_numel(const Shape& shape);
std::string shape_str(const Shape& shape);

class Tensor {
 public:
  Tensor() = default;

  // Uninitialised contents (pool memory); use when every element is written next.
  static Tensor empty(Shape shape, DType dtype = DType::kF32);
  static Tensor zeros(Shape shape, DType dtype = DType::kF32);
  static Tensor full(Shape shape, double value, DType dtype = DType::kF32);
  // Copies `values` (converted to `dtype`); values.size() must equal the shape's element count.
  static Tensor from_values(Shape shape, const std::vector<double>& values,
                            DType dtype = DType::kF32);
  static Tensor from_indices(Shape shape, const std::vector<int64_t>& values);

  bool defined() const { return storage_ != nullptr; }
  DType dtype() const { return dtype_; }
  const Shape& shape() const { return shape_; }
  int64_t ndim() const { return static_cast<int64_t>(shape_.size()); }
  // Size of dimension `d`; negative d counts from the end.
  int64_t size(int64_t d) const;
  int64_t numel() const { return numel_; }
  size_t nbytes() const { return static_cast<size_t>(numel_) * dtype_size(dtype_); }

  template <class T> T* data() {
    check_dtype(dtype_of<T>());
    return static_cast<T*>(raw()) ;
  }
  template <class T> const T* data() const {
    check_dtype(dtype_of<T>());
    return static_cast<const T*>(raw());
  }
  void* raw() { return static_cast<char*>(storage_->data()) + offset_bytes_; }
  const void* raw() const { return static_cast<const char*>(storage_->data()) + offset_bytes_; }

  // A view with a new shape of the same element count (shares storage).
  Tensor reshape(Shape shape) const;
  // A view of `shape` elements starting at flat element `offset` (shares storage).
  Tensor flat_view(int64_t offset, Shape shape) const;
  Tensor clone() const;
  Tensor to(DType dtype) const;

  void fill(double value);
  void copy_from(const Tensor& other);  // same numel and dtype
  void add_(const Tensor& other);       // this += other, same numel and dtype
  bool shares_storage_alone() const { return storage_ && storage_.use_count() == 1; }

  double item() const;  // the single element, as double
  double at(int64_t flat_index) const;
  std::vector<double> to_vector() const;

 private:
  void check_dtype(DType expected) const;

  std::shared_ptr<Storage> storage_;
  size_t offset_bytes_ = 0;
  Shape shape_;
  int64_t numel_ = 0;
  DType dtype_ = DType::kF32;
};

// Resolves a possibly negative dimension index against `ndim`, throwing when out of range.
int64_t normalize_dim(int64_t dim, int64_t ndim);

}  // namespace histpol::ag
