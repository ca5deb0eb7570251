// Differentiable operations on Var. Shapes follow PyTorch conventions; every op works in float32
// and float64 (the gradient checks run in float64). Integer index tensors are kI64, boolean
// masks are kU8 (nonzero = true).
#pragma once

#include <cstdint>
#include <vector>

#include "libcore/autograd/variable.hpp"

namespace histpol::ag {

// ---- Element-wise, with NumPy broadcasting (ops_elementwise.cpp) ----
Var add(const Var& a, const Var& b);
Var sub(const Var& a, const Var& b);
Var mul(const Var& a, const Var& b);
Var div(const Var& a, const Var& b);
Var add_scalar(const Var& a, double s);
Var mul_scalar(const Var& a, double s);
Var pow_scalar(const Var& a, double exponent);
Var neg(const Var& a);
Var exp(const Var& a);
Var log(const Var& a);
Var sqrt(const Var& a);
Var abs(const Var& a);
Var tanh(const Var& a);
Var sigmoid(const Var& a);
Var relu(const Var& a);
// Exact (erf) GELU, PyTorch's default; approximate=true is the tanh form.
Var gelu(const Var& a, bool approximate = false);
Var silu(const Var& a);
Var mish(const Var& a);

inline Var operator+(const Var& a, const Var& b) { return add(a, b); }
inline Var operator-(const Var& a, const Var& b) { return sub(a, b); }
inline Var operator*(const Var& a, const Var& b) { return mul(a, b); }
inline Var operator/(const Var& a, const Var& b) { return div(a, b); }
inline Var operator-(const Var& a) { return neg(a); }
inline Var operator+(const Var& a, double s) { return add_scalar(a, s); }
inline Var operator-(const Var& a, double s) { return add_scalar(a, -s); }
inline Var operator*(const Var& a, double s) { return mul_scalar(a, s); }
inline Var operator*(double s, const Var& a) { return mul_scalar(a, s); }
inline Var operator/(const Var& a, double s) { return mul_scalar(a, 1.0 / s); }

// Sums `t` down to `shape` (the reverse of broadcasting); used by broadcasting backwards.
Tensor sum_to_shape(const Tensor& t, const Shape& shape);

// ---- Reductions and softmax (ops_reduce.cpp) ----
Var sum(const Var& a);                                   // all elements -> scalar []
Var mean(const Var& a);
Var sum(const Var& a, int64_t dim, bool keepdim = false);
Var mean(const Var& a, int64_t dim, bool keepdim = false);
Var max(const Var& a, int64_t dim, bool keepdim = false);  // values; ties go to the first
// Max over consecutive row segments of a [Q, d]: out [S, d], row s the max over rows
// [offsets[s], offsets[s+1]) (S + 1 ascending offsets, offsets[S] <= Q; ties go to the first
// row). An empty segment gives `empty_value` and passes no gradient. torch_scatter's
// segment_max_csr: a variable-size max-pool without a padded [S, max_len, d] copy.
Var segment_max(const Var& a, const std::vector<int64_t>& offsets, double empty_value = 0.0);
Var softmax(const Var& a, int64_t dim = -1);
Var log_softmax(const Var& a, int64_t dim = -1);

// ---- Products (ops_matmul.cpp) ----
// a [..., m, k] @ b [..., k, n]; batch dims must match, or b may be 2-d (shared weights).
Var matmul(const Var& a, const Var& b);
// x [..., in] @ weight[out, in]^T + bias[out] (bias may be undefined): torch.nn.functional.linear.
Var linear(const Var& x, const Var& weight, const Var& bias);

// ---- Normalisation (ops_norm.cpp) ----
// Normalises over the last dimension; weight/bias [d] may be undefined.
Var layer_norm(const Var& x, const Var& weight, const Var& bias, double eps = 1e-5);
// x [N, C, *]; C split into `groups`; weight/bias [C] may be undefined.
Var group_norm(const Var& x, int64_t groups, const Var& weight, const Var& bias,
               double eps = 1e-5);

// ---- Shape and indexing (ops_shape.cpp, ops_index.cpp) ----
Var reshape(const Var& a, Shape shape);  // one entry may be -1
Var flatten(const Var& a, int64_t start_dim = 0, int64_t end_dim = -1);
Var unsqueeze(const Var& a, int64_t dim);
Var squeeze(const Var& a, int64_t dim);
Var permute(const Var& a, const Shape& order);
Var transpose(const Var& a, int64_t dim0, int64_t dim1);
Var concat(const std::vector<Var>& parts, int64_t dim);
Var stack(const std::vector<Var>& parts, int64_t dim);
// Elements start, start+step, ... < end along dim (negative start/end count from the end).
Var slice(const Var& a, int64_t dim, int64_t start, int64_t end, int64_t step = 1);
// Repeats a broadcastable tensor out to `shape` (materialised, as torch.expand().contiguous()).
Var expand(const Var& a, const Shape& shape);
// out[i][j][k] = a[index[i][j][k]][j][k] for dim 0, etc. (torch.gather).
Var gather(const Var& a, int64_t dim, const Tensor& index);
// Rows of `a` along `dim` picked by the 1-d kI64 `index` (torch.index_select).
Var index_select(const Var& a, int64_t dim, const Tensor& index);
// Where the broadcastable kU8 mask is nonzero, the output is `value` (no gradient flows there).
Var masked_fill(const Var& a, const Tensor& mask, double value);

// ---- Convolution and pooling (ops_conv.cpp) ----
// x [N, C, L], weight [O, C, K], bias [O] (may be undefined).
Var conv1d(const Var& x, const Var& weight, const Var& bias, int64_t stride = 1,
           int64_t padding = 0);
// x [N, C, H, W], weight [O, C, KH, KW], bias [O] (may be undefined).
Var conv2d(const Var& x, const Var& weight, const Var& bias, int64_t stride = 1,
           int64_t padding = 0);
Var max_pool2d(const Var& x, int64_t kernel, int64_t stride, int64_t padding = 0);
Var avg_pool2d(const Var& x, int64_t kernel, int64_t stride, int64_t padding = 0);
Var max_pool1d(const Var& x, int64_t kernel, int64_t stride, int64_t padding = 0);
// Mean over every dimension after the first two: [N, C, *] -> [N, C].
Var global_avg_pool(const Var& x);

// ---- Channels-last convolution (ops_conv_channels_last.cpp) ----
// A CNN can keep its activations NHWC from the stem to the pooling: the convolution's GEMM then
// produces its output in place, with no layout transpose at any layer boundary.
// [N, C, H, W] -> [N, H, W, C] and back (permute, through tiled register transposes).
Var to_channels_last(const Var& x);
Var to_channels_first(const Var& x);
// The same convolution as conv2d (weight [O, C, KH, KW], bias [O] or undefined), on x [N, H, W, C]
// and returning [N, OH, OW, O], followed by max(., 0) when relu (fused: the bias and the ReLU are
// the GEMM's epilogue, the ReLU's mask is applied with the bias gradient). Equal to
// to_channels_last(relu(conv2d(to_channels_first(x), ...))), which it runs when the AVX-512
// kernels are absent, for float64, or with HISTPOL_CONV=im2col.
Var conv2d_channels_last(const Var& x, const Var& weight, const Var& bias, int64_t stride = 1,
                         int64_t padding = 0, bool relu = false);
// Mean over the pixels of [N, H, W, C] -> [N, C].
Var global_avg_pool_channels_last(const Var& x);

// ---- Embedding and dropout (ops_misc.cpp) ----
// weight [V, D], indices (any shape, kI64) -> [..., D].
Var embedding(const Var& weight, const Tensor& indices);
// Zeroes elements with probability p and scales the rest by 1/(1-p). The mask is a hash of
// (seed, element index), so it is identical for any thread count.
Var dropout(const Var& a, double p, uint64_t seed);
// A process-wide dropout seed stream: manual_seed resets it; next_seed() draws the next seed.
void manual_seed(uint64_t seed);
uint64_t next_seed();

// ---- Attention (ops_attention.cpp) ----
// Fused softmax(q k^T * scale + masks) v over q [B, H, Lq, D], k and v [B, H, Lk, D]
// (scale = 1/sqrt(D) when scale <= 0). key_padding_mask [B, Lk] (kU8, nonzero = ignore that key)
// may be undefined; causal hides keys j > i. A row with every key hidden outputs zeros.
// Saves only the probabilities for backward.
// dropout_p > 0 zeroes attention probabilities with that probability and scales the rest by
// 1/(1-p) (torch's attention dropout); probability [b, h, i, j] is dropped by a hash of
// (dropout_seed, its index in [B, H, Lq, Lk]), so the mask is identical for any thread count.
// The dropped probabilities are saved too.
Var scaled_dot_product_attention(const Var& q, const Var& k, const Var& v,
                                 const Tensor& key_padding_mask = Tensor(), bool causal = false,
                                 double scale = 0.0, double dropout_p = 0.0,
                                 uint64_t dropout_seed = 0);

// Multi-head attention on head-interleaved projections, with no head split or merge copies:
// head h of the queries is columns [q_col + h*D, q_col + (h+1)*D) of q [B, Lq, *], likewise
// for k and v [B, Lk, *], which may be one packed Var (e.g. the fused QKV projection, with
// q_col 0, k_col d, v_col 2d). Returns [B, Lq, H*D] with heads merged, ready for the output
// projection. Masks, scale, dropout (the same mask for the same seed and [B, H, Lq, Lk]) and
// the all-hidden rule are those of scaled_dot_product_attention.
Var multi_head_attention(const Var& q, int64_t q_col, const Var& k, int64_t k_col, const Var& v,
                         int64_t v_col, int64_t heads, int64_t head_dim,
                         const Tensor& key_padding_mask = Tensor(), bool causal = false,
                         double scale = 0.0, double dropout_p = 0.0, uint64_t dropout_seed = 0);

// Attention pooling with one query per head, in the collapsed form the track encoder allows
// (the key projection folded into u = W_k^T q per head; values averaged before projection):
// alpha[t, :, h] = softmax_i(scale * x[t, i] . u[h]) over unmasked i, out[t, h] =
// sum_i alpha[t, i, h] x[t, i]. x [T, n, d], u [H, d] -> [T, H, d]; key_padding_mask [T, n]
// (kU8, nonzero = ignore) may be undefined. Fused forward and backward; saves alpha only.
Var attention_pool(const Var& x, const Var& u, const Tensor& key_padding_mask = Tensor(),
                   double scale = 1.0);

// ---- Losses, mean-reduced (ops_loss.cpp) ----
Var mse_loss(const Var& pred, const Var& target);
Var l1_loss(const Var& pred, const Var& target);
Var smooth_l1_loss(const Var& pred, const Var& target, double beta = 1.0);
// logits [N, C], target [N] kI64; targets equal to ignore_index add nothing and are not counted.
Var cross_entropy(const Var& logits, const Tensor& target, int64_t ignore_index = -100);

}  // namespace histpol::ag
