// PolicyConfig <-> JSON, with validation that names the offending key.
#include "libcore/policy/policy_config.hpp"

#include <set>

#include "libcore/base/error.hpp"

namespace histpol::policy {

bool is_policy_name(const std::string& name) {
  static const std::set<std::string> names = {"hist-act", "hist-dp", "hist-rise", "act", "dp", "rise"};
  return names.count(name) > 0;
}

nlohmann::json PolicyConfig::to_json() const {
  return {{"policy", policy},
          {"horizon", horizon},
          {"action_dim", action_dim},
          {"proprio_dim", proprio_dim},
          {"use_proprio", use_proprio},
          {"obs", obs},
          {"image_width", image_width},
          {"image_height", image_height},
          {"use_image", use_image},
          {"wrist_camera", wrist_camera},
          {"num_objects", num_objects},
          {"points_per_object", points_per_object},
          {"d_model", d_model},
          {"heads", heads},
          {"encoder_layers", encoder_layers},
          {"decoder_layers", decoder_layers},
          {"ffn", ffn},
          {"dropout", dropout},
          {"cnn_channels", cnn_channels},
          {"act_latent_dim", act_latent_dim},
          {"act_cvae_layers", act_cvae_layers},
          {"act_kl_weight", act_kl_weight},
          {"act_latent_inference", act_latent_inference},
          {"act_object_anchors", act_object_anchors},
          {"track",
           {{"patch", track.patch},
            {"dim", track.dim},
            {"heads", track.heads},
            {"ffn", track.ffn},
            {"history_window", track.history_window},
            {"object_position", track.object_position},
            {"object_position_encoding", track.object_position_encoding},
            {"object_identity", track.object_identity},
            {"object_shape", track.object_shape},
            {"lag_fill", track.lag_fill}}},
          {"diffusion_train_steps", diffusion_train_steps},
          {"diffusion_inference_steps", diffusion_inference_steps},
          {"diffusion_hidden", diffusion_hidden},
          {"cloud_voxel_m", cloud_voxel_m},
          {"max_cloud_tokens", max_cloud_tokens}};
}

namespace {

template <class T>
void read(const nlohmann::json& j, const char* key, T& out, const std::string& where, const std::string& prefix = "") {
  if (!j.contains(key)) return;
  try {
    out = j.at(key).get<T>();
  } catch (const nlohmann::json::exception&) {
    throw Error("config key '" + prefix + key + "' has the wrong type (" + std::string(j.at(key).type_name()) + ")",
                ErrorContext{where, {}, prefix + key, "see docs/policies.md for the config keys"});
  }
}

void reject_unknown(const nlohmann::json& j, const std::set<std::string>& known, const std::string& where,
                    const std::string& prefix) {
  for (const auto& [key, value] : j.items())
    if (!known.count(key))
      throw Error("unknown config key '" + prefix + key + "'", ErrorContext{where, {}, prefix + key, "see docs/policies.md for the config keys"});
}

}  // namespace

PolicyConfig PolicyConfig::from_json(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) throw Error("a policy config must be a JSON object", in_file(where));
  reject_unknown(j, {"policy", "horizon", "action_dim", "proprio_dim", "use_proprio", "obs", "image_width", "image_height", "use_image", "wrist_camera", "num_objects",
                     "points_per_object", "d_model", "heads", "encoder_layers", "decoder_layers", "ffn", "dropout",
                     "cnn_channels", "act_latent_dim", "act_cvae_layers", "act_kl_weight", "act_latent_inference", "act_object_anchors", "track", "diffusion_train_steps", "diffusion_inference_steps", "diffusion_hidden",
                     "cloud_voxel_m", "max_cloud_tokens"},
                 where, "");
  PolicyConfig c;
  read(j, "policy", c.policy, where);
  read(j, "horizon", c.horizon, where);
  read(j, "action_dim", c.action_dim, where);
  read(j, "proprio_dim", c.proprio_dim, where);
  read(j, "use_proprio", c.use_proprio, where);
  read(j, "obs", c.obs, where);
  read(j, "image_width", c.image_width, where);
  read(j, "image_height", c.image_height, where);
  read(j, "use_image", c.use_image, where);
  read(j, "wrist_camera", c.wrist_camera, where);
  read(j, "num_objects", c.num_objects, where);
  read(j, "points_per_object", c.points_per_object, where);
  read(j, "d_model", c.d_model, where);
  read(j, "heads", c.heads, where);
  read(j, "encoder_layers", c.encoder_layers, where);
  read(j, "decoder_layers", c.decoder_layers, where);
  read(j, "ffn", c.ffn, where);
  read(j, "dropout", c.dropout, where);
  read(j, "cnn_channels", c.cnn_channels, where);
  read(j, "act_latent_dim", c.act_latent_dim, where);
  read(j, "act_cvae_layers", c.act_cvae_layers, where);
  read(j, "act_kl_weight", c.act_kl_weight, where);
  read(j, "act_latent_inference", c.act_latent_inference, where);
  read(j, "act_object_anchors", c.act_object_anchors, where);
  read(j, "diffusion_train_steps", c.diffusion_train_steps, where);
  read(j, "diffusion_inference_steps", c.diffusion_inference_steps, where);
  read(j, "diffusion_hidden", c.diffusion_hidden, where);
  read(j, "cloud_voxel_m", c.cloud_voxel_m, where);
  read(j, "max_cloud_tokens", c.max_cloud_tokens, where);
  if (j.contains("track")) {
    const auto& t = j.at("track");
    if (!t.is_object()) throw Error("config key 'track' must be an object", ErrorContext{where, {}, "track", {}});
    reject_unknown(t, {"patch", "dim", "heads", "ffn", "history_window", "object_position", "object_position_encoding", "object_identity", "object_shape", "lag_fill"},
                   where, "track.");
    read(t, "patch", c.track.patch, where, "track.");
    read(t, "dim", c.track.dim, where, "track.");
    read(t, "heads", c.track.heads, where, "track.");
    read(t, "ffn", c.track.ffn, where, "track.");
    read(t, "history_window", c.track.history_window, where, "track.");
    read(t, "object_position", c.track.object_position, where, "track.");
    read(t, "object_position_encoding", c.track.object_position_encoding, where, "track.");
    read(t, "object_identity", c.track.object_identity, where, "track.");
    read(t, "object_shape", c.track.object_shape, where, "track.");
    read(t, "lag_fill", c.track.lag_fill, where, "track.");
  }
  c.validate(where);
  return c;
}

