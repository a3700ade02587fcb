#include "pipeline/registration/ransac.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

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
  int fit = 0;     // kOpen3dFitness: source-cloud points with a target point within d
  double fit_sse = 0;
  Eigen::Matrix4d T;
};

// Uniform grid over the target cloud with cells of at least d, so every target point within d
// of a query lies in the 27 cells around the query's cell. Points sorted by linear cell index
// (x fastest), so each (y, z) row of three cells is one contiguous range.
class TargetGrid {
 public:
  TargetGrid(PointsCRef t, double d) {
    const Eigen::Index n = t.rows();
    const Eigen::Vector3f lo = t.colwise().minCoeff(), hi = t.colwise().maxCoeff();
    double cell = d;
    for (;;) {  // at most 2^24 cells: coarser cells stay exact (>= d), only slower
      for (int c = 0; c < 3; ++c) dims_[c] = static_cast<long>(std::floor((hi[c] - lo[c]) / cell)) + 1;
      if (double(dims_[0]) * double(dims_[1]) * double(dims_[2]) <= double(1 << 24)) break;
      cell *= 2;
    }
    inv_ = static_cast<float>(1.0 / cell);
    for (int c = 0; c < 3; ++c) lo_[c] = lo[c];
    const long ncells = dims_[0] * dims_[1] * dims_[2];
    std::vector<long> key(n);
    start_.assign(ncells + 1, 0);
    for (Eigen::Index i = 0; i < n; ++i) {
      long k[3];
      for (int c = 0; c < 3; ++c) k[c] = std::min<long>(dims_[c] - 1, static_cast<long>((t(i, c) - lo_[c]) * inv_));
      key[i] = (k[2] * dims_[1] + k[1]) * dims_[0] + k[0];
      ++start_[key[i] + 1];
    }
    for (long c = 0; c < ncells; ++c) start_[c + 1] += start_[c];
    std::vector<long> pos(start_.begin(), start_.end() - 1);
    pts_.resize(3 * static_cast<std::size_t>(n));
    for (Eigen::Index i = 0; i < n; ++i) {
      const long p = pos[key[i]]++;
      for (int c = 0; c < 3; ++c) pts_[3 * p + c] = t(i, c);
    }
  }

  // Smallest squared distance to a target point if it is < d2, else -1.
  float nearest(const float q[3], float d2) const {
    long k[3];
    for (int c = 0; c < 3; ++c) {
      const float f = std::floor((q[c] - lo_[c]) * inv_);
      if (f < -1.0f || f > static_cast<float>(dims_[c])) return -1.0f;  // no cell within reach
      k[c] = static_cast<long>(f);
    }
    const long x0 = std::max<long>(0, k[0] - 1), x1 = std::min<long>(dims_[0] - 1, k[0] + 1);
    if (x0 > x1) return -1.0f;
    float best = d2;
    for (long z = std::max<long>(0, k[2] - 1); z <= std::min<long>(dims_[2] - 1, k[2] + 1); ++z)
      for (long y = std::max<long>(0, k[1] - 1); y <= std::min<long>(dims_[1] - 1, k[1] + 1); ++y) {
        const long row = (z * dims_[1] + y) * dims_[0];
        for (long p = start_[row + x0]; p < start_[row + x1 + 1]; ++p) {
          const float* t = &pts_[3 * p];
          const float dx = q[0] - t[0], dy = q[1] - t[1], dz = q[2] - t[2];
          best = std::min(best, dx * dx + dy * dy + dz * dz);
        }
      }
    return best < d2 ? best : -1.0f;
  }

 private:
  long dims_[3] = {1, 1, 1};
  float lo_[3] = {0, 0, 0};
  float inv_ = 1;
  std::vector<long> start_;
  std::vector<float> pts_;
};

// Open3D's score of T over the source cloud: points with a target point within d, and the sum
// of their squared distances (float transform, as score()).
void score_fitness(PointsCRef source, const TargetGrid& grid, const Eigen::Matrix4d& T, float d2, int* count,
                   double* sse) {
  const Eigen::Matrix4f Tf = T.cast<float>();
  int cnt = 0;
  double acc = 0;
  for (Eigen::Index i = 0; i < source.rows(); ++i) {
    const float q[3] = {Tf(0, 0) * source(i, 0) + Tf(0, 1) * source(i, 1) + Tf(0, 2) * source(i, 2) + Tf(0, 3),
                        Tf(1, 0) * source(i, 0) + Tf(1, 1) * source(i, 1) + Tf(1, 2) * source(i, 2) + Tf(1, 3),
                        Tf(2, 0) * source(i, 0) + Tf(2, 1) * source(i, 1) + Tf(2, 2) * source(i, 2) + Tf(2, 3)};
    const float e = grid.nearest(q, d2);
    if (e >= 0) {
      ++cnt;
      acc += e;
    }
  }
  *count = cnt;
  *sse = acc;
}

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

// Open3D's IsBetterRANSACThan: higher fitness, ties by lower inlier RMSE.
bool better_fit(int fit_a, double sse_a, int fit_b, double sse_b) {
  if (fit_a != fit_b) return fit_a > fit_b;
  return fit_a > 0 && sse_a / fit_a < sse_b / fit_b;
}

RansacResult ransac_impl(PointsCRef src, PointsCRef tgt, const RansacClouds* clouds, const RansacOptions& opts);

}  // namespace

