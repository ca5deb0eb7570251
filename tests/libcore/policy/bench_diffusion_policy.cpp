// Training-step timing of the diffusion policies on synthetic batches shaped like the default
// dataset (image 128x96 or a tabletop cloud, 3 objects x 5 points, ~300-frame histories).
//   bench_diffusion_policy [policy=hist-dp] [batch=32] [steps=10] [diffusion_hidden=256]
// Prints ms per step (loss + backward + AdamW) and the forward split. Not part of ctest.
#include <chrono>
#include <ctime>
#include <cstdio>
#include <random>
#include <string>

#include "libcore/autograd/parallel.hpp"
#include "libcore/nn/flat_parameters.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/optim/optim.hpp"
#include "libcore/policy/diffusion_policy.hpp"

using namespace histpol;

namespace {

// Process CPU time (all threads): robust to other processes sharing the cores.
double cpu_ms() { return 1000.0 * static_cast<double>(std::clock()) / CLOCKS_PER_SEC; }
double now_ms() { return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// A 70 x 90 cm table seen at 5 mm (every 4th cell of a 1 cm grid jittered, as a stride-2
// RGB-D crop gives) plus three 6 cm boxes.
std::vector<float> tabletop_cloud(std::mt19937& rng) {
  std::uniform_real_distribution<float> j(-0.002f, 0.002f), u(0, 1);
  std::vector<float> c;
  for (float x = 0.3f; x < 1.0f; x += 0.008f)
    for (float y = -0.45f; y < 0.45f; y += 0.008f) c.insert(c.end(), {x + j(rng), y + j(rng), j(rng), 0.6f, 0.5f, 0.4f});
  for (int o = 0; o < 3; ++o) {
    const float cx = 0.5f + 0.15f * o + j(rng) * 20, cy = -0.2f + 0.2f * o;
    for (int i = 0; i < 900; ++i) c.insert(c.end(), {cx + 0.06f * u(rng), cy + 0.06f * u(rng), 0.06f * u(rng), 0.9f, 0.2f * o, 0.1f});
  }
  return c;
}

dataset::Sample synthetic_sample(const policy::PolicyConfig& c, std::mt19937& rng) {
  dataset::Sample s;
  std::uniform_real_distribution<float> u(-1, 1);
  if (c.obs == "image") {
    s.image = cv::Mat(c.image_height, c.image_width, CV_8UC3);
    cv::randu(s.image, 0, 255);
  } else {
    s.cloud = tabletop_cloud(rng);
  }
  s.proprio.resize(10);
  for (float& v : s.proprio) v = u(rng);
  s.actions.resize(static_cast<size_t>(c.horizon) * 10);
  for (float& v : s.actions) v = u(rng) * 0.9f;
  s.num_objects = c.num_objects;
  s.points_per_object = c.points_per_object;
  s.history = 280 + static_cast<int>(rng() % 40);
  s.tracks.resize(static_cast<size_t>(c.num_objects) * c.points_per_object * s.history * 3);
  for (float& v : s.tracks) v = u(rng) * 0.1f;
  s.track_visible.assign(static_cast<size_t>(c.num_objects) * c.points_per_object * s.history, 1);
  s.track_position.resize(static_cast<size_t>(c.num_objects) * c.points_per_object * 3);
  for (float& v : s.track_position) v = u(rng);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  policy::PolicyConfig c;
  c.policy = argc > 1 ? argv[1] : "hist-dp";
  c.obs = c.uses_cloud() ? "cloud" : "image";
  const int batch = argc > 2 ? std::stoi(argv[2]) : 32, steps = argc > 3 ? std::stoi(argv[3]) : 10;
  if (argc > 4) c.diffusion_hidden = std::stoi(argv[4]);
  if (c.uses_tracks()) c.num_objects = 3, c.points_per_object = 5;
  c.validate();
  nn::manual_seed(1);
  policy::DiffusionPolicy model(c);
  nn::FlatParameters flat(model);
  optim::AdamW adam(flat, {.lr = 1e-4, .weight_decay = 1e-6});
  std::mt19937 rng(7);
  std::vector<dataset::Sample> samples;
  for (int i = 0; i < batch; ++i) samples.push_back(synthetic_sample(c, rng));
  policy::Batch b = policy::collate(samples, c, true);
  std::printf("%s: %lld parameters (head %lld), batch %d, %d threads, diffusion_hidden %d\n", c.policy.c_str(),
              static_cast<long long>(model.num_parameters()), static_cast<long long>(model.head.num_parameters()), batch,
              ag::num_threads(), c.diffusion_hidden);
  double total = 0, total_cpu = 0, tokens_ms = 0, cond_ms = 0;
  for (int step = 0; step <= steps; ++step) {
    b.seed = static_cast<uint64_t>(step);
    const double t0 = now_ms(), c0 = cpu_ms();
    flat.zero_grad();
    ag::Var loss = model.loss(b);
    loss.backward();
    optim::clip_grad_norm(flat.grads(), 1.0);
    adam.step();
    if (step > 0) total += now_ms() - t0, total_cpu += cpu_ms() - c0;  // step 0 warms the memory pool
    if (step == steps) {
      ag::NoGradGuard g;
      const double a = now_ms();
      const auto t = model.obs.forward(b);
      const double m = now_ms();
      model.condition(b);
      tokens_ms = m - a, cond_ms = now_ms() - m;
      std::printf("tokens %lld per sample; loss %.4f\n", static_cast<long long>(t.tokens.size(1)), loss.item());
    }
  }
  std::printf("train step: %.1f ms wall, %.1f ms CPU over all threads (forward, no graph: observation tokens %.1f ms, + transformer %.1f ms)\n", total / steps, total_cpu / steps, tokens_ms,
              cond_ms - tokens_ms);
  {  // the head alone, forward + backward on a fixed condition
    ag::Var cond(ag::Tensor::zeros({batch, c.d_model}), true);
    const double h0 = now_ms();
    for (int i = 0; i < steps; ++i) model.head.loss(cond, b.actions, static_cast<uint64_t>(i)).backward();
    std::printf("diffusion head forward + backward: %.1f ms\n", (now_ms() - h0) / steps);
  }
  model.eval();
  const double p0 = now_ms();
  model.predict(b, 1);
  std::printf("predict (%d DDIM steps, batch %d): %.1f ms\n", c.diffusion_inference_steps, batch, now_ms() - p0);
  return 0;
}
