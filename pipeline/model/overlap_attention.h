// The overlap attention module of COTReg (paper Sec. 3.6, "Overlap Attention Module"):
// positional encoding (Eq. 15), alternating self/cross multi-head attention with the g^l block
// (Eq. 16), and the overlap-score head (Eq. 17). Templated on the scalar so every part can be
// gradchecked in double; the model runs float.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "autograd/tape.h"
#include "autograd/tensor.h"
#include "nn/attention.h"
#include "nn/layers.h"
#include "nn/params.h"

namespace cotreg {

// ---------------------------------------------------------------- positional encoding (Eq. 15)
// f_pos_i = varphi(|p_i - p_c|) + max_{x in K_i} phi(alpha_ix), p_c the centroid (mean) of the
// cloud's superpoints, K_i the k nearest other superpoints of p_i, alpha_ix the angle between
// p_i - p_c and p_x - p_c; varphi, phi = Linear(1 -> b) + ReLU each.
template <typename T>
struct PositionalEncodingT {
  nn::LinearT<T> dist_linear;   // varphi
  nn::LinearT<T> angle_linear;  // phi
  int k = 5;
};
template <typename T>
PositionalEncodingT<T> positional_encoding_init(int64_t dim, int k, uint64_t seed);

// The geometric inputs of Eq. 15 (no gradient flows to coordinates): centroid distances (N) and
// the angles (N, k') to the k' = min(k, N - 1) nearest other points (k' = 0 when N = 1).
struct PositionalGeometry {
  std::vector<double> dist;   // (N)
  std::vector<double> angle;  // (N * k') row-major
  int k = 0;
};
// points: (N, 3) superpoints of ONE cloud. Throws on N = 0 or non-finite points.
PositionalGeometry positional_geometry(const float* points, int64_t n, int k);

// -> (N, b). With k' = 0 only the distance term is used.
template <typename T>
ag::TensorT<T> positional_encoding_forward(ag::Tape& tape, const PositionalEncodingT<T>& pe,
                                           const PositionalGeometry& geom);
template <typename T>
void positional_encoding_params(const PositionalEncodingT<T>& pe, const std::string& prefix,
                                nn::NamedParamsT<T>& out);

// ---------------------------------------------------------------- attention layers (Eq. 16)
enum class AttentionKind { kSelf, kCross };

// F^{l+1} = F^l + g^l([F^l || MHA(F^l, F^x)]), F^x = F^l (self) or the other cloud's F^l (cross).
template <typename T>
struct AttentionLayerT {
  AttentionKind kind = AttentionKind::kSelf;
  nn::MultiHeadAttentionT<T> mha;
  nn::GBlockT<T> g;  // Linear(2b -> b) + InstanceNorm + LeakyReLU
};

template <typename T>
struct OverlapAttentionT {
  std::vector<AttentionLayerT<T>> layers;
  nn::LinearT<T> score_head;  // g_beta: Linear(b -> 1), then sigmoid (Eq. 17)
};

// kinds: e.g. {self, cross, self} (docs/decisions.md). dim: b, heads: 4 (paper).
template <typename T>
OverlapAttentionT<T> overlap_attention_init(int64_t dim, int64_t heads, const std::vector<AttentionKind>& kinds,
                                            uint64_t seed);

// fp: (N, b), fq: (M, b) -> updated in place (both clouds use layer l's features: the paper's
// "simultaneously performed").
template <typename T>
void overlap_attention_forward(ag::Tape& tape, const OverlapAttentionT<T>& m, ag::TensorT<T>& fp, ag::TensorT<T>& fq);

// Overlap logits (N, 1): mu = sigmoid(logits) (the sigmoid is left to the caller so the BCE can
// work on logits).
template <typename T>
ag::TensorT<T> overlap_score_logits(ag::Tape& tape, const OverlapAttentionT<T>& m, const ag::TensorT<T>& f);

template <typename T>
void overlap_attention_params(const OverlapAttentionT<T>& m, const std::string& prefix, nn::NamedParamsT<T>& out);

}  // namespace cotreg
