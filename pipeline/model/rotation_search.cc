#include "pipeline/model/rotation_search.h"

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <deque>

#include "autograd/tape.h"
#include "common/check.h"
#include "common/memory.h"
#include "common/parallel.h"
#include "pipeline/geometry/normals.h"

#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

namespace cotreg {

const char* rotation_group_name(RotationGroup g) {
  switch (g) {
    case RotationGroup::kNone: return "none";
    case RotationGroup::kTetrahedral: return "t12";
    case RotationGroup::kOctahedral: return "o24";
    case RotationGroup::kIcosahedral: return "i60";
    case RotationGroup::kPlane: return "plane";
  }
  return "?";
}

RotationGroup rotation_group_parse(const std::string& name) {
  for (RotationGroup g : {RotationGroup::kNone, RotationGroup::kTetrahedral, RotationGroup::kOctahedral,
                          RotationGroup::kIcosahedral, RotationGroup::kPlane})
    if (name == rotation_group_name(g)) return g;
  throw Error("unknown rotation search '" + name + "' (none, t12, o24, i60, plane)");
}

namespace {
Eigen::Matrix3d axis_angle(double deg, Eigen::Vector3d axis) {
  return Eigen::AngleAxisd(deg * M_PI / 180.0, axis.normalized()).toRotationMatrix();
}

// Breadth-first closure of {I} under right multiplication by the generators.
std::vector<Eigen::Matrix3d> closure(const std::vector<Eigen::Matrix3d>& generators, size_t order) {
  std::vector<Eigen::Matrix3d> out = {Eigen::Matrix3d::Identity()};
  std::deque<size_t> queue = {0};
  while (!queue.empty()) {
    const Eigen::Matrix3d g = out[queue.front()];
    queue.pop_front();
    for (const auto& s : generators) {
      const Eigen::Matrix3d h = g * s;
      bool seen = false;
      for (const auto& e : out) seen = seen || (e - h).cwiseAbs().maxCoeff() < 1e-9;
      if (seen) continue;
      out.push_back(h);
      queue.push_back(out.size() - 1);
      COTREG_CHECK(out.size() <= order, "rotation group: closure exceeded order " << order);
    }
  }
  COTREG_CHECK(out.size() == order, "rotation group: closure has " << out.size() << " elements, expected " << order);
  return out;
}

double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

void check_spin(double spin_deg) {
  // At least 1 degree: 360 spins per axis (2161 passes of the network) is already a search no one
  // waits for, and 1e-9 made a spin count that overflowed int (no spins: the search quietly off).
  COTREG_CHECK(
      spin_deg >= 1 && spin_deg <= 360 &&
          std::abs(360.0 / spin_deg - std::round(360.0 / spin_deg)) < 1e-9,
      "rotation search: spin_deg must divide 360 and be at least 1 degree, got " << spin_deg);
}

// R (p - c) + c for every row p of `points` (R^T undoes it).
PointsF turn(const PointsF& points, const Eigen::Matrix3d& R, const Eigen::RowVector3d& c) {
  return (((points.cast<double>().rowwise() - c) * R.transpose()).rowwise() + c).cast<float>();
}
}  // namespace

std::vector<Eigen::Matrix3d> rotation_group(RotationGroup g) {
  const Eigen::Vector3d diag(1, 1, 1);
  switch (g) {
    case RotationGroup::kNone: return {Eigen::Matrix3d::Identity()};
    case RotationGroup::kTetrahedral: return closure({axis_angle(180, {0, 0, 1}), axis_angle(120, diag)}, 12);
    case RotationGroup::kOctahedral: return closure({axis_angle(90, {0, 0, 1}), axis_angle(120, diag)}, 24);
    case RotationGroup::kIcosahedral: {
      // A 5-fold axis through the icosahedron's vertex (0, 1, phi) and a 3-fold axis through
      // the centre of its face {(0, 1, phi), (1, phi, 0), (phi, 0, 1)}.
      const double phi = 0.5 * (1.0 + std::sqrt(5.0));
      return closure({axis_angle(72, {0, 1, phi}), axis_angle(120, diag)}, 60);
    }
    case RotationGroup::kPlane: break;
  }
  throw Error("rotation_group: 'plane' is data-driven, use rotation_hypotheses");
}

namespace {
// The candidate direction (from `cands`) shared by the most normals among `pool` (|n . d| > c),
// refined as the mean of its sign-aligned inliers. Returns false when the pool is empty.
bool dominant_direction(const std::vector<Eigen::Vector3d>& normals, const std::vector<int>& pool,
                        const std::vector<int>& cands, double c, Eigen::Vector3d* dir, int* count) {
  if (pool.empty() || cands.empty()) return false;
  int best = -1, best_count = -1;
  for (int k : cands) {
    int n = 0;
    for (int i : pool) n += std::abs(normals[i].dot(normals[k])) > c;
    if (n > best_count) {
      best_count = n;
      best = k;
    }
  }
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int i : pool) {
    const double d = normals[i].dot(normals[best]);
    if (std::abs(d) > c) sum += d > 0 ? normals[i] : Eigen::Vector3d(-normals[i]);
  }
  *dir = sum.normalized();
  *count = best_count;
  return true;
}

std::vector<int> strided(const std::vector<int>& pool, size_t cap) {
  const size_t stride = std::max<size_t>(1, (pool.size() + cap - 1) / cap);
  std::vector<int> out;
  for (size_t k = 0; k < pool.size(); k += stride) out.push_back(pool[k]);
  return out;
}

// Any unit vector perpendicular to d (deterministic).
Eigen::Vector3d perpendicular(const Eigen::Vector3d& d) {
  Eigen::Index least;
  d.cwiseAbs().minCoeff(&least);
  return d.cross(Eigen::Vector3d::Unit(least)).normalized();
}

// The rotation that takes unit a onto unit b by the shortest arc (a half turn about a
// perpendicular when they are opposite).
Eigen::Matrix3d align(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d v = a.cross(b);
  const double c = a.dot(b);
  if (v.norm() < 1e-12) return c > 0 ? Eigen::Matrix3d::Identity() : Eigen::Matrix3d(Eigen::AngleAxisd(M_PI, perpendicular(a)));
  return Eigen::AngleAxisd(std::atan2(v.norm(), c), v.normalized()).toRotationMatrix();
}
}  // namespace

