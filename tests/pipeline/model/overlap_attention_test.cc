#include "pipeline/model/overlap_attention.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Geometry>

#include "autograd/gradcheck.h"
#include "autograd/ops.h"
#include "common/check.h"

namespace cotreg {
namespace {

using ag::Tape;
using ag::TensorD;

// Four points of a unit square around the origin plus a far point: the centroid, distances and
// neighbour angles are known in closed form.
TEST(PositionalGeometry, HandComputedDistancesAndAngles) {
  const float pts[] = {1, 0, 0, 0, 1, 0, -1, 0, 0, 0, -1, 0};
  const PositionalGeometry g = positional_geometry(pts, 4, 2);
  ASSERT_EQ(g.k, 2);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(g.dist[i], 1.0, 1e-7);
  // Each point's two nearest others are its square neighbours, both at 90 degrees.
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(g.angle[i], M_PI / 2, 1e-6);
  // Eq. 15 measures from the centroid: the same square moved by (5, -3, 2) gives the same
  // distances and angles (about the origin its angles would be a few degrees).
  float moved[12];
  for (int i = 0; i < 4; ++i)
    for (int d = 0; d < 3; ++d) moved[3 * i + d] = pts[3 * i + d] + (d == 0 ? 5.0f : d == 1 ? -3.0f : 2.0f);
  const PositionalGeometry gm = positional_geometry(moved, 4, 2);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(gm.dist[i], 1.0, 1e-6);
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(gm.angle[i], M_PI / 2, 1e-6);
  const PositionalGeometry g1 = positional_geometry(pts, 1, 5);
  EXPECT_EQ(g1.k, 0);
  EXPECT_THROW(positional_geometry(pts, 0, 5), Error);
}

// Against a brute-force reference on 12 random points, k = 3: the centroid distances and the
// angles to each point's 3 nearest other points, in order (Eq. 15).
TEST(PositionalGeometry, MatchesBruteForceNearestOthers) {
  std::vector<float> pts(36);
  uint32_t s = 12345;
  for (float& v : pts) v = float((s = s * 1664525u + 1013904223u) >> 8) / float(1 << 24) - 0.5f;
  const PositionalGeometry g = positional_geometry(pts.data(), 12, 3);
  ASSERT_EQ(g.k, 3);
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (int i = 0; i < 12; ++i) c += Eigen::Vector3d(pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]) / 12.0;
  for (int i = 0; i < 12; ++i) {
    const Eigen::Vector3d a = Eigen::Vector3d(pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]) - c;
    EXPECT_NEAR(g.dist[i], a.norm(), 1e-6);
    std::vector<std::pair<float, int>> by_dist;
    for (int j = 0; j < 12; ++j) {
      if (j == i) continue;
      float d2 = 0;
      for (int d = 0; d < 3; ++d) d2 += (pts[3 * i + d] - pts[3 * j + d]) * (pts[3 * i + d] - pts[3 * j + d]);
      by_dist.push_back({d2, j});
    }
    std::sort(by_dist.begin(), by_dist.end());
    for (int w = 0; w < 3; ++w) {
      const int j = by_dist[w].second;
      const Eigen::Vector3d b = Eigen::Vector3d(pts[3 * j], pts[3 * j + 1], pts[3 * j + 2]) - c;
      EXPECT_NEAR(g.angle[i * 3 + w], std::atan2(a.cross(b).norm(), a.dot(b)), 1e-6) << i << " " << w;
    }
  }
}

TEST(PositionalEncoding, GradcheckThroughBothMlps) {
  const float pts[] = {0.1f, 0.2f, 0.0f, 0.5f, -0.3f, 0.2f, -0.4f, 0.1f, 0.3f, 0.2f, 0.6f, -0.5f, -0.1f, -0.2f, 0.4f};
  const PositionalGeometry geom = positional_geometry(pts, 5, 3);
  PositionalEncodingT<double> pe = positional_encoding_init<double>(6, 3, 1);
  auto f = [&](Tape& t, const std::vector<TensorD>& in) {
    PositionalEncodingT<double> p = pe;
    p.dist_linear.weight = in[0];
    p.dist_linear.bias = in[1];
    p.angle_linear.weight = in[2];
    p.angle_linear.bias = in[3];
    return positional_encoding_forward(t, p, geom);
  };
  ag::GradcheckOptions opt;
  opt.kink_aware = true;  // ReLU and max
  const ag::GradcheckResult r = ag::gradcheck(
      f, {pe.dist_linear.weight.clone(), pe.dist_linear.bias.clone(), pe.angle_linear.weight.clone(),
          pe.angle_linear.bias.clone()}, opt);
  EXPECT_TRUE(r.ok) << r.report;
  EXPECT_GT(r.checked, 10);
}

