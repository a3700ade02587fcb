#include "pipeline/model/rotation_search.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <random>

#include "common/check.h"
#include "pipeline/geometry/subsample.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/datasets.h"
#include "pipeline/model/model_io.h"
#include "pipeline/model/register_learned.h"
#include "tests/error_message.h"
#include "tests/omp_threads.h"
#include "tests/pipeline/model/tiny_config.h"

namespace cotreg {
namespace {

double angle_deg(const Eigen::Matrix3d& R) {
  return std::acos(std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / M_PI;
}

TEST(RotationGroup, ElementsAreDistinctRotationsClosedUnderProductIdentityFirst) {
  for (auto [g, order] : {std::pair{RotationGroup::kNone, 1}, {RotationGroup::kTetrahedral, 12},
                          {RotationGroup::kOctahedral, 24}, {RotationGroup::kIcosahedral, 60}}) {
    const std::vector<Eigen::Matrix3d> G = rotation_group(g);
    ASSERT_EQ(static_cast<int>(G.size()), order) << rotation_group_name(g);
    EXPECT_TRUE(G[0] == Eigen::Matrix3d::Identity());
    auto index_of = [&](const Eigen::Matrix3d& R) {
      for (size_t k = 0; k < G.size(); ++k)
        if ((G[k] - R).cwiseAbs().maxCoeff() < 1e-9) return static_cast<int>(k);
      return -1;
    };
    for (size_t a = 0; a < G.size(); ++a) {
      EXPECT_LT((G[a] * G[a].transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
      EXPECT_NEAR(G[a].determinant(), 1.0, 1e-12);
      EXPECT_EQ(index_of(G[a]), static_cast<int>(a)) << "duplicate element";
      for (size_t b = 0; b < G.size(); ++b) EXPECT_GE(index_of(G[a] * G[b]), 0) << "not closed";
    }
  }
}

// Every rotation lies within the group's covering radius of an element (exact radii: T 90 deg,
// O 62.8 deg, I 44.5 deg); sampled rotations come close to it, so the bound is tight.
TEST(RotationGroup, CoveringRadiusMatchesTheKnownValues) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  for (auto [g, radius] : {std::pair{RotationGroup::kTetrahedral, 90.0}, {RotationGroup::kOctahedral, 62.8},
                           {RotationGroup::kIcosahedral, 44.5}}) {
    const std::vector<Eigen::Matrix3d> G = rotation_group(g);
    double worst = 0;
    for (int s = 0; s < 20000; ++s) {
      Eigen::Quaterniond q(normal(rng), normal(rng), normal(rng), normal(rng));
      const Eigen::Matrix3d R = q.normalized().toRotationMatrix();
      double nearest = 180;
      for (const auto& e : G) nearest = std::min(nearest, angle_deg(e.transpose() * R));
      worst = std::max(worst, nearest);
    }
    EXPECT_LE(worst, radius + 0.1) << rotation_group_name(g);
    EXPECT_GE(worst, radius - 5.0) << rotation_group_name(g);
  }
  EXPECT_EQ(rotation_group_parse("o24"), RotationGroup::kOctahedral);
  EXPECT_THROW(rotation_group_parse("o48"), Error);
}

// A room corner: floor z = 0 (60 % of the points), wall x = 0 (30 %), wall y = 0 (10 %), 5 cm
// grid with 1 cm jitter, turned by R. The frame finds R e_z, then R e_x (up to sign).
PointsF room_corner(const Eigen::Matrix3d& R, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.01, 0.01);
  std::vector<Eigen::Vector3d> p;
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 40; ++j) p.emplace_back(0.05 * i + 0.1, 0.05 * j + 0.1, jitter(rng));  // 2400
  for (int i = 0; i < 30; ++i)
    for (int j = 0; j < 40; ++j) p.emplace_back(jitter(rng), 0.05 * j + 0.1, 0.05 * i + 0.1);  // 1200
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 20; ++j) p.emplace_back(0.05 * j + 0.1, jitter(rng), 0.05 * i + 0.1);  // 400
  PointsF out(static_cast<Eigen::Index>(p.size()), 3);
  for (size_t k = 0; k < p.size(); ++k) out.row(static_cast<Eigen::Index>(k)) = (R * p[k]).transpose().cast<float>();
  return out;
}

TEST(PlaneFrame, FindsTheFloorThenTheLargerWallOfARoomCorner) {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const PlaneFrame f = plane_frame(room_corner(R, 1), 0.2);
  EXPECT_GT(std::abs(f.axes.col(0).dot(R * Eigen::Vector3d::UnitZ())), std::cos(2.0 * M_PI / 180));
  EXPECT_GT(std::abs(f.axes.col(1).dot(R * Eigen::Vector3d::UnitX())), std::cos(2.0 * M_PI / 180));
  EXPECT_NEAR(f.axes.determinant(), 1.0, 1e-9);
  // Points near the seams get mixed normals, so the shares are a little below 60 % and 30 %.
  EXPECT_NEAR(f.fraction1, 0.6, 0.08);
  EXPECT_NEAR(f.fraction2, 0.3, 0.08);
}

// Target = the corner turned by any A (with its own jitter): the plane set holds a hypothesis
// within spin / 2 = 15 deg of A (plus the frames' error), the identity first, 1 + 6 x 12 in all.
TEST(RotationHypotheses, PlaneSetHoldsARotationNearTheTrueOne) {
  const PointsF source = room_corner(Eigen::Matrix3d::Identity(), 2);
  for (const Eigen::Vector3d& axis : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, -1, 0.5), Eigen::Vector3d(0.2, 1, -1)}) {
    const Eigen::Matrix3d A = Eigen::AngleAxisd(2.6, axis.normalized()).toRotationMatrix();
    const std::vector<Eigen::Matrix3d> H =
        rotation_hypotheses(RotationGroup::kPlane, source, room_corner(A, 3), 0.2, 30.0);
    ASSERT_EQ(H.size(), 73u);
    EXPECT_TRUE(H[0] == Eigen::Matrix3d::Identity());
    double nearest = 180;
    for (const auto& h : H) nearest = std::min(nearest, angle_deg(h.transpose() * A));
    EXPECT_LT(nearest, 17.0) << axis.transpose();
  }
  EXPECT_EQ(rotation_hypotheses(RotationGroup::kPlane, source, source, 0.2, 90.0).size(), 25u);
  EXPECT_THROW(rotation_hypotheses(RotationGroup::kPlane, source, source, 0.2, 25.0), Error);  // 360 / 25
  // Below 1 degree: 1e-9 divides 360 to 1e-9, but its 3.6e11 spins overflowed int (no spins).
  EXPECT_THROW(rotation_hypotheses(RotationGroup::kPlane, source, source, 0.2, 1e-9), Error);
  EXPECT_THROW(rotation_hypotheses(RotationGroup::kPlane, source, source, 0.2, 0.5), Error);
  EXPECT_EQ(rotation_hypotheses(RotationGroup::kPlane, source, source, 0.2, 1.0).size(), 2161u);
  EXPECT_THROW(rotation_group(RotationGroup::kPlane), Error);
  EXPECT_EQ(rotation_hypotheses(RotationGroup::kOctahedral, source, source, 0.2).size(), 24u);
}

