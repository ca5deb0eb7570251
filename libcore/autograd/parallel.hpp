// Threading for the engine: one thread count (default 2) and one persistent pool serve GEMMs and
// element-wise loops alike. Work is cut into chunks whose boundaries depend only on the shape,
// never on the thread count or on scheduling, so runs are bit-identical for a fixed seed, and
// even across thread counts.
#pragma once

#include <cstdint>
#include <memory>
#include <type_traits>
#include <utility>

namespace histpol::ag {

// A non-owning reference to a callable: unlike std::function it never allocates, which keeps
// the per-op parallel loops off the heap. The callable must outlive the call.
template <class Sig>
class FunctionRef;
template <class R, class... Args>
class FunctionRef<R(Args...)> {
 public:
  template <class F>
    requires(!std::is_same_v<std::remove_cvref_t<F>, FunctionRef>)
  FunctionRef(F&& f)  // NOLINT: implicit, like std::function
      : object_(const_cast<void*>(static_cast<const void*>(std::addressof(f)))),
        call_([](void* o, Args... args) -> R {
          return (*static_cast<std::remove_reference_t<F>*>(o))(std::forward<Args>(args)...);
        }) {}
  R operator()(Args... args) const { return call_(object_, std::forward<Args>(args)...); }

 private:
  void* object_;
  R (*call_)(void*, Args...);
};

// Below this many elements a loop runs on one thread; forking costs more than it saves.
constexpr int64_t kElementwiseGrain = 32768;

void set_num_threads(int threads);
int num_threads();

// Calls body(begin, end) on contiguous chunks of [0, n), each at least `grain` long, spread over
// the pool. Runs inline when there is one chunk, one thread, or when called from inside a
// chunk. Bodies must not throw: kernels validate their arguments before the parallel loop.
void parallel_for(int64_t n, int64_t grain, FunctionRef<void(int64_t, int64_t)> body);

// C[m,n] (+)= op(A) * op(B), all row-major and contiguous. op(A) is m x k: A is stored m x k, or
// k x m when trans_a. op(B) is k x n: B is stored k x n, or n x k when trans_b.
// GEMM floating-point operations (2*m*n*k per call) since the last reset, for benchmarks.
int64_t gemm_flops();
void reset_gemm_flops();
void count_gemm_flops(int64_t flops);  // for GEMMs that bypass gemm() (the direct convolution)

template <class T>
void gemm(bool trans_a, bool trans_b, int64_t m, int64_t n, int64_t k, const T* a, const T* b,
          T* c, bool accumulate);

// The same on strided row-major blocks (leading dimensions lda, ldb, ldc), on the calling
// thread only: for small products inside a parallel_for body.
template <class T>
void gemm_strided(bool trans_a, bool trans_b, int64_t m, int64_t n, int64_t k, const T* a,
                  int64_t lda, const T* b, int64_t ldb, T* c, int64_t ldc, bool accumulate);

}  // namespace histpol::ag
