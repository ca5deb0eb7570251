// Simulator benchmarks: 640x480 RGB-D rendering of each task's first frame on one core, the full
// observation (render + uint16 depth), and a whole expert episode without rendering.
#include <benchmark/benchmark.h>

#include "libcore/sim/env.hpp"

namespace histpol::sim {
namespace {

const char* const kTasks[] = {"add_salt", "one_move", "three_scoop", "swap_easy", "swap_hard", "guess_easy", "guess_hard"};

void BM_Render(benchmark::State& state) {
  SimOptions o;
  o.task = kTasks[state.range(0)];
  o.width = static_cast<int>(state.range(1));
  o.height = o.width * 3 / 4;
  SimEnv env(o);
  env.reset(0);
  std::vector<RenderItem> items;
  env.world().render_items(items);
  Renderer renderer;
  RenderBuffers out;
  for (auto _ : state) {
    renderer.render(env.global_camera(), items, out);
    benchmark::DoNotOptimize(out.color_bgr.data);
  }
  state.SetLabel(o.task);
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Render)->ArgsProduct({{0, 1, 2, 3, 4, 5, 6}, {640}})->Args({4, 1280})->Unit(benchmark::kMillisecond);

void BM_Observe(benchmark::State& state) {
  SimOptions o;
  o.task = "swap_hard";
  o.wrist_camera = state.range(0) != 0;
  SimEnv env(o);
  env.reset(0);
  for (auto _ : state) {
    Observation obs = env.observe();
    benchmark::DoNotOptimize(obs.cameras[0].depth_mm.data);
  }
  state.SetLabel(o.wrist_camera ? "global+wrist" : "global");
  state.counters["fps"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Observe)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_ExpertEpisodeNoRender(benchmark::State& state) {
  SimOptions o;
  o.task = kTasks[state.range(0)];
  int64_t steps = 0;
  uint64_t seed = 0;
  for (auto _ : state) {
    SimEnv env(o);
    env.reset(seed++);
    Expert expert = env.make_expert();
    while (!env.done()) {
      if (env.in_preload()) env.step_preload();
      else env.step(expert.act(env.world()));
      ++steps;
    }
  }
  state.SetLabel(o.task);
  state.counters["steps/s"] = benchmark::Counter(static_cast<double>(steps), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ExpertEpisodeNoRender)->DenseRange(0, 6)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace histpol::sim

BENCHMARK_MAIN();