// A cloud of fewer than 3 points has no plane frame: the plane set is the identity alone, so the
// search is the plain path and fails as it does: an empty source with the plain path's error,
// a one-point source with an honest status (no pose), never plane_frame's precondition.
TEST(RotationHypotheses, PlaneSetOfACloudBelowThreePointsIsTheIdentityAlone) {
  const PointsF corner = room_corner(Eigen::Matrix3d::Identity(), 2);
  for (Eigen::Index n : {0, 1, 2}) {
    const PointsF tiny = corner.topRows(n);
    for (const auto& H : {rotation_hypotheses(RotationGroup::kPlane, tiny, corner, 0.2),
                          rotation_hypotheses(RotationGroup::kPlane, corner, tiny, 0.2)}) {
      ASSERT_EQ(H.size(), 1u) << n << " points";
      EXPECT_TRUE(H[0] == Eigen::Matrix3d::Identity());
    }
  }
  EXPECT_EQ(rotation_hypotheses(RotationGroup::kPlane, corner.topRows(3), corner, 0.2).size(), 73u);

  const CotregModel model = cotreg_model_make(test::tiny_cotreg_config());
  RotationSearchOptions so;
  so.group = RotationGroup::kPlane;
  const std::string msg = test::error_message([&] {
    cotreg_match_rotation_search(model, PointsF(0, 3), corner, {CotregMatchOptions{}}, so, "pair");
  });
  EXPECT_NE(msg.find("pair: the source cloud is empty"), std::string::npos) << msg;
  const RotationSearchResult r = cotreg_match_rotation_search(model, corner.topRows(1), corner, {CotregMatchOptions{}}, so);
  EXPECT_EQ(r.per_matcher.at(0).hypothesis, 0);
  EXPECT_TRUE(r.per_matcher.at(0).inliers.empty());
}

