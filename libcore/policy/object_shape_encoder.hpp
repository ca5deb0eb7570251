// The object's current shape and orientation as a token term (track.object_shape): a PointNet
// (Qi et al. 2017) over the object's K tracked points at the last history frame, each taken
// relative to the object's mean position.
//   offsets [B, N, K, 3] -> shared point MLP (3 -> dim -> dim, GELU after both)
//   -> max over the K points -> linear to d_model: [B, N, d_model], added to the object token.
// Why: the object token is otherwise the mean of its track tokens (each track relative to its own
// first position) plus the mean position, so nothing in it says how the object stands. A yawed
// block and an unyawed one give the same token, yet the fingers must close across a face. The
// max after a nonlinearity keeps the points' arrangement; a mean of a linear map of the offsets
// would be zero by construction. The max makes it independent of the points' order.
#pragma once

#include "libcore/nn/layers.hpp"

namespace histpol::policy {

using ag::Var;

// The offsets are in normalised workspace units (a 0.5-0.7 m range maps to 2), so an object's few
// centimetres are ~0.1; this scale brings them to order 1 before the MLP.
inline constexpr double kObjectShapeScale = 10.0;

class ObjectShapeEncoder : public nn::Module {
 public:
  ObjectShapeEncoder(int dim, int d_model);
  // offsets [B, N, K, 3] (already scaled by kObjectShapeScale) -> [B, N, d_model].
  Var forward(const Var& offsets) const;

  nn::MLP point_mlp;
  nn::Linear proj;
};

}  // namespace histpol::policy