PlaneFrame plane_frame(PointsCRef points, double normal_radius, double tol_deg) {
  COTREG_CHECK(points.rows() >= 3, "plane_frame: need at least 3 points, got " << points.rows());
  COTREG_CHECK(normal_radius > 0 && tol_deg > 0 && tol_deg < 45, "plane_frame: bad radius or tolerance");
  NormalOptions no;
  no.radius = normal_radius;
  no.orientation = NormalOrientation::kNone;
  const PointsF nf = normals_estimate(points, no).normals;
  std::vector<Eigen::Vector3d> normals(static_cast<size_t>(nf.rows()));
  std::vector<int> all(normals.size());
  for (Eigen::Index i = 0; i < nf.rows(); ++i) {
    normals[static_cast<size_t>(i)] = nf.row(i).cast<double>().transpose().normalized();
    all[static_cast<size_t>(i)] = static_cast<int>(i);
  }
  const double c = std::cos(tol_deg * M_PI / 180.0), s = std::sin(tol_deg * M_PI / 180.0);
  constexpr size_t kCandidates = 2000;
  PlaneFrame f;
  Eigen::Vector3d d1, d2;
  int n1 = 0, n2 = 0;
  dominant_direction(normals, all, strided(all, kCandidates), c, &d1, &n1);
  std::vector<int> perp;
  for (int i : all)
    if (std::abs(normals[static_cast<size_t>(i)].dot(d1)) < s) perp.push_back(i);
  if (dominant_direction(normals, perp, strided(perp, kCandidates), c, &d2, &n2) &&
      (d2 - d2.dot(d1) * d1).norm() > 1e-6) {
    d2 = (d2 - d2.dot(d1) * d1).normalized();
  } else {
    d2 = perpendicular(d1);
    n2 = 0;
  }
  f.axes.col(0) = d1;
  f.axes.col(1) = d2;
  f.axes.col(2) = d1.cross(d2);
  f.fraction1 = double(n1) / double(normals.size());
  f.fraction2 = double(n2) / double(normals.size());
  return f;
}

