// Per-layer CPU time of the benchmark CNN's four convolutions with their ReLU (docs/benchmarks.md,
// shape (c)): forward, backward, and backward with no input gradient (weight and bias only), for
// each float32 path: relu(conv2d) on HISTPOL_CONV im2col, direct and nhwc, and "cl",
// conv2d_channels_last with the fused ReLU on NHWC activations. Prints the minimum and median
// over reps.
// Usage: bench_conv_layers [threads] [reps] [layer 0-3, default all]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <vector>

#include "libcore/autograd/conv_kernel.hpp"
#include "libcore/autograd/ops.hpp"
#include "libcore/autograd/parallel.hpp"

namespace {

double cpu_ms() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec / 1e6;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace histpol::ag;
  set_num_threads(argc > 1 ? std::atoi(argv[1]) : 1);
  const int reps = argc > 2 ? std::atoi(argv[2]) : 12;
  struct Layer {
    int64_t C, H, O;
  };
  const Layer layers[] = {{3, 96, 32}, {32, 48, 64}, {64, 24, 128}, {128, 12, 256}};
  const char* names[] = {"im2col", "direct", "nhwc", "cl"};
  const detail::ConvPath paths[] = {detail::ConvPath::kIm2col, detail::ConvPath::kDirect,
                                    detail::ConvPath::kNhwc, detail::ConvPath::kAuto};
  std::printf("layer      path    fwd min/med ms   bwd min/med ms   bwd w+b only min ms\n");
  const int only = argc > 3 ? std::atoi(argv[3]) : -1;
  for (int li = 0; li < 4; ++li) {
    if (only >= 0 && li != only) continue;
    const Layer& l = layers[li];
    Tensor xt = Tensor::empty({32, l.C, l.H, l.H}), wt = Tensor::empty({l.O, l.C, 3, 3});
    Tensor xt_nhwc = Tensor::empty({32, l.H, l.H, l.C});
    for (int64_t i = 0; i < xt.numel(); ++i) xt.data<float>()[i] = static_cast<float>(i % 17) * 0.01f;
    for (int64_t i = 0; i < wt.numel(); ++i) wt.data<float>()[i] = static_cast<float>(i % 13) * 0.01f;
    for (int64_t i = 0; i < xt_nhwc.numel(); ++i) xt_nhwc.data<float>()[i] = static_cast<float>(i % 17) * 0.01f;
    const Tensor bt = Tensor::zeros({l.O});
    for (int pi = 0; pi < 4; ++pi) {
      detail::set_conv_path(paths[pi]);
      const bool cl = pi == 3;
      auto layer = [&](const Var& x, const Var& w, const Var& b) {
        return cl ? conv2d_channels_last(x, w, b, 2, 1, true) : relu(conv2d(x, w, b, 2, 1));
      };
      const Tensor& xin = cl ? xt_nhwc : xt;
      std::vector<double> fwd, bwd, bwd_w;
      for (int rep = 0; rep < reps + 2; ++rep) {  // the first two warm the pool and scratch up
        {
          Var x(xin, false), w(wt, true), b(bt, true);
          Var s = sum(layer(x, w, b));
          const double t0 = cpu_ms();
          s.backward();
          if (rep >= 2) bwd_w.push_back(cpu_ms() - t0);
        }
        Var x(xin, l.C != 3), w(wt, true), b(bt, true);  // the RGB stem needs no input gradient
        const double t0 = cpu_ms();
        Var y = layer(x, w, b);
        const double t1 = cpu_ms();
        Var s = sum(y);
        const double t2 = cpu_ms();
        s.backward();
        if (rep >= 2) fwd.push_back(t1 - t0), bwd.push_back(cpu_ms() - t2);
      }
      for (auto* v : {&fwd, &bwd, &bwd_w}) std::sort(v->begin(), v->end());
      std::printf("%3ld->%-4ld  %-7s %6.2f / %6.2f   %6.2f / %6.2f   %6.2f\n", static_cast<long>(l.C),
                  static_cast<long>(l.O), names[pi], fwd[0], fwd[fwd.size() / 2], bwd[0],
                  bwd[bwd.size() / 2], bwd_w[0]);
    }
  }
  detail::set_conv_path(detail::ConvPath::kAuto);
}
