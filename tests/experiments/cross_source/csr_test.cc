#include "experiments/cross_source/csr.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "common/check.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/pairs.h"
#include "pipeline/io/ply.h"
#include "pipeline/io/threedmatch.h"
#include "pipeline/io/transform_text.h"
#include "tests/error_message.h"
#include "tests/temp_dir.h"

namespace cotreg {
namespace {

namespace fs = std::filesystem;

struct CsrLayout {
  std::string root = "/tmp/cotreg_test_" + std::to_string(::getpid()) + "_3dcsr";
  CsrLayout() {
    fs::remove_all(root);
    PointCloud c;
    c.points = PointsF::Random(20, 3);
    auto pair = [&](const std::string& dir, const char* other, double tx) {
      fs::create_directories(root + "/" + dir);
      ply_write(root + "/" + dir + "/kinect.ply", c);
      ply_write(root + "/" + dir + "/" + other, c);
      Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
      T(0, 3) = tx;
      transform_text_write(root + "/" + dir + "/T_gt.txt", T);
    };
    pair("kinect_sfm/easy/scene_b", "sfm.ply", 1);
    pair("kinect_sfm/easy/scene_a", "sfm.ply", 2);
    pair("kinect_sfm/hard/scene_c", "sfm.ply", 3);
    pair("kinect_lidar/hall/part_1", "lidar.ply", 4);
  }
  ~CsrLayout() { fs::remove_all(root); }
};

TEST(Csr, FindsEveryPairFolderOfTheBenchmarkLayout) {
  const CsrLayout L;
  const auto pairs = csr_find_pairs(L.root);
  ASSERT_EQ(pairs.size(), 4u);
  EXPECT_EQ(pairs[0].category, "kinect_sfm/easy");
  EXPECT_EQ(pairs[0].name, "kinect_sfm/easy/scene_a");  // sorted
  EXPECT_EQ(pairs[2].category, "kinect_sfm/hard");
  EXPECT_EQ(pairs[3].category, "kinect_lidar");
  EXPECT_EQ(pairs[3].name, "kinect_lidar/hall/part_1");
  // source = the sfm / lidar cloud, target = the Kinect cloud, T = T_gt
  EXPECT_EQ(pairs[0].entry.source, L.root + "/kinect_sfm/easy/scene_a/sfm.ply");
  EXPECT_EQ(pairs[0].entry.target, L.root + "/kinect_sfm/easy/scene_a/kinect.ply");
  EXPECT_EQ(pairs[3].entry.source, L.root + "/kinect_lidar/hall/part_1/lidar.ply");
  EXPECT_NEAR(pairs[0].entry.T(0, 3), 2.0, 1e-9);
  EXPECT_NEAR(pairs[3].entry.T(0, 3), 4.0, 1e-9);
}

TEST(Csr, IncompleteOrEmptyLayoutsAreErrors) {
  const CsrLayout L;
  fs::remove(L.root + "/kinect_lidar/hall/part_1/T_gt.txt");
  const std::string msg = test::error_message([&] { csr_find_pairs(L.root); });
  EXPECT_NE(msg.find("part_1 has no T_gt.txt"), std::string::npos) << msg;
  EXPECT_THROW(csr_find_pairs(L.root + "/kinect_sfm/easy/scene_a"), Error);
}

TEST(Csr, SuccessUsesBothThresholdsStrictly) {
  EXPECT_TRUE(csr_success(14.9, 0.29));
  EXPECT_FALSE(csr_success(15.0, 0.1));
  EXPECT_FALSE(csr_success(1.0, 0.3));
  EXPECT_TRUE(csr_success(20, 1.0, {25, 2}));
}

TEST(Csr, OverlapCountsPointsWithinTheRadius) {
  PointsF a(4, 3), b(2, 3);
  a << 0, 0, 0, 1, 0, 0, 5, 0, 0, 9, 9, 9;
  b << 0.01, 0, 0, 1.5, 0, 0;
  EXPECT_DOUBLE_EQ(csr_overlap(a, b, Eigen::Matrix4d::Identity(), 0.05), 0.25);
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T(0, 3) = 0.5;  // a + 0.5: 1.5 hits b[1]
  EXPECT_DOUBLE_EQ(csr_overlap(a, b, T, 0.05), 0.25);
  EXPECT_DOUBLE_EQ(csr_overlap(a, b, T, 0.6), 0.5);
  EXPECT_DOUBLE_EQ(csr_overlap(a, b, T, 0.3), 0.25);  // 0.5 -> 0.01 is 0.49 m: beyond 0.3 (not sqrt(0.3))
}

TEST(Csr, OrthonormaliseMakesTheNearestRotation) {
  Eigen::Matrix4d P = Eigen::Matrix4d::Identity();
  P.block<3, 3>(0, 0) = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix() * 1.0002;  // 7-Scenes-like drift
  P(0, 3) = 1.5;
  const Eigen::Matrix4d Q = csr_orthonormalise(P);
  EXPECT_TRUE(transform_is_rigid(Q, 1e-12));
  EXPECT_NEAR((Q.block<3, 3>(0, 0) - P.block<3, 3>(0, 0) / 1.0002).norm(), 0.0, 1e-12);
  EXPECT_EQ(Q(0, 3), 1.5);
  // A reflection (det -1) becomes the nearest proper rotation, not a reflection.
  const Eigen::Matrix3d flip = Eigen::Vector3d(1, 1, -1).asDiagonal();
  P.block<3, 3>(0, 0) = P.block<3, 3>(0, 0) * flip;
  const Eigen::Matrix4d F = csr_orthonormalise(P);
  EXPECT_TRUE(transform_is_rigid(F, 1e-12));
  const Eigen::Matrix3d RF = F.block<3, 3>(0, 0);
  EXPECT_NEAR(RF.determinant(), 1.0, 1e-12);
}

// poses.txt line k is frame 8 + k: each line equals that frame's original 7-Scenes pose file
// (raw/frame-NNNNNN.pose.txt, read independently), up to the orthonormalisation (1e-4).
TEST(Csr, PoseLinesAreFramesEightOnAndMatchTheRawPoseFiles) {
  const std::string seq = std::string(COTREG_DATA_DIR) + "/rgbd_sequence";
  std::vector<int> frames;
  std::vector<Eigen::Matrix4d> poses;
  csr_poses_read(seq + "/poses.txt", &frames, &poses);
  ASSERT_EQ(frames.size(), 42u);
  ASSERT_EQ(poses.size(), 42u);
  EXPECT_EQ(frames.front(), 8);
  EXPECT_EQ(frames.back(), 49);
  for (const size_t k : {size_t{0}, size_t{12}, size_t{41}}) {
    char name[64];
    std::snprintf(name, sizeof name, "/raw/frame-%06d.pose.txt", frames[k]);
    const Eigen::Matrix4d raw = transform_text_read(seq + name);
    EXPECT_LT((poses[k] - raw).cwiseAbs().maxCoeff(), 1e-3) << name;
    EXPECT_TRUE(transform_is_rigid(poses[k], 1e-12)) << name;
  }
}

// The chain also walks a record from its source to its target (M_i = T(j -> i) M_j): two
// synthetic records 2 -> 0 and 2 -> 1 reach 2 from 0 backwards, then 1 from 2 forwards.
TEST(Csr, FragmentChainWalksRecordsBothWays) {
  const test::TempDir dir("csr_chain");
  const std::string& root = dir.path;
  const Eigen::Matrix4d T20 = transform_from_rt(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()).toRotationMatrix(), {1, 0, 0});
  const Eigen::Matrix4d T21 = transform_from_rt(Eigen::AngleAxisd(-0.7, Eigen::Vector3d::UnitX()).toRotationMatrix(), {0, 2, 0.5});
  for (const char* b : {"3DMatch", "3DLoMatch"}) {
    const std::string dir = root + "/3dmatch/benchmarks/" + b + "/7-scenes-redkitchen";
    std::filesystem::create_directories(dir);
    gt_log_write(dir + "/gt.log", std::string(b) == "3DMatch" ? std::vector<LogRecord>{{0, 2, 3, T20}, {1, 2, 3, T21}}
                                                              : std::vector<LogRecord>{});
  }
  const auto chain = csr_fragment_chain(root);
  std::map<int, Eigen::Matrix4d> M(chain.begin(), chain.end());
  ASSERT_EQ(M.size(), 3u);
  EXPECT_LT((M[0] * transform_inverse(M[2]) - T20).cwiseAbs().maxCoeff(), 1e-7);
  EXPECT_LT((M[1] * transform_inverse(M[2]) - T21).cwiseAbs().maxCoeff(), 1e-7);
}

TEST(Csr, FragmentChainReproducesTheOfficialRecords) {
  const std::string data = COTREG_DATA_DIR;
  const auto chain = csr_fragment_chain(data);
  ASSERT_FALSE(chain.empty());
  EXPECT_EQ(chain[0].first, 0);
  std::map<int, Eigen::Matrix4d> M(chain.begin(), chain.end());
  ASSERT_TRUE(M.count(6) && M.count(21) && M.count(34));
  // pairs.txt: T(j → i). M_k maps fragment 0 into fragment k, so M_i inv(M_j) must equal T(j → i)
  // for every listed pair, whichever records the chain went through. The official records are
  // printed independently (8-9 digits) from one reconstruction, so products of records agree with
  // a direct record to ~1e-3 (sub-mm, < 0.1 deg); a wrong direction would be off by ~1.
  for (const PairEntry& p : pairs_convert_dataset(data + "/3dmatch")) {
    const Eigen::Matrix4d T = M[p.target_id] * transform_inverse(M[p.source_id]);
    EXPECT_NEAR((T - p.T).norm(), 0.0, 2e-3) << p.target_id << " <- " << p.source_id;
  }
}

}  // namespace
}  // namespace cotreg

