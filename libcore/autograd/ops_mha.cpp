// Fused multi-head attention reading heads in place from packed projections (see ops.hpp).
// Per (batch, head) task: S = Q K^T, masked softmax, O = P V, all as strided GEMMs on column
// windows, so the projection output is never permuted or split into copies.
#include <array>
#include <cmath>

#include "libcore/autograd/attention_softmax.hpp"
#include "libcore/autograd/dropout_mask.hpp"
#include "libcore/autograd/ops.hpp"
#include "libcore/autograd/parallel.hpp"

namespace histpol::ag {
namespace {

// The distinct Vars among (q, k, v), so a packed QKV input is one graph input with one
// gradient.
struct Operands {
  Var distinct[3];
  size_t count = 0;
  int slot[3];
};

Operands dedupe(const Var& q, const Var& k, const Var& v) {
  Operands o;
  const Var* all[3] = {&q, &k, &v};
  for (int i = 0; i < 3; ++i) {
    o.slot[i] = -1;
    for (size_t j = 0; j < o.count; ++j) {
      if (o.distinct[j].data().raw() == all[i]->data().raw() &&
          o.distinct[j].node() == all[i]->node() &&
          o.distinct[j].shape() == all[i]->shape()) {
        o.slot[i] = static_cast<int>(j);
      }
    }
    if (o.slot[i] < 0) {
      o.slot[i] = static_cast<int>(o.count);
      o.distinct[o.count++] = *all[i];
    }
  }
  return o;
}

void check_window(const Var& x, int64_t col, int64_t width, int64_t B, const char* what) {
  if (x.ndim() != 3 || x.size(0) != B || col < 0 || col + width > x.size(2)) {
    throw Error(std::string("multi_head_attention: ") + what + " " + shape_str(x.shape()) +
                " has no column window [" + std::to_string(col) + ", " +
                std::to_string(col + width) + ")");
  }
}

}  // namespace

Var multi_head_attention(const Var& q, int64_t q_col, const Var& k, int64_t k_col, const Var& v,
                         int64_t v_col, int64_t heads, int64_t head_dim,
                         const Tensor& key_padding_mask, bool causal, double scale,
                         double dropout_p, uint64_t dropout_seed) {
  const int64_t H = heads, D = head_dim, HD = H * D;
  if (q.ndim() != 3) throw Error("multi_head_attention: q must be [B, Lq, *]");
  const int64_t B = q.size(0), Lq = q.size(1), Lk = k.ndim() == 3 ? k.size(1) : -1;
  check_window(q, q_col, HD, B, "q");
  check_window(k, k_col, HD, B, "k");
  check_window(v, v_col, HD, B, "v");
  if (v.size(1) != Lk) throw Error("multi_head_attention: k and v lengths differ");
  if (q.dtype() != k.dtype() || k.dtype() != v.dtype()) throw Error("multi_head_attention: dtypes differ");
  const bool has_mask = key_padding_mask.defined();
  if (has_mask && (key_padding_mask.dtype() != DType::kU8 || key_padding_mask.shape() != Shape{B, Lk})) {
    throw Error("multi_head_attention: key_padding_mask must be uint8 [B, Lk]");
  }
  if (!(dropout_p >= 0 && dropout_p < 1)) throw Error("multi_head_attention: dropout_p must be in [0, 1)");
  const double sc = scale > 0 ? scale : 1.0 / std::sqrt(static_cast<double>(D));
  const bool drop = dropout_p > 0;
  const uint64_t threshold = detail::drop_threshold(dropout_p);
  const Operands ops = dedupe(q, k, v);
  const int64_t wq = q.size(2), wk = k.size(2), wv = v.size(2);  // row strides
  return dispatch_float(q.dtype(), [&]<class T>() {
    Tensor probs = Tensor::empty({B, H, Lq, Lk}, q.dtype());
    // With dropout, the probabilities the value product uses (mask * p / (1 - rate)).
    Tensor dropped = drop ? Tensor::empty({B, H, Lq, Lk}, q.dtype()) : probs;
    const T keep_scale = static_cast<T>(1.0 / (1.0 - dropout_p));
    Tensor out = Tensor::empty({B, Lq, HD}, q.dtype());
    const T* pq = q.data().data<T>() + q_col;
    const T* pk = k.data().data<T>() + k_col;
    const T* pv = v.data().data<T>() + v_col;
    const uint8_t* pm = has_mask ? key_padding_mask.data<uint8_t>() : nullptr;
    T* pp = probs.data<T>();
    T* po = out.data<T>();
    parallel_for(B * H, 1, [&](int64_t b0, int64_t b1) {
      for (int64_t bh = b0; bh < b1; ++bh) {
        const int64_t b = bh / H, h = bh % H;
        T* S = pp + bh * Lq * Lk;
        gemm_strided<T>(false, true, Lq, Lk, D, pq + b * Lq * wq + h * D, wq,
                        pk + b * Lk * wk + h * D, wk, S, Lk, false);
        detail::masked_softmax_block(S, Lq, Lk, pm ? pm + b * Lk : nullptr, causal, static_cast<T>(sc));
        T* Pd = S;
        if (drop) {
          Pd = dropped.data<T>() + bh * Lq * Lk;
          detail::drop_block(S, Pd, Lq, Lk, dropout_seed, static_cast<uint64_t>(bh * Lq * Lk), threshold, keep_scale);
        }
        gemm_strided<T>(false, false, Lq, D, Lk, Pd, Lk, pv + b * Lk * wv + h * D, wv,
                        po + b * Lq * HD + h * D, HD, false);
      }
    });
    // Fixed-size arrays (at most three distinct inputs) keep the closure off the heap.
    std::array<Tensor, 3> saved;
    const size_t count = ops.count;
    for (size_t i = 0; i < count; ++i) saved[i] = ops.distinct[i].data();
    const int sq = ops.slot[0], sk = ops.slot[1], sv = ops.slot[2];
    auto backward = [=](const Tensor& g, GradNode& n) {
      // One zeroed gradient per distinct input; tasks write disjoint (b, head, window) blocks.
      std::array<Tensor, 3> grads;
      for (size_t i = 0; i < count; ++i) {
        if (n.needs(i)) grads[i] = Tensor::zeros(saved[i].shape(), g.dtype());
      }
      auto gptr = [&](int slot, int64_t col) -> T* {
        return grads[slot].defined() ? grads[slot].data<T>() + col : nullptr;
      };
      T* dq = gptr(sq, q_col);
      T* dk = gptr(sk, k_col);
      T* dv = gptr(sv, v_col);
      const T* pq = saved[sq].data<T>() + q_col;
      const T* pk = saved[sk].data<T>() + k_col;
      const T* pv = saved[sv].data<T>() + v_col;
      const T* pg = g.data<T>();
      const T* pp = probs.data<T>();
      const T* pdrop = dropped.data<T>();
      Tensor ds_all = Tensor::empty({B * H, Lq, Lk}, g.dtype());
      parallel_for(B * H, 1, [&](int64_t b0, int64_t b1) {
        for (int64_t bh = b0; bh < b1; ++bh) {
          const int64_t b = bh / H, h = bh % H;
          const T* P = pp + bh * Lq * Lk;
          const T* Pd = pdrop + bh * Lq * Lk;  // == P without dropout
          const T* G = pg + b * Lq * HD + h * D;  // dO block, row stride HD
          if (dv) {  // dV += P'^T dO
            gemm_strided<T>(true, false, Lk, D, Lq, Pd, Lk, G, HD, dv + b * Lk * wv + h * D, wv,
                            true);
          }
          T* dS = ds_all.data<T>() + bh * Lq * Lk;
          gemm_strided<T>(false, true, Lq, Lk, D, G, HD, pv + b * Lk * wv + h * D, wv, dS, Lk,
                          false);  // dP = dO V^T
          detail::softmax_backward_block(P, Pd, dS, Lq, Lk, drop, static_cast<T>(sc));
          if (dq) {  // dQ += dS K
            gemm_strided<T>(false, false, Lq, D, Lk, dS, Lk, pk + b * Lk * wk + h * D, wk,
                            dq + b * Lq * wq + h * D, wq, true);
          }
          if (dk) {  // dK += dS^T Q
            gemm_strided<T>(true, false, Lk, D, Lq, dS, Lk, pq + b * Lq * wq + h * D, wq,
                            dk + b * Lk * wk + h * D, wk, true);
          }
        }
      });
      for (size_t i = 0; i < count; ++i) {
        if (grads[i].defined()) n.add_grad(i, grads[i]);
      }
    };
    const Var* d = ops.distinct;
    if (count == 1) return Var::make(out, {&d[0]}, std::move(backward));
    if (count == 2) return Var::make(out, {&d[0], &d[1]}, std::move(backward));
    return Var::make(out, {&d[0], &d[1], &d[2]}, std::move(backward));
  });
}

}  // namespace histpol::ag
