#include "pipeline/model/register_learned.h"

#include <chrono>

#include "common/check.h"
#include "pipeline/geometry/subsample.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/registration/kabsch.h"
#include "pipeline/registration/matching.h"
#include "pipeline/registration/ransac.h"

namespace cotreg {

void LearnedRegisterOptions::validate() const {
  COTREG_CHECK(num_samples >= 0, "learned register: num_samples must be >= 0, got " << num_samples);
  ransac.validate();
  lgr.validate();
  match.validate();
  rotation_search.validate();
  if (refine_icp) refine.validate();
}

namespace {
double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }
}  // namespace

PointCloud register_learned_voxelise(const CotregModel& model, const PointCloud& cloud) {
  VoxelOptions vo;
  vo.voxel_size = model.config.backbone.pyramid.first_voxel;
  vo.mode = VoxelMode::kBarycentre;
  PointCloud out = voxel_subsample(cloud, vo).cloud;
  out.normals.resize(0, 3);
  return out;
}

bool register_learned_too_few_points(const PointCloud& source_down, const PointCloud& target_down) {
  return source_down.size() < 3 || target_down.size() < 3;
}

void register_estimate(PointsCRef src, PointsCRef tgt, const Eigen::VectorXd& weights,
                       const std::vector<int32_t>& groups, Estimator estimator, const EstimateOptions& opts,
                       RegisterResult* res) {
  if (estimator == Estimator::kLgr) {
    if (groups.empty()) {
      res->ok = false;
      res->status = "lgr: no patch groups";
      return;
    }
    res->lgr = lgr_register(src, tgt, weights, groups, opts.lgr);
    res->ok = res->lgr.status != LgrStatus::kFailed;
    res->status = res->lgr.status == LgrStatus::kOk ? "ok" : std::string("lgr: ") + lgr_status_name(res->lgr.status);
    res->T = res->lgr.T;
  } else if (estimator == Estimator::kRansac) {
    res->ransac = ransac_register(src, tgt, opts.ransac);
    res->ok = res->ransac.status == RansacStatus::kOk;
    res->status = ransac_status_name(res->ransac.status);
    res->T = res->ransac.T;
  } else {
    res->svd = kabsch_solve(src, tgt, weights);
    res->ok = res->svd.status == KabschStatus::kOk;
    res->status = kabsch_status_name(res->svd.status);
    res->T = res->svd.T;
  }
}

RegisterResult register_learned(const CotregModel& model, const PointCloud& source, const PointCloud& target,
                                const LearnedRegisterOptions& opts, double* t_model, int* hypothesis) {
  opts.validate();
  register_check_cloud_sizes(source, target, "register_learned");
  const double t0 = now_s();
  RegisterResult res;
  res.src.down = with_context("the source cloud", [&] { return register_learned_voxelise(model, source); });
  res.tgt.down = with_context("the target cloud", [&] { return register_learned_voxelise(model, target); });
  res.src.t_downsample = res.tgt.t_downsample = 0.5 * (now_s() - t0);
  if (register_learned_too_few_points(res.src.down, res.tgt.down)) {  // e.g. a scan inside one voxel
    res.status = "too_few_points";
    res.t_total = now_s() - t0;
    if (t_model) *t_model = 0;
    if (hypothesis) *hypothesis = -1;
    return res;
  }

  const double t1 = now_s();
  RotationSearchResult search = cotreg_match_rotation_search(model, res.src.down.points, res.tgt.down.points,
                                                              {opts.match}, opts.rotation_search, "register");
  if (hypothesis) *hypothesis = search.per_matcher[0].hypothesis;
  res.src_superpoints = search.per_matcher[0].src_nodes.rows();
  res.tgt_superpoints = search.per_matcher[0].tgt_nodes.rows();
  const CotregMatches m = std::move(search.per_matcher[0].matches);
  // The pyramid's stage 0 is the voxelised input in order, so indices refer to res.*.down.
  const size_t n = opts.num_samples > 0 ? std::min<size_t>(m.score.size(), opts.num_samples) : m.score.size();
  for (size_t k = 0; k < n; ++k) {  // m is sorted by confidence
    res.matches.corr.src.push_back(m.src_index[k]);
    res.matches.corr.tgt.push_back(m.tgt_index[k]);
    res.matches.corr.feature_dist.push_back(1.0f - m.score[k]);
  }
  res.matches.num_nn = res.matches.num_mutual = static_cast<int>(n);
  res.t_match = now_s() - t1;  // the network (forward + coarse/fine OT) is the match time
  if (t_model) *t_model = res.t_match;

  const double t2 = now_s();
  if (m.coarse_status != ot::CoupledStatus::Ok) {
    res.status = std::string("coarse OT: ") + ot::to_string(m.coarse_status);
  } else {
    PointsF cs(static_cast<Eigen::Index>(n), 3), ct(static_cast<Eigen::Index>(n), 3);
    for (size_t k = 0; k < n; ++k) {
      cs.row(k) = m.src.row(k);
      ct.row(k) = m.tgt.row(k);
    }
    Eigen::VectorXd w(static_cast<Eigen::Index>(n));
    for (size_t k = 0; k < n; ++k) w[k] = m.score[k];
    const std::vector<int32_t> groups(m.patch.begin(), m.patch.begin() + static_cast<std::ptrdiff_t>(n));
    register_estimate(cs, ct, w, groups, opts.estimator, {opts.ransac, opts.lgr}, &res);
  }
  res.t_estimate = now_s() - t2;
  if (res.ok && opts.refine_icp)  // register_pair's refinement, on the input clouds at refine.voxel
    register_refine_icp(register_downsample(source, opts.refine), register_downsample(target, opts.refine),
                        opts.refine, &res);
  res.t_total = now_s() - t0;
  return res;
}

LearnedPairEvaluation register_learned_evaluate(const CotregModel& model, const PairEntry& e,
                                                const Dataset& ds,
                                                const LearnedRegisterOptions& opts) {
  // About each cloud's origin (re-centred when far from its file's), scored in those frames.
  const LocalCloud src = cloud_read_local(e.source), tgt = cloud_read_local(e.target);
  LearnedPairEvaluation out;
  out.reg = register_learned(model, src.cloud, tgt.cloud, opts);  // sees no ground truth
  PointsF cs, ct;
  correspondences_points(out.reg.src.down.points, out.reg.tgt.down.points, out.reg.matches.corr,
                         &cs, &ct);
  const auto it = ds.info.find({e.scene, e.target_id, e.source_id});
  out.metrics =
      metrics_evaluate_pair_about(src.origin, tgt.origin, src.cloud.points, out.reg.T, e.T, cs, ct,
                                  it == ds.info.end() ? nullptr : &it->second);
  out.correspondences = static_cast<int>(cs.rows());
  return out;
}

}  // namespace cotreg
