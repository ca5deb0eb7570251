// The worker pool, parallel_for, and GEMM as independent single-threaded products on row-major
// blocks (histpol's float32 kernel, gemm_kernel.hpp; Eigen for float64 and as the fallback).
#include "libcore/autograd/parallel.hpp"

#include "libcore/autograd/gemm_kernel.hpp"
#include "libcore/autograd/tensor.hpp"

// Eigen's own GEMM threading is never used: gemm() below splits work itself.
#define EIGEN_DONT_PARALLELIZE
#include <Eigen/Core>
#include <malloc.h>

#include <algorithm>
#include <atomic>
#include <mutex>
#include <thread>
#include <vector>

namespace histpol::ag {
namespace {
int g_threads = 2;
std::atomic<int64_t> g_gemm_flops{0};

template <class T>
using MatR = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
}  // namespace

namespace {

// A persistent pool with lock-free chunk claiming. The caller works too and never waits for a
// worker that has not started: a helper preempted by another process (2 shared cores) costs
// at most the chunk it already claimed, instead of a scheduler latency per parallel region as
// with an OpenMP fork/join.
class Pool {
 public:
  static Pool& instance() {
    static Pool* pool = new Pool();  // leaked: workers must outlive static destructors
    return *pool;
  }

  void resize(int threads) {
    std::lock_guard<std::mutex> lock(mutex_);
    while (static_cast<int>(workers_.size()) < threads - 1) {
      workers_.emplace_back([this] { worker_loop(); });
      workers_.back().detach();
    }
  }

  // Runs body(c) for c in [0, chunks) on the caller plus up to `helpers` workers.
  void run(int64_t chunks, int helpers, FunctionRef<void(int64_t)> body) {
    std::lock_guard<std::mutex> lock(mutex_);  // one job at a time
    body_ = &body;
    done_.store(0, std::memory_order_relaxed);
    helpers_allowed_.store(helpers, std::memory_order_relaxed);
    // The chunk count travels inside the state word, so a late worker can never pair a stale
    // index with a newer job's bounds; body_ is only read after a successful claim, which
    // proves the job is still running.
    const uint64_t gen = (state_.load() >> 32) + 1;
    state_.store(gen << 32 | static_cast<uint64_t>(chunks) << 16, std::memory_order_release);
    generation_.fetch_add(1, std::memory_order_release);
    generation_.notify_all();
    while (claim(gen)) {
    }
    // Wait only for chunks a helper has already claimed.
    while (done_.load(std::memory_order_acquire) < chunks) std::this_thread::yield();
  }

 private:
  // Claims and runs the next chunk of job `gen`; false when none is left (or the job changed).
  bool claim(uint64_t gen) {
    uint64_t v = state_.load(std::memory_order_acquire);
    while (true) {
      if ((v >> 32) != gen) return false;
      const uint64_t chunks = (v >> 16) & 0xFFFFu, idx = v & 0xFFFFu;
      if (idx >= chunks) return false;
      if (state_.compare_exchange_weak(v, v + 1, std::memory_order_acq_rel)) {
        (*body_)(static_cast<int64_t>(idx));
        done_.fetch_add(1, std::memory_order_acq_rel);
        return true;
      }
    }
  }

  void worker_loop() {
    uint32_t seen = generation_.load();
    while (true) {
      // Spin briefly (the next op usually follows within microseconds), then sleep.
      int spins = 0;
      while (generation_.load(std::memory_order_acquire) == seen) {
        if (++spins > 20000) {
          generation_.wait(seen);
          spins = 0;
        }
      }
      seen = generation_.load(std::memory_order_acquire);
      const uint64_t gen = state_.load(std::memory_order_acquire) >> 32;
      if (helpers_allowed_.fetch_sub(1, std::memory_order_acq_rel) <= 0) continue;
      while (claim(gen)) {
      }
    }
  }