// f_pos = relu(varphi(d)) + max_k relu(phi(angle_k)) (Eq. 15-16): width 1, varphi(d) = 2d,
// phi(a) = a - 1 on the square, whose two angles per point are both pi / 2.
TEST(PositionalEncoding, HandComputedWithAMaxOverNeighbours) {
  const float pts[] = {1, 0, 0, 0, 1, 0, -1, 0, 0, 0, -1, 0};
  const PositionalGeometry geom = positional_geometry(pts, 4, 2);
  PositionalEncodingT<double> pe = positional_encoding_init<double>(1, 2, 1);
  pe.dist_linear.weight = TensorD::from_vector({1, 1}, {2.0});
  pe.dist_linear.bias = TensorD::from_vector({1}, {0.0});
  pe.angle_linear.weight = TensorD::from_vector({1, 1}, {1.0});
  pe.angle_linear.bias = TensorD::from_vector({1}, {-1.0});
  Tape tape;
  const TensorD out = positional_encoding_forward(tape, pe, geom);
  ASSERT_EQ(out.numel(), 4);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(out.data()[i], 2.0 + (M_PI / 2 - 1), 1e-6);  // a sum would add it twice
  // varphi(d) = -2d < 0: its ReLU gives 0 (the paper's Linear + ReLU), only the angle term is left
  pe.dist_linear.weight = TensorD::from_vector({1, 1}, {-2.0});
  const TensorD neg = positional_encoding_forward(tape, pe, geom);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(neg.data()[i], M_PI / 2 - 1, 1e-6);
}

TEST(OverlapAttention, GradcheckSelfCrossSelf) {
  const std::vector<AttentionKind> kinds = {AttentionKind::kSelf, AttentionKind::kCross, AttentionKind::kSelf};
  const OverlapAttentionT<double> m = overlap_attention_init<double>(8, 2, kinds, 3);
  // A scalar of both outputs and the overlap head, so every path is checked.
  auto g = [&](Tape& t, const std::vector<TensorD>& in) {
    TensorD fp = in[0], fq = in[1];
    overlap_attention_forward(t, m, fp, fq);
    return ag::add(t, ag::sum_all(t, ag::mul(t, fp, fp)),
                   ag::add(t, ag::sum_all(t, fq), ag::sum_all(t, overlap_score_logits(t, m, fq))));
  };
  ag::GradcheckOptions opt;
  opt.kink_aware = true;  // LeakyReLU
  opt.eps = 1e-5;
  opt.rtol = 1e-4;
  const ag::GradcheckResult r = ag::gradcheck(g, {TensorD::randn({5, 8}, 4), TensorD::randn({4, 8}, 5)}, opt);
  EXPECT_TRUE(r.ok) << r.report;
  EXPECT_GT(r.checked, 30);
}

// Self/cross attention and instance norm treat points as a set: permuting the source rows
// permutes the source output rows and leaves the target output unchanged.
TEST(OverlapAttention, EquivariantToPointOrder) {
  const std::vector<AttentionKind> kinds = {AttentionKind::kSelf, AttentionKind::kCross};
  const OverlapAttentionT<double> m = overlap_attention_init<double>(8, 4, kinds, 9);
  Tape tape;
  TensorD fp = TensorD::randn({6, 8}, 1), fq = TensorD::randn({5, 8}, 2);
  const std::vector<int64_t> perm = {3, 0, 5, 1, 4, 2};
  TensorD fp2 = ag::index_select(tape, fp, ag::Index::from_vector({6}, perm));
  TensorD fq2 = fq.clone();
  overlap_attention_forward(tape, m, fp, fq);
  overlap_attention_forward(tape, m, fp2, fq2);
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 8; ++c) EXPECT_NEAR(fp2.data()[r * 8 + c], fp.data()[perm[r] * 8 + c], 1e-12);
  for (int k = 0; k < 40; ++k) EXPECT_NEAR(fq2.data()[k], fq.data()[k], 1e-12);
}

