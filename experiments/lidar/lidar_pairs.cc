#include "experiments/lidar/lidar_pairs.h"

#include <cmath>
#include <cstdio>

#include "common/rng.h"
#include "experiments/lidar/kitti_odometry.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/pairs.h"
#include "pipeline/io/transform_text.h"
#include "pipeline/metrics/metrics.h"

namespace cotreg {

const char* const kLidarSetBench = "KITTI 08-10 benchmark";
const char* const kLidarSetOfficial = "real pairs here, official GT";
const char* const kLidarSetReference = "real pairs here, reference GT";
const char* const kLidarSetYaw = "real pairs here, official GT, yaw-rotated";

namespace {

std::string frame_name(int f) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%06d", f);
  return buf;
}

}  // namespace

std::vector<LidarPair> lidar_pairs_here(const std::string& data, nlohmann::json* checks) {
  std::vector<LidarPair> out;
  const std::string k00 = data + "/kitti_seq00_scancontext";
  const std::string poses00 = data + "/kitti/poses/00.txt", calib = data + "/kitti/calib_Tr_velo_to_cam.txt";
  if (io_is_file(k00 + "/pairs.txt") && io_is_file(poses00) && io_is_file(calib)) {
    const auto P = kitti_poses_read(poses00);
    const Eigen::Matrix4d Tr = kitti_calib_groups_tr(io_read_file(calib), calib, 0);
    for (const PairEntry& e : pairs_convert_dataset(k00)) {
      const int src = std::stoi(e.source.substr(e.source.find_last_of('/') + 1));
      const int tgt = std::stoi(e.target.substr(e.target.find_last_of('/') + 1));
      LidarPair p;
      p.key = "kitti00/" + frame_name(src) + "->" + frame_name(tgt);
      p.set = kLidarSetOfficial;
      p.source = e.source, p.target = e.target;
      p.T = kitti_velo_relative(P.at(tgt), P.at(src), Tr);
      p.gt = "official KITTI poses 00 + Tr (our loader)";
      (*checks)[p.key] = {{"vs_pairs_txt_rre_deg", metrics_rre_deg(p.T, e.T)}, {"vs_pairs_txt_rte_m", metrics_rte(p.T, e.T)}};
      out.push_back(p);
    }
  }
  const std::string av2 = data + "/lidar_av2_pair";
  if (io_is_file(av2 + "/pairs.txt"))
    for (const PairEntry& e : pairs_convert_dataset(av2))
      out.push_back({"av2/" + e.source.substr(e.source.find_last_of('/') + 1), kLidarSetOfficial, e.source, e.target, e.T,
                     "Argoverse 2 city_SE3_egovehicle poses", false});
  const std::string hdl = data + "/lidar_hdl32_smallgicp";
  if (io_is_file(hdl + "/T_target_source.txt"))
    out.push_back({"hdl32/source->target", kLidarSetReference, hdl + "/source.ply", hdl + "/target.ply",
                   transform_text_read(hdl + "/T_target_source.txt"), "small_gicp reference alignment", true});
  const std::string onet = data + "/kitti/overlapnet_scans";
  if (io_is_file(onet + "/T_icp_000001_to_000000.txt"))
    out.push_back({"overlapnet/000001->000000", kLidarSetReference, onet + "/000001.bin", onet + "/000000.bin",
                   transform_text_read(onet + "/T_icp_000001_to_000000.txt"), "ICP estimate (no official GT)", false});
  return out;
}

std::vector<LidarPair> lidar_yaw_copies(const std::vector<LidarPair>& pairs, uint64_t seed) {
  std::vector<LidarPair> out;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (pairs[k].set != std::string(kLidarSetOfficial)) continue;
    LidarPair p = pairs[k];
    Rng rng(rng_stream_seed(seed, k));
    p.yaw_deg = rng.uniform(-180.0, 180.0);
    Eigen::Matrix4d A = Eigen::Matrix4d::Identity();
    const double a = p.yaw_deg * M_PI / 180;
    A(0, 0) = std::cos(a), A(0, 1) = -std::sin(a), A(1, 0) = std::sin(a), A(1, 1) = std::cos(a);
    p.T_orig = p.T;
    p.T = p.T * transform_inverse(A);
    p.key = "yaw/" + p.key;
    p.set = kLidarSetYaw;
    out.push_back(p);
  }
  return out;
}

PointCloud lidar_read(const std::string& path, bool drop_origin) {
  PointCloud c = cloud_read(path);
  if (!drop_origin) return c;
  decltype(c.points) nonzero(c.points.rows(), 3);
  Eigen::Index n = 0;
  for (Eigen::Index i = 0; i < c.points.rows(); ++i)
    if (c.points.row(i).squaredNorm() > 0) nonzero.row(n++) = c.points.row(i);
  PointCloud kept;
  kept.points = nonzero.topRows(n);  // a copy: conservativeResize tripped GCC 12's -Wuse-after-free in Eigen
  return kept;
}

void lidar_pair_load(const LidarPair& p, PointCloud* source, PointCloud* target) {
  *source = lidar_read(p.source, p.drop_origin);
  *target = lidar_read(p.target, p.drop_origin);
  // T = T_orig A^-1, so T^-1 T_orig = A: the file's source turned by the yaw.
  if (p.yaw_deg != 0) source->points = transform_points(transform_inverse(p.T) * p.T_orig, source->points);
}

}  // namespace cotreg
