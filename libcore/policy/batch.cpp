// Collating samples: images to normalised CHW floats, tracks to padded patch tensors.
#include "libcore/policy/batch.hpp"

#include <algorithm>
#include <cstring>

#include "libcore/base/error.hpp"
#include "libcore/policy/object_shape_encoder.hpp"

namespace histpol::policy {

int64_t num_patches(int64_t frames, int patch) { return (frames + patch - 1) / patch; }

void patchify_track(const float* xyz, int64_t frames, int patch, float* out) {
  const int64_t n = num_patches(frames, patch);
  for (int64_t p = 0; p < n; ++p)
    for (int f = 0; f < patch; ++f) {
      const int64_t src = std::min<int64_t>(p * patch + f, frames - 1);
      std::memcpy(out + (p * patch + f) * 3, xyz + src * 3, 3 * sizeof(float));
    }
}

namespace {

// ImageNet statistics, as torchvision and RISE normalise colour.
constexpr float kMean[3] = {0.485f, 0.456f, 0.406f};
constexpr float kStd[3] = {0.229f, 0.224f, 0.225f};

void check_sample(const dataset::Sample& s, const PolicyConfig& c) {
  auto fail = [&](const std::string& what) {
    throw Error("sample does not fit the policy: " + what, ErrorContext{s.episode, s.frame, {}, "train on a dataset made for this config"});
  };
  if (s.proprio.size() != 10) fail("proprioception must have 10 values");
  auto check_image = [&](const cv::Mat& image, const std::string& name) {
    if (image.empty() || image.type() != CV_8UC3 || image.cols != c.image_width || image.rows != c.image_height)
      fail(name + " must be " + std::to_string(c.image_width) + "x" + std::to_string(c.image_height) + " BGR");
  };
  if (c.obs == "image") check_image(s.image, "image");
  if (c.wrist_camera) check_image(s.wrist_image, "wrist image (a dataset built with --wrist-camera)");
  if (c.uses_tracks()) {
    if (s.num_objects != c.num_objects || s.points_per_object != c.points_per_object)
      fail("tracks are " + std::to_string(s.num_objects) + " objects x " + std::to_string(s.points_per_object) + " points, config wants " +
           std::to_string(c.num_objects) + " x " + std::to_string(c.points_per_object));
    if (s.history < 1 || s.tracks.size() != static_cast<size_t>(s.num_objects) * s.points_per_object * s.history * 3)
      fail("track history is empty or has the wrong size");
    if (c.track.reads_positions() && s.track_position.size() != static_cast<size_t>(s.num_objects) * s.points_per_object * 3)
      fail("track positions missing");
  }
}

// One image of every sample as [B, 3, H, W] ImageNet-normalised RGB planes.
Tensor image_tensor(const std::vector<dataset::Sample>& samples, cv::Mat dataset::Sample::*image, int W, int H) {
  const auto B = static_cast<int64_t>(samples.size());
  Tensor t = Tensor::empty({B, 3, H, W});
  float* out = t.data<float>();
  for (int64_t i = 0; i < B; ++i)
    for (int y = 0; y < H; ++y) {
      const uint8_t* row = (samples[i].*image).ptr<uint8_t>(y);
      for (int x = 0; x < W; ++x)
        for (int ch = 0; ch < 3; ++ch)  // BGR -> RGB planes
          out[((i * 3 + ch) * H + y) * W + x] = (row[x * 3 + (2 - ch)] / 255.f - kMean[ch]) / kStd[ch];
    }
  return t;
}

}  // namespace

int64_t seen_frames(const dataset::Sample& s, const PolicyConfig& c) {
  return c.track.lag_fill == "hold" ? s.history + s.drop : s.history;
}

const float* seen_tracks(const dataset::Sample& s, const PolicyConfig& c, std::vector<float>& storage) {
  const int64_t L = seen_frames(s, c);
  if (L == s.history) return s.tracks.data();
  // "hold": the frames not tracked yet repeat the last tracked one.
  const int64_t tracks = static_cast<int64_t>(s.num_objects) * s.points_per_object;
  storage.resize(static_cast<size_t>(tracks * L * 3));
  for (int64_t t = 0; t < tracks; ++t) {
    const float* src = s.tracks.data() + t * s.history * 3;
    float* dst = storage.data() + t * L * 3;
    std::copy(src, src + s.history * 3, dst);
    for (int64_t f = s.history; f < L; ++f) std::copy(src + (s.history - 1) * 3, src + s.history * 3, dst + f * 3);
  }
  return storage.data();
}

Batch collate(const std::vector<dataset::Sample>& samples, const PolicyConfig& c, bool with_actions, bool with_track_patches) {
  Batch b;
  b.size = static_cast<int64_t>(samples.size());
  if (b.size == 0) throw Error("empty batch");
  for (const auto& s : samples) check_sample(s, c);
  const int64_t B = b.size;
  b.proprio = Tensor::empty({B, 10});
  for (int64_t i = 0; i < B; ++i) std::copy(samples[i].proprio.begin(), samples[i].proprio.end(), b.proprio.data<float>() + i * 10);
  if (with_actions) {
    b.actions = Tensor::empty({B, c.horizon, 10});
    for (int64_t i = 0; i < B; ++i) {
      if (samples[i].actions.size() != static_cast<size_t>(c.horizon) * 10)
        throw Error("action chunk has the wrong horizon", ErrorContext{samples[i].episode, samples[i].frame, "actions", {}});
      std::copy(samples[i].actions.begin(), samples[i].actions.end(), b.actions.data<float>() + i * c.horizon * 10);
    }
  }
  if (c.obs == "image") {
    b.image = image_tensor(samples, &dataset::Sample::image, c.image_width, c.image_height);
    if (c.wrist_camera) b.wrist_image = image_tensor(samples, &dataset::Sample::wrist_image, c.image_width, c.image_height);
  } else {
    b.cloud_offsets.push_back(0);
    for (const auto& s : samples) b.cloud_offsets.push_back(b.cloud_offsets.back() + static_cast<int64_t>(s.cloud.size() / 6));
    b.cloud = Tensor::empty({std::max<int64_t>(1, b.cloud_offsets.back()), 6});
    b.cloud.fill(0.0);
    for (int64_t i = 0; i < B; ++i) std::copy(samples[i].cloud.begin(), samples[i].cloud.end(), b.cloud.data<float>() + b.cloud_offsets[i] * 6);
  }
  if (!c.uses_tracks()) return b;
  const int N = c.num_objects, K = c.points_per_object, P = c.track.patch;
  const int64_t window = c.track.history_window;
  int64_t n_max = 1;
  for (const auto& s : samples) {
    const int64_t L = seen_frames(s, c);
    n_max = std::max(n_max, num_patches(window > 0 ? std::min<int64_t>(window, L) : L, P));
  }
  if (!with_track_patches) n_max = 1;  // a placeholder; the tokens come from elsewhere
  const int64_t rows = B * N * K;
  b.track_patches = Tensor::zeros({rows, n_max, 3 * P});
  b.track_mask = Tensor::full({rows, n_max}, 1.0, ag::DType::kU8);
  b.object_position = Tensor::zeros({B, N, 3});
  if (c.track.object_shape) b.object_points = Tensor::empty({B, N, K, 3});
  std::vector<float> rebased, held;
  for (int64_t i = 0; i < B; ++i) {
    const auto& s = samples[i];
    const int64_t L = seen_frames(s, c);
    const int64_t begin = window > 0 ? std::max<int64_t>(0, L - window) : 0;
    const int64_t frames = L - begin;
    const int64_t n = num_patches(frames, P);
    const float* all_tracks = with_track_patches ? seen_tracks(s, c, held) : nullptr;
    for (int track = 0; track < N * K && with_track_patches; ++track) {
      const float* xyz = all_tracks + (static_cast<size_t>(track) * L + begin) * 3;
      if (begin > 0) {
        // The window baseline sees its window only: displacements from the window's first frame.
        rebased.assign(xyz, xyz + frames * 3);
        for (int64_t f = 0; f < frames; ++f)
          for (int k = 0; k < 3; ++k) rebased[f * 3 + k] -= xyz[k];
        xyz = rebased.data();
      }
      const int64_t row = i * N * K + track;
      patchify_track(xyz, frames, P, b.track_patches.data<float>() + row * n_max * 3 * P);
      std::fill_n(b.track_mask.data<uint8_t>() + row * n_max, n, uint8_t{0});
    }
    if (c.track.reads_positions())
      for (int o = 0; o < N; ++o)
        for (int k = 0; k < K; ++k)
          for (int a = 0; a < 3; ++a)
            b.object_position.data<float>()[(i * N + o) * 3 + a] += s.track_position[(static_cast<size_t>(o) * K + k) * 3 + a] / K;
    if (c.track.object_shape)
      for (int o = 0; o < N; ++o)
        for (int k = 0; k < K; ++k)
          for (int a = 0; a < 3; ++a) {
            const float mean = b.object_position.data<float>()[(i * N + o) * 3 + a];
            const float point = s.track_position[(static_cast<size_t>(o) * K + k) * 3 + a];
            b.object_points.data<float>()[((i * N + o) * K + k) * 3 + a] = static_cast<float>((point - mean) * kObjectShapeScale);
          }
  }
  return b;
}

}  // namespace histpol::policy
