#include "experiments/ot_study/ot_problem.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "common/check.h"
#include "common/rng.h"
#include "ot/costs.h"
#include "pipeline/geometry/subsample.h"
#include "pipeline/model/patches.h"

namespace cotreg {

using MatD = ot::Mat<double>;
using VecD = ot::Vec<double>;

namespace {

// Rows `rows` of a row-major (n, c) float tensor as a double matrix (rows.size(), c).
MatD tensor_rows(const ag::Tensor& t, const std::vector<int64_t>& rows) {
  ag::check_contiguous(t, "ot_study");
  const int64_t c = t.shape[1];
  MatD m(static_cast<Eigen::Index>(rows.size()), c);
  for (size_t r = 0; r < rows.size(); ++r)
    for (int64_t k = 0; k < c; ++k) m(r, k) = t.data()[rows[r] * c + k];
  return m;
}

// Overlap scores sigmoid(logit) of rows `rows` of an (n, 1) logit tensor; ones when OS is off.
VecD scores_of(const CotregConfig& c, const ag::Tensor& logits, const std::vector<int64_t>& rows) {
  VecD v(static_cast<Eigen::Index>(rows.size()));
  for (size_t r = 0; r < rows.size(); ++r)
    v[r] = c.overlap_marginals ? 1.0 / (1.0 + std::exp(-double(logits.data()[rows[r]]))) : 1.0;
  return v;
}

MatD coords_of(const PointsF& p, const std::vector<int64_t>& rows) {
  MatD m(static_cast<Eigen::Index>(rows.size()), 3);
  for (size_t r = 0; r < rows.size(); ++r) m.row(r) = p.row(rows[r]).cast<double>();
  return m;
}

std::vector<int64_t> range(int64_t begin, int64_t count) {
  std::vector<int64_t> v(count);
  std::iota(v.begin(), v.end(), begin);
  return v;
}

// Seeded sample of min(n, count) indices of [begin, begin + count), ascending.
std::vector<int64_t> sample(int64_t begin, int64_t count, int n, Rng& rng) {
  std::vector<int64_t> v = range(begin, count);
  const size_t take = std::min<size_t>(v.size(), static_cast<size_t>(n));
  for (size_t k = 0; k < take; ++k) std::swap(v[k], v[k + rng.below(v.size() - k)]);
  v.resize(take);
  std::sort(v.begin(), v.end());
  return v;
}

OtProblem problem_from(const CotregConfig& c, const MatD& Fp, const MatD& Fq, const MatD& P, const MatD& Q,
                       VecD mu, VecD nu, const ot::CoupledOtOptions& base) {
  OtProblem p;
  p.Cpq = ot::cost_feature(Fp, Fq);
  p.Cp = ot::cost_structure(P, Fp, c.lambda);
  p.Cq = ot::cost_structure(Q, Fq, c.lambda);
  p.mu = std::move(mu);
  p.nu = std::move(nu);
  p.options = base;
  if (!c.structural_matching) p.options.xi2 = 0.0;
  return p;
}

}  // namespace

OtProblem ot_study_coarse_problem(const CotregModel& model, const CotregForward& f) {
  COTREG_CHECK(f.ns_src > 0 && f.ns_tgt > 0, "ot_study: a side of the pair has no superpoints");
  const CotregConfig& c = model.config;
  const std::vector<int64_t> ip = range(0, f.ns_src), iq = range(0, f.ns_tgt);
  return problem_from(c, tensor_rows(f.node_feats_src, ip), tensor_rows(f.node_feats_tgt, iq), coords_of(f.src_nodes, ip),
                      coords_of(f.tgt_nodes, iq), scores_of(c, f.node_logits_src, ip), scores_of(c, f.node_logits_tgt, iq),
                      c.coarse_ot);
}

OtProblem ot_study_point_problem(const CotregModel& model, const CotregForward& f, int n, uint64_t seed) {
  COTREG_CHECK(n > 0, "ot_study: the point problem needs n > 0, got " << n);
  COTREG_CHECK(f.n_src > 0 && f.n_tgt > 0, "ot_study: a side of the pair has no points");
  const CotregConfig& c = model.config;
  Rng rng(seed);
  const std::vector<int64_t> ip = sample(0, f.n_src, n, rng), iq = sample(f.n_src, f.n_tgt, n, rng);
  std::vector<int64_t> iq_local(iq.size());
  for (size_t k = 0; k < iq.size(); ++k) iq_local[k] = iq[k] - f.n_src;
  return problem_from(c, tensor_rows(f.point_feats, ip), tensor_rows(f.point_feats, iq), coords_of(f.src_points, ip),
                      coords_of(f.tgt_points, iq_local), scores_of(c, f.point_logits, ip), scores_of(c, f.point_logits, iq),
                      c.fine_ot);
}

CoarseTruth ot_study_coarse_truth(const CotregModel& model, const CotregForward& f, const Transform& T) {
  const CotregConfig& c = model.config;
  const Patches ps = patches_partition(f.src_points, f.src_nodes);
  const Patches pt = patches_partition(f.tgt_points, f.tgt_nodes);
  const PatchOverlap po = patch_overlap(f.src_points, ps, f.tgt_points, pt, T, c.pos_radius);
  CoarseTruth t;
  t.overlap = 0.5 * (po.ratio_pq + po.ratio_qp.transpose()).cast<double>();
  const PointsF moved = transform_points(T, f.src_nodes);
  t.node_dist.resize(f.ns_src, f.ns_tgt);
  for (int64_t j = 0; j < f.ns_tgt; ++j)
    for (int64_t i = 0; i < f.ns_src; ++i) t.node_dist(i, j) = (moved.row(i) - f.tgt_nodes.row(j)).cast<double>().norm();
  t.pos_overlap = c.coarse_pos_overlap;
  t.dist_radius = c.backbone.pyramid.voxel(c.backbone.pyramid.num_stages - 1);
  return t;
}

MatchQuality ot_study_match_quality(const std::vector<ot::Match<double>>& matches, const CoarseTruth& t) {
  MatchQuality q;
  q.matches = static_cast<int>(matches.size());
  if (matches.empty()) return q;
  int pos = 0, any = 0, near = 0;
  for (const auto& m : matches) {
    const double o = t.overlap(m.i, m.j);
    pos += o >= t.pos_overlap;
    any += o > 0;
    near += t.node_dist(m.i, m.j) < t.dist_radius;
  }
  q.ir_overlap = double(pos) / q.matches;
  q.pir = double(any) / q.matches;
  q.ir_dist = double(near) / q.matches;
  return q;
}

}  // namespace cotreg