// Both clouds are updated from the previous layer's features of both (the target's cross
// attention sees the source before this layer's update, as the source's sees the target), so the
// module treats the two clouds alike: swapping them swaps the outputs.
TEST(OverlapAttention, SwappingTheCloudsSwapsTheOutputs) {
  const std::vector<AttentionKind> kinds = {AttentionKind::kSelf, AttentionKind::kCross, AttentionKind::kCross};
  const OverlapAttentionT<double> m = overlap_attention_init<double>(8, 2, kinds, 5);
  Tape tape;
  TensorD fp = TensorD::randn({6, 8}, 1), fq = TensorD::randn({5, 8}, 2);
  TensorD sp = fq.clone(), sq = fp.clone();
  overlap_attention_forward(tape, m, fp, fq);
  overlap_attention_forward(tape, m, sp, sq);
  ASSERT_EQ(sp.numel(), fq.numel());
  ASSERT_EQ(sq.numel(), fp.numel());
  for (int64_t k = 0; k < fq.numel(); ++k) EXPECT_NEAR(sp.data()[k], fq.data()[k], 1e-12);
  for (int64_t k = 0; k < fp.numel(); ++k) EXPECT_NEAR(sq.data()[k], fp.data()[k], 1e-12);
}

// Each layer is residual, F <- F + g([F, message]) (Sec. 3.4): with g's linear weights zeroed
// its columns are constant, instance norm maps them to 0 and so does LeakyReLU, and every layer,
// self or cross, passes its input through unchanged.
TEST(OverlapAttention, LayersAreResidual) {
  const std::vector<AttentionKind> kinds = {AttentionKind::kSelf, AttentionKind::kCross};
  OverlapAttentionT<double> m = overlap_attention_init<double>(8, 2, kinds, 6);
  for (auto& l : m.layers) l.g.linear.weight = TensorD::zeros(l.g.linear.weight.shape);
  Tape tape;
  const TensorD p0 = TensorD::randn({6, 8}, 1), q0 = TensorD::randn({5, 8}, 2);
  TensorD fp = p0.clone(), fq = q0.clone();
  overlap_attention_forward(tape, m, fp, fq);
  for (int64_t k = 0; k < fp.numel(); ++k) EXPECT_NEAR(fp.data()[k], p0.data()[k], 1e-12);
  for (int64_t k = 0; k < fq.numel(); ++k) EXPECT_NEAR(fq.data()[k], q0.data()[k], 1e-12);
}

// g reads [F | message]: with the weights of its second half (the message) zeroed, a cross layer
// passes F + g([F | 0]), which does not depend on the other cloud at all.
TEST(OverlapAttention, TheUpdateReadsTheFeaturesThenTheMessage) {
  OverlapAttentionT<double> m = overlap_attention_init<double>(8, 2, {AttentionKind::kCross}, 7);
  TensorD w = m.layers[0].g.linear.weight.clone();  // (8, 16)
  for (int r = 0; r < 8; ++r)
    for (int c = 8; c < 16; ++c) w.data()[r * 16 + c] = 0;
  m.layers[0].g.linear.weight = w;
  Tape tape;
  const TensorD p0 = TensorD::randn({6, 8}, 1);
  TensorD a = p0.clone(), qa = TensorD::randn({5, 8}, 2), b = p0.clone(), qb = TensorD::randn({7, 8}, 3);
  overlap_attention_forward(tape, m, a, qa);
  overlap_attention_forward(tape, m, b, qb);
  double moved = 0;
  for (int64_t k = 0; k < a.numel(); ++k) {
    EXPECT_NEAR(a.data()[k], b.data()[k], 1e-12);
    moved = std::max(moved, std::abs(a.data()[k] - p0.data()[k]));
  }
  EXPECT_GT(moved, 1e-3);  // the layer did update F
}

TEST(OverlapAttention, RejectsWidthNotDivisibleByHeads) {
  EXPECT_THROW(overlap_attention_init<float>(10, 4, {AttentionKind::kSelf}, 0), Error);
}

}  // namespace
}  // namespace cotreg
