#include "pipeline/registration/ransac.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/check.h"
#include "pipeline/registration/kabsch.h"

namespace cotreg {
namespace {

constexpr int kMaxRansacN = 16;

uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

struct Hypothesis {
  bool valid = false;
  int inliers = 0;
  double sse = 0;  // sum of squared residuals over the inliers
  Eigen::Matrix4d T;
};

// Correspondences in structure-of-arrays float form for the scoring loop.
struct CorrSoA {
  std::vector<float> sx, sy, sz, tx, ty, tz;
  explicit CorrSoA(PointsCRef s, PointsCRef t) {
    const Eigen::Index k = s.rows();
    for (auto* v : {&sx, &sy, &sz, &tx, &ty, &tz}) v->resize(k);
    for (Eigen::Index i = 0; i < k; ++i) {
      sx[i] = s(i, 0); sy[i] = s(i, 1); sz[i] = s(i, 2);
      tx[i] = t(i, 0); ty[i] = t(i, 1); tz[i] = t(i, 2);
    }
  }
};

// Inlier count and SSE of T over all correspondences (float, vectorisable).
void score(const CorrSoA& c, const Eigen::Matrix4d& T, float d2, int* inliers, double* sse) {
  const float r00 = T(0, 0), r01 = T(0, 1), r02 = T(0, 2), t0 = T(0, 3);
  const float r10 = T(1, 0), r11 = T(1, 1), r12 = T(1, 2), t1 = T(1, 3);
  const float r20 = T(2, 0), r21 = T(2, 1), r22 = T(2, 2), t2 = T(2, 3);
  const std::size_t k = c.sx.size();
  int cnt = 0;
  float acc = 0;
#pragma omp simd reduction(+ : cnt, acc)
  for (std::size_t i = 0; i < k; ++i) {
    const float ex = r00 * c.sx[i] + r01 * c.sy[i] + r02 * c.sz[i] + t0 - c.tx[i];
    const float ey = r10 * c.sx[i] + r11 * c.sy[i] + r12 * c.sz[i] + t1 - c.ty[i];
    const float ez = r20 * c.sx[i] + r21 * c.sy[i] + r22 * c.sz[i] + t2 - c.tz[i];
    const float e = ex * ex + ey * ey + ez * ez;
    const bool in = e < d2;
    cnt += in ? 1 : 0;
    acc += in ? e : 0.0f;
  }
  *inliers = cnt;
  *sse = acc;
}

bool better(int inl_a, double sse_a, int inl_b, double sse_b) {
  return inl_a > inl_b || (inl_a == inl_b && sse_a < sse_b);
}

}  // namespace

const char* ransac_status_name(RansacStatus s) {
  switch (s) {
    case RansacStatus::kOk: return "ok";
    case RansacStatus::kTooFewCorrespondences: return "too_few_correspondences";
    case RansacStatus::kNoValidHypothesis: return "no_valid_hypothesis";
  }
  return "?";
}

void RansacOptions::validate() const {
  COTREG_CHECK(std::isfinite(max_correspondence_distance) && max_correspondence_distance > 0,
               "RansacOptions: max_correspondence_distance must be > 0, got " << max_correspondence_distance);
  COTREG_CHECK(ransac_n >= 3 && ransac_n <= kMaxRansacN, "RansacOptions: ransac_n must be in [3, " << kMaxRansacN << "], got " << ransac_n);
  COTREG_CHECK(max_iterations >= 1, "RansacOptions: max_iterations must be >= 1");
  COTREG_CHECK(confidence > 0 && confidence <= 1, "RansacOptions: confidence must be in (0, 1], got " << confidence);
  COTREG_CHECK(edge_length_similarity >= 0 && edge_length_similarity < 1, "RansacOptions: edge_length_similarity must be in [0, 1)");
  COTREG_CHECK(block_size >= 1, "RansacOptions: block_size must be >= 1");
}

uint64_t ransac_random(uint64_t seed, uint64_t iteration, uint64_t draw) {
  return splitmix64(splitmix64(seed ^ 0xC0FFEE1234567ULL) ^ splitmix64(iteration * kMaxRansacN + draw));
}

RansacResult ransac_register(PointsCRef src, PointsCRef tgt, const RansacOptions& opts) {
  opts.validate();
  COTREG_CHECK(src.rows() == tgt.rows(), "ransac_register: " << src.rows() << " source vs " << tgt.rows() << " target points");
  COTREG_CHECK(src.allFinite() && tgt.allFinite(), "ransac_register: NaN/Inf in correspondences");
  RansacResult res;
  const int64_t K = src.rows();
  if (K < opts.ransac_n) {
    res.status = RansacStatus::kTooFewCorrespondences;
    return res;
  }
  const CorrSoA soa(src, tgt);
  const double d = opts.max_correspondence_distance;
  const float d2 = static_cast<float>(d * d);
  const int n = opts.ransac_n;
  const double sim = opts.edge_length_similarity;

  // Evaluates iteration `it` (pure function of (seed, it) and the inputs).
  auto evaluate = [&](int64_t it, Hypothesis* h) {
    h->valid = false;
    int idx[kMaxRansacN];
    Eigen::Vector3d s[kMaxRansacN], t[kMaxRansacN];
    for (int j = 0; j < n; ++j) {
      const uint64_t r = ransac_random(opts.seed, static_cast<uint64_t>(it), static_cast<uint64_t>(j)) >> 32;
      idx[j] = static_cast<int>((r * static_cast<uint64_t>(K)) >> 32);  // uniform in [0, K)
      s[j] = src.row(idx[j]).cast<double>().transpose();
      t[j] = tgt.row(idx[j]).cast<double>().transpose();
    }
    if (sim > 0) {  // CorrespondenceCheckerBasedOnEdgeLength
      for (int a = 0; a < n; ++a)
        for (int b = a + 1; b < n; ++b) {
          const double ds = (s[a] - s[b]).norm(), dt = (t[a] - t[b]).norm();
          if (ds < sim * dt || dt < sim * ds) return;
        }
    }
    const KabschResult k = kabsch_solve(s, t, nullptr, n);
    if (k.status != KabschStatus::kOk) return;
    if (opts.distance_check) {  // CorrespondenceCheckerBasedOnDistance
      const Eigen::Matrix3d R = k.T.topLeftCorner<3, 3>();
      const Eigen::Vector3d tr = k.T.topRightCorner<3, 1>();
      for (int j = 0; j < n; ++j)
        if ((R * s[j] + tr - t[j]).norm() > d) return;
    }
    h->T = k.T;
    score(soa, k.T, d2, &h->inliers, &h->sse);
    h->valid = true;
  };

  int best_inl = -1;
  double best_sse = std::numeric_limits<double>::infinity();
  int64_t est_k = opts.max_iterations;
  // Blocks start at block_size iterations and double (up to 16 x): few parallel regions (each
  // ends in a barrier, costly on a loaded machine) and little wasted work after an early exit.
  const int64_t max_block = std::min<int64_t>(static_cast<int64_t>(opts.block_size) * 16, opts.max_iterations);
  std::vector<Hypothesis> block(static_cast<std::size_t>(max_block));
  int64_t block_len = std::min<int64_t>(opts.block_size, max_block);
  int64_t it0 = 0;
  while (it0 < est_k) {
    const int64_t it1 = std::min<int64_t>(it0 + block_len, est_k);
    block_len = std::min<int64_t>(block_len * 2, max_block);
#pragma omp parallel for schedule(dynamic, 64)
    for (int64_t it = it0; it < it1; ++it) evaluate(it, &block[it - it0]);
    // Accept in index order, exactly as the sequential loop would.
    int64_t it = it0;
    for (; it < it1 && it < est_k; ++it) {
      const Hypothesis& h = block[it - it0];
      if (!h.valid) continue;
      ++res.valid_hypotheses;
      if (!better(h.inliers, h.sse, best_inl, best_sse)) continue;
      best_inl = h.inliers;
      best_sse = h.sse;
      res.T_hypothesis = h.T;
      res.best_iteration = static_cast<int>(it);
      if (opts.confidence < 1.0 && best_inl > 0) {
        const double w = static_cast<double>(best_inl) / static_cast<double>(K);
        const double denom = std::log(1.0 - std::pow(w, n));
        const double k_d = denom < 0 ? std::log(1.0 - opts.confidence) / denom : 0.0;  // w == 1 → stop now
        if (k_d < static_cast<double>(est_k)) est_k = std::max<int64_t>(it + 1, static_cast<int64_t>(std::ceil(k_d)));
      }
    }
    res.iterations = static_cast<int>(it);
    it0 = it1;
  }
  if (best_inl < 0) {
    res.status = RansacStatus::kNoValidHypothesis;
    return res;
  }
  res.status = RansacStatus::kOk;
  res.inliers_hypothesis = best_inl;
  res.T = res.T_hypothesis;
  res.inliers = best_inl;
  double sse = best_sse;
  if (opts.refit && best_inl >= 3) {
    // Kabsch on the inliers of the best hypothesis.
    std::vector<Eigen::Vector3d> s, t;
    const Eigen::Matrix3d R = res.T.topLeftCorner<3, 3>();
    const Eigen::Vector3d tr = res.T.topRightCorner<3, 1>();
    for (int64_t i = 0; i < K; ++i) {
      const Eigen::Vector3d si = src.row(i).cast<double>().transpose(), ti = tgt.row(i).cast<double>().transpose();
      if ((R * si + tr - ti).squaredNorm() < d * d) {
        s.push_back(si);
        t.push_back(ti);
      }
    }
    const KabschResult k = kabsch_solve(s.data(), t.data(), nullptr, static_cast<int>(s.size()));
    if (k.status == KabschStatus::kOk) {
      int inl = 0;
      double e = 0;
      score(soa, k.T, d2, &inl, &e);
      if (inl >= best_inl) {
        res.T = k.T;
        res.inliers = inl;
        sse = e;
        res.refit_applied = true;
      }
    }
  }
  res.inlier_ratio = static_cast<double>(res.inliers) / static_cast<double>(K);
  res.inlier_rmse = res.inliers > 0 ? std::sqrt(sse / res.inliers) : 0.0;
  return res;
}

Open3dScore open3d_fitness(PointsCRef source, const KdTree& target_tree, const Eigen::Matrix4d& T, double distance) {
  COTREG_CHECK(distance > 0, "open3d_fitness: distance must be > 0");
  Open3dScore out;
  const Eigen::Index n = source.rows();
  if (n == 0 || target_tree.size() == 0) return out;
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = T.topRightCorner<3, 1>();
  const float d2 = static_cast<float>(distance * distance);
  std::vector<float> dist(n, -1.0f);  // per point, merged in index order (thread-count independent)
#pragma omp parallel for schedule(static)
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3f q = (R * source.row(i).cast<double>().transpose() + t).cast<float>();
    int32_t j;
    float dist2;
    if (target_tree.knn_query(q.data(), 1, &j, &dist2) == 1 && dist2 < d2) dist[i] = dist2;
  }
  int matched = 0;
  double sse = 0;
  for (Eigen::Index i = 0; i < n; ++i)
    if (dist[i] >= 0) {
      ++matched;
      sse += dist[i];
    }
  out.matched = matched;
  out.fitness = static_cast<double>(matched) / static_cast<double>(n);
  out.inlier_rmse = matched ? std::sqrt(sse / matched) : 0.0;
  return out;
}

}  // namespace cotreg
