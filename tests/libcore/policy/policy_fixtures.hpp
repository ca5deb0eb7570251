// Shared by the policy tests: a configuration small enough to train in a test, the memory
// problem in its smallest form (the same observation after two different pasts), and a loop
// that fits one batch.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "libcore/dataset/dataset.hpp"
#include "libcore/nn/flat_parameters.hpp"
#include "libcore/optim/optim.hpp"
#include "libcore/policy/batch.hpp"
#include "libcore/policy/policy.hpp"
#include "libcore/policy/policy_config.hpp"

namespace histpol::policy::test {

inline PolicyConfig small_config(const std::string& name, int horizon) {
  PolicyConfig c;
  c.policy = name;
  c.obs = name.find("rise") != std::string::npos ? "cloud" : "image";
  c.horizon = horizon;
  c.image_width = 32;
  c.image_height = 24;
  c.num_objects = 2;
  c.points_per_object = 3;
  c.d_model = 32;
  c.heads = 4;
  c.encoder_layers = 1;
  c.decoder_layers = 1;
  c.ffn = 64;
  c.dropout = 0.0;
  c.cnn_channels = {8, 16};
  c.track.dim = 16;
  c.track.heads = 2;
  c.track.ffn = 32;
  c.diffusion_hidden = 128;
  c.diffusion_inference_steps = 10;
  c.max_cloud_tokens = 16;
  return c;
}

// A sample whose observation and proprioception do not depend on `sign`: a flat image (or a
// table patch for cloud policies) and the same current object positions. Only the past differs:
// object 0 moved left (sign -1) or right (+1), then stood still, over `history` frames. The
// caller sets the target actions.
inline dataset::Sample ambiguous_observation(const PolicyConfig& c, float sign, int history) {
  dataset::Sample s;
  if (c.obs == "image") {
    s.image = cv::Mat(c.image_height, c.image_width, CV_8UC3, cv::Scalar(90, 120, 200));
  } else {
    for (int i = 0; i < 200; ++i)  // a 20 x 10 grid of points on a 40 x 20 cm patch of table
      s.cloud.insert(s.cloud.end(), {0.4f + 0.02f * static_cast<float>(i % 20), -0.1f + 0.02f * static_cast<float>(i / 20), 0.01f, 0.6f, 0.5f, 0.4f});
  }
  s.proprio.assign(10, 0.1f);
  s.num_objects = c.num_objects;
  s.points_per_object = c.points_per_object;
  s.history = history;
  for (int n = 0; n < c.num_objects; ++n)
    for (int k = 0; k < c.points_per_object; ++k)
      for (int f = 0; f < history; ++f) {
        const float x = n == 0 && f > history / 3 ? 0.4f * sign : 0.f;  // moved, then stood still
        s.tracks.insert(s.tracks.end(), {x, 0.01f * k, 0.f});
        s.track_visible.push_back(1);
      }
  s.track_position.assign(static_cast<size_t>(c.num_objects) * c.points_per_object * 3, 0.f);  // now identical
  return s;
}

// Fits `policy` to `batch` by `steps` AdamW steps (lr 3e-3, no weight decay), each with its own
// batch seed as in training (the noise of ACT's latent and the diffusion heads); the last loss.
inline double fit_batch(Policy& policy, Batch batch, int steps = 150) {
  nn::FlatParameters flat(policy);
  optim::AdamW adam(flat, {.lr = 3e-3, .weight_decay = 0});
  double loss = 0;
  for (int step = 0; step < steps; ++step) {
    batch.seed = static_cast<uint64_t>(step);
    flat.zero_grad();
    ag::Var l = policy.loss(batch);
    loss = l.item();
    l.backward();
    adam.step();
  }
  return loss;
}

}  // namespace histpol::policy::test
