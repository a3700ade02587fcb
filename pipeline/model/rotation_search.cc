#include "pipeline/model/rotation_search.h"

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <deque>

#include "autograd/tape.h"
#include "common/check.h"

namespace cotreg {

const char* rotation_group_name(RotationGroup g) {
  switch (g) {
    case RotationGroup::kNone: return "none";
    case RotationGroup::kTetrahedral: return "t12";
    case RotationGroup::kOctahedral: return "o24";
    case RotationGroup::kIcosahedral: return "i60";
  }
  return "?";
}

RotationGroup rotation_group_parse(const std::string& name) {
  for (RotationGroup g : {RotationGroup::kNone, RotationGroup::kTetrahedral, RotationGroup::kOctahedral,
                          RotationGroup::kIcosahedral})
    if (name == rotation_group_name(g)) return g;
  throw Error("unknown rotation group '" + name + "' (none, t12, o24, i60)");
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
  }
  return {};
}

void RotationSearchOptions::validate() const {
  COTREG_CHECK(selection_samples >= 0, "rotation search: selection_samples must be >= 0, got " << selection_samples);
  ransac.validate();
}

RotationSearchResult cotreg_match_rotation_search(const CotregModel& model, const PointsF& source,
                                                  const PointsF& target,
                                                  const std::vector<CotregMatchOptions>& matchers,
                                                  const RotationSearchOptions& opts, const std::string& what) {
  opts.validate();
  for (const auto& m : matchers) m.validate();
  const std::vector<Eigen::Matrix3d> rotations = rotation_group(opts.group);
  const bool search = rotations.size() > 1;
  RotationSearchResult out;
  out.per_matcher.resize(matchers.size());
  for (auto& pm : out.per_matcher) pm.inliers.assign(search ? rotations.size() : 0, -1);

  const Eigen::RowVector3d centroid =
      source.rows() > 0 ? Eigen::RowVector3d(source.cast<double>().colwise().mean()) : Eigen::RowVector3d::Zero();
  for (size_t k = 0; k < rotations.size(); ++k) {
    const Eigen::Matrix3d& R = rotations[k];
    const bool identity = k == 0;  // the plain path, bit for bit
    // turned: R (p - c) + c for every source point p.
    PointsF turned;
    if (!identity)
      turned = (((source.cast<double>().rowwise() - centroid) * R.transpose()).rowwise() + centroid).cast<float>();
    const double t0 = now_s();
    ag::Tape tape;
    ag::NoGradGuard no_grad(tape);
    const CotregForward f = cotreg_forward(tape, model, identity ? source : turned, target, what);
    out.forward_s += now_s() - t0;

    for (size_t mi = 0; mi < matchers.size(); ++mi) {
      SearchedMatches& best = out.per_matcher[mi];
      const double t1 = now_s();
      CotregMatches m = cotreg_match(model, f, matchers[mi]);
      best.match_s += now_s() - t1;
      // Back to the input frame: the same stage-0 points by index, nodes turned back.
      if (!identity)
        for (Eigen::Index r = 0; r < m.src.rows(); ++r) m.src.row(r) = source.row(m.src_index[r]);
      int score = 0;
      if (search) {
        const double t2 = now_s();
        const Eigen::Index n = opts.selection_samples > 0
                                   ? std::min<Eigen::Index>(m.src.rows(), opts.selection_samples)
                                   : m.src.rows();
        if (m.coarse_status == ot::CoupledStatus::Ok && n >= opts.ransac.ransac_n) {
          const RansacResult r = ransac_register(m.src.topRows(n), m.tgt.topRows(n), opts.ransac);
          score = r.status == RansacStatus::kOk ? r.inliers : 0;
        }
        best.inliers[k] = score;
        best.select_s += now_s() - t2;
      }
      const bool better = k == 0 || score > best.inliers[best.hypothesis];  // ties: the earlier
      if (!better) continue;
      best.hypothesis = static_cast<int>(k);
      best.rotation = R;
      best.src_nodes = identity ? f.src_nodes
                                : PointsF((((f.src_nodes.cast<double>().rowwise() - centroid) * R).rowwise() + centroid)
                                              .cast<float>());
      best.tgt_nodes = f.tgt_nodes;
      best.matches = std::move(m);
    }
  }
  return out;
}

}  // namespace cotreg
