#include "pipeline/registration/register.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

#include "common/check.h"
#include "pipeline/registration/kabsch.h"

namespace cotreg {

const char* estimator_name(Estimator e) {
  switch (e) {
    case Estimator::kRansac: return "ransac";
    case Estimator::kSvd: return "svd";
    case Estimator::kLgr: return "lgr";
  }
  return "?";
}

bool estimator_parse(const std::string& name, Estimator* e) {
  if (name == "ransac") *e = Estimator::kRansac;
  else if (name == "svd") *e = Estimator::kSvd;
  else if (name == "lgr") *e = Estimator::kLgr;
  else return false;
  return true;
}
namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

void RegisterOptions::validate() const {
  COTREG_CHECK(std::isfinite(voxel) && voxel > 0, "RegisterOptions: voxel must be > 0, got " << voxel);
  COTREG_CHECK(normal_radius_factor > 0 && fpfh_radius_factor > 0 && ransac_distance_factor > 0 && icp_distance_factor > 0,
               "RegisterOptions: radius / distance factors must be > 0");
  COTREG_CHECK(normal_max_nn >= 3 && fpfh_max_nn >= 2, "RegisterOptions: max_nn too small");
  match.validate();
}

PointCloud register_downsample(const PointCloud& cloud, const RegisterOptions& opts,
                               double* t_downsample, double* t_normals, int* num_degenerate) {
  opts.validate();
  const double t0 = now_s();
  PointCloud down = voxel_subsample(cloud, {opts.voxel, opts.voxel_mode, opts.voxel_anchor}).cloud;
  const double t1 = now_s();
  NormalOptions no;
  no.radius = opts.normal_radius_factor * opts.voxel;
  no.max_nn = opts.normal_max_nn;
  NormalResult nr = normals_estimate(down.points, no);
  down.normals = std::move(nr.normals);
  if (num_degenerate) *num_degenerate = nr.num_degenerate;
  if (t_downsample) *t_downsample = t1 - t0;
  if (t_normals) *t_normals = now_s() - t1;
  return down;
}

RansacOptions ransac_options_of(const RegisterOptions& opts) {
  RansacOptions o = opts.ransac;
  o.max_correspondence_distance = opts.ransac_distance_factor * opts.voxel;
  o.score = opts.ransac_score;
  return o;
}

IcpOptions icp_options_of(const RegisterOptions& opts) {
  IcpOptions o = opts.icp;
  o.max_correspondence_distance = opts.icp_distance_factor * opts.voxel;
  return o;
}

void register_refine_icp(const PointCloud& src_down, const PointCloud& tgt_down, const RegisterOptions& opts,
                         RegisterResult* res) {
  const double t0 = now_s();
  res->icp = icp_refine(src_down, tgt_down, res->T, icp_options_of(opts));
  if (res->icp.status != IcpStatus::kNoCorrespondences) res->T = res->icp.T;
  res->t_icp = now_s() - t0;
}

PreparedCloud register_prepare(const PointCloud& cloud, const RegisterOptions& opts) {
  PreparedCloud out;
  out.down = register_downsample(cloud, opts, &out.t_downsample, &out.t_normals,
                                 &out.num_degenerate_normals);
  const double t0 = now_s();
  out.features = fpfh_compute(out.down.points, out.down.normals, {opts.fpfh_radius_factor * opts.voxel, opts.fpfh_max_nn}).features;
  out.t_features = now_s() - t0;
  return out;
}

std::string register_degenerate_warning(const PreparedCloud& c, const RegisterOptions& opts,
                                        const char* side) {
  const long n = static_cast<long>(c.down.size()), bad = c.num_degenerate_normals;
  // Seen: 3DMatch fragments at 2.5 cm 0.5 %, LiDAR at 30 cm 5 %, a KITTI scan at 2.5 cm 45 %.
  if (n == 0 || 4 * bad < n) return "";
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "the %s cloud: %ld of %ld points (%.0f %%) have fewer than 3 neighbours within the "
                "normal radius "
                "%.4g (%.4g x voxel %.4g), so their normals and FPFH descriptors are degenerate: "
                "is the voxel right "
                "for the clouds' units and spacing (--voxel)?",
                side, bad, n, 100.0 * bad / n, opts.normal_radius_factor * opts.voxel,
                opts.normal_radius_factor, opts.voxel);
  return buf;
}

void register_check_cloud_sizes(const PointCloud& source, const PointCloud& target, const char* who) {
  for (const auto& [cloud, side] : {std::pair{&source, "source"}, std::pair{&target, "target"}})
    if (cloud->size() < 3)
      throw Error(std::string(who) + ": the " + side + " cloud has " + std::to_string(cloud->size()) + " points (need >= 3)");
}

RegisterResult register_pair(const PointCloud& source, const PointCloud& target, const RegisterOptions& opts) {
  opts.validate();
  const RansacOptions ropts = ransac_options_of(opts);
  ropts.validate();
  icp_options_of(opts).validate();
  if (opts.estimator == Estimator::kLgr)
    throw Error("register_pair: estimator lgr needs correspondences grouped by patch pair (the learned path, --model); "
                "FPFH matches have none: use ransac or svd");
  register_check_cloud_sizes(source, target, "register_pair");

  RegisterResult res;
  const double t_start = now_s();
  res.src = with_context("the source cloud", [&] { return register_prepare(source, opts); });
  res.tgt = with_context("the target cloud", [&] { return register_prepare(target, opts); });
  for (const auto& [c, side] : {std::pair{&res.src, "source"}, std::pair{&res.tgt, "target"}})
    if (std::string w = register_degenerate_warning(*c, opts, side); !w.empty()) {
      if (opts.on_warning) opts.on_warning(w);
      res.warnings.push_back(std::move(w));
    }
  double t0 = now_s();
  res.matches = features_match(res.src.features, res.tgt.features, opts.match);
  res.t_match = now_s() - t0;
  PointsF cs, ct;
  correspondences_points(res.src.down.points, res.tgt.down.points, res.matches.corr, &cs, &ct);
  t0 = now_s();
  if (opts.estimator == Estimator::kRansac) {
    res.ransac = ransac_register(cs, ct, RansacClouds{res.src.down.points, res.tgt.down.points}, ropts);
    res.ok = res.ransac.status == RansacStatus::kOk;
    res.status = ransac_status_name(res.ransac.status);
    res.T = res.ransac.T;
  } else {
    res.svd = kabsch_solve(cs, ct);
    res.ok = res.svd.status == KabschStatus::kOk;
    res.status = kabsch_status_name(res.svd.status);
    res.T = res.svd.T;
  }
  res.t_estimate = now_s() - t0;
  if (res.ok && opts.refine_icp) register_refine_icp(res.src.down, res.tgt.down, opts, &res);
  res.t_total = now_s() - t_start;
  return res;
}

}  // namespace cotreg
