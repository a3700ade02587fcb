#include "pipeline/registration/lgr.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "common/check.h"
#include "pipeline/registration/kabsch.h"

namespace cotreg {

void LgrOptions::validate() const {
  COTREG_CHECK(acceptance_radius > 0 && std::isfinite(acceptance_radius),
               "LgrOptions: acceptance_radius must be finite and > 0, got " << acceptance_radius);
  COTREG_CHECK(min_group >= 3, "LgrOptions: min_group must be >= 3 (a rigid fit needs 3 points), got " << min_group);
  COTREG_CHECK(refinement_steps >= 1, "LgrOptions: refinement_steps must be >= 1, got " << refinement_steps);
  COTREG_CHECK(local_top >= 3 && local_top <= 16, "LgrOptions: local_top must be in [3, 16], got " << local_top);
}

const char* lgr_local_name(LgrLocal l) { return l == LgrLocal::kFit ? "fit" : "triplets"; }

bool lgr_local_parse(const std::string& name, LgrLocal* l) {
  if (name == "fit") *l = LgrLocal::kFit;
  else if (name == "triplets") *l = LgrLocal::kTriplets;
  else return false;
  return true;
}

const char* lgr_status_name(LgrStatus s) {
  switch (s) {
    case LgrStatus::kOk: return "ok";
    case LgrStatus::kAllCorrespondences: return "all_correspondences";
    case LgrStatus::kFailed: return "failed";
  }
  return "?";
}

namespace {

struct Score {
  int inliers = 0;
  double sq_sum = 0;  // sum of the inliers' squared residuals
};

// Inliers of T over all K correspondences; mask (K) receives 1 / 0 when non-null.
Score score_pose(const Eigen::Matrix4d& T, const std::vector<Eigen::Vector3d>& s, const std::vector<Eigen::Vector3d>& t,
                 double r2, std::vector<double>* mask) {
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const Eigen::Vector3d tr = T.topRightCorner<3, 1>();
  Score sc;
  for (size_t k = 0; k < s.size(); ++k) {
    const double d2 = (R * s[k] + tr - t[k]).squaredNorm();
    const bool in = d2 < r2;
    if (mask) (*mask)[k] = in ? 1.0 : 0.0;
    if (in) {
      ++sc.inliers;
      sc.sq_sum += d2;
    }
  }
  return sc;
}

// a better than b: more inliers, then lower inlier RMSE (an exact tie keeps the earlier one).
bool better(const Score& a, const Score& b) {
  if (a.inliers != b.inliers) return a.inliers > b.inliers;
  return a.inliers > 0 && a.sq_sum / a.inliers < b.sq_sum / b.inliers;
}

}  // namespace

LgrResult lgr_register(PointsCRef src, PointsCRef tgt, const Eigen::VectorXd& weights,
                       const std::vector<int32_t>& groups, const LgrOptions& opts) {
  opts.validate();
  const Eigen::Index K = src.rows();
  COTREG_CHECK(tgt.rows() == K && weights.size() == K && static_cast<Eigen::Index>(groups.size()) == K,
               "lgr_register: " << K << " source points but " << tgt.rows() << " target points, " << weights.size()
                                << " weights and " << groups.size() << " group ids");
  COTREG_CHECK(src.allFinite() && tgt.allFinite(), "lgr_register: a correspondence has NaN or Inf coordinates");
  COTREG_CHECK(weights.allFinite() && (weights.array() >= 0).all(), "lgr_register: weights must be finite and >= 0");
  COTREG_CHECK(std::all_of(groups.begin(), groups.end(), [](int32_t g) { return g >= 0; }),
               "lgr_register: group ids must be >= 0");
  std::vector<Eigen::Vector3d> s(K), t(K);
  for (Eigen::Index k = 0; k < K; ++k) {
    s[k] = src.row(k).cast<double>().transpose();
    t[k] = tgt.row(k).cast<double>().transpose();
  }
  // Members of each group, in correspondence order; groups in id order.
  std::map<int32_t, std::vector<int>> members;
  for (Eigen::Index k = 0; k < K; ++k) members[groups[k]].push_back(static_cast<int>(k));
  std::vector<std::pair<int32_t, const std::vector<int>*>> list;
  for (const auto& [g, m] : members)
    if (static_cast<int>(m.size()) >= opts.min_group) list.emplace_back(g, &m);

  // Local: each group's hypotheses (one weighted fit, or its triplets). Global: each
  // hypothesis's inliers over all correspondences. Groups run in parallel; the results are
  // merged in group order, so the choice does not depend on the thread count.
  const double r2 = opts.acceptance_radius * opts.acceptance_radius;
  const int G = static_cast<int>(list.size());
  struct Hypothesis {
    Eigen::Matrix4d T;
    Score score;
  };
  std::vector<std::vector<Hypothesis>> hyps(G);
#pragma omp parallel for schedule(dynamic, 1)
  for (int h = 0; h < G; ++h) {
    const std::vector<int>& m = *list[h].second;
    if (opts.local == LgrLocal::kFit) {
      std::vector<Eigen::Vector3d> gs(m.size()), gt(m.size());
      std::vector<double> gw(m.size());
      for (size_t k = 0; k < m.size(); ++k) {
        gs[k] = s[m[k]];
        gt[k] = t[m[k]];
        gw[k] = weights[m[k]];
      }
      const KabschResult fit = kabsch_solve(gs.data(), gt.data(), gw.data(), static_cast<int>(m.size()));
      if (fit.status == KabschStatus::kOk) hyps[h].push_back({fit.T, score_pose(fit.T, s, t, r2, nullptr)});
      continue;
    }
    // kTriplets: the local_top most confident members (ties: earlier correspondence).
    std::vector<int> top(m);
    std::stable_sort(top.begin(), top.end(), [&](int x, int y) { return weights[x] > weights[y]; });
    top.resize(std::min<size_t>(top.size(), static_cast<size_t>(opts.local_top)));
    const int n = static_cast<int>(top.size());
    for (int a = 0; a < n; ++a)
      for (int b = a + 1; b < n; ++b)
        for (int c = b + 1; c < n; ++c) {
          const Eigen::Vector3d ts[3] = {s[top[a]], s[top[b]], s[top[c]]}, tt[3] = {t[top[a]], t[top[b]], t[top[c]]};
          const double tw[3] = {weights[top[a]], weights[top[b]], weights[top[c]]};
          const KabschResult fit = kabsch_solve(ts, tt, tw, 3);
          if (fit.status == KabschStatus::kOk) hyps[h].push_back({fit.T, score_pose(fit.T, s, t, r2, nullptr)});
        }
  }
  LgrResult res;
  int best_h = -1;
  const Hypothesis* best = nullptr;
  for (int h = 0; h < G; ++h)  // group order, then triplet order: thread-count independent
    for (const Hypothesis& hy : hyps[h]) {
      ++res.hypotheses;
      if (!best || better(hy.score, best->score)) {
        best = &hy;
        best_h = h;
      }
    }
  const double* w = weights.data();
  if (!best) {  // the peer's degenerate case: one fit on all correspondences
    const KabschResult all = kabsch_solve(s.data(), t.data(), w, static_cast<int>(K));
    if (all.status != KabschStatus::kOk) return res;
    res.status = LgrStatus::kAllCorrespondences;
    res.T = all.T;
    const Score sc = score_pose(res.T, s, t, r2, nullptr);
    res.inliers = sc.inliers;
    res.inlier_rmse = sc.inliers ? std::sqrt(sc.sq_sum / sc.inliers) : 0;
    return res;
  }
  res.status = LgrStatus::kOk;
  res.best_group = list[best_h].first;
  res.hypothesis_inliers = best->score.inliers;
  res.T = best->T;
  Score cur = best->score;
  // Refinement (fits 2..refinement_steps): weighted Kabsch on weights x inlier mask of the
  // current pose. A fit that would lose inliers is not taken, and the loop stops there. Each
  // pass over the correspondences scores a fit and gives the next fit's mask.
  std::vector<double> mask(K), next_mask(K), wm(K);
  if (opts.refinement_steps > 1) score_pose(res.T, s, t, r2, &mask);
  for (int step = 1; step < opts.refinement_steps; ++step) {
    for (Eigen::Index k = 0; k < K; ++k) wm[k] = w[k] * mask[k];
    const KabschResult fit = kabsch_solve(s.data(), t.data(), wm.data(), static_cast<int>(K));
    if (fit.status != KabschStatus::kOk) break;
    const Score sc = score_pose(fit.T, s, t, r2, &next_mask);
    if (sc.inliers < cur.inliers) break;
    res.T = fit.T;
    cur = sc;
    mask.swap(next_mask);
  }
  res.inliers = cur.inliers;
  res.inlier_rmse = cur.inliers ? std::sqrt(cur.sq_sum / cur.inliers) : 0;
  return res;
}

}  // namespace cotreg
