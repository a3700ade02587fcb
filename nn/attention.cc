#include "nn/attention.h"

#include <cmath>
#include <limits>

#include "autograd/ops/elementwise.h"
#include "autograd/ops/matmul.h"
#include "autograd/ops/select.h"
#include "autograd/ops/shape.h"
#include "autograd/ops/softmax.h"
#include "nn/init.h"

namespace cotreg::nn {

template <typename T>
MultiHeadAttentionT<T> mha_init(int64_t E, int64_t heads, uint64_t seed) {
  COTREG_CHECK(E > 0 && heads > 0 && E % heads == 0, "mha_init: embed_dim " << E << " not divisible by " << heads << " heads");
  MultiHeadAttentionT<T> m;
  m.heads = heads;
  m.in_proj_weight = xavier_uniform<T>({3 * E, E}, E, 3 * E, seed_mix(seed, 0)).set_requires_grad();
  m.in_proj_bias = ag::TensorT<T>::zeros({3 * E}).set_requires_grad();
  m.out_proj_weight = kaiming_uniform<T>({E, E}, E, seed_mix(seed, 1)).set_requires_grad();
  m.out_proj_bias = ag::TensorT<T>::zeros({E}).set_requires_grad();
  return m;
}

namespace {
// (N, E) -> (H, N, d)
template <typename T>
ag::TensorT<T> split_heads(ag::Tape& tape, const ag::TensorT<T>& x, int64_t H) {
  const int64_t N = x.shape[0], d = x.shape[1] / H;
  return ag::permute(tape, ag::reshape(tape, x, {N, H, d}), {1, 0, 2});
}
}  // namespace

template <typename T>
ag::TensorT<T> mha_forward(ag::Tape& tape, const MultiHeadAttentionT<T>& m, const ag::TensorT<T>& x,
                           const ag::TensorT<T>& y, const ag::Mask* mask) {
  const int64_t E = m.embed_dim(), H = m.heads, d = E / H;
  COTREG_CHECK(x.ndim() == 2 && y.ndim() == 2 && x.shape[1] == E && y.shape[1] == E,
               "mha_forward: expects x (N, " << E << ") and y (M, " << E << "), got " << ag::shape_str(x.shape)
                                             << " and " << ag::shape_str(y.shape));
  const int64_t N = x.shape[0], M = y.shape[0];
  if (mask)
    COTREG_CHECK(mask->shape == ag::Shape({N, M}),
                 "mha_forward: mask " << ag::shape_str(mask->shape) << " must be (" << N << ", " << M << ")");
  // Row blocks of the packed projection are views of the parameter (gradients flow back into it).
  auto proj = [&](const ag::TensorT<T>& in, int64_t k) {
    return ag::linear(tape, in, ag::slice(tape, m.in_proj_weight, 0, k * E, (k + 1) * E),
                      ag::slice(tape, m.in_proj_bias, 0, k * E, (k + 1) * E));
  };
  ag::TensorT<T> q = ag::scale(tape, proj(x, 0), T(1) / std::sqrt(T(d)));
  ag::TensorT<T> qh = split_heads(tape, q, H);           // (H, N, d)
  ag::TensorT<T> kh = split_heads(tape, proj(y, 1), H);  // (H, M, d)
  ag::TensorT<T> vh = split_heads(tape, proj(y, 2), H);  // (H, M, d)
  ag::TensorT<T> scores = ag::bmm(tape, qh, kh, false, true);  // (H, N, M)
  if (mask) scores = ag::masked_fill(tape, scores, *mask, -std::numeric_limits<T>::infinity());
  ag::TensorT<T> attn = ag::softmax(tape, scores, -1);
  ag::TensorT<T> oh = ag::bmm(tape, attn, vh);           // (H, N, d)
  ag::TensorT<T> o = ag::reshape(tape, ag::permute(tape, oh, {1, 0, 2}), {N, E});
  return ag::linear(tape, o, m.out_proj_weight, m.out_proj_bias);
}

template <typename T>
void mha_params(const MultiHeadAttentionT<T>& m, const std::string& prefix, NamedParamsT<T>& out) {
  out.add(prefix + "in_proj_weight", m.in_proj_weight);
  out.add(prefix + "in_proj_bias", m.in_proj_bias);
  out.add(prefix + "out_proj.weight", m.out_proj_weight);
  out.add(prefix + "out_proj.bias", m.out_proj_bias);
}

#define COTREG_INSTANTIATE(T)                                                                                 \
  template MultiHeadAttentionT<T> mha_init<T>(int64_t, int64_t, uint64_t);                                    \
  template ag::TensorT<T> mha_forward<T>(ag::Tape&, const MultiHeadAttentionT<T>&, const ag::TensorT<T>&,     \
                                         const ag::TensorT<T>&, const ag::Mask*);                             \
  template void mha_params<T>(const MultiHeadAttentionT<T>&, const std::string&, NamedParamsT<T>&);
COTREG_INSTANTIATE(float)
COTREG_INSTANTIATE(double)
#undef COTREG_INSTANTIATE

}  // namespace cotreg::nn
