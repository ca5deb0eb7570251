// The PointNet over each object's current points.
#include "libcore/policy/object_shape_encoder.hpp"

#include "libcore/base/error.hpp"

namespace histpol::policy {

ObjectShapeEncoder::ObjectShapeEncoder(int dim, int d_model)
    : point_mlp({3, dim, dim}, nn::Activation::kGelu, /*final_activation=*/true), proj(dim, d_model) {
  register_module("point_mlp", point_mlp);
  register_module("proj", proj);
}

Var ObjectShapeEncoder::forward(const Var& offsets) const {
  if (offsets.ndim() != 4 || offsets.size(3) != 3)
    throw Error("ObjectShapeEncoder: offsets " + ag::shape_str(offsets.shape()) + " must be [B, N, K, 3]");
  return proj.forward(ag::max(point_mlp.forward(offsets), 2));  // [B, N, K, dim] -> [B, N, dim] -> [B, N, d]
}

}  // namespace histpol::policy
