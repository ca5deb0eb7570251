// Fixed sinusoidal positional encodings ("Attention Is All You Need"): 1-D over sequence
// positions (the track encoder's temporal encoding, paper Sec. 3) and 3-D over point coordinates.
#pragma once

#include <vector>

#include "libcore/nn/module.hpp"

namespace histpol::nn {

// pe[p, 2i] = sin(p / 10000^(2i/dim)), pe[p, 2i+1] = cos(same), for positions[p] (any reals).
// positions is 1-d; dim must be even. Returns [len(positions), dim] in positions' dtype.
Tensor sinusoidal_encoding(const Tensor& positions, int64_t dim);
// The same at positions 0 .. length-1.
Tensor sinusoidal_encoding_1d(int64_t length, int64_t dim, DType dtype = DType::kF32);
// coords [N, 3] -> [N, dim]: dim/3 channels per axis (x, y, z), each a 1-d encoding of that
// coordinate scaled by `scale` (e.g. 1 / voxel size). dim must be divisible by 6.
Tensor sinusoidal_encoding_3d(const Tensor& coords, int64_t dim, double scale = 1.0);
// The same for a model width that need not be divisible by 6: coords holds N xyz triples; the
// encoding fills the first dim / 6 * 6 channels and the rest are zero. Returns [N, dim] in dtype.
Tensor sinusoidal_encoding_3d_padded(const std::vector<double>& coords, int64_t dim, double scale, DType dtype);

// Adds the 1-d encoding to x [B, L, d] (a constant; no parameters).
class SinusoidalPositionalEncoding1D : public Module {
 public:
  SinusoidalPositionalEncoding1D(int64_t dim, int64_t max_length);
  Var forward(const Var& x) const;

 private:
  Tensor table_;  // [max_length, dim]
};

// Encodes [N, 3] coordinates into [N, dim] features (a constant; no parameters).
class SinusoidalPositionalEncoding3D : public Module {
 public:
  explicit SinusoidalPositionalEncoding3D(int64_t dim, double scale = 1.0);
  Var forward(const Tensor& coords) const;

 private:
  int64_t dim_;
  double scale_;
};

}  // namespace histpol::nn