void PolicyConfig::validate(const std::string& where) const {
  auto fail = [&](const std::string& key, const std::string& why) {
    throw Error("config key '" + key + "' " + why, ErrorContext{where, {}, key, "see docs/policies.md for the config keys"});
  };
  if (!is_policy_name(policy)) fail("policy", "must be one of hist-act, hist-dp, hist-rise, act, dp, rise (got '" + policy + "')");
  if (horizon < 1) fail("horizon", "must be >= 1");
  if (action_dim != 10 || proprio_dim != 10) fail("action_dim", "must be 10 (xyz + rot6d + gripper)");
  if (uses_cloud() != (obs == "cloud"))
    fail("obs", "'" + obs + "' does not suit policy '" + policy + "' (rise/hist-rise need a cloud dataset, the others an image one)");
  if (wrist_camera && obs != "image") fail("wrist_camera", "adds a second image; it needs an image policy (not '" + policy + "')");
  if (!use_image && obs != "image") fail("use_image", "applies to image policies (not '" + policy + "')");
  if (!use_image && !uses_tracks())
    fail("use_image", "false leaves the Markovian policy '" + policy + "' only the proprioception; use it with hist-act or hist-dp");
  if (!use_image && wrist_camera) fail("use_image", "false drops the images, so it cannot go with wrist_camera (a dataset built with --wrist-camera)");
  if (obs == "image" && (image_width < 16 || image_height < 16)) fail("image_width", "must be >= 16");
  if (d_model < 8 || d_model % heads != 0) fail("d_model", "must be >= 8 and divisible by heads");
  if (encoder_layers < 1) fail("encoder_layers", "must be >= 1");
  if (decoder_layers < 1) fail("decoder_layers", "must be >= 1");
  if (ffn < 1) fail("ffn", "must be >= 1");
  if (dropout < 0 || dropout >= 1) fail("dropout", "must be in [0, 1)");
  if (cnn_channels.empty()) fail("cnn_channels", "must list at least one stage");
  for (int ch : cnn_channels)
    if (ch < 8 || ch % 8 != 0) fail("cnn_channels", "entries must be multiples of 8 (GroupNorm groups)");
  if (act_latent_dim < 0) fail("act_latent_dim", "must be >= 0 (0 = no CVAE)");
  if (act_latent_dim > 0 && uses_diffusion())
    fail("act_latent_dim", "is ACT's CVAE: it applies to hist-act and act, not '" + policy + "'");
  if (act_cvae_layers < 1) fail("act_cvae_layers", "must be >= 1");
  if (act_kl_weight < 0) fail("act_kl_weight", "must be >= 0");
  if (act_latent_inference != "zero" && act_latent_inference != "sample")
    fail("act_latent_inference", "must be \"zero\" or \"sample\" (got '" + act_latent_inference + "')");
  if (act_object_anchors && policy != "hist-act")
    fail("act_object_anchors", "anchors HistACT's actions to the tracked objects: it applies to hist-act only, not '" + policy + "'");
  if (act_object_anchors && !track.object_position)
    fail("act_object_anchors", "needs track.object_position true: the anchors are the objects' current positions");
  if (track.patch < 1) fail("track.patch", "must be >= 1");
  if (track.dim < 8 || track.dim % track.heads != 0) fail("track.dim", "must be >= 8 and divisible by track.heads");
  if (track.history_window < 0) fail("track.history_window", "must be >= 0 (0 = the full history)");
  if (track.lag_fill != "truncate" && track.lag_fill != "hold")
    fail("track.lag_fill", "must be \"truncate\" or \"hold\" (got '" + track.lag_fill + "')");
  if (track.object_position_encoding != "linear" && track.object_position_encoding != "sinusoidal")
    fail("track.object_position_encoding", "must be \"linear\" or \"sinusoidal\" (got '" + track.object_position_encoding + "')");
  if (track.object_position_encoding == "sinusoidal" && !track.object_position)
    fail("track.object_position_encoding", "\"sinusoidal\" encodes the object position: it needs track.object_position true");
  if (uses_tracks() && (num_objects < 1 || points_per_object < 1))
    fail("num_objects", "a history-aware policy needs tracks (the dataset has none)");
  if (diffusion_train_steps < 2) fail("diffusion_train_steps", "must be >= 2");
  if (diffusion_inference_steps < 1 || diffusion_inference_steps > diffusion_train_steps)
    fail("diffusion_inference_steps", "must be in [1, diffusion_train_steps]");
  if (cloud_voxel_m <= 0) fail("cloud_voxel_m", "must be > 0");
  if (max_cloud_tokens < 1) fail("max_cloud_tokens", "must be >= 1");
}

}  // namespace histpol::policy