const char* ransac_status_name(RansacStatus s) {
  switch (s) {
    case RansacStatus::kOk: return "ok";
    case RansacStatus::kTooFewCorrespondences: return "too_few_correspondences";
    case RansacStatus::kNoValidHypothesis: return "no_valid_hypothesis";
    case RansacStatus::kNoSupport:
      return "no_support";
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
  COTREG_CHECK(opts.score == RansacScore::kCorrespondenceInliers,
               "ransac_register: RansacScore::kOpen3dFitness needs the clouds (the RansacClouds overload)");
  return ransac_impl(src, tgt, nullptr, opts);
}

RansacResult ransac_register(PointsCRef src, PointsCRef tgt, const RansacClouds& clouds, const RansacOptions& opts) {
  COTREG_CHECK(clouds.source.allFinite() && clouds.target.allFinite(), "ransac_register: NaN/Inf in the clouds");
  return ransac_impl(src, tgt, &clouds, opts);
}

namespace {

RansacResult ransac_impl(PointsCRef src, PointsCRef tgt, const RansacClouds* clouds, const RansacOptions& opts) {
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
  const bool by_fit = opts.score == RansacScore::kOpen3dFitness;
  std::unique_ptr<TargetGrid> grid;
  if (by_fit && clouds->source.rows() > 0 && clouds->target.rows() > 0) grid = std::make_unique<TargetGrid>(clouds->target, d);
  const double n_source = by_fit ? std::max<double>(1.0, static_cast<double>(clouds->source.rows())) : 0.0;

  // Evaluates iteration `it` (pure function of (seed, it) and the inputs).
  auto evaluate = [&](int64_t it, Hypothesis* h) {
    h->valid = false;
    h->fit = 0;
    h->fit_sse = 0;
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
    if (grid) score_fitness(clouds->source, *grid, k.T, d2, &h->fit, &h->fit_sse);
    h->valid = true;
  };

  int best_inl = -1, best_fit = -1;
  double best_sse = std::numeric_limits<double>::infinity(), best_fit_sse = std::numeric_limits<double>::infinity();
  int64_t est_k = opts.max_iterations;
  // Blocks start at block_size iterations and double (up to 16 x): few parallel regions (each
  // ends in a barrier, costly on a loaded machine) and little wasted work after an early exit.
  const int64_t max_block = std::min<int64_t>(static_cast<int64_t>(opts.block_size) * 16, opts.max_iterations);
  std::vector<Hypothesis> block;  // grows with the blocks (no 16 x block_size allocation up front)
  // Scoring by fitness costs a pass over the source cloud per valid hypothesis: start with small
  // blocks, so an early exit (easy pairs) wastes little.
  int64_t block_len = std::min<int64_t>(by_fit ? std::min(opts.block_size, 64) : opts.block_size, max_block);
  int64_t it0 = 0;
  while (it0 < est_k) {
    const int64_t it1 = std::min<int64_t>(it0 + block_len, est_k);
    block_len = std::min<int64_t>(block_len * 2, max_block);
    if (block.size() < static_cast<std::size_t>(it1 - it0)) block.resize(static_cast<std::size_t>(it1 - it0));
#pragma omp parallel for schedule(dynamic, 64)
    for (int64_t it = it0; it < it1; ++it) evaluate(it, &block[it - it0]);
    // Accept in index order, exactly as the sequential loop would.
    int64_t it = it0;
    for (; it < it1 && it < est_k; ++it) {
      const Hypothesis& h = block[it - it0];
      if (!h.valid) continue;
      ++res.valid_hypotheses;
      if (by_fit ? !better_fit(h.fit, h.fit_sse, best_fit, best_fit_sse) : !better(h.inliers, h.sse, best_inl, best_sse))
        continue;
      best_inl = h.inliers;
      best_sse = h.sse;
      best_fit = h.fit;
      best_fit_sse = h.fit_sse;
      res.T_hypothesis = h.T;
      res.best_iteration = static_cast<int>(it);
      // The early exit uses the best hypothesis's correspondence inlier ratio in both modes (the
      // chance that a drawn correspondence is an inlier, what the formula assumes); Open3D puts
      // its fitness there, which stops after a few hundred iterations (docs/decisions.md).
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
      int inl = 0, fit = 0;
      double e = 0, fe = 0;
      score(soa, k.T, d2, &inl, &e);
      if (grid) score_fitness(clouds->source, *grid, k.T, d2, &fit, &fe);
      if (by_fit ? fit >= best_fit : inl >= best_inl) {
        res.T = k.T;
        res.inliers = inl;
        sse = e;
        best_fit = fit;
        best_fit_sse = fe;
        res.refit_applied = true;
      }
    }
  }
  res.inlier_ratio = static_cast<double>(res.inliers) / static_cast<double>(K);
  res.inlier_rmse = res.inliers > 0 ? std::sqrt(sse / res.inliers) : 0.0;
  if (by_fit) {
    res.fitness = static_cast<double>(std::max(best_fit, 0)) / n_source;
    res.fitness_rmse = best_fit > 0 ? std::sqrt(best_fit_sse / best_fit) : 0.0;
  }
  // A pose no correspondence supports beyond its own sample (Kabsch fits any ransac_n matches
  // that pass the checkers) is no estimate: kNoSupport, T kept for inspection. Open3D returns it
  // as a result (docs/decisions.md, "RANSAC: no pose without support").
  if (res.inliers <= opts.ransac_n) res.status = RansacStatus::kNoSupport;
  return res;
}

}  // namespace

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
