// Cross-source registration (paper Table 4): the 3DCSR benchmark layout and protocol, and the
// proxy we run here (single Kinect frames against fused 3DMatch fragments of the same scene).
//
// 3DCSR layout (Huang et al., "A comprehensive survey on point cloud registration", 2021; read
// from the benchmark's own loader `crosssource_loader.py`, see docs/decisions.md):
//   <root>/kinect_sfm/{easy,hard}/<scene>/{kinect.ply, sfm.ply, T_gt.txt}
//   <root>/kinect_lidar/<scene>/<part>/{kinect.ply, lidar.ply, T_gt.txt}
// Assumed: T_gt (4x4 text) maps the sfm / lidar cloud into the Kinect cloud's frame, metric
// units (the benchmark loader rescales each cloud to the unit ball before its FGR baseline; we
// register the clouds as stored). So source = sfm/lidar, target = kinect.
// Protocol: success iff RRE < 15 deg and RTE < 0.3 (the benchmark's evaluate script; the paper
// prints "RTE < 6m", inconsistent with its own 0.21-0.27 mean RTE column); RR = successes /
// pairs, mean RRE / RTE over the successes.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/geometry/point_cloud.h"
#include "pipeline/io/pairs.h"

namespace cotreg {

struct CsrPair {
  std::string category;  // "kinect_sfm/easy", "kinect_sfm/hard", "kinect_lidar"
  std::string name;      // the pair folder relative to root
  PairEntry entry;       // source = sfm/lidar cloud, target = kinect.ply, T = T_gt
};
// Every pair folder under root, sorted by name within each category. Throws cotreg::Error naming
// the folder when a pair folder lacks a file, or when root holds no pair at all.
std::vector<CsrPair> csr_find_pairs(const std::string& root);

struct CsrThresholds {
  double rre_deg = 15.0;
  double rte = 0.3;
};
bool csr_success(double rre_deg, double rte, const CsrThresholds& th = {});

// ---- the proxy: 7-Scenes redkitchen frames 8-49 (rgbd_sequence) vs 3DMatch fragments
//
// Chain (all maps p_dst = T p_src):
//   frame i camera --P_i--> 7-Scenes world --X--> fragment 0 frame --M_k--> fragment k frame
// P_i: rgbd_sequence/poses.txt (camera-to-world), rotation re-orthonormalised (the 7-Scenes
// rotations are orthonormal only to ~1e-4, which alone reads as a 1 deg RRE). X: world → fragment 0 = camera of frame 0
// (3DMatch fused fragment 0 from frames 0-49 in frame 0's camera). Frame 0's pose is not in the
// data, so X is estimated once: point-to-plane ICP of the union of the frames (in the world
// frame) against cloud_bin_0, started from inv(P_8) (the camera barely moves between frames 0
// and 8). M_k: from the official gt.log records (i, j), which map fragment j into fragment i,
// chained from fragment 0. GT of (frame i → fragment k) = M_k X P_i.
struct CsrFrameCheck {
  int frame = 0;
  double within_1cm = 0, within_2cm = 0, median_m = 0;  // frame points vs cloud_bin_0 under X P_i
  double identity_within_1cm = 0;                        // the same with no transform (a baseline)
};
struct CsrChain {
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  double icp_fitness = 0, icp_rmse = 0;
  std::vector<CsrFrameCheck> checks;
  std::vector<int> frames;             // frame numbers, in poses.txt order
  std::vector<Eigen::Matrix4d> poses;  // P_i
};
// rgbd_sequence/poses.txt: one camera-to-world pose per line (16 numbers, row-major), line k
// being frame 8 + k (the folder's README); each rotation made orthonormal (csr_orthonormalise).
void csr_poses_read(const std::string& poses_path, std::vector<int>* frames, std::vector<Eigen::Matrix4d>* poses);

// data: the ../shared/data folder. Reads rgbd_sequence/poses.txt, clouds/frame-NNNNNN.ply and
// 3dmatch/fragments/7-scenes-redkitchen/cloud_bin_0.ply; checks `check_frames` frame numbers.
CsrChain csr_proxy_chain(const std::string& data, const std::vector<int>& check_frames);

// M_k for each fragment id reachable from fragment 0 through the gt.log records of
// 3dmatch/benchmarks/{3DMatch,3DLoMatch}/7-scenes-redkitchen/gt.log (breadth-first, 3DMatch
// records first). Returns (fragment id, M_k) pairs, fragment 0 first.
std::vector<std::pair<int, Eigen::Matrix4d>> csr_fragment_chain(const std::string& data);

// The nearest rigid transform (SVD projection of the rotation block, det +1).
Eigen::Matrix4d csr_orthonormalise(const Eigen::Matrix4d& P);

// Fraction of `source` points (mapped by T) with a `target` point within `radius`.
double csr_overlap(const PointsF& source, const PointsF& target, const Eigen::Matrix4d& T, double radius);

// A pair the experiment registers: a proxy pair (a raw frame as the source, moved by A when
// loaded, against a fused fragment) or a 3DCSR pair (A identity, overlap 0: not measured).
struct CsrRegistrationPair {
  std::string key;  // proxy: "frame-<f>->cloud_bin_<k>"
  std::string set;  // proxy: "proxy: frame inside its fragment (0)", "proxy: overlap >= 30%" or "proxy: overlap 10-30%"
  std::string source, target;
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();  // ground truth of the moved source: M_k X P_f A^-1
  Eigen::Matrix4d A = Eigen::Matrix4d::Identity();  // the seeded random motion applied to the source first
  double overlap = 0;  // fraction of source points within 3.75 cm of the target under the GT
};

struct CsrProxyOptions {
  double rotate_deg = 180;    // A: rotation about a random axis by up to this many degrees, in [0, 180]
  double translate_m = 0.5;   // A: translation uniform in [-t, t]^3
  double min_overlap = 0.10;  // pairs below are dropped (listed in `dropped`)
  uint64_t seed = 0;          // A of (fragment k, frame f) from stream k * 1000 + f
};

// Every (frame of `frames`, fragment of csr_fragment_chain whose .ds025.ply exists) with at least
// min_overlap, in fragment-then-frame order; frames must be in chain.frames. `dropped` (may be
// null) gets (key, overlap) of the pairs below min_overlap.
std::vector<CsrRegistrationPair> csr_proxy_pairs(const std::string& data, const std::vector<int>& frames,
                                                 const CsrChain& chain, const CsrProxyOptions& opts,
                                                 std::vector<std::pair<std::string, double>>* dropped);

// Both clouds of `p` as the registration sees them (A applied to the source).
void csr_registration_pair_load(const CsrRegistrationPair& p, PointCloud* source, PointCloud* target);

}  // namespace cotreg
