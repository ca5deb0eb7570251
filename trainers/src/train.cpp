// The training loop of `histpol train`.
#include "trainers/src/train.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>

#include "libcore/autograd/parallel.hpp"
#include "libcore/base/atomic_file.hpp"
#include "libcore/base/error.hpp"
#include "libcore/base/progress.hpp"
#include "libcore/dataset/dataset.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/nn/state_dict.hpp"
#include "libcore/optim/optim.hpp"
#include "libcore/policy/policy.hpp"
#include "trainers/src/checkpoint.hpp"
#include "trainers/src/loss_curve.hpp"

namespace histpol::trainers {
namespace fs = std::filesystem;

nlohmann::json TrainConfig::to_json() const {
  return {{"steps", steps},
          {"batch_size", batch_size},
          {"lr", lr},
          {"min_lr", min_lr},
          {"beta1", beta1},
          {"beta2", beta2},
          {"weight_decay", weight_decay},
          {"warmup_steps", warmup_steps},
          {"clip_grad_norm", clip_grad_norm},
          {"ema_decay", ema_decay},
          {"val_every", val_every},
          {"val_batches", val_batches},
          {"checkpoint_every", checkpoint_every},
          {"seed", seed},
          {"threads", threads},
          {"random_drop", random_drop},
          {"drop_probability", drop_probability},
          {"se3_augment", se3_augment},
          {"se3_max_shift_m", se3_max_shift_m},
          {"se3_max_yaw_deg", se3_max_yaw_deg},
          {"se3_warp_image", se3_warp_image},
          {"image_shift_px", image_shift_px},
          {"start_fraction", start_fraction},
          {"start_frames", start_frames},
          {"image_dropout", image_dropout}};
}

TrainConfig TrainConfig::from_json(const nlohmann::json& j, const std::string& where) {
  TrainConfig c;
  nlohmann::json merged = c.to_json();
  for (const auto& [key, value] : j.items()) {
    if (!merged.contains(key))
      throw Error("unknown training config key '" + key + "'", ErrorContext{where, {}, "train." + key, "see docs/policies.md"});
    if (value.type() != merged[key].type() && !(value.is_number() && merged[key].is_number()))
      throw Error("training config key '" + key + "' has the wrong type", ErrorContext{where, {}, "train." + key, "see docs/policies.md"});
    merged[key] = value;
  }
  auto get = [&](const char* key, auto& out) { out = merged.at(key).get<std::decay_t<decltype(out)>>(); };
  get("steps", c.steps);
  get("batch_size", c.batch_size);
  get("lr", c.lr);
  get("min_lr", c.min_lr);
  get("beta1", c.beta1);
  get("beta2", c.beta2);
  get("weight_decay", c.weight_decay);
  get("warmup_steps", c.warmup_steps);
  get("clip_grad_norm", c.clip_grad_norm);
  get("ema_decay", c.ema_decay);
  get("val_every", c.val_every);
  get("val_batches", c.val_batches);
  get("checkpoint_every", c.checkpoint_every);
  get("seed", c.seed);
  get("threads", c.threads);
  get("random_drop", c.random_drop);
  get("drop_probability", c.drop_probability);
  get("se3_augment", c.se3_augment);
  get("se3_max_shift_m", c.se3_max_shift_m);
  get("se3_max_yaw_deg", c.se3_max_yaw_deg);
  get("se3_warp_image", c.se3_warp_image);
  get("image_shift_px", c.image_shift_px);
  get("start_fraction", c.start_fraction);
  get("start_frames", c.start_frames);
  get("image_dropout", c.image_dropout);
  auto fail = [&](const std::string& key, const std::string& why) {
    throw Error("training config key '" + key + "' " + why, ErrorContext{where, {}, "train." + key, {}});
  };
  if (c.steps < 1) fail("steps", "must be >= 1");
  if (c.batch_size < 1) fail("batch_size", "must be >= 1");
  if (c.image_shift_px < 0 || c.image_shift_px > 64) fail("image_shift_px", "must be in 0..64");
  if (!(c.se3_max_shift_m >= 0 && c.se3_max_shift_m <= 1)) fail("se3_max_shift_m", "must be in 0..1 (metres)");
  if (!(c.se3_max_yaw_deg >= 0 && c.se3_max_yaw_deg <= 180)) fail("se3_max_yaw_deg", "must be in 0..180");
  if (!(c.lr > 0)) fail("lr", "must be > 0");
  if (c.warmup_steps < 0) fail("warmup_steps", "must be >= 0");
  if (c.val_every < 1 || c.checkpoint_every < 1) fail("checkpoint_every", "and val_every must be >= 1");
  if (c.threads < 1) fail("threads", "must be >= 1");
  if (!(c.drop_probability >= 0 && c.drop_probability <= 1)) fail("drop_probability", "must be in 0..1");
  if (c.ema_decay < 0 || c.ema_decay >= 1) fail("ema_decay", "must be in [0, 1)");
  if (!(c.start_fraction >= 0 && c.start_fraction <= 1)) fail("start_fraction", "must be in 0..1");
  if (c.start_frames < 0) fail("start_frames", "must be >= 0 (0: the horizon)");
  if (!(c.image_dropout >= 0 && c.image_dropout < 1))
    fail("image_dropout", "must be in [0, 1): at 1 the policy would never see the image it deploys with (set policy.use_image "
                          "to false for a policy without one)");
  return c;
}

namespace {

// The randomness of step `step` depends on (seed, step) only, so a resumed run replays it.
uint64_t step_seed(uint64_t seed, int64_t step, uint64_t stream) {
  uint64_t z = seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(step) * 0xBF58476D1CE4E5B9ull + stream * 0x94D049BB133111EBull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// The dataset fixes the observation, horizon and track shape; the config file and flags the rest.
nlohmann::json resolve_config(const TrainOptions& o, const dataset::TrackDataset& ds, TrainConfig& train) {
  policy::PolicyConfig pc;
  pc.policy = o.policy;
  nlohmann::json pj = pc.to_json();
  const auto& dc = ds.config();
  pj["horizon"] = ds.horizon();
  pj["obs"] = dc.at("obs");
  pj["image_width"] = dc.at("image_size")[0];
  pj["image_height"] = dc.at("image_size")[1];
  pj["wrist_camera"] = dc.value("wrist_camera", false);
  const auto& episodes = dc.at("episodes");
  const auto& e0 = episodes.at(0);
  pj["num_objects"] = e0.at("objects").size();
  pj["points_per_object"] = e0.at("points_per_object");
  for (const auto& e : episodes)
    if (e.at("objects") != e0.at("objects") || e.at("points_per_object") != e0.at("points_per_object"))
      throw Error("episodes of the dataset track different objects (" + e.at("name").get<std::string>() + " vs " +
                      e0.at("name").get<std::string>() + ")",
                  ErrorContext{o.dataset.string(), {}, "objects", "track every episode with the same objects"});
  train = o.train;
  if (!o.config_file.empty()) {
    nlohmann::json file;
    try {
      file = nlohmann::json::parse(read_file(o.config_file));
    } catch (const nlohmann::json::exception& e) {
      throw Error(std::string("invalid JSON: ") + e.what(), in_file(o.config_file.string()));
    }
    for (const auto& [key, value] : file.items())
      if (key != "policy" && key != "train")
        throw Error("unknown top-level key '" + key + "' (expected \"policy\" and \"train\")", ErrorContext{o.config_file.string(), {}, key, {}});
    if (file.contains("policy")) {
      for (const char* fixed : {"horizon", "obs", "image_width", "image_height", "wrist_camera", "num_objects", "points_per_object"})
        if (file["policy"].contains(fixed) && file["policy"][fixed] != pj[fixed])
          throw Error(std::string("'policy.") + fixed + "' is fixed by the dataset (" + pj[fixed].dump() + ")",
                      ErrorContext{o.config_file.string(), {}, std::string("policy.") + fixed, "remove it from the config"});
      if (file["policy"].contains("policy") && file["policy"]["policy"] != o.policy)
        throw Error("'policy.policy' says " + file["policy"]["policy"].dump() + " but --policy is '" + o.policy + "'",
                    ErrorContext{o.config_file.string(), {}, "policy.policy", "remove it from the config or pass the same --policy"});
      pj.merge_patch(file["policy"]);
    }
    if (file.contains("train")) {
      nlohmann::json tj = train.to_json();
      tj.merge_patch(file["train"]);
      train = TrainConfig::from_json(tj, o.config_file.string());
    }
  }
  pj["policy"] = o.policy;  // the file may repeat it, not contradict it (checked above)
  if (o.policy_overrides.is_object()) pj.merge_patch(o.policy_overrides);
  if (o.train_overrides.is_object()) {
    nlohmann::json tj = train.to_json();
    tj.merge_patch(o.train_overrides);
    train = TrainConfig::from_json(tj, "command line");
  }
  const auto config = policy::PolicyConfig::from_json(pj, o.config_file.empty() ? "--policy" : o.config_file.string());
  return {{"format", "histpol-run"},
          {"format_version", 1},
          {"policy", config.to_json()},
          {"train", train.to_json()},
          {"dataset", {{"path", fs::absolute(o.dataset).string()}, {"config", dc}}}};
}

bool decays(const std::string& name) {
  // No weight decay on biases, norms, embeddings, positions and queries (as minGPT / DETR).
  for (const char* keep : {"bias", "norm", "pos", "query", "token_type"})
    if (name.find(keep) != std::string::npos) return false;
  return true;
}

double validation_loss(const policy::Policy& model, const std::vector<policy::Batch>& batches) {
  if (batches.empty()) return -1;
  ag::NoGradGuard no_grad;
  double sum = 0;
  for (const auto& b : batches) sum += model.loss(b).item();
  return sum / static_cast<double>(batches.size());
}

void write_losses_csv(const fs::path& path, const LossLog& log) {
  std::ostringstream out;
  out << "step,train_loss,val_loss\n";
  size_t v = 0;
  for (size_t i = 0; i < log.train.size(); ++i) {
    out << i + 1 << ',' << log.train[i] << ',';
    if (v < log.val.size() && log.val[v].first == static_cast<int64_t>(i + 1)) out << log.val[v++].second;
    out << '\n';
  }
  write_file_atomic(path, out.str(), false);
}

}  // namespace

// The training samples within `start_frames` (0: the horizon) of their episode's first.
std::vector<int64_t> start_samples(const dataset::TrackDataset& ds, const TrainConfig& c) {
  const int64_t frames = c.start_frames > 0 ? c.start_frames : ds.horizon();
  std::vector<int64_t> out;
  for (int64_t i = 0; i < ds.size(dataset::Split::kTrain); ++i)
    if (ds.frames_after_start(dataset::Split::kTrain, i) < frames) out.push_back(i);
  return out;
}

std::vector<dataset::Sample> draw_batch(const dataset::TrackDataset& ds, const TrainConfig& c, const std::vector<int64_t>& starts,
                                        int64_t step) {
  std::mt19937_64 rng(step_seed(c.seed, step, 1));
  dataset::AugmentOptions aug;
  aug.random_drop = c.random_drop;
  aug.drop_probability = c.drop_probability;
  aug.se3 = c.se3_augment;
  aug.max_shift_m = c.se3_max_shift_m;
  aug.max_yaw_rad = c.se3_max_yaw_deg * M_PI / 180.0;
  aug.se3_warp_image = c.se3_warp_image;
  aug.image_shift_px = c.image_shift_px;
  const int64_t n = ds.size(dataset::Split::kTrain);
  std::vector<dataset::Sample> samples;
  for (int i = 0; i < c.batch_size; ++i) {
    int64_t index = static_cast<int64_t>(rng() % static_cast<uint64_t>(n));
    // Drawn only when asked for, so runs without it keep their exact sample stream.
    if (c.start_fraction > 0 && !starts.empty() && std::uniform_real_distribution<double>(0, 1)(rng) < c.start_fraction)
      index = starts[rng() % starts.size()];
    samples.push_back(ds.sample(dataset::Split::kTrain, index, rng, aug));
  }
  return samples;
}

ag::Tensor image_dropout_mask(const TrainConfig& c, int64_t step, int64_t batch_size) {
  if (c.image_dropout <= 0) return {};
  std::mt19937_64 rng(step_seed(c.seed, step, 5));
  ag::Tensor mask = ag::Tensor::zeros({batch_size}, ag::DType::kU8);
  for (int64_t i = 0; i < batch_size; ++i)
    mask.data<uint8_t>()[i] = std::uniform_real_distribution<double>(0, 1)(rng) < c.image_dropout ? 1 : 0;
  return mask;
}

std::vector<std::string> config_warnings(const policy::PolicyConfig& policy, const TrainConfig& train) {
  std::vector<std::string> out;
  if (policy.wrist_camera && train.se3_augment)
    out.push_back(
        "train.se3_augment moves the actions but not the wrist camera's view of the table; on swap_hard the two together "
        "made 2 of 46 first grasps against 14 of 46 with the shift alone (docs/policies.md, \"The wrist camera\"). "
        "Set train.se3_augment to false, or build the dataset without --wrist-camera");
  if (policy.uses_cloud() && train.image_shift_px > 0)
    out.push_back("train.image_shift_px has no effect on the point-cloud policy " + policy.policy + "; remove it from the config");
  if (train.se3_warp_image && (policy.uses_cloud() || !train.se3_augment))
    out.push_back(std::string("train.se3_warp_image has no effect ") +
                  (policy.uses_cloud() ? "on the point-cloud policy " + policy.policy + " (its cloud moves with the shift anyway)"
                                       : "without train.se3_augment") +
                  "; remove it or set train.se3_augment to true");
  if (train.se3_augment && !policy.uses_cloud() && !policy.uses_tracks() && !train.se3_warp_image)
    out.push_back("train.se3_augment shifts the actions of the Markovian image policy " + policy.policy +
                  " while its image stays put, and it has no tracks to learn the shift from (docs/policies.md, "
                  "\"Augmentation\"); set train.se3_warp_image to true or train.se3_augment to false");
  if (train.image_dropout > 0 && policy.uses_cloud())
    out.push_back("train.image_dropout has no effect on the point-cloud policy " + policy.policy + "; remove it from the config");
  if (!policy.use_image)
    for (const auto& [key, set] : {std::pair<const char*, bool>{"image_dropout", train.image_dropout > 0},
                                   {"image_shift_px", train.image_shift_px > 0},
                                   {"se3_warp_image", train.se3_warp_image}})
      if (set) out.push_back(std::string("train.") + key + " has no effect on a policy with policy.use_image false; remove it from the config");
  return out;
}

TrainSummary run_training(const TrainOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  const dataset::TrackDataset ds = dataset::TrackDataset::open(o.dataset);
  if (ds.size(dataset::Split::kTrain) == 0)
    throw Error("the dataset has no training samples", ErrorContext{o.dataset.string(), {}, "episodes", "record more episodes"});
  TrainConfig tc;
  const nlohmann::json resolved = resolve_config(o, ds, tc);
  const std::string resolved_text = resolved.dump(2);
  const policy::PolicyConfig pc = policy::PolicyConfig::from_json(resolved["policy"]);
  const fs::path checkpoint = o.out / "checkpoint.safetensors";
  if (!o.resume && fs::exists(checkpoint))
    throw Error("run directory already holds a checkpoint", ErrorContext{o.out.string(), {}, {}, "pass --resume to continue it, or choose another --out"});
  if (o.resume && !fs::exists(checkpoint))
    throw Error("nothing to resume: no checkpoint", ErrorContext{checkpoint.string(), {}, {}, "drop --resume to start the run"});
  fs::create_directories(o.out);

  ag::set_num_threads(tc.threads);
  nn::manual_seed(tc.seed);
  std::unique_ptr<policy::Policy> model = policy::make_policy(pc);
  nn::FlatParameters flat(*model);
  optim::AdamW adam(flat, {.lr = tc.lr, .beta1 = tc.beta1, .beta2 = tc.beta2, .eps = 1e-8, .weight_decay = tc.weight_decay});
  adam.set_weight_decay_filter(decays);
  std::unique_ptr<optim::EMA> ema;
  if (pc.uses_diffusion()) ema = std::make_unique<optim::EMA>(flat, optim::EMAOptions{.decay = tc.ema_decay, .warmup = true});

  CheckpointState state;
  state.config = resolved_text;
  if (o.resume) {
    const CheckpointState saved =
        read_checkpoint(checkpoint, resolved_text, flat, adam.exp_avg(), adam.exp_avg_sq(), ema ? &ema->shadow() : nullptr);
    state = saved;
    adam.set_steps(saved.adam_steps);
    if (ema) ema->set_updates(saved.ema_updates);
  }
  write_file_atomic(o.out / "config.json", resolved_text + "\n");

  // A fixed validation set: evenly spaced samples, no drop, no augmentation.
  std::vector<policy::Batch> val_batches;
  const int64_t n_val = ds.size(dataset::Split::kVal);
  if (n_val > 0) {
    std::mt19937_64 unused(0);
    const int64_t count = std::min<int64_t>(n_val, static_cast<int64_t>(tc.val_batches) * tc.batch_size);
    std::vector<dataset::Sample> samples;
    for (int64_t i = 0; i < count; ++i) {
      samples.push_back(ds.sample(dataset::Split::kVal, i * n_val / count, unused));
      if (static_cast<int>(samples.size()) == tc.batch_size || i + 1 == count) {
        val_batches.push_back(policy::collate(samples, pc, true));
        val_batches.back().seed = step_seed(tc.seed, static_cast<int64_t>(val_batches.size()), 3);
        samples.clear();
      }
    }
  }

  const std::vector<int64_t> starts = tc.start_fraction > 0 ? start_samples(ds, tc) : std::vector<int64_t>{};
  TrainSummary summary;
  summary.warnings = config_warnings(pc, tc);
  for (const auto& w : summary.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
  summary.resumed_from = state.step;
  summary.parameters = flat.size();
  summary.config = pc;
  ProgressBar bar("train " + pc.policy, tc.steps, "steps", o.progress);
  bar.add(state.step);
  // Datasets are often named "ds" inside a task folder: name the folder too.
  const fs::path ds_abs = fs::absolute(o.dataset).lexically_normal();
  const std::string ds_name = (ds_abs.filename().empty() ? ds_abs.parent_path() : ds_abs).filename().string();
  const std::string title = pc.policy + " on " + (ds_abs.parent_path().filename() / ds_name).string() + (pc.uses_diffusion() ? ", noise MSE" : ", L1");
  auto save = [&] {
    state.adam_steps = adam.steps();
    state.ema_updates = ema ? ema->updates() : 0;
    write_checkpoint(checkpoint, flat, adam.exp_avg(), adam.exp_avg_sq(), ema ? &ema->shadow() : nullptr, state);
    write_loss_curve(o.out / "loss_curve.png", state.log, title);
    write_losses_csv(o.out / "losses.csv", state.log);
  };
  const auto loop_start = std::chrono::steady_clock::now();
  int64_t ran = 0;
  model->train();
  while (state.step < tc.steps && (o.stop_after == 0 || ran < o.stop_after)) {
    const int64_t step = state.step;
    policy::Batch batch = policy::collate(draw_batch(ds, tc, starts, step), pc, true);
    batch.seed = step_seed(tc.seed, step, 2);
    batch.image_dropped = image_dropout_mask(tc, step, batch.size);  // policies without an image ignore it
    ag::manual_seed(step_seed(tc.seed, step, 4));  // dropout masks
    adam.set_lr(optim::cosine_with_warmup(step, tc.lr, tc.warmup_steps, tc.steps, tc.min_lr));
    flat.zero_grad();
    ag::Var loss = model->loss(batch);
    const double value = loss.item();
    if (!std::isfinite(value))
      throw Error("training loss is not finite at step " + std::to_string(step + 1),
                  ErrorContext{o.out.string(), {}, "loss", "lower train.lr or check the dataset normalisation"});
    loss.backward();
    if (tc.clip_grad_norm > 0) optim::clip_grad_norm(flat.grads(), tc.clip_grad_norm);
    adam.step();
    if (ema) ema->update();
    state.log.train.push_back(static_cast<float>(value));
    ++state.step;
    ++ran;
    if (state.step % tc.val_every == 0 || state.step == tc.steps) {
      model->eval();
      double v;
      if (ema) {
        // Validate the averaged weights, which are what gets exported.
        ag::Tensor live = flat.values().clone();
        ema->copy_to(flat);
        v = validation_loss(*model, val_batches);
        flat.values().copy_from(live);
      } else {
        v = validation_loss(*model, val_batches);
      }
      model->train();
      if (v >= 0) state.log.val.emplace_back(state.step, static_cast<float>(v));
    }
    if (state.step % tc.checkpoint_every == 0 || state.step == tc.steps) save();
    char status[96];
    std::snprintf(status, sizeof status, "loss %.4f%s", value,
                  state.log.val.empty() ? "" : (" val " + std::to_string(state.log.val.back().second).substr(0, 6)).c_str());
    bar.set_status(status);
    bar.add(1);
  }
  bar.finish();
  const double loop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - loop_start).count();
  if (state.step == tc.steps) {
    if (ema) ema->copy_to(flat);
    nn::save_safetensors(*model, o.out / "model.safetensors",
                         {{"format", "histpol-model"}, {"config", resolved["policy"].dump()}, {"steps", std::to_string(state.step)}});
  }
  summary.steps = state.step;
  const size_t tail = std::min<size_t>(50, state.log.train.size());
  for (size_t i = state.log.train.size() - tail; i < state.log.train.size(); ++i) summary.train_loss += state.log.train[i] / tail;
  summary.val_loss = state.log.val.empty() ? -1 : state.log.val.back().second;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  summary.steps_per_s = ran > 0 ? ran / loop_s : 0;
  return summary;
}

}  // namespace histpol::trainers
