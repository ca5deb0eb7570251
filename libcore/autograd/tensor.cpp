// Tensor storage management and the few whole-tensor utilities ops share.
#include "libcore/autograd/tensor.hpp"

#include <algorithm>
#include <cstring>

#include "libcore/autograd/parallel.hpp"
#include "libcore/autograd/small_alloc.hpp"

namespace histpol::ag {

int64_t shape_numel(const Shape& shape) {
  int64_t n = 1;
  for (int64_t s : shape) {
    if (s < 0) throw Error("negative dimension in shape " + shape_str(shape));
    n *= s;
  }
  return n;
}

std::string shape_str(const Shape& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

int64_t normalize_dim(int64_t dim, int64_t ndim) {
  const int64_t d = dim < 0 ? dim + ndim : dim;
  if (d < 0 || d >= ndim) {
    throw Error("dimension " + std::to_string(dim) + " out of range for a " +
                std::to_string(ndim) + "-d tensor");
  }
  return d;
}

Tensor Tensor::empty(Shape shape, DType dtype) {
  Tensor t;
  t.numel_ = shape_numel(shape);
  t.shape_ = std::move(shape);
  t.dtype_ = dtype;
  t.storage_ = std::allocate_shared<Storage>(RecyclingAllocator<Storage>(), t.nbytes());
  return t;
}

Tensor Tensor::zeros(Shape shape, DType dtype) {
  Tensor t = empty(std::move(shape), dtype);
  std::memset(t.raw(), 0, t.nbytes());
  return t;
}

Tensor Tensor::full(Shape shape, double value, DType dtype) {
  Tensor t = empty(std::move(shape), dtype);
  t.fill(value);
  return t;
}

Tensor Tensor::from_values(Shape shape, const std::vector<double>& values, DType dtype) {
  Tensor t = empty(std::move(shape), dtype);
  if (static_cast<int64_t>(values.size()) != t.numel_) {
    throw Error("from_values: " + std::to_string(values.size()) + " values for shape " +
                shape_str(t.shape_));
  }
  switch (dtype) {
    case DType::kF32: std::copy(values.begin(), values.end(), t.data<float>()); break;
    case DType::kF64: std::copy(values.begin(), values.end(), t.data<double>()); break;
    case DType::kI64: std::copy(values.begin(), values.end(), t.data<int64_t>()); break;
    case DType::kU8: std::copy(values.begin(), values.end(), t.data<uint8_t>()); break;
  }
  return t;
}

Tensor Tensor::from_indices(Shape shape, const std::vector<int64_t>& values) {
  Tensor t = empty(std::move(shape), DType::kI64);
  if (static_cast<int64_t>(values.size()) != t.numel_) {
    throw Error("from_indices: " + std::to_string(values.size()) + " values for shape " +
                shape_str(t.shape_));
  }
  std::copy(values.begin(), values.end(), t.data<int64_t>());
  return t;
}

int64_t Tensor::size(int64_t d) const { return shape_[normalize_dim(d, ndim())]; }

Tensor Tensor::reshape(Shape shape) const {
  // One -1 entry is inferred, as in torch.reshape.
  int64_t known = 1, infer = -1;
  for (size_t i = 0; i < shape.size(); ++i) {
    if (shape[i] == -1) {
      if (infer >= 0) throw Error("reshape: more than one -1 in " + shape_str(shape));
      infer = static_cast<int64_t>(i);
    } else {
      known *= shape[i];
    }
  }
  if (infer >= 0) shape[infer] = known == 0 ? 0 : numel_ / known;
  if (shape_numel(shape) != numel_) {
    throw Error("reshape: cannot view " + shape_str(shape_) + " as " + shape_str(shape));
  }
  Tensor t = *this;
  t.shape_ = std::move(shape);
  return t;
}

Tensor Tensor::flat_view(int64_t offset, Shape shape) const {
  const int64_t n = shape_numel(shape);
  if (offset < 0 || offset + n > numel_) throw Error("flat_view: range outside the tensor");
  Tensor t = *this;
  t.offset_bytes_ += static_cast<size_t>(offset) * dtype_size(dtype_);
  t.shape_ = std::move(shape);
  t.numel_ = n;
  return t;
}

Tensor Tensor::clone() const {
  Tensor t = empty(shape_, dtype_);
  std::memcpy(t.raw(), raw(), nbytes());
  return t;
}

Tensor Tensor::to(DType dtype) const {
  if (dtype == dtype_) return clone();
  Tensor t = empty(shape_, dtype);
  for (int64_t i = 0; i < numel_; ++i) {
    const double v = at(i);
    switch (dtype) {
      case DType::kF32: t.data<float>()[i] = static_cast<float>(v); break;
      case DType::kF64: t.data<double>()[i] = v; break;
      case DType::kI64: t.data<int64_t>()[i] = static_cast<int64_t>(v); break;
      case DType::kU8: t.data<uint8_t>()[i] = static_cast<uint8_t>(v); break;
    }
  }
  return t;
}

void Tensor::fill(double value) {
  switch (dtype_) {
    case DType::kF32: std::fill_n(data<float>(), numel_, static_cast<float>(value)); break;
    case DType::kF64: std::fill_n(data<double>(), numel_, value); break;
    case DType::kI64: std::fill_n(data<int64_t>(), numel_, static_cast<int64_t>(value)); break;
    case DType::kU8: std::fill_n(data<uint8_t>(), numel_, static_cast<uint8_t>(value)); break;
  }
}

void Tensor::copy_from(const Tensor& other) {
  if (other.numel_ != numel_ || other.dtype_ != dtype_) {
    throw Error("copy_from: " + shape_str(other.shape_) + " into " + shape_str(shape_));
  }
  std::memcpy(raw(), other.raw(), nbytes());
}

void Tensor::add_(const Tensor& other) {
  if (other.numel_ != numel_ || other.dtype_ != dtype_) {
    throw Error("add_: " + shape_str(other.shape_) + " into " + shape_str(shape_));
  }
  dispatch_float(dtype_, [&]<class T>() {
    T* dst = data<T>();
    const T* src = other.data<T>();
    parallel_for(numel_, kElementwiseGrain, [&](int64_t b, int64_t e) {
      for (int64_t i = b; i < e; ++i) dst[i] += src[i];
    });
  });
}

double Tensor::at(int64_t i) const {
  switch (dtype_) {
    case DType::kF32: return data<float>()[i];
    case DType::kF64: return data<double>()[i];
    case DType::kI64: return static_cast<double>(data<int64_t>()[i]);
    case DType::kU8: return data<uint8_t>()[i];
  }
  return 0;
}

double Tensor::item() const {
  if (numel_ != 1) throw Error("item: tensor of shape " + shape_str(shape_) + " is not a scalar");
  return at(0);
}

std::vector<double> Tensor::to_vector() const {
  std::vector<double> v(static_cast<size_t>(numel_));
  for (int64_t i = 0; i < numel_; ++i) v[static_cast<size_t>(i)] = at(i);
  return v;
}

void Tensor::check_dtype(DType expected) const {
  if (!storage_) throw Error("use of an undefined tensor");
  if (expected != dtype_) {
    throw Error("tensor holds " + std::string(dtype_name(dtype_)) + ", accessed as " +
                std::string(dtype_name(expected)));
  }
}

}  // namespace histpol::ag
