#include "experiments/cross_source/csr.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <map>

#include <Eigen/LU>
#include <Eigen/SVD>

#include "common/check.h"
#include "common/rng.h"
#include "pipeline/geometry/neighbors.h"
#include "pipeline/geometry/normals.h"
#include "pipeline/geometry/subsample.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/threedmatch.h"
#include "pipeline/io/transform_text.h"
#include "pipeline/registration/icp.h"
#include "pipeline/train/crop_pairs.h"

namespace cotreg {

namespace fs = std::filesystem;

namespace {

std::vector<std::string> subdirs(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!io_is_dir(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_directory()) out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

CsrPair csr_pair_at(const std::string& root, const std::string& dir, const std::string& category, const char* other) {
  CsrPair p;
  p.category = category;
  p.name = fs::relative(dir, root).string();
  p.entry.source = dir + "/" + other;
  p.entry.target = dir + "/kinect.ply";
  for (const std::string& f : {p.entry.source, p.entry.target, dir + "/T_gt.txt"})
    if (!io_is_file(f)) throw Error("3DCSR: pair folder " + dir + " has no " + fs::path(f).filename().string());
  p.entry.T = transform_text_read(dir + "/T_gt.txt");
  p.entry.has_gt = true;
  return p;
}

}  // namespace

Eigen::Matrix4d csr_orthonormalise(const Eigen::Matrix4d& P) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(P.block<3, 3>(0, 0), Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  Eigen::Matrix4d out = P;
  out.block<3, 3>(0, 0) = svd.matrixU() * D * svd.matrixV().transpose();
  out.row(3) << 0, 0, 0, 1;
  return out;
}

std::vector<CsrPair> csr_find_pairs(const std::string& root) {
  std::vector<CsrPair> out;
  for (const char* level : {"easy", "hard"})
    for (const std::string& d : subdirs(root + "/kinect_sfm/" + level))
      out.push_back(csr_pair_at(root, d, std::string("kinect_sfm/") + level, "sfm.ply"));
  for (const std::string& scene : subdirs(root + "/kinect_lidar"))
    for (const std::string& d : subdirs(scene)) out.push_back(csr_pair_at(root, d, "kinect_lidar", "lidar.ply"));
  if (out.empty()) throw Error("3DCSR: no pair folders under " + root + " (expected kinect_sfm/{easy,hard}/*/ and kinect_lidar/*/*/)");
  return out;
}

bool csr_success(double rre_deg, double rte, const CsrThresholds& th) { return rre_deg < th.rre_deg && rte < th.rte; }

double csr_overlap(const PointsF& source, const PointsF& target, const Eigen::Matrix4d& T, double radius) {
  if (source.rows() == 0 || target.rows() == 0) return 0;
  const KdTree tree(target);
  const PointsF moved = transform_points(T, source);
  const KnnResult nn = knn_search(tree, moved, 1);
  Eigen::Index in = 0;
  for (Eigen::Index i = 0; i < moved.rows(); ++i) in += nn.dist2(i, 0) < radius * radius;
  return static_cast<double>(in) / moved.rows();
}

std::vector<std::pair<int, Eigen::Matrix4d>> csr_fragment_chain(const std::string& data) {
  std::vector<LogRecord> recs;
  for (const char* b : {"3DMatch", "3DLoMatch"}) {
    const std::string p = data + "/3dmatch/benchmarks/" + b + "/7-scenes-redkitchen/gt.log";
    COTREG_CHECK(io_is_file(p), "cross-source: missing " << p);
    for (const LogRecord& r : gt_log_read(p)) recs.push_back(r);
  }
  std::map<int, Eigen::Matrix4d> M = {{0, Eigen::Matrix4d::Identity()}};
  std::vector<int> order = {0};
  std::deque<int> queue = {0};
  while (!queue.empty()) {
    const int a = queue.front();
    queue.pop_front();
    for (const LogRecord& r : recs) {  // r.T maps fragment j (source) into fragment i (target)
      int b = -1;
      Eigen::Matrix4d Mb;
      if (r.target_id == a && !M.count(r.source_id)) b = r.source_id, Mb = transform_inverse(r.T) * M[a];
      if (r.source_id == a && !M.count(r.target_id)) b = r.target_id, Mb = r.T * M[a];
      if (b < 0) continue;
      M[b] = Mb;
      order.push_back(b);
      queue.push_back(b);
    }
  }
  std::vector<std::pair<int, Eigen::Matrix4d>> out;
  for (int k : order) out.emplace_back(k, M[k]);
  return out;
}

void csr_poses_read(const std::string& poses_path, std::vector<int>* frames, std::vector<Eigen::Matrix4d>* poses) {
  frames->clear();
  poses->clear();
  std::size_t lineno = 0;
  const std::string poses_text = io_read_file(poses_path);  // the lines below view into it
  for (std::string_view line : io_split_lines(poses_text)) {
    ++lineno;
    const auto tok = io_split_tokens(line);
    if (tok.empty()) continue;
    COTREG_CHECK(tok.size() == 16, poses_path << ":" << lineno << ": a pose has 16 numbers, found " << tok.size());
    Eigen::Matrix4d P;
    for (int k = 0; k < 16; ++k) P(k / 4, k % 4) = io_expect_double(tok[k], poses_path, lineno, "pose");
    poses->push_back(csr_orthonormalise(P));  // 7-Scenes rotations are orthonormal to 1e-4 only
    frames->push_back(8 + static_cast<int>(poses->size()) - 1);  // line k is frame 8 + k (README)
  }
  COTREG_CHECK(!poses->empty(), poses_path << ": no poses");
}

CsrChain csr_proxy_chain(const std::string& data, const std::vector<int>& check_frames) {
  CsrChain c;
  const std::string seq = data + "/rgbd_sequence";
  const std::string poses_path = seq + "/poses.txt";
  const std::string frag0 = data + "/3dmatch/fragments/7-scenes-redkitchen/cloud_bin_0.ply";
  COTREG_CHECK(io_is_file(poses_path) && io_is_file(frag0), "cross-source: needs " << poses_path << " and " << frag0);
  csr_poses_read(poses_path, &c.frames, &c.poses);
  auto frame_path = [&](int f) {
    char buf[48];
    std::snprintf(buf, sizeof buf, "/clouds/frame-%06d.ply", f);
    return seq + buf;
  };
  // Union of every third frame in the world frame, 1 cm voxels.
  PointCloud world;
  std::vector<PointsF> parts;
  Eigen::Index total = 0;
  for (std::size_t k = 0; k < c.poses.size(); k += 3) {
    parts.push_back(transform_points(c.poses[k], cloud_read(frame_path(c.frames[k])).points));
    total += parts.back().rows();
  }
  world.points.resize(total, 3);
  Eigen::Index row = 0;
  for (const PointsF& p : parts) world.points.middleRows(row, p.rows()) = p, row += p.rows();
  VoxelOptions vo;
  vo.voxel_size = 0.01;
  world = voxel_subsample(world, vo).cloud;
  PointCloud target = cloud_read(frag0);
  NormalOptions no;
  no.radius = 0.05;
  no.max_nn = 30;
  target.normals = normals_estimate(target.points, no).normals;
  Eigen::Matrix4d X = transform_inverse(c.poses[0]);
  IcpResult icp;
  for (double d : {0.10, 0.05, 0.02, 0.01}) {  // coarse to fine
    IcpOptions io;
    io.max_correspondence_distance = d;
    io.loss_scale = d / 2;
    io.max_iterations = 30;
    icp = icp_refine(world, target, X, io);
    COTREG_CHECK(icp.status != IcpStatus::kNoCorrespondences, "cross-source: chain ICP found no correspondences at " << d << " m");
    X = icp.T;
  }
  c.X = X;
  c.icp_fitness = icp.fitness;
  c.icp_rmse = icp.inlier_rmse;
  // Verify the chain frame by frame: the frames are the raw input of fragment 0.
  const KdTree tree(target.points);
  for (int f : check_frames) {
    const auto it = std::find(c.frames.begin(), c.frames.end(), f);
    COTREG_CHECK(it != c.frames.end(), "cross-source: no frame " << f << " in " << poses_path);
    const PointsF pts = cloud_read(frame_path(f)).points;
    CsrFrameCheck ch;
    ch.frame = f;
    for (int pass = 0; pass < 2; ++pass) {
      const Eigen::Matrix4d T = pass == 0 ? Eigen::Matrix4d(X * c.poses[it - c.frames.begin()]) : Eigen::Matrix4d::Identity();
      const KnnResult nn = knn_search(tree, transform_points(T, pts), 1);
      std::vector<float> d(nn.dist2.data(), nn.dist2.data() + nn.dist2.rows());
      const double n = static_cast<double>(d.size());
      const double in1 = std::count_if(d.begin(), d.end(), [](float v) { return v < 1e-4f; }) / n;
      if (pass == 1) {
        ch.identity_within_1cm = in1;
        continue;
      }
      ch.within_1cm = in1;
      ch.within_2cm = std::count_if(d.begin(), d.end(), [](float v) { return v < 4e-4f; }) / n;
      std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
      ch.median_m = std::sqrt(d[d.size() / 2]);
    }
    c.checks.push_back(ch);
  }
  return c;
}

namespace {

std::string frame_path(const std::string& data, int f) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "/rgbd_sequence/clouds/frame-%06d.ply", f);
  return data + buf;
}

}  // namespace

