// The soft choice of an object to anchor each action query's position to.
#include "libcore/policy/object_anchor.hpp"

#include <cmath>

#include "libcore/base/error.hpp"

namespace histpol::policy {

ObjectAnchor::ObjectAnchor(int d_model)
    : query(d_model, d_model), key(d_model, d_model), none(d_model, 1), d_model_(d_model) {
  register_module("query", query);
  register_module("key", key);
  register_module("none", none);
}

Var ObjectAnchor::weights(const Var& queries, const Var& objects) const {
  if (queries.ndim() != 3 || objects.ndim() != 3 || queries.size(0) != objects.size(0) ||
      queries.size(2) != d_model_ || objects.size(2) != d_model_)
    throw Error("ObjectAnchor: queries " + ag::shape_str(queries.shape()) + " and objects " +
                ag::shape_str(objects.shape()) + " must be [B, H, " + std::to_string(d_model_) +
                "] and [B, N, " + std::to_string(d_model_) + "]");
  const Var scores = ag::matmul(query.forward(queries), ag::transpose(key.forward(objects), 1, 2)) *
                     (1.0 / std::sqrt(d_model_));
  return ag::softmax(ag::concat({scores, none.forward(queries)}, 2), 2);  // [B, H, N + 1]
}

Var ObjectAnchor::anchor(const Var& queries, const Var& objects, const Var& object_position) const {
  return anchor_of(weights(queries, objects), object_position);
}

Var ObjectAnchor::anchor_of(const Var& weights, const Var& object_position) {
  const int64_t N = weights.ndim() == 3 ? weights.size(2) - 1 : -1;
  if (N < 1 || object_position.ndim() != 3 || object_position.size(0) != weights.size(0) ||
      object_position.size(1) != N || object_position.size(2) != 3)
    throw Error("ObjectAnchor: object_position " + ag::shape_str(object_position.shape()) +
                " must be [B, N, 3] for weights " + ag::shape_str(weights.shape()) +
                " [B, H, N + 1]");
  return ag::matmul(ag::slice(weights, 2, 0, N), object_position);  // "none" adds 0
}

}  // namespace histpol::policy
