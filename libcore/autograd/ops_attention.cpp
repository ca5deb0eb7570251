// Fused scaled dot-product attention. One (batch, head) pair is one task: scores, masking,
// softmax and the value product run back to back on cache-resident blocks, and only the
// probabilities are saved. Pairs are spread over threads; their GEMMs then run single-threaded.
#include <cmath>

#include "libcore/autograd/attention_softmax.hpp"
#include "libcore/autograd/dropout_mask.hpp"
#include "libcore/autograd/ops.hpp"
#include "libcore/autograd/parallel.hpp"

namespace histpol::ag {

Var scaled_dot_product_attention(const Var& q, const Var& k, const Var& v,
                                 const Tensor& key_padding_mask, bool causal, double scale,
                                 double dropout_p, uint64_t dropout_seed) {
  if (q.ndim() != 4 || k.ndim() != 4 || v.ndim() != 4) {
    throw Error("attention: q, k, v must be [B, H, L, D]");
  }
  const int64_t B = q.size(0), H = q.size(1), Lq = q.size(2), D = q.size(3), Lk = k.size(2);
  if (k.shape() != Shape{B, H, Lk, D} || v.shape() != Shape{B, H, Lk, D}) {
    throw Error("attention: q " + shape_str(q.shape()) + ", k " + shape_str(k.shape()) + ", v " +
                shape_str(v.shape()) + " are inconsistent");
  }
  const bool has_mask = key_padding_mask.defined();
  if (has_mask && (key_padding_mask.dtype() != DType::kU8 ||
                   key_padding_mask.shape() != Shape{B, Lk})) {
    throw Error("attention: key_padding_mask must be uint8 [B, Lk] = [" + std::to_string(B) +
                ", " + std::to_string(Lk) + "]");
  }
  if (!(dropout_p >= 0 && dropout_p < 1)) throw Error("attention: dropout_p must be in [0, 1)");
  const double sc = scale > 0 ? scale : 1.0 / std::sqrt(static_cast<double>(D));
  const bool drop = dropout_p > 0;
  const uint64_t threshold = detail::drop_threshold(dropout_p);
  return dispatch_float(q.dtype(), [&]<class T>() {
    Tensor probs = Tensor::empty({B, H, Lq, Lk}, q.dtype());
    Tensor dropped = drop ? Tensor::empty({B, H, Lq, Lk}, q.dtype()) : probs;  // mask * p / (1 - rate)
    const T keep_scale = static_cast<T>(1.0 / (1.0 - dropout_p));
    Tensor out = Tensor::empty({B, H, Lq, D}, q.dtype());
    const T* pq = q.data().data<T>();
    const T* pk = k.data().data<T>();
    const T* pv = v.data().data<T>();
    const uint8_t* pm = has_mask ? key_padding_mask.data<uint8_t>() : nullptr;
    T* pp = probs.data<T>();
    T* po = out.data<T>();
    parallel_for(B * H, 1, [&](int64_t b0, int64_t b1) {
      for (int64_t bh = b0; bh < b1; ++bh) {
        const int64_t b = bh / H;
        T* S = pp + bh * Lq * Lk;
        gemm<T>(false, true, Lq, Lk, D, pq + bh * Lq * D, pk + bh * Lk * D, S, false);
        detail::masked_softmax_block(S, Lq, Lk, pm ? pm + b * Lk : nullptr, causal, static_cast<T>(sc));
        T* Pd = S;
        if (drop) {
          Pd = dropped.data<T>() + bh * Lq * Lk;
          detail::drop_block(S, Pd, Lq, Lk, dropout_seed, static_cast<uint64_t>(bh * Lq * Lk), threshold, keep_scale);
        }
        gemm<T>(false, false, Lq, D, Lk, Pd, pv + bh * Lk * D, po + bh * Lq * D, false);
      }
    });
    return Var::make(
        out, {&q, &k, &v},
        [=, qd = q.data(), kd = k.data(), vd = v.data()](const Tensor& g, GradNode& n) {
          const T* pg = g.data<T>();
          const T* pq = qd.data<T>();
          const T* pk = kd.data<T>();
          const T* pv = vd.data<T>();
          const T* pp = probs.data<T>();
          const T* pdrop = dropped.data<T>();
          Tensor dq = n.needs(0) ? Tensor::empty(qd.shape(), g.dtype()) : Tensor();
          Tensor dk = n.needs(1) ? Tensor::empty(kd.shape(), g.dtype()) : Tensor();
          Tensor dv = n.needs(2) ? Tensor::empty(vd.shape(), g.dtype()) : Tensor();
          Tensor ds_all = Tensor::empty({B * H, Lq, Lk}, g.dtype());
          parallel_for(B * H, 1, [&](int64_t b0, int64_t b1) {
            for (int64_t bh = b0; bh < b1; ++bh) {
              const T* P = pp + bh * Lq * Lk;
              const T* Pd = pdrop + bh * Lq * Lk;  // == P without dropout
              const T* G = pg + bh * Lq * D;
              if (dv.defined()) {  // dV = P'^T dO
                gemm<T>(true, false, Lk, D, Lq, Pd, G, dv.data<T>() + bh * Lk * D, false);
              }
              // dS = P * (dP - rowsum(dP * P)) with dP = dO V^T, scaled for the score scale.
              T* dS = ds_all.data<T>() + bh * Lq * Lk;
              gemm<T>(false, true, Lq, Lk, D, G, pv + bh * Lk * D, dS, false);
              detail::softmax_backward_block(P, Pd, dS, Lq, Lk, drop, static_cast<T>(sc));
              if (dq.defined()) {  // dQ = dS K
                gemm<T>(false, false, Lq, D, Lk, dS, pk + bh * Lk * D,
                        dq.data<T>() + bh * Lq * D, false);
              }
              if (dk.defined()) {  // dK = dS^T Q
                gemm<T>(true, false, Lk, D, Lq, dS, pq + bh * Lq * D,
                        dk.data<T>() + bh * Lk * D, false);
              }
            }
          });
          if (dq.defined()) n.add_grad(0, dq);
          if (dk.defined()) n.add_grad(1, dk);
          if (dv.defined()) n.add_grad(2, dv);
        });
  });
}

}  // namespace histpol::ag
