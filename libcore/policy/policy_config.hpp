// The architecture of a policy, as a resolved JSON config saved with every run and bundle.
// Defaults are sized to train on two CPU cores (widths 64-128); every size is configurable.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace histpol::policy {

struct TrackEncoderConfig {
  int patch = 4;             // P frames per patch (paper Sec. III-C)
  int dim = 64;              // patch embedding and track token width
  int heads = 4;             // the learnable query's cross-attention heads
  int ffn = 128;             // the FFN after the cross-attention
  int history_window = 0;    // > 0: only the last h frames (the fixed-window baseline)
  bool object_position = true;  // add the object's current position to its token (reference 2.2)
  // How that position enters the token: "linear" (a learned Linear(3 -> d) of the normalised
  // position) or "sinusoidal" (that plus a fixed 3D sinusoidal encoding of it, as the reference's
  // SparsePositionalEncoding places objects; kObjectPositionScale sets its unit).
  std::string object_position_encoding = "linear";
  // Add a learned embedding of the object's slot to its token. Slot i is the i-th object of the
  // dataset, which every episode and the bundle list by the same names in the same order, so it
  // names one object everywhere. Off, the tokens are told apart by their content alone, as in the
  // reference; on swap_hard a toy's token then differs from its coaster's by height only.
  bool object_identity = false;
  // Add a PointNet feature of the object's K points at the last history frame, each relative to
  // their mean (object_shape_encoder.hpp): how the object stands now (its yaw, its outline),
  // which neither the track tokens (relative to each track's first position) nor the mean
  // position carry. Off by default, as in the paper.
  bool object_shape = false;
  // Whether the batch needs each point's current position (sample.track_position).
  bool reads_positions() const { return object_position || object_shape; }
  // The newest frames a lagging tracker has not delivered (and random drop removes in training):
  //   "truncate"  the history ends at the last tracked frame (the paper's and reference's random
  //               drop, 2.4), so its length no longer says how long the episode has run;
  //   "hold"      the history keeps one frame per elapsed frame, the missing ones repeating the
  //               last tracked position: the policy still knows the elapsed time; only the
  //               positions are stale.
  std::string lag_fill = "truncate";
};

struct PolicyConfig {
  std::string policy = "hist-act";  // hist-act | hist-dp | hist-rise | act | dp | rise
  int horizon = 20;
  int action_dim = 10;
  int proprio_dim = 10;
  // false: the proprioception token sees zeros (a learned constant), so the policy must read the
  // robot's state from the observation, as RISE does (reference 1.3: no proprioception input).
  bool use_proprio = true;
  // Observation (fixed by the dataset).
  std::string obs = "image";
  int image_width = 128, image_height = 96;
  // false (image policies with tracks): the sequence has no image tokens and the CNN never runs,
  // so the policy acts on proprioception and the object tokens alone, which carry each tracked
  // object's history and current 3D position. A diagnostic of what the image adds; the dataset
  // still holds the images, so the same dataset trains both.
  bool use_image = true;
  // A second image from the wrist camera, at the same size, through its own encoder (the paper's
  // 2D policies read it as an auxiliary input, Sec. IV-A). Set by datasets built with
  // --wrist-camera; configs from before it read as false.
  bool wrist_camera = false;
  int num_objects = 0, points_per_object = 0;
  // Backbone.
  int d_model = 128;
  int heads = 4;
  int encoder_layers = 2;
  int decoder_layers = 1;
  int ffn = 512;
  double dropout = 0.1;
  std::vector<int> cnn_channels = {16, 32, 64, 128};  // image encoder stages (stride 2 each)
  // ACT's CVAE (hist-act, act; Zhao et al. 2023, Sec. IV-B): in training a transformer encoder
  // reads [CLS, proprioception, the target chunk] and infers a style latent z ~ N(mu, sigma^2);
  // the policy reads z as one more token, and the loss adds act_kl_weight * KL(q(z) || N(0, I)).
  // At inference z is act_latent_inference's (below). The latent lets demonstrations that go two ways from
  // the same observation be fitted without averaging the two (swap_hard's choice of toy).
  // 0 leaves the CVAE out (the default, and every run before it existed).
  int act_latent_dim = 0;
  int act_cvae_layers = 2;      // ACT's encoder has 4 at d_model 512
  double act_kl_weight = 10.0;  // ACT's beta
  // The latent at inference: "zero" (ACT's: the prior's mean) or "sample" (one z ~ N(0, I) per
  // trial, held for all its queries, so a trial commits to one way of acting; the mean of two
  // ways can lie between them). A deploy-time choice: histpol deploy --act-latent.
  std::string act_latent_inference = "zero";
  // hist-act: each action query's TCP position is an offset from a soft choice among the objects'
  // current positions, or from none (object_anchor.hpp). Off (the paper's head, and every run
  // before it existed), the position is regressed directly. Needs track.object_position.
  bool act_object_anchors = false;
  TrackEncoderConfig track;
  // Diffusion heads (hist-dp, hist-rise, dp, rise).
  int diffusion_train_steps = 100;
  int diffusion_inference_steps = 16;
  int diffusion_hidden = 256;
  // Point-cloud encoder (hist-rise, rise).
  double cloud_voxel_m = 0.02;
  int max_cloud_tokens = 96;

  bool uses_tracks() const { return policy.rfind("hist-", 0) == 0; }
  bool uses_cloud() const { return policy == "hist-rise" || policy == "rise"; }
  bool uses_diffusion() const { return policy != "hist-act" && policy != "act"; }

  nlohmann::json to_json() const;
  // Unknown keys and out-of-range values are errors naming the key (`where` names the file).
  static PolicyConfig from_json(const nlohmann::json& j, const std::string& where = "");
  void validate(const std::string& where = "") const;
};

bool is_policy_name(const std::string& name);

}  // namespace histpol::policy