std::vector<Eigen::Matrix3d> rotation_hypotheses(RotationGroup g, PointsCRef source, PointsCRef target,
                                                 double normal_radius, double spin_deg) {
  if (g != RotationGroup::kPlane) return rotation_group(g);
  check_spin(spin_deg);
  // No plane frame below 3 points: the identity alone, so the search is the plain path and
  // reports what it reports on such a cloud (an empty cloud's error, a degenerate one's status).
  if (source.rows() < 3 || target.rows() < 3) return {Eigen::Matrix3d::Identity()};
  const Eigen::Vector3d ds = plane_frame(source, normal_radius).axes.col(0);
  const Eigen::Matrix3d Mt = plane_frame(target, normal_radius).axes;
  const int spins = static_cast<int>(std::lround(360.0 / spin_deg));
  std::vector<Eigen::Matrix3d> out = {Eigen::Matrix3d::Identity()};
  for (int axis = 0; axis < 3; ++axis)
    for (double sign : {1.0, -1.0}) {
      const Eigen::Vector3d a = sign * Mt.col(axis);
      const Eigen::Matrix3d A0 = align(ds, a);
      for (int k = 0; k < spins; ++k) out.push_back(Eigen::AngleAxisd(k * spin_deg * M_PI / 180.0, a) * A0);
    }
  return out;
}

void RotationSearchOptions::validate() const {
  COTREG_CHECK(selection_samples >= 0, "rotation search: selection_samples must be >= 0, got " << selection_samples);
  check_spin(spin_deg);
  ransac.validate();
}

