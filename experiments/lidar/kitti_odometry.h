// The official KITTI odometry layout and the KITTI registration pair lists (paper Table 3).
//
//   <root>/sequences/XX/velodyne/NNNNNN.bin   scans (float32 x y z reflectance)
//   <root>/sequences/XX/calib.txt             line "Tr: 12 numbers" = velodyne → camera 0
//   <root>/poses/XX.txt                       12 numbers per line: camera-0 pose of frame k in
//                                             the camera-0 frame of frame 0 (3x4, row-major)
//
// The relative Velodyne transform mapping scan `source` into the frame of scan `target` is
//   T = inv(Tr) * inv(P_target) * P_source * Tr                       (p_target = T p_source)
// Pair lists (../shared/data/kitti/geotransformer_pairs/*.txt):
//   "seq frame0 frame1 [T(16)]": frame0 is the target, frame1 the source, T (ICP-refined, as in
//   the paper's protocol) maps frame1 into frame0. Without T, the pair's T comes from the poses.
#pragma once

#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/io/pairs.h"

namespace cotreg {

// Each line: 12 numbers (3x4 row-major) → 4x4. Throws "<name>:<line>: ..." on bad input.
std::vector<Eigen::Matrix4d> kitti_poses_parse(std::string_view text, const std::string& name);
std::vector<Eigen::Matrix4d> kitti_poses_read(const std::string& path);

// The "Tr:" (or "Tr_velo_to_cam:") line of a KITTI calib.txt → 4x4.
Eigen::Matrix4d kitti_calib_parse_tr(std::string_view text, const std::string& name);
Eigen::Matrix4d kitti_calib_read_tr(const std::string& path);
// ../shared/data/kitti/calib_Tr_velo_to_cam.txt: lines "00-02: 12 numbers", "03: ...",
// "04-10: ..."; returns the Tr of the group holding `seq`.
Eigen::Matrix4d kitti_calib_groups_tr(std::string_view text, const std::string& name, int seq);

// inv(Tr) inv(P_target) P_source Tr.
Eigen::Matrix4d kitti_velo_relative(const Eigen::Matrix4d& P_target, const Eigen::Matrix4d& P_source,
                                    const Eigen::Matrix4d& Tr);

struct KittiPair {
  int seq = 0;
  int target_frame = 0;  // frame0
  int source_frame = 0;  // frame1
  bool has_T = false;
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();  // source → target (velodyne frames)
};
std::vector<KittiPair> kitti_pairs_parse(std::string_view text, const std::string& name);
std::vector<KittiPair> kitti_pairs_read(const std::string& path);

std::string kitti_velodyne_path(const std::string& root, int seq, int frame);  // root/sequences/%02d/velodyne/%06d.bin

struct KittiResolved {
  PairEntry entry;          // source/target .bin paths, T (the list's, else the poses')
  bool has_pose_T = false;  // poses + calib were found
  Eigen::Matrix4d pose_T = Eigen::Matrix4d::Identity();  // the poses' T (a check on the list's)
};
// Resolves pairs against an odometry folder. Scans must exist (error naming the first missing
// file). Poses: root/poses/XX.txt; calib: root/sequences/XX/calib.txt, else `calib_groups_file`
// (the shared calib_Tr_velo_to_cam.txt; "" = none). A pair without T needs poses and calib.
std::vector<KittiResolved> kitti_resolve(const std::string& root, const std::vector<KittiPair>& pairs,
                                         const std::string& calib_groups_file);

// True if root/sequences/ exists (an odometry folder is present).
bool kitti_has_odometry(const std::string& root);

}  // namespace cotreg
