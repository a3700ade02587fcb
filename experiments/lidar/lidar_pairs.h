// The LiDAR pairs of experiment_lidar (the paper's Table 3 protocol) that are present in
// ../shared/data, their seeded yaw-rotated copies, and how each pair's clouds are loaded.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

// The four pair sets of the experiment's tables.
extern const char* const kLidarSetBench;      // the KITTI 08-10 benchmark (official odometry folder)
extern const char* const kLidarSetOfficial;   // pairs here with official GT
extern const char* const kLidarSetReference;  // pairs here with a reference (ICP) alignment only
extern const char* const kLidarSetYaw;        // the official-GT pairs with a yaw-rotated source

struct LidarPair {
  std::string key;  // unique, stable across runs (resume)
  std::string set;  // one of kLidarSet*
  std::string source, target;
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();  // ground truth, p_target = T p_source (as loaded)
  std::string gt;                                   // where T comes from
  bool drop_origin = false;  // invalid returns stored at (0, 0, 0): dropped when loading
  double yaw_deg = 0;        // the loaded source is the file's turned about z by this much ...
  Eigen::Matrix4d T_orig = Eigen::Matrix4d::Identity();  // ... and T_orig is the file pair's GT
};

// The pairs of `data` (../shared/data) that exist: KITTI 00 (our loader's GT from poses + Tr),
// the Argoverse 2 pair (official set), the HDL-32 and OverlapNet pairs (reference set).
// `checks` gets, per KITTI 00 pair, how our loader's T differs from the folder's pairs.txt
// ({"vs_pairs_txt_rre_deg", "vs_pairs_txt_rte_m"}).
std::vector<LidarPair> lidar_pairs_here(const std::string& data, nlohmann::json* checks);

// A copy of every kLidarSetOfficial pair of `pairs`, its source turned about z by a seeded
// uniform yaw in [-180, 180) deg (stream k of `seed` for the k-th entry of `pairs`), GT updated:
// T = T_orig A^-1 with A the yaw, key "yaw/<key>", set kLidarSetYaw.
std::vector<LidarPair> lidar_yaw_copies(const std::vector<LidarPair>& pairs, uint64_t seed);

// The cloud at `path`; drop_origin leaves out the points at exactly (0, 0, 0).
PointCloud lidar_read(const std::string& path, bool drop_origin);

// Both clouds of `p` as the registration sees them (the yaw applied to the source).
void lidar_pair_load(const LidarPair& p, PointCloud* source, PointCloud* target);

}  // namespace cotreg