RotationSearchResult cotreg_match_rotation_search(const CotregModel& model, const PointsF& source,
                                                  const PointsF& target,
                                                  const std::vector<CotregMatchOptions>& matchers,
                                                  const RotationSearchOptions& opts, const std::string& what) {
  opts.validate();
  for (const auto& m : matchers) m.validate();
  // Normals for the plane frames at 4 model voxels (20 cm for cpu-small: a neighbourhood that
  // sees planes, not clutter).
  const std::vector<Eigen::Matrix3d> rotations = rotation_hypotheses(
      opts.group, source, target, 4.0 * model.config.backbone.pyramid.first_voxel, opts.spin_deg);
  const bool search = rotations.size() > 1;
  RotationSearchResult out;
  out.per_matcher.resize(matchers.size());
  for (auto& pm : out.per_matcher) {
    pm.inliers.assign(search ? rotations.size() : 0, -1);
    pm.poses.assign(search ? rotations.size() : 0, Eigen::Matrix4d::Identity());
  }

  // The target is the same in every pass: its subsampling and neighbour searches once.
  const PyramidCloud tgt_part = kpconv_pyramid_cloud(target, model.config.backbone.pyramid);
  const Eigen::RowVector3d centroid =
      source.rows() > 0 ? Eigen::RowVector3d(source.cast<double>().colwise().mean()) : Eigen::RowVector3d::Zero();

  // One hypothesis: the network on the turned source, each matcher, each selection RANSAC.
  // Every stage gives the same bits for any thread count, so the hypotheses run one per thread
  // (a forward and a fine level scale ~1.4x on 2 threads, whole hypotheses ~2x) and the result
  // is the serial search's, bit for bit: the winner is the most inliers, ties to the earlier
  // hypothesis, whatever order the hypotheses finish in. Only each matcher's best so far is kept.
  struct Outcome {
    int k = -1;  // hypothesis (-1: none yet)
    int score = 0;
    CotregMatches matches;
    PointsF src_nodes, tgt_nodes;
  };
  const size_t H = rotations.size();
  std::vector<Outcome> best(matchers.size());
  std::vector<double> forward_s(H, 0), match_s(H * matchers.size(), 0), select_s(H * matchers.size(), 0);
  const auto beats = [](const Outcome& a, const Outcome& b) {
    return b.k < 0 || a.score > b.score || (a.score == b.score && a.k < b.k);
  };
  double budget = memory_available_bytes();  // per forward (cotreg_forward)
  const auto run = [&](size_t k) {
    const Eigen::Matrix3d& R = rotations[k];
    const bool identity = k == 0;  // the plain path, bit for bit
    PointsF turned;
    if (!identity) turned = turn(source, R, centroid);
    const double t0 = now_s();
    ag::Tape tape;
    ag::NoGradGuard no_grad(tape);
    const CotregForward f = cotreg_forward(tape, model, identity ? source : turned, target, what, &tgt_part, budget);
    forward_s[k] = now_s() - t0;
    for (size_t mi = 0; mi < matchers.size(); ++mi) {
      const double t1 = now_s();
      Outcome o;
      o.k = static_cast<int>(k);
      o.matches = cotreg_match(model, f, matchers[mi]);
      match_s[k * matchers.size() + mi] = now_s() - t1;
      CotregMatches& m = o.matches;
      // Back to the input frame: the same stage-0 points by index, nodes turned back.
      if (!identity)
        for (Eigen::Index r = 0; r < m.src.rows(); ++r) m.src.row(r) = source.row(m.src_index[r]);
      if (search) {
        const double t2 = now_s();
        const Eigen::Index n = opts.selection_samples > 0
                                   ? std::min<Eigen::Index>(m.src.rows(), opts.selection_samples)
                                   : m.src.rows();
        if (m.coarse_status == ot::CoupledStatus::Ok && n >= opts.ransac.ransac_n) {
          const RansacResult r = ransac_register(m.src.topRows(n), m.tgt.topRows(n), opts.ransac);
          o.score = r.status == RansacStatus::kOk ? r.inliers : 0;
          if (r.status == RansacStatus::kOk) out.per_matcher[mi].poses[k] = r.T;
        }
        out.per_matcher[mi].inliers[k] = o.score;
        select_s[k * matchers.size() + mi] = now_s() - t2;
      }
#pragma omp critical(cotreg_rotation_search_best)
      if (beats(o, best[mi])) {
        o.src_nodes = identity ? f.src_nodes : turn(f.src_nodes, R.transpose(), centroid);
        o.tgt_nodes = f.tgt_nodes;
        best[mi] = std::move(o);
      }
    }
  };
  const double wall0 = now_s();
  bool parallel = false;
#ifdef COTREG_HAVE_OPENMP
  parallel = search && omp_get_max_threads() > 1 && !omp_in_parallel();
  if (parallel) budget /= omp_get_max_threads();  // that many forwards at once
#endif
  // The first hypothesis's error is rethrown, as the serial loop would stop at it.
  parallel_for_dynamic(static_cast<long>(H), parallel, [&](long k) { run(static_cast<size_t>(k)); });
  const double wall = now_s() - wall0;

  // The phase times are summed over hypotheses; with hypotheses in parallel that sum exceeds
  // the wall time, so each phase gets its share of the wall time (serially the two agree).
  double busy = 0;
  for (double t : forward_s) busy += t;
  for (size_t i = 0; i < match_s.size(); ++i) busy += match_s[i] + select_s[i];
  const double scale = busy > wall && busy > 0 ? wall / busy : 1.0;
  for (double t : forward_s) out.forward_s += scale * t;
  for (size_t mi = 0; mi < matchers.size(); ++mi) {
    SearchedMatches& sm = out.per_matcher[mi];
    for (size_t k = 0; k < H; ++k) {
      sm.match_s += scale * match_s[k * matchers.size() + mi];
      sm.select_s += scale * select_s[k * matchers.size() + mi];
    }
    sm.hypothesis = best[mi].k;
    sm.rotation = rotations[static_cast<size_t>(best[mi].k)];
    sm.matches = std::move(best[mi].matches);
    sm.src_nodes = std::move(best[mi].src_nodes);
    sm.tgt_nodes = std::move(best[mi].tgt_nodes);
  }
  return out;
}

}  // namespace cotreg
