// HistACT's object anchors (act_object_anchors): each action query's TCP position is predicted
// as an offset from a point it chooses among the tracked objects' current positions.
//   scores[b, q, i] = (W_q h[b, q]) . (W_k m[b, i]) / sqrt(d_model)   i over the N objects
//   scores[b, q, N] = w_none . h[b, q] + c                             "no object"
//   w = softmax over the N + 1;  anchor[b, q] = sum_i w[b, q, i] p[b, i]   (none contributes 0)
// h are the decoder's outputs for the action queries, m the encoder's outputs at the object
// tokens, p the objects' normalised positions (the mean of each object's points at the last
// history frame, in the action's own normalisation). The action head's xyz is added to the anchor.
// Why: without it the reach to an object is a regression from the object's position through the
// transformer to an absolute TCP position, learned from the demonstrations' few dozen layouts; a
// grasp that must land within a centimetre of a toy's centre misses by +-2 cm on layouts it has
// not seen. With the anchor, "go to that object" is a choice plus a constant offset, exact for
// any layout, and a reach that does not go to an object (the corner, the ready pose) puts its
// weight on "none" and stays an absolute position.
#pragma once

#include "libcore/nn/layers.hpp"

namespace histpol::policy {

using ag::Var;

class ObjectAnchor : public nn::Module {
 public:
  explicit ObjectAnchor(int d_model);
  // queries [B, H, d], objects [B, N, d] -> the choice's weights [B, H, N + 1] (the last: none).
  Var weights(const Var& queries, const Var& objects) const;
  // ... and the anchor itself, [B, H, 3], from object_position [B, N, 3].
  Var anchor(const Var& queries, const Var& objects, const Var& object_position) const;
  // The anchor of given weights [B, H, N + 1] (from weights()).
  static Var anchor_of(const Var& weights, const Var& object_position);

  nn::Linear query, key, none;

 private:
  int d_model_;
};

}  // namespace histpol::policy