std::vector<CsrRegistrationPair> csr_proxy_pairs(const std::string& data, const std::vector<int>& frames,
                                                 const CsrChain& chain, const CsrProxyOptions& opts,
                                                 std::vector<std::pair<std::string, double>>* dropped) {
  COTREG_CHECK(opts.rotate_deg >= 0 && opts.rotate_deg <= 180 && opts.translate_m >= 0 && opts.min_overlap >= 0 &&
                   opts.min_overlap <= 1,
               "csr_proxy_pairs: rotate_deg must be in [0, 180], translate_m >= 0, min_overlap in [0, 1]");
  std::vector<CsrRegistrationPair> pairs;
  for (const auto& [k, M] : csr_fragment_chain(data)) {
    const std::string frag = data + "/3dmatch/fragments/7-scenes-redkitchen/cloud_bin_" + std::to_string(k) + ".ds025.ply";
    if (!io_is_file(frag)) continue;
    const PointsF fpts = cloud_read(frag).points;
    for (const int f : frames) {
      const std::size_t pi = std::find(chain.frames.begin(), chain.frames.end(), f) - chain.frames.begin();
      COTREG_CHECK(pi < chain.frames.size(), "csr_proxy_pairs: frame " << f << " has no pose in the chain");
      CsrRegistrationPair p;
      p.key = "frame-" + std::to_string(f) + "->cloud_bin_" + std::to_string(k);
      p.source = frame_path(data, f);
      p.target = frag;
      const Eigen::Matrix4d T0 = M * chain.X * chain.poses[pi];
      p.overlap = csr_overlap(cloud_read(p.source).points, fpts, T0, 0.0375);
      if (p.overlap < opts.min_overlap) {
        if (dropped) dropped->push_back({p.key, p.overlap});
        continue;
      }
      p.set = k == 0 ? "proxy: frame inside its fragment (0)" : p.overlap >= 0.3 ? "proxy: overlap >= 30%" : "proxy: overlap 10-30%";
      Rng rng(rng_stream_seed(opts.seed, static_cast<uint64_t>(k) * 1000 + f));
      p.A = random_rigid_transform(rng, opts.rotate_deg, opts.translate_m);
      p.T = T0 * transform_inverse(p.A);  // the moved source A s maps by T0 A^-1
      pairs.push_back(p);
    }
  }
  return pairs;
}

void csr_registration_pair_load(const CsrRegistrationPair& p, PointCloud* source, PointCloud* target) {
  *source = cloud_read(p.source);
  source->points = transform_points(p.A, source->points);
  *target = cloud_read(p.target);
}

}  // namespace cotreg
