// Sinusoidal encodings, computed in float64 and converted, so float32 tables are exact to
// rounding.
#include "libcore/nn/positional.hpp"

#include <cmath>

#include "libcore/nn/init.hpp"

namespace histpol::nn {

Tensor sinusoidal_encoding(const Tensor& positions, int64_t dim) {
  if (positions.ndim() != 1) throw Error("sinusoidal_encoding: positions must be 1-d");
  if (dim <= 0 || dim % 2 != 0) throw Error("sinusoidal_encoding: dim must be positive and even");
  const int64_t n = positions.numel();
  std::vector<double> v(static_cast<size_t>(n * dim));
  for (int64_t p = 0; p < n; ++p) {
    const double x = positions.at(p);
    for (int64_t i = 0; i < dim / 2; ++i) {
      const double freq = std::exp(-std::log(10000.0) * (2.0 * i) / static_cast<double>(dim));
      v[p * dim + 2 * i] = std::sin(x * freq);
      v[p * dim + 2 * i + 1] = std::cos(x * freq);
    }
  }
  const DType dtype = positions.dtype() == DType::kF64 ? DType::kF64 : DType::kF32;
  return Tensor::from_values({n, dim}, v, dtype);
}

Tensor sinusoidal_encoding_1d(int64_t length, int64_t dim, DType dtype) {
  std::vector<double> pos(static_cast<size_t>(length));
  for (int64_t i = 0; i < length; ++i) pos[i] = static_cast<double>(i);
  return sinusoidal_encoding(Tensor::from_values({length}, pos, DType::kF64), dim).to(dtype);
}

Tensor sinusoidal_encoding_3d(const Tensor& coords, int64_t dim, double scale) {
  if (coords.ndim() != 2 || coords.size(1) != 3) throw Error("sinusoidal_encoding_3d: coords must be [N, 3]");
  if (dim % 6 != 0) throw Error("sinusoidal_encoding_3d: dim must be divisible by 6");
  const int64_t n = coords.size(0), per_axis = dim / 3;
  const DType dtype = coords.dtype() == DType::kF64 ? DType::kF64 : DType::kF32;
  Tensor out = Tensor::empty({n, dim}, dtype);
  for (int64_t axis = 0; axis < 3; ++axis) {
    std::vector<double> pos(static_cast<size_t>(n));
    for (int64_t p = 0; p < n; ++p) pos[p] = coords.at(p * 3 + axis) * scale;
    const Tensor enc = sinusoidal_encoding(Tensor::from_values({n}, pos, DType::kF64), per_axis);
    for (int64_t p = 0; p < n; ++p) {
      for (int64_t j = 0; j < per_axis; ++j) {
        const double val = enc.at(p * per_axis + j);
        if (dtype == DType::kF64) {
          out.data<double>()[p * dim + axis * per_axis + j] = val;
        } else {
          out.data<float>()[p * dim + axis * per_axis + j] = static_cast<float>(val);
        }
      }
    }
  }
  return out;
}

Tensor sinusoidal_encoding_3d_padded(const std::vector<double>& coords, int64_t dim, double scale, DType dtype) {
  if (coords.size() % 3 != 0) throw Error("sinusoidal_encoding_3d_padded: coords must hold xyz triples");
  const int64_t n = static_cast<int64_t>(coords.size() / 3), d6 = dim / 6 * 6;
  Tensor out = Tensor::zeros({n, dim}, dtype);
  if (d6 == 0 || n == 0) return out;
  const Tensor enc = sinusoidal_encoding_3d(Tensor::from_values({n, 3}, coords, DType::kF64), d6, scale);
  for (int64_t p = 0; p < n; ++p) {
    for (int64_t j = 0; j < d6; ++j) {
      const double val = enc.data<double>()[p * d6 + j];
      if (dtype == DType::kF64) {
        out.data<double>()[p * dim + j] = val;
      } else {
        out.data<float>()[p * dim + j] = static_cast<float>(val);
      }
    }
  }
  return out;
}

SinusoidalPositionalEncoding1D::SinusoidalPositionalEncoding1D(int64_t dim, int64_t max_length)
    : table_(sinusoidal_encoding_1d(max_length, dim, default_dtype())) {}

Var SinusoidalPositionalEncoding1D::forward(const Var& x) const {
  const int64_t L = x.size(1);
  if (L > table_.size(0) || x.size(2) != table_.size(1)) {
    throw Error("positional encoding: input " + ag::shape_str(x.shape()) + " exceeds table " +
                ag::shape_str(table_.shape()));
  }
  return x + Var(table_.flat_view(0, {L, table_.size(1)}));
}

SinusoidalPositionalEncoding3D::SinusoidalPositionalEncoding3D(int64_t dim, double scale)
    : dim_(dim), scale_(scale) {}

Var SinusoidalPositionalEncoding3D::forward(const Tensor& coords) const {
  return Var(sinusoidal_encoding_3d(coords, dim_, scale_));
}

}  // namespace histpol::nn
