// Times one forward + backward + AdamW step on the benchmark shapes and reports ms/step,
// GEMM GFLOP/s, the fraction of the machine's FMA peak, and allocations in the steady state.
// Usage: bench_autograd [--shapes a,b,b-mha,c,c-nchw] [--steps 15] [--warmup 3] [--threads 2]
//                       [--clock-ghz 2.096] [--fma-flops-per-cycle 64]
#include <algorithm>
#include <atomic>
#include <chrono>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <sstream>
#include <string>
#include <vector>

#include "bench_models.hpp"
#include "libcore/autograd/parallel.hpp"
#include "libcore/nn/flat_parameters.hpp"
#include "libcore/nn/init.hpp"
#include "libcore/optim/optim.hpp"

// Counts every heap allocation of the process, to show what a steady-state step allocates.
namespace {
std::atomic<int64_t> g_heap_allocations{0};
}
void* operator new(size_t n) {
  g_heap_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }

namespace histpol::bench {
namespace {

struct Args {
  std::vector<std::string> shapes{"a", "b", "c"};
  int steps = 15, warmup = 3, threads = 2;
  double clock_ghz = 2.096;           // /proc/cpuinfo "cpu MHz" of the benchmark machine
  double fma_flops_per_cycle = 64.0;  // per core: 2 x 512-bit FMA pipes x 16 floats x 2 FLOP
};

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--shapes") {
      a.shapes.clear();
      std::stringstream ss(v);
      for (std::string s; std::getline(ss, s, ',');) a.shapes.push_back(s);
    } else if (k == "--steps") a.steps = std::stoi(v);
    else if (k == "--warmup") a.warmup = std::stoi(v);
    else if (k == "--threads") a.threads = std::stoi(v);
    else if (k == "--clock-ghz") a.clock_ghz = std::stod(v);
    else if (k == "--fma-flops-per-cycle") a.fma_flops_per_cycle = std::stod(v);
    else {
      std::fprintf(stderr, "unknown flag %s\n", k.c_str());
      std::exit(2);
    }
  }
  return a;
}

void run(const std::string& shape, const Args& args) {
  nn::manual_seed(0);
  std::unique_ptr<BenchModel> m;
  if (shape == "a") m = make_transformer();
  else if (shape == "b") m = make_track_encoder(true);
  else if (shape == "b-mha") m = make_track_encoder(false);
  else if (shape == "c") m = make_cnn(true);
  else if (shape == "c-nchw") m = make_cnn(false);
  else {
    std::fprintf(stderr, "unknown shape %s (a, b, b-mha, c, c-nchw)\n", shape.c_str());
    std::exit(2);
  }
  nn::FlatParameters flat(m->module());
  optim::AdamW opt(flat, {1e-4});
  auto step = [&] {
    flat.zero_grad();
    ag::Var loss = m->loss();
    loss.backward();
    opt.step();
    return loss.item();
  };
  for (int i = 0; i < args.warmup; ++i) step();
  ag::reset_gemm_flops();
  std::vector<double> ms, cpu_ms;
  ms.reserve(args.steps);  // so the timing loop itself allocates nothing
  cpu_ms.reserve(args.steps);
  const auto pool_before = ag::pool_stats();
  const int64_t heap_before = g_heap_allocations.load();
  for (int i = 0; i < args.steps; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    step();
    cpu_ms.push_back(1e3 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                     .count());
  }
  const double heap = static_cast<double>(g_heap_allocations.load() - heap_before) / args.steps;
  const auto pool_after = ag::pool_stats();
  const double gflop = static_cast<double>(ag::gemm_flops()) / args.steps / 1e9;
  std::sort(ms.begin(), ms.end());
  std::sort(cpu_ms.begin(), cpu_ms.end());
  const double median = ms[ms.size() / 2];
  const double peak = args.threads * args.fma_flops_per_cycle * args.clock_ghz;
  std::printf(
      "%-6s %9.2f ms/step  %7.2f GFLOP/step  %7.1f GFLOP/s  %5.1f%% of %.0f GFLOP/s peak  "
      "cpu %.2f ms/step  params %lld  buffer mallocs/step %.2f  heap allocs/step %.2f  "
      "min %.2f ms, cpu-min %.2f ms  [%s]\n",
      shape.c_str(), median, gflop, gflop / (median / 1e3), 100.0 * gflop / (median / 1e3) / peak,
      peak, cpu_ms[cpu_ms.size() / 2], static_cast<long long>(flat.size()),
      static_cast<double>(pool_after.system_allocations - pool_before.system_allocations) /
          args.steps,
      heap, ms.front(), cpu_ms.front(), m->description.c_str());
  std::fflush(stdout);
}

}  // namespace
}  // namespace histpol::bench

int main(int argc, char** argv) {
  const auto args = histpol::bench::parse(argc, argv);
  histpol::ag::set_num_threads(args.threads);
  for (const auto& s : args.shapes) histpol::bench::run(s, args);
  return 0;
}