// On the real validation pairs (18-167 deg apart) the plane set, built from the clouds alone on
// the cpu-small model's 5 cm grid, holds a hypothesis within 16 deg of the true rotation (the
// spin step's 15 plus the frames' error; measured 3-14 deg): the
// rotation is then within reach of a model trained on small relative rotations.
TEST(RotationHypotheses, PlaneSetReachesEveryThreeDMatchValidationRotation) {
  const Dataset ds = dataset_open(std::string(COTREG_DATA_DIR) + "/3dmatch");
  ASSERT_EQ(ds.pairs.size(), 5u);
  VoxelOptions vo;
  vo.voxel_size = 0.05;
  for (const PairEntry& e : ds.pairs) {
    const PointsF s = voxel_subsample(cloud_read(e.source), vo).cloud.points;
    const PointsF t = voxel_subsample(cloud_read(e.target), vo).cloud.points;
    const Eigen::Matrix3d R = e.T.topLeftCorner<3, 3>();
    double nearest = 180;
    for (const auto& h : rotation_hypotheses(RotationGroup::kPlane, s, t, 0.2)) nearest = std::min(nearest, angle_deg(h.transpose() * R));
    EXPECT_LT(nearest, 16.0) << e.source << " -> " << e.target << " (" << angle_deg(R) << " deg apart)";
  }
}

// Group none is the plain path: one forward pass and cotreg_match, bit for bit.
TEST(RotationSearch, GroupNoneEqualsThePlainForwardAndMatch) {
  const CotregModel model = cotreg_model_make(test::tiny_cotreg_config());
  const PointCloud cloud = register_learned_voxelise(
      model, cloud_read(std::string(COTREG_DATA_DIR) + "/3dmatch/fragments/7-scenes-redkitchen/cloud_bin_6.ds025.ply"));
  const PointsF src = cloud.points.topRows(cloud.points.rows() / 2), tgt = cloud.points.bottomRows(cloud.points.rows() / 2);
  ag::Tape tape;
  ag::NoGradGuard no_grad(tape);
  const CotregForward f = cotreg_forward(tape, model, src, tgt);
  const CotregMatches plain = cotreg_match(model, f, {});
  const RotationSearchResult r = cotreg_match_rotation_search(model, src, tgt, {CotregMatchOptions{}}, {});
  ASSERT_EQ(r.per_matcher.size(), 1u);
  const CotregMatches& m = r.per_matcher[0].matches;
  EXPECT_EQ(r.per_matcher[0].hypothesis, 0);
  EXPECT_TRUE(r.per_matcher[0].inliers.empty());
  EXPECT_TRUE(m.src == plain.src && m.tgt == plain.tgt);
  EXPECT_EQ(m.score, plain.score);
  EXPECT_EQ(m.src_index, plain.src_index);
  EXPECT_TRUE(r.per_matcher[0].src_nodes == f.src_nodes);
}