  std::mutex mutex_;
  std::vector<std::thread> workers_;
  std::atomic<uint64_t> state_{0};  // generation << 32 | chunk count << 16 | next chunk
  std::atomic<uint32_t> generation_{0};
  std::atomic<int64_t> done_{0};
  std::atomic<int> helpers_allowed_{0};
  const FunctionRef<void(int64_t)>* body_ = nullptr;
};

thread_local bool t_in_pool_job = false;

// Runs body over chunks on the pool; nested calls (from inside a chunk) run inline.
void run_chunks(int64_t chunks, FunctionRef<void(int64_t)> body) {
  const int threads = static_cast<int>(std::min<int64_t>(g_threads, chunks));
  if (threads <= 1 || t_in_pool_job || chunks > 0xFFFF) {
    for (int64_t c = 0; c < chunks; ++c) body(c);
    return;
  }
  Pool& pool = Pool::instance();
  pool.resize(g_threads);
  const auto guarded = [&](int64_t c) {
    const bool outer = t_in_pool_job;
    t_in_pool_job = true;
    body(c);
    t_in_pool_job = outer;
  };
  pool.run(chunks, threads - 1, guarded);
}

}  // namespace

void set_num_threads(int threads) { g_threads = std::max(1, threads); }

int num_threads() { return g_threads; }
int64_t gemm_flops() { return g_gemm_flops.load(); }
void reset_gemm_flops() { g_gemm_flops.store(0); }
void count_gemm_flops(int64_t flops) { g_gemm_flops.fetch_add(flops, std::memory_order_relaxed); }

void parallel_for(int64_t n, int64_t grain, FunctionRef<void(int64_t, int64_t)> body) {
  if (n <= 0) return;
  grain = std::max<int64_t>(grain, 1);
  // Chunk boundaries depend only on n and grain, never on the thread count, so the same
  // elements are always computed together.
  const int64_t chunk = std::max<int64_t>(grain, (n + 7) / 8);
  const int64_t chunks = (n + chunk - 1) / chunk;
  if (chunks == 1) {
    body(0, n);
    return;
  }
  run_chunks(chunks, [&](int64_t c) { body(c * chunk, std::min(n, (c + 1) * chunk)); });
}

namespace {

// Below this many FLOPs a GEMM runs on the calling thread.
constexpr double kParallelGemmFlops = 4e6;

template <class T>
using ConstStrided = Eigen::Map<const MatR<T>, 0, Eigen::OuterStride<>>;
template <class T>
using Strided = Eigen::Map<MatR<T>, 0, Eigen::OuterStride<>>;

// One single-threaded GEMM on (possibly strided) row-major blocks: histpol's own kernel for
// float32 where the build has it (gemm_kernel.hpp), Eigen otherwise and for float64.
template <class T>
void gemm_block(bool trans_a, bool trans_b, int64_t m, int64_t n, int64_t k, const T* a,
                int64_t lda, const T* b, int64_t ldb, T* c, int64_t ldc, bool accumulate) {
  if constexpr (std::is_same_v<T, float>) {
    if (detail::have_fast_sgemm()) {
      detail::sgemm(trans_a, trans_b, m, n, k, a, lda, b, ldb, c, ldc, accumulate);
      return;
    }
  }
  Strided<T> C(c, m, n, Eigen::OuterStride<>(ldc));
  if (k == 0) {
    if (!accumulate) C.setZero();
    return;
  }
  const ConstStrided<T> A(a, trans_a ? k : m, trans_a ? m : k, Eigen::OuterStride<>(lda));
  const ConstStrided<T> B(b, trans_b ? n : k, trans_b ? k : n, Eigen::OuterStride<>(ldb));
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

}  // namespace

// Eigen takes its packing buffers from malloc on every product. glibc serves blocks above its
// mmap threshold with fresh mmap()s, and returns freed heap tops to the kernel; both make each
// GEMM page-fault its buffers in again. Keep such memory in the heap instead.
void keep_gemm_buffers_in_heap() {
  static std::once_flag once;
  std::call_once(once, [] {
    mallopt(M_MMAP_THRESHOLD, 256 << 20);
    mallopt(M_TRIM_THRESHOLD, 512 << 20);
  });
}

template <class T>
void gemm(bool trans_a, bool trans_b, int64_t m, int64_t n, int64_t k, const T* a, const T* b,
          T* c, bool accumulate) {
  keep_gemm_buffers_in_heap();
  g_gemm_flops.fetch_add(2 * m * n * k, std::memory_order_relaxed);
  const int64_t lda = trans_a ? m : k, ldb = trans_b ? k : n;
  const double flops = 2.0 * static_cast<double>(m) * n * k;
  if (flops < kParallelGemmFlops) {
    gemm_block(trans_a, trans_b, m, n, k, a, lda, b, ldb, c, n, accumulate);
    return;
  }
  // A long reduction into a small C (weight gradients: k = batch rows): split k into fixed
  // chunks with private partial products, summed in chunk order. Splitting C instead would
  // re-pack the long operand once per block. The split depends on the shape alone, not on the
  // thread count or on nesting (run_chunks then runs the chunks inline), so the summation order
  // and hence the result are the same for any thread count.
  if (k >= 4 * std::max(m, n) && m * n <= (1 << 20)) {
    const int64_t kb = detail::kSgemmKBlock;
    const int64_t kchunk = std::max<int64_t>(kb, ((k + 7) / 8 + kb - 1) / kb * kb);
    const int64_t kchunks = (k + kchunk - 1) / kchunk;
    Tensor partial = Tensor::empty({kchunks, m, n}, dtype_of<T>());
    T* pp = partial.data<T>();
    run_chunks(kchunks, [&](int64_t ci) {
      const int64_t k0 = ci * kchunk, len = std::min(k, k0 + kchunk) - k0;
      const T* ak = trans_a ? a + k0 * lda : a + k0;
      const T* bk = trans_b ? b + k0 : b + k0 * ldb;
      gemm_block(trans_a, trans_b, m, n, len, ak, lda, bk, ldb, pp + ci * m * n, n, false);
    });
    parallel_for(m * n, kElementwiseGrain, [&](int64_t lo, int64_t hi) {
      for (int64_t i = lo; i < hi; ++i) {
        T s = accumulate ? c[i] : T(0);
        for (int64_t ci = 0; ci < kchunks; ++ci) s += pp[ci * m * n + i];
        c[i] = s;
      }
    });
    return;
  }
  // Splitting C does not change how any element is summed (for the float kernel), so one
  // thread, or a GEMM nested in a parallel loop, computes C whole.
  if (g_threads <= 1 || t_in_pool_job) {
    gemm_block(trans_a, trans_b, m, n, k, a, lda, b, ldb, c, n, accumulate);
    return;
  }
  // Independent blocks of C instead of Eigen's lock-step parallel GEMM: one join per GEMM, and
  // dynamic hand-out, so a thread preempted by another process delays only its current block.
  // Block boundaries depend only on the shape, so results are identical for any thread count.
  const bool split_rows = m >= n;
  const int64_t extent = split_rows ? m : n;
  const int64_t block = std::max<int64_t>(32, ((extent + 7) / 8 + 15) / 16 * 16);
  const int64_t blocks = (extent + block - 1) / block;
  if constexpr (std::is_same_v<T, float>) {
    // Row blocks of the float kernel share one packing of B (packed in parallel, k block by k
    // block) instead of each packing all of it; the arithmetic is unchanged.
    if (split_rows && detail::have_fast_sgemm()) {
      Tensor packed = Tensor::empty({detail::packed_b_floats(n, k)}, DType::kF32);
      float* pb = packed.data<float>();
      const int64_t kblocks = (k + detail::kSgemmKBlock - 1) / detail::kSgemmKBlock;
      parallel_for(kblocks, 1, [&](int64_t lo, int64_t hi) {
        detail::pack_b_all(trans_b, b, ldb, n, k, lo, hi, pb);
      });
      run_chunks(blocks, [&](int64_t bi) {
        const int64_t lo = bi * block, len = std::min(extent, lo + block) - lo;
        const T* ab = trans_a ? a + lo : a + lo * lda;
        detail::sgemm_prepacked(trans_a, len, n, k, ab, lda, pb, c + lo * n, n, accumulate);
      });
      return;
    }
  }
  run_chunks(blocks, [&](int64_t bi) {
    const int64_t lo = bi * block, len = std::min(extent, lo + block) - lo;
    if (split_rows) {
      const T* ab = trans_a ? a + lo : a + lo * lda;
      gemm_block(trans_a, trans_b, len, n, k, ab, lda, b, ldb, c + lo * n, n, accumulate);
    } else {
      const T* bb = trans_b ? b + lo * ldb : b + lo;
      gemm_block(trans_a, trans_b, m, len, k, a, lda, bb, ldb, c + lo, n, accumulate);
    }
  });
}

template <class T>
void gemm_strided(bool trans_a, bool trans_b, int64_t m, int64_t n, int64_t k, const T* a,
                  int64_t lda, const T* b, int64_t ldb, T* c, int64_t ldc, bool accumulate) {
  keep_gemm_buffers_in_heap();
  g_gemm_flops.fetch_add(2 * m * n * k, std::memory_order_relaxed);
  gemm_block(trans_a, trans_b, m, n, k, a, lda, b, ldb, c, ldc, accumulate);
}

template void gemm_strided<float>(bool, bool, int64_t, int64_t, int64_t, const float*, int64_t,
                                  const float*, int64_t, float*, int64_t, bool);
template void gemm_strided<double>(bool, bool, int64_t, int64_t, int64_t, const double*,
                                   int64_t, const double*, int64_t, double*, int64_t, bool);
template void gemm<float>(bool, bool, int64_t, int64_t, int64_t, const float*, const float*,
                          float*, bool);
template void gemm<double>(bool, bool, int64_t, int64_t, int64_t, const double*, const double*,
                           double*, bool);

}  // namespace histpol::ag
