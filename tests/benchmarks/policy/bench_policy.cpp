// Policy timings on synthetic batches of the default sizes (128x96 images, 3 objects x 5
// points): one training step (forward, backward, clipping, AdamW) at batch 32 for HistACT and
// ACT, and one HistACT prediction (batch 1) at growing history lengths.
// Run: build/bench/bench_policy --benchmark_min_time=2   (docs/benchmarks.md)
#include <benchmark/benchmark.h>

#include <random>

#include "libcore/autograd/parallel.hpp"
#include "libcore/nn/flat_parameters.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/optim/optim.hpp"
#include "libcore/policy/policy.hpp"
#include "libcore/policy/track_stream.hpp"

namespace histpol::policy {
namespace {

PolicyConfig default_config(const std::string& name) {
  PolicyConfig c;
  c.policy = name;
  c.num_objects = 3;
  c.points_per_object = 5;
  return c;
}

dataset::Sample sample(const PolicyConfig& c, int history, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  dataset::Sample s;
  s.image = cv::Mat(c.image_height, c.image_width, CV_8UC3);
  cv::randu(s.image, 0, 255);
  for (int i = 0; i < 10; ++i) s.proprio.push_back(u(rng));
  for (int i = 0; i < c.horizon * 10; ++i) s.actions.push_back(u(rng));
  s.num_objects = c.num_objects;
  s.points_per_object = c.points_per_object;
  s.history = history;
  const size_t tracks = static_cast<size_t>(c.num_objects) * c.points_per_object;
  s.tracks.resize(tracks * history * 3);
  for (float& x : s.tracks) x = 0.1f * u(rng);
  s.track_visible.assign(tracks * history, 1);
  s.track_position.resize(tracks * 3);
  for (float& x : s.track_position) x = u(rng);
  return s;
}

void BM_TrainStep(benchmark::State& state, const std::string& name) {
  ag::set_num_threads(static_cast<int>(state.range(0)));
  nn::manual_seed(0);
  const PolicyConfig c = default_config(name);
  auto model = make_policy(c);
  nn::FlatParameters flat(*model);
  optim::AdamW adam(flat);
  std::vector<dataset::Sample> samples;
  for (int b = 0; b < 32; ++b) samples.push_back(sample(c, 60 + 5 * b, b));  // histories of 60..215 frames
  const Batch batch = collate(samples, c, true);
  for (auto _ : state) {
    flat.zero_grad();
    ag::Var loss = model->loss(batch);
    loss.backward();
    optim::clip_grad_norm(flat.grads(), 1.0);
    adam.step();
    benchmark::DoNotOptimize(loss.item());
  }
  state.counters["params"] = static_cast<double>(flat.size());
}
BENCHMARK_CAPTURE(BM_TrainStep, hist_act, std::string("hist-act"))->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_TrainStep, act, std::string("act"))->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_PredictVsHistory(benchmark::State& state) {
  ag::set_num_threads(1);
  nn::manual_seed(0);
  const PolicyConfig c = default_config("hist-act");
  auto model = make_policy(c);
  model->eval();
  const Batch batch = collate({sample(c, static_cast<int>(state.range(0)), 1)}, c, false);
  for (auto _ : state) benchmark::DoNotOptimize(model->predict(batch, 0));
  state.counters["history_frames"] = static_cast<double>(state.range(0));
}
BENCHMARK(BM_PredictVsHistory)->Arg(10)->Arg(100)->Arg(1000)->Arg(10000)->Arg(100000)->Unit(benchmark::kMillisecond)->UseRealTime();

// The deploy runtime's per-query track cost: the stream has seen `frames - 1` frames and one new
// frame arrives (15 tracks).
void BM_StreamOneNewFrame(benchmark::State& state) {
  ag::set_num_threads(1);
  nn::manual_seed(0);
  const PolicyConfig c = default_config("hist-act");
  TrackEncoder encoder(c.track);
  encoder.eval();
  const int64_t frames = state.range(0), tracks = 15;
  const dataset::Sample s = sample(c, static_cast<int>(frames), 1);
  std::vector<float> prefix;
  for (int64_t t = 0; t < tracks; ++t)
    prefix.insert(prefix.end(), s.tracks.begin() + t * frames * 3, s.tracks.begin() + (t * frames + frames - 1) * 3);
  for (auto _ : state) {
    state.PauseTiming();
    TrackEncoderStream stream(encoder);
    stream.encode(prefix.data(), tracks, frames - 1);
    state.ResumeTiming();
    benchmark::DoNotOptimize(stream.encode(s.tracks.data(), tracks, frames));
  }
}
BENCHMARK(BM_StreamOneNewFrame)->Arg(100)->Arg(1000)->Arg(10000)->Arg(100000)->Unit(benchmark::kMicrosecond)->Iterations(20);

}  // namespace
}  // namespace histpol::policy

BENCHMARK_MAIN();