// Ties go to the earlier hypothesis, so with every score equal the identity (hypothesis 0, the
// plain path) wins: a selection of 2 correspondences is below RANSAC's 3, every hypothesis
// scores 0.
TEST(RotationSearch, TiedHypothesesGoToTheEarlierOneSoTheIdentityWinsAnAllZeroSearch) {
  const CotregModel model = cotreg_model_make(test::tiny_cotreg_config());
  const PointCloud cloud = register_learned_voxelise(
      model, cloud_read(std::string(COTREG_DATA_DIR) + "/3dmatch/fragments/7-scenes-redkitchen/cloud_bin_6.ds025.ply"));
  const PointsF src = cloud.points.topRows(cloud.points.rows() / 2), tgt = cloud.points.bottomRows(cloud.points.rows() / 2);
  RotationSearchOptions so;
  so.group = RotationGroup::kTetrahedral;
  so.selection_samples = 2;
  const RotationSearchResult r = cotreg_match_rotation_search(model, src, tgt, {CotregMatchOptions{}}, so);
  ASSERT_EQ(r.per_matcher.size(), 1u);
  const SearchedMatches& sm = r.per_matcher[0];
  ASSERT_EQ(sm.inliers.size(), 12u);
  for (int v : sm.inliers) EXPECT_EQ(v, 0);
  EXPECT_EQ(sm.hypothesis, 0);
  EXPECT_TRUE(sm.rotation == Eigen::Matrix3d::Identity());
}

// The hypotheses run one per thread; every stage is thread-count independent, so two threads
// give the serial search's outcome bit for bit: the same scores and poses for every
// hypothesis, the same choice, matches and superpoints, for each matcher.
TEST(RotationSearch, HypothesesOnTwoThreadsGiveTheSerialSearchBitForBit) {
  const CotregModel model = cotreg_model_make(test::tiny_cotreg_config());
  const std::string dir = std::string(COTREG_DATA_DIR) + "/3dmatch/fragments/7-scenes-redkitchen/";
  const PointsF src = register_learned_voxelise(model, cloud_read(dir + "cloud_bin_6.ds025.ply")).points;
  const PointsF tgt = register_learned_voxelise(model, cloud_read(dir + "cloud_bin_0.ds025.ply")).points;
  CotregMatchOptions mnn;
  mnn.matcher = Matcher::kMutualNn;
  RotationSearchOptions so;
  so.group = RotationGroup::kTetrahedral;
  so.ransac.max_iterations = 2000;
  const auto search = [&](int threads) {
    test::OmpThreads scope(threads);
    return cotreg_match_rotation_search(model, src, tgt, {CotregMatchOptions{}, mnn}, so);
  };
  const RotationSearchResult one = search(1), two = search(2);
  ASSERT_EQ(one.per_matcher.size(), 2u);
  ASSERT_EQ(two.per_matcher.size(), 2u);
  for (size_t mi = 0; mi < 2; ++mi) {
    const SearchedMatches &a = one.per_matcher[mi], &b = two.per_matcher[mi];
    ASSERT_EQ(a.inliers.size(), 12u);
    EXPECT_GT(*std::max_element(a.inliers.begin(), a.inliers.end()),
              *std::min_element(a.inliers.begin(), a.inliers.end()))
        << "matcher " << mi << ": every hypothesis scored the same, the choice is not exercised";
    EXPECT_EQ(a.inliers, b.inliers) << "matcher " << mi;
    for (size_t k = 0; k < a.poses.size(); ++k) EXPECT_TRUE(a.poses[k] == b.poses[k]) << "matcher " << mi << ", hypothesis " << k;
    EXPECT_EQ(a.hypothesis, b.hypothesis) << "matcher " << mi;
    // The most inliers, ties to the earlier hypothesis (max_element's first maximum).
    EXPECT_EQ(a.hypothesis, std::max_element(a.inliers.begin(), a.inliers.end()) - a.inliers.begin());
    EXPECT_TRUE(a.rotation == b.rotation);
    EXPECT_TRUE(a.matches.src == b.matches.src && a.matches.tgt == b.matches.tgt) << "matcher " << mi;
    EXPECT_EQ(a.matches.score, b.matches.score) << "matcher " << mi;
    EXPECT_EQ(a.matches.src_index, b.matches.src_index) << "matcher " << mi;
    EXPECT_EQ(a.matches.tgt_index, b.matches.tgt_index) << "matcher " << mi;
    EXPECT_TRUE(a.src_nodes == b.src_nodes && a.tgt_nodes == b.tgt_nodes) << "matcher " << mi;
    EXPECT_GT(a.match_s, 0);
    EXPECT_GT(b.match_s, 0);
  }
}

