// Multi-head attention with torch.nn.MultiheadAttention's parameter layout and maths
// (batch_first, no dropout, need_weights = false), for one cloud at a time:
//   q = x Wq^T + bq (N, E), k = y Wk^T + bk (M, E), v = y Wv^T + bv (M, E)
//   per head h (d = E / H): A_h = softmax(q_h k_h^T / sqrt(d)) (N, M), o_h = A_h v_h (N, d)
//   out = concat_h(o_h) Wo^T + bo (N, E)
// Self-attention: y = x. Cross-attention: query from one cloud, key/value from the other.
#pragma once

#include <cstdint>
#include <string>

#include "autograd/tape.h"
#include "nn/params.h"

namespace cotreg::nn {

template <typename T>
struct MultiHeadAttentionT {
  int64_t heads = 4;
  ag::TensorT<T> in_proj_weight;   // (3E, E): rows [Wq; Wk; Wv]
  ag::TensorT<T> in_proj_bias;     // (3E)
  ag::TensorT<T> out_proj_weight;  // (E, E)
  ag::TensorT<T> out_proj_bias;    // (E)
  int64_t embed_dim() const { return out_proj_weight.shape[0]; }
};

// torch's init: xavier_uniform for in_proj_weight, zero biases, out_proj as nn.Linear weight.
template <typename T>
MultiHeadAttentionT<T> mha_init(int64_t embed_dim, int64_t heads, uint64_t seed);

// x: (N, E) queries, y: (M, E) keys/values, mask: (N, M) with 1 = may NOT attend (torch bool
// attn_mask), or nullptr for none. A query row whose keys are all masked gets zeros. -> (N, E).
template <typename T>
ag::TensorT<T> mha_forward(ag::Tape& tape, const MultiHeadAttentionT<T>& m, const ag::TensorT<T>& x,
                           const ag::TensorT<T>& y, const ag::Mask* mask = nullptr);

template <typename T>
void mha_params(const MultiHeadAttentionT<T>& m, const std::string& prefix, NamedParamsT<T>& out);

using MultiHeadAttention = MultiHeadAttentionT<float>;

}  // namespace cotreg::nn
