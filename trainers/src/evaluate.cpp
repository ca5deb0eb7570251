// Open-loop evaluation of a bundle on a track dataset.
#include "trainers/src/evaluate.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <random>

#include "libcore/autograd/parallel.hpp"
#include "libcore/base/error.hpp"
#include "libcore/base/progress.hpp"
#include "libcore/dataset/dataset.hpp"
#include "libcore/dataset/rotation6d.hpp"
#include "libcore/policy/act_policy.hpp"
#include "libcore/policy/bundle.hpp"

namespace histpol::trainers {
namespace {

// Running sums of one error class.
struct ErrorSum {
  double xyz = 0, rot = 0, grip = 0, l1 = 0;
  int64_t n = 0;
  // The normalised pair gives the L1 the training loss sees; the physical pair (denormalised
  // once by the caller) the metres, degrees and gripper error.
  void add(const double* pred_norm, const double* target_norm, const double* pred, const double* target) {
    for (int k = 0; k < 10; ++k) l1 += std::abs(pred_norm[k] - target_norm[k]) / 10.0;
    const double dx = pred[0] - target[0], dy = pred[1] - target[1], dz = pred[2] - target[2];
    xyz += std::sqrt(dx * dx + dy * dy + dz * dz);  // as Normalization::position_distance_m
    const Eigen::Matrix3d Rp = dataset::rotation_from_6d(Eigen::Map<const Eigen::Matrix<double, 6, 1>>(pred + 3));
    const Eigen::Matrix3d Rt = dataset::rotation_from_6d(Eigen::Map<const Eigen::Matrix<double, 6, 1>>(target + 3));
    const double c = std::clamp(((Rp.transpose() * Rt).trace() - 1.0) / 2.0, -1.0, 1.0);
    rot += std::acos(c) * 180.0 / M_PI;
    grip += std::abs(pred[9] - target[9]);
    ++n;
  }
  ActionError mean() const {
    const double d = n > 0 ? static_cast<double>(n) : 1.0;
    return {xyz / d, rot / d, grip / d, l1 / d};
  }
};

nlohmann::json error_json(const ActionError& e) {
  return {{"xyz_m", e.xyz_m}, {"rotation_deg", e.rotation_deg}, {"gripper_m", e.gripper_m}, {"l1_normalised", e.l1_normalised}};
}

// The bundle must have been trained on data shaped and normalised like this dataset.
void check_compatible(const policy::Bundle& b, const dataset::TrackDataset& ds, const EvaluateOptions& o) {
  const auto where = [&](const std::string& field, const std::string& fix) {
    return ErrorContext{(o.dataset / "dataset.json").string(), {}, field, fix};
  };
  const auto& dc = ds.config();
  const std::string fix = "evaluate on a dataset built like the bundle's training dataset";
  if (dc.at("obs") != b.config.obs) throw Error("the dataset's observations are '" + dc.at("obs").get<std::string>() + "', the bundle's '" + b.config.obs + "'", where("obs", fix));
  if (ds.horizon() != b.config.horizon)
    throw Error("the dataset's horizon is " + std::to_string(ds.horizon()) + ", the bundle's " + std::to_string(b.config.horizon), where("horizon", fix));
  if (b.config.obs == "image" && (dc.at("image_size")[0] != b.config.image_width || dc.at("image_size")[1] != b.config.image_height))
    throw Error("the dataset's image size is " + dc.at("image_size").dump() + ", the bundle's [" + std::to_string(b.config.image_width) + "," +
                    std::to_string(b.config.image_height) + "]",
                where("image_size", fix));
  if (ds.normalization().to_json() != b.normalization.to_json())
    throw Error("the dataset's normalisation differs from the bundle's (" + ds.normalization().to_json().dump() + " vs " +
                    b.normalization.to_json().dump() + ")",
                where("normalization", "evaluate on the dataset the bundle was trained on, or one built with the same --fit-workspace"));
  const auto& episodes = dc.at("episodes");
  if (b.config.uses_tracks() && !episodes.empty()) {
    const auto objects = episodes.at(0).at("objects").get<std::vector<std::string>>();
    if (objects != b.objects) throw Error("the dataset tracks " + nlohmann::json(objects).dump() + ", the bundle " + nlohmann::json(b.objects).dump(), where("objects", fix));
  }
}

}  // namespace

nlohmann::json EvaluateResult::to_json() const {
  return {{"policy", policy},
          {"split", split},
          {"lag", lag},
          {"lag_fill", lag_fill},
          {"samples", samples},
          {"episodes", episodes},
          {"all", error_json(all)},
          {"first_step", error_json(first_step)},
          {"episode_start", error_json(episode_start)},
          {"xyz_m_by_step", xyz_m_by_step},
          {"median_xyz_m", median_xyz_m},
          {"denoising", DenoisingProbe::to_json(denoising)},
          {"grasp_targets", grasp_targets.to_json()},
          {"anchors", anchors.choices.empty() ? nlohmann::json() : anchors.to_json()}};
}

EvaluateResult evaluate_offline(const EvaluateOptions& o) {
  if (o.split != "val" && o.split != "train")
    throw Error("unknown split '" + o.split + "'", ErrorContext{{}, {}, "--split", "use val or train"});
  policy::Bundle bundle = policy::load_bundle(o.bundle);
  policy::override_lag_fill(bundle, o.lag_fill, "--lag-fill");
  const dataset::TrackDataset ds = dataset::TrackDataset::open(o.dataset);
  check_compatible(bundle, ds, o);
  const dataset::Split split = o.split == "val" ? dataset::Split::kVal : dataset::Split::kTrain;
  const int64_t available = ds.size(split);
  if (o.lag < 0) throw Error("negative lag " + std::to_string(o.lag), ErrorContext{{}, {}, "--lag", "use 0 or more frames"});
  if (available == 0)
    throw Error("the dataset has no " + o.split + " samples", ErrorContext{o.dataset.string(), {}, "split", "rebuild it with --val-frac > 0, or use --split train"});
  const int64_t count = o.max_samples > 0 ? std::min(o.max_samples, available) : available;
  ag::set_num_threads(o.threads);
  ag::NoGradGuard no_grad;

  const int H = bundle.config.horizon;
  EvaluateResult r;
  r.policy = bundle.config.policy;
  r.split = o.split;
  r.lag = o.lag;
  r.lag_fill = bundle.config.track.lag_fill;
  r.samples = count;
  ErrorSum all, first, start;
  std::vector<ErrorSum> by_step(static_cast<size_t>(H));
  std::vector<double> sample_means;
  GraspTargets grasp_targets(H);
  // Each episode's first sample: the first robot frame (samples start at frame 1 at the earliest).
  std::map<std::string, int64_t> start_frame;
  for (const auto& e : ds.config().at("episodes"))
    start_frame[e.at("name").get<std::string>()] = std::max<int64_t>(1, e.at("robot_start_index").get<int64_t>());
  std::map<std::string, bool> seen;
  dataset::AugmentOptions none;
  none.random_drop = false;
  none.fixed_drop = o.lag;
  std::mt19937_64 unused(0);
  std::unique_ptr<DenoisingProbe> probe;
  if (o.denoise) {
    const auto* diffusion = dynamic_cast<const policy::DiffusionPolicy*>(bundle.model.get());
    if (!diffusion)
      throw Error("--denoise probes a diffusion head, and '" + r.policy + "' has none", ErrorContext{o.bundle.string(), {}, "--denoise", "use it with hist-dp, dp, hist-rise or rise bundles"});
    probe = std::make_unique<DenoisingProbe>(*diffusion, bundle.normalization);
  }
  const policy::ActPolicy* anchored = nullptr;
  std::unique_ptr<AnchorProbe> anchor_probe;
  if (!o.anchors_png.empty()) {
    anchored = dynamic_cast<const policy::ActPolicy*>(bundle.model.get());
    if (!anchored || !anchored->anchor)
      throw Error("--anchors probes HistACT's object anchors, and this '" + r.policy + "' bundle has none",
                  ErrorContext{o.bundle.string(), {}, "--anchors", "use it with a hist-act bundle trained with policy.act_object_anchors true"});
    const auto dir = o.anchors_png.parent_path();
    if (!dir.empty() && !std::filesystem::is_directory(dir))
      throw Error("the directory of the anchor strips does not exist", ErrorContext{o.anchors_png.string(), {}, "--anchors", "create " + dir.string() + " first"});
    anchor_probe = std::make_unique<AnchorProbe>(bundle.objects, H);
  }
  ProgressBar bar("evaluate " + r.policy, count, "samples", o.progress);
  std::vector<dataset::Sample> samples, partners;
  for (int64_t i = 0; i < count; ++i) {
    const int64_t index = count == available ? i : i * available / count;
    samples.push_back(ds.sample(split, index, unused, none));
    // The probe's partner: half the split away, so in another episode (a split lists its
    // episodes' samples one episode after another).
    if (probe) partners.push_back(ds.sample(split, (index + available / 2) % available, unused, none));
    if (static_cast<int>(samples.size()) < o.batch_size && i + 1 < count) continue;
    policy::Batch batch = policy::collate(samples, bundle.config, true);
    // An anchored policy's chunk and its choice of object come from the one forward pass that
    // predict() runs (the same latent), so the probe adds no second pass.
    ag::Tensor pred, anchor_weights;
    if (anchored) {
      ag::Var weights;
      pred = anchored->forward(batch, anchored->inference_latent(batch), &weights).data();
      anchor_weights = weights.data();
    } else {
      pred = bundle.model->predict(batch, 17 + static_cast<uint64_t>(i));
    }
    if (probe) probe->add(batch, policy::collate(partners, bundle.config, false), 1000003 * static_cast<uint64_t>(i));
    partners.clear();
    for (size_t s = 0; s < samples.size(); ++s) {
      seen[samples[s].episode] = true;
      const bool is_start = samples[s].frame == start_frame.at(samples[s].episode);
      double chunk_xyz = 0;
      std::vector<double> pred_chunk(static_cast<size_t>(H) * 10), target_chunk(static_cast<size_t>(H) * 10);
      for (int k = 0; k < H; ++k) {
        double p[10], t[10];
        for (int c = 0; c < 10; ++c) {
          p[c] = pred.data<float>()[(s * H + k) * 10 + c];
          t[c] = samples[s].actions[static_cast<size_t>(k) * 10 + c];
        }
        double* const pred_m = pred_chunk.data() + k * 10;
        double* const target_m = target_chunk.data() + k * 10;
        std::copy(p, p + 10, pred_m);
        std::copy(t, t + 10, target_m);
        bundle.normalization.denormalize_action(pred_m);
        bundle.normalization.denormalize_action(target_m);
        const double before = by_step[k].xyz;
        by_step[k].add(p, t, pred_m, target_m);
        chunk_xyz += by_step[k].xyz - before;
        all.add(p, t, pred_m, target_m);
        if (k == 0) first.add(p, t, pred_m, target_m);
        if (is_start) start.add(p, t, pred_m, target_m);
      }
      sample_means.push_back(chunk_xyz / H);
      grasp_targets.add(samples[s].episode, samples[s].frame, is_start, pred_chunk.data(), target_chunk.data());
      if (anchor_probe) {
        const int N = bundle.config.num_objects;
        std::vector<Eigen::Vector3d> objects_m;
        for (int n = 0; n < N; ++n) {
          const float* p = batch.object_position.data<float>() + (s * N + n) * 3;
          objects_m.push_back(bundle.normalization.denormalize_position(Eigen::Vector3d(p[0], p[1], p[2])));
        }
        anchor_probe->add(samples[s].episode, samples[s].frame, anchor_weights.data<float>() + s * H * (N + 1), target_chunk.data(), objects_m);
      }
    }
    bar.add(static_cast<int64_t>(samples.size()));
    samples.clear();
  }
  bar.finish();
  r.episodes = static_cast<int64_t>(seen.size());
  r.all = all.mean();
  r.first_step = first.mean();
  r.episode_start = start.mean();
  for (const auto& e : by_step) r.xyz_m_by_step.push_back(e.mean().xyz_m);
  std::nth_element(sample_means.begin(), sample_means.begin() + sample_means.size() / 2, sample_means.end());
  r.median_xyz_m = sample_means[sample_means.size() / 2];
  if (probe) r.denoising = probe->levels();
  r.grasp_targets = grasp_targets.summary();
  if (anchor_probe) {
    r.anchors = anchor_probe->summary();
    anchor_probe->write_png(o.anchors_png);
  }
  return r;
}

}  // namespace histpol::trainers