// The shipped model handles 3DMatch pair 6 -> 0 (18 deg apart). Turned by a further 90 deg about
// x it is lost; the o24 search turns it back (the group holds the inverse) and registers it, and
// its correspondences are points of the input source (not of the turned copy).
TEST(RotationSearch, RecoversASourceTurnedByAGroupRotation) {
  const CotregModel model = cotreg_model_load(std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-small-v1t.bin");
  const Dataset ds = dataset_open(std::string(COTREG_DATA_DIR) + "/3dmatch");
  const PairEntry& e = ds.pairs.at(0);
  ASSERT_EQ(e.source_id, 6);
  ASSERT_EQ(e.target_id, 0);
  const Transform G = transform_from_rt(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix(),
                                        Eigen::Vector3d(0.3, -0.2, 0.1));
  const PointCloud source = transform_cloud(G, cloud_read(e.source)), target = cloud_read(e.target);
  const Transform T_gt = transform_compose(e.T, transform_inverse(G));

  LearnedRegisterOptions o;
  auto rre = [&](const RegisterResult& r) {
    return rotation_error_deg(r.T.topLeftCorner<3, 3>(), T_gt.topLeftCorner<3, 3>());
  };
  const RegisterResult plain = register_learned(model, source, target, o);
  EXPECT_GT(rre(plain), 15.0) << "the turned pair should be out of the model's reach without a search";

  o.rotation_search.group = RotationGroup::kOctahedral;
  int hypothesis = -1;
  const RegisterResult searched = register_learned(model, source, target, o, nullptr, &hypothesis);
  ASSERT_TRUE(searched.ok) << searched.status;
  EXPECT_LT(rre(searched), 10.0);
  EXPECT_LT(translation_error(searched.T.topRightCorner<3, 1>(), T_gt.topRightCorner<3, 1>()), 0.3);
  const Eigen::Matrix3d Rk = rotation_group(RotationGroup::kOctahedral).at(hypothesis);
  // The chosen hypothesis undoes most of the turn: Rk G is close to the identity (the pair's own
  // 18 deg aside).
  EXPECT_LT(angle_deg(Rk * G.topLeftCorner<3, 3>()), 45.0);
  // Correspondence indices refer to the voxelised input source.
  const PointCloud down = register_learned_voxelise(model, source);
  ASSERT_FALSE(searched.matches.corr.src.empty());
  for (size_t k = 0; k < searched.matches.corr.src.size(); ++k)
    ASSERT_LT(searched.matches.corr.src[k], down.points.rows());
  EXPECT_TRUE(searched.src.down.points == down.points);

  // The chosen hypothesis's superpoints come back to the input frame: each lies within one
  // superpoint voxel of an input point (turned the wrong way they would be metres off).
  CotregMatchOptions mnn;
  mnn.matcher = Matcher::kMutualNn;
  RotationSearchOptions so;
  so.group = RotationGroup::kOctahedral;
  const SearchedMatches sm = cotreg_match_rotation_search(model, down.points, register_learned_voxelise(model, target).points,
                                                          {mnn}, so).per_matcher.at(0);
  ASSERT_NE(sm.hypothesis, 0) << "the turned pair should pick a non-identity hypothesis";
  const auto& pyr = model.config.backbone.pyramid;
  for (Eigen::Index r = 0; r < sm.src_nodes.rows(); ++r)
    ASSERT_LT((down.points.rowwise() - sm.src_nodes.row(r)).rowwise().norm().minCoeff(), pyr.voxel(pyr.num_stages - 1))
        << "node " << r;
}

}  // namespace
}  // namespace cotreg