namespace cotreg {
namespace {

// The proxy pairs of two frames, built once (the chain's ICP takes a few seconds).
struct ProxyFixture {
  std::vector<int> frames = {8, 38};
  CsrChain chain = csr_proxy_chain(COTREG_DATA_DIR, frames);
};
const ProxyFixture& proxy() {
  static const ProxyFixture f;
  return f;
}

// The fragments of the chain whose .ds025.ply is in the data (the proxy's targets).
size_t fragments_here() {
  size_t n = 0;
  for (const auto& [k, M] : csr_fragment_chain(COTREG_DATA_DIR))
    n += io_is_file(std::string(COTREG_DATA_DIR) + "/3dmatch/fragments/7-scenes-redkitchen/cloud_bin_" + std::to_string(k) + ".ds025.ply");
  return n;
}

TEST(CsrProxy, PairsCarryAGroundTruthThatMapsTheMovedFrameOntoItsFragment) {
  const ProxyFixture& f = proxy();
  CsrProxyOptions o;
  o.rotate_deg = 90;
  std::vector<std::pair<std::string, double>> dropped;
  const std::vector<CsrRegistrationPair> pairs = csr_proxy_pairs(COTREG_DATA_DIR, f.frames, f.chain, o, &dropped);
  const size_t fragments = fragments_here();
  ASSERT_GE(pairs.size(), 2u);
  EXPECT_EQ(pairs.size() + dropped.size(), f.frames.size() * fragments);
  for (const auto& [key, overlap] : dropped) EXPECT_LT(overlap, o.min_overlap) << key;
  int inside = 0;
  for (const CsrRegistrationPair& p : pairs) {
    EXPECT_GE(p.overlap, o.min_overlap) << p.key;
    const std::string suffix = "->cloud_bin_0";
    const bool frag0 = p.key.size() > suffix.size() && p.key.compare(p.key.size() - suffix.size(), suffix.size(), suffix) == 0;
    inside += frag0;
    EXPECT_EQ(p.set, frag0 ? "proxy: frame inside its fragment (0)" : p.overlap >= 0.3 ? "proxy: overlap >= 30%" : "proxy: overlap 10-30%")
        << p.key;
    // A is a rotation of at most rotate_deg and a translation of at most 0.5 m per axis.
    EXPECT_TRUE(transform_is_rigid(p.A));
    EXPECT_LE(rotation_error_deg(p.A.topLeftCorner<3, 3>(), Eigen::Matrix3d::Identity()), o.rotate_deg + 1e-9) << p.key;
    EXPECT_LE((p.A.topRightCorner<3, 1>().cwiseAbs().maxCoeff()), 0.5) << p.key;
    EXPECT_GT(rotation_error_deg(p.A.topLeftCorner<3, 3>(), Eigen::Matrix3d::Identity()), 0.0) << p.key;
    // The clouds as registered: T takes the moved frame onto the fragment with the recorded overlap
    // (a GT that forgot A^-1 would leave the moved frame ~tens of degrees away: overlap ~0).
    PointCloud s, t;
    csr_registration_pair_load(p, &s, &t);
    EXPECT_EQ(t.points.rows(), cloud_read(p.target).points.rows());
    EXPECT_NEAR(csr_overlap(s.points, t.points, p.T, 0.0375), p.overlap, 2e-3) << p.key;
    EXPECT_LT(csr_overlap(s.points, t.points, p.T * p.A, 0.0375), 0.5 * p.overlap) << p.key;
  }
  EXPECT_EQ(inside, 2) << "each frame lies inside fragment 0";
}

TEST(CsrProxy, MotionsAreSeededPerFragmentAndFrameAndDropsFollowTheThreshold) {
  const ProxyFixture& f = proxy();
  CsrProxyOptions o;
  const auto a = csr_proxy_pairs(COTREG_DATA_DIR, f.frames, f.chain, o, nullptr);
  const auto b = csr_proxy_pairs(COTREG_DATA_DIR, f.frames, f.chain, o, nullptr);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(a[i].A.isApprox(b[i].A, 0)) << a[i].key;
  // Each (fragment, frame) has its own motion: the two frames against fragment 0 differ.
  const CsrRegistrationPair* f8 = nullptr;
  const CsrRegistrationPair* f38 = nullptr;
  for (const auto& p : a) {
    if (p.key == "frame-8->cloud_bin_0") f8 = &p;
    if (p.key == "frame-38->cloud_bin_0") f38 = &p;
  }
  ASSERT_TRUE(f8 && f38);
  EXPECT_FALSE(f8->A.isApprox(f38->A, 1e-6));
  // Stream k * 1000 + f: one frame alone gets the same motion as in the pair of frames.
  const auto one = csr_proxy_pairs(COTREG_DATA_DIR, {38}, f.chain, o, nullptr);
  ASSERT_FALSE(one.empty());
  for (const auto& p : a)
    if (p.key == one[0].key) {
      EXPECT_TRUE(p.A.isApprox(one[0].A, 0));
    }
  o.seed = 1;
  const auto c = csr_proxy_pairs(COTREG_DATA_DIR, f.frames, f.chain, o, nullptr);
  ASSERT_EQ(c.size(), a.size());
  EXPECT_FALSE(c[0].A.isApprox(a[0].A, 1e-6));
  // No motion: the GT is the chain's M_k X P_f itself.
  o.rotate_deg = 0;
  o.translate_m = 0;
  for (const auto& p : csr_proxy_pairs(COTREG_DATA_DIR, {8}, f.chain, o, nullptr)) {
    EXPECT_TRUE(p.A.isApprox(Eigen::Matrix4d::Identity(), 1e-12)) << p.key;
    if (p.key == "frame-8->cloud_bin_0") {
      EXPECT_TRUE(p.T.isApprox(f.chain.X * f.chain.poses[0], 1e-12));
    }
  }
  // Nothing reaches overlap 1: every pair is dropped and listed.
  o.min_overlap = 1.0;
  std::vector<std::pair<std::string, double>> dropped;
  EXPECT_TRUE(csr_proxy_pairs(COTREG_DATA_DIR, f.frames, f.chain, o, &dropped).empty());
  EXPECT_EQ(dropped.size(), f.frames.size() * fragments_here());
  // Bad options and a frame the chain has no pose for are errors.
  o.min_overlap = 0.1;
  o.rotate_deg = 181;
  EXPECT_THROW(csr_proxy_pairs(COTREG_DATA_DIR, f.frames, f.chain, o, nullptr), Error);
  o.rotate_deg = 10;
  EXPECT_THROW(csr_proxy_pairs(COTREG_DATA_DIR, {7}, f.chain, o, nullptr), Error);
}

}  // namespace
}  // namespace cotreg
