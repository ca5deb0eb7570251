// Thread-count state, the static parallel_for, and GEMM through Eigen's row-major maps.
#include "libcore/autograd/parallel.hpp"

#include <omp.h>

#include <Eigen/Core>
#include <algorithm>

namespace histpol::ag {
namespace {
int g_threads = 2;

template <class T>
using MatR = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
}  // namespace

void set_num_threads(int threads) {
  g_threads = std::max(1, threads);
  Eigen::setNbThreads(g_threads);
}

int num_threads() { return g_threads; }

void parallel_for(int64_t n, int64_t grain, const std::function<void(int64_t, int64_t)>& body) {
  if (n <= 0) return;
  const int threads = static_cast<int>(std::min<int64_t>(g_threads, (n + grain - 1) / grain));
  if (threads <= 1 || omp_in_parallel()) {
    body(0, n);
    return;
  }
#pragma omp parallel num_threads(threads)
  {
    const int64_t t = omp_get_thread_num();
    const int64_t nt = omp_get_num_threads();
    const int64_t begin = n * t / nt, end = n * (t + 1) / nt;
    if (begin < end) body(begin, end);
  }
}

template <class T>
void gemm(bool trans_a, bool trans_b, int64_t m, int64_t n, int64_t k, const T* a, const T* b,
          T* c, bool accumulate) {
  using Map = Eigen::Map<const MatR<T>>;
  Eigen::setNbThreads(g_threads);  // a static store; keeps Eigen in step with set_num_threads
  Eigen::Map<MatR<T>> C(c, m, n);
  if (k == 0) {
    if (!accumulate) C.setZero();
    return;
  }
  const Map A(a, trans_a ? k : m, trans_a ? m : k);
  const Map B(b, trans_b ? n : k, trans_b ? k : n);
  // Eigen picks its own thread split from the configured count, deterministically per shape.
  auto run = [&](const auto& lhs, const auto& rhs) {
    if (accumulate) {
      C.noalias() += lhs * rhs;
    } else {
      C.noalias() = lhs * rhs;
    }
  };
  if (!trans_a && !trans_b) run(A, B);
  if (!trans_a && trans_b) run(A, B.transpose());
  if (trans_a && !trans_b) run(A.transpose(), B);
  if (trans_a && trans_b) run(A.transpose(), B.transpose());
}

template void gemm<float>(bool, bool, int64_t, int64_t, int64_t, const float*, const float*,
                          float*, bool);
template void gemm<double>(bool, bool, int64_t, int64_t, int64_t, const double*, const double*,
                           double*, bool);

}  // namespace histpol::ag
