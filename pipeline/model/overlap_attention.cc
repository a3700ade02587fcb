#include "pipeline/model/overlap_attention.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "autograd/ops.h"
#include "common/check.h"
#include "nn/init.h"
#include "pipeline/geometry/neighbors.h"

namespace cotreg {

using ag::Tape;
using ag::TensorT;

template <typename T>
PositionalEncodingT<T> positional_encoding_init(int64_t dim, int k, uint64_t seed) {
  COTREG_CHECK(dim > 0 && k >= 0, "positional_encoding_init: need dim > 0, k >= 0");
  PositionalEncodingT<T> pe;
  pe.dist_linear = nn::linear_init<T>(1, dim, nn::seed_mix(seed, 1));
  pe.angle_linear = nn::linear_init<T>(1, dim, nn::seed_mix(seed, 2));
  pe.k = k;
  return pe;
}

PositionalGeometry positional_geometry(const float* points, int64_t n, int k) {
  COTREG_CHECK(n > 0, "positional_geometry: no superpoints");
  Eigen::Map<const PointsF> P(points, n, 3);
  COTREG_CHECK(P.allFinite(), "positional_geometry: non-finite superpoint coordinates");
  const Eigen::RowVector3d c = P.cast<double>().colwise().mean();
  PositionalGeometry g;
  g.k = static_cast<int>(std::min<int64_t>(k, n - 1));
  g.dist.resize(n);
  for (int64_t i = 0; i < n; ++i) g.dist[i] = (P.row(i).cast<double>() - c).norm();
  if (g.k == 0) return g;
  g.angle.resize(static_cast<size_t>(n) * g.k);
  const KdTree tree(P);
  const KnnResult nn = knn_search(tree, P, g.k + 1);  // includes the point itself
  for (int64_t i = 0; i < n; ++i) {
    const Eigen::Vector3d a = (P.row(i).cast<double>() - c).transpose();
    int w = 0;
    for (int64_t s = 0; s < nn.indices.cols() && w < g.k; ++s) {
      const int32_t x = nn.indices(i, s);
      if (x == i) continue;
      const Eigen::Vector3d b = (P.row(x).cast<double>() - c).transpose();
      g.angle[i * g.k + w++] = std::atan2(a.cross(b).norm(), a.dot(b));  // in [0, pi]
    }
    // Duplicated points can push the point itself out of its own k+1 list: fill from the end.
    for (; w < g.k; ++w) g.angle[i * g.k + w] = g.angle[i * g.k + std::max(0, w - 1)];
  }
  return g;
}

template <typename T>
TensorT<T> positional_encoding_forward(Tape& tape, const PositionalEncodingT<T>& pe, const PositionalGeometry& geom) {
  const int64_t n = static_cast<int64_t>(geom.dist.size());
  std::vector<T> d(geom.dist.begin(), geom.dist.end());
  TensorT<T> out = ag::relu(tape, nn::linear_forward(tape, pe.dist_linear, TensorT<T>::from_vector({n, 1}, d)));
  if (geom.k == 0) return out;
  std::vector<T> a(geom.angle.begin(), geom.angle.end());
  const int64_t dim = pe.angle_linear.out_features();
  TensorT<T> fa = ag::relu(tape, nn::linear_forward(tape, pe.angle_linear, TensorT<T>::from_vector({n * geom.k, 1}, a)));
  fa = ag::max(tape, ag::reshape(tape, fa, {n, geom.k, dim}), 1);  // (N, b)
  return ag::add(tape, out, fa);
}

template <typename T>
void positional_encoding_params(const PositionalEncodingT<T>& pe, const std::string& prefix, nn::NamedParamsT<T>& out) {
  nn::linear_params(pe.dist_linear, prefix + "dist.", out);
  nn::linear_params(pe.angle_linear, prefix + "angle.", out);
}

template <typename T>
OverlapAttentionT<T> overlap_attention_init(int64_t dim, int64_t heads, const std::vector<AttentionKind>& kinds,
                                            uint64_t seed) {
  COTREG_CHECK(dim > 0 && heads > 0 && dim % heads == 0,
               "overlap_attention_init: dim " << dim << " must be a positive multiple of heads " << heads);
  OverlapAttentionT<T> m;
  for (size_t l = 0; l < kinds.size(); ++l) {
    AttentionLayerT<T> layer;
    layer.kind = kinds[l];
    layer.mha = nn::mha_init<T>(dim, heads, nn::seed_mix(seed, 100 + 2 * l));
    layer.g = nn::gblock_init<T>(2 * dim, dim, nn::seed_mix(seed, 101 + 2 * l));
    m.layers.push_back(std::move(layer));
  }
  m.score_head = nn::linear_init<T>(dim, 1, nn::seed_mix(seed, 7));
  return m;
}

namespace {
template <typename T>
TensorT<T> attention_update(Tape& tape, const AttentionLayerT<T>& l, const TensorT<T>& x, const TensorT<T>& y) {
  const TensorT<T> msg = nn::mha_forward(tape, l.mha, x, y);                    // (N, b)
  const TensorT<T> upd = nn::gblock_forward(tape, l.g, ag::concat(tape, {x, msg}, 1));  // (N, b)
  return ag::add(tape, x, upd);
}
}  // namespace

template <typename T>
void overlap_attention_forward(Tape& tape, const OverlapAttentionT<T>& m, TensorT<T>& fp, TensorT<T>& fq) {
  for (const AttentionLayerT<T>& l : m.layers) {
    const bool self = l.kind == AttentionKind::kSelf;
    TensorT<T> np = attention_update(tape, l, fp, self ? fp : fq);
    TensorT<T> nq = attention_update(tape, l, fq, self ? fq : fp);
    fp = np;
    fq = nq;
  }
}

template <typename T>
TensorT<T> overlap_score_logits(Tape& tape, const OverlapAttentionT<T>& m, const TensorT<T>& f) {
  return nn::linear_forward(tape, m.score_head, f);
}

template <typename T>
void overlap_attention_params(const OverlapAttentionT<T>& m, const std::string& prefix, nn::NamedParamsT<T>& out) {
  for (size_t l = 0; l < m.layers.size(); ++l) {
    const std::string p = prefix + "layer" + std::to_string(l) + ".";
    nn::mha_params(m.layers[l].mha, p + "mha.", out);
    nn::gblock_params(m.layers[l].g, p + "g.", out);
  }
  nn::linear_params(m.score_head, prefix + "score.", out);
}

#define COTREG_INSTANTIATE(T)                                                                              \
  template PositionalEncodingT<T> positional_encoding_init<T>(int64_t, int, uint64_t);                       \
  template TensorT<T> positional_encoding_forward<T>(Tape&, const PositionalEncodingT<T>&,                  \
                                                     const PositionalGeometry&);                            \
  template void positional_encoding_params<T>(const PositionalEncodingT<T>&, const std::string&,            \
                                              nn::NamedParamsT<T>&);                                        \
  template OverlapAttentionT<T> overlap_attention_init<T>(int64_t, int64_t, const std::vector<AttentionKind>&, \
                                                          uint64_t);                                        \
  template void overlap_attention_forward<T>(Tape&, const OverlapAttentionT<T>&, TensorT<T>&, TensorT<T>&); \
  template TensorT<T> overlap_score_logits<T>(Tape&, const OverlapAttentionT<T>&, const TensorT<T>&);       \
  template void overlap_attention_params<T>(const OverlapAttentionT<T>&, const std::string&, nn::NamedParamsT<T>&);
COTREG_INSTANTIATE(float)
COTREG_INSTANTIATE(double)
#undef COTREG_INSTANTIATE

}  // namespace cotreg
