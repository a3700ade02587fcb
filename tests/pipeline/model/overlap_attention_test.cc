#include "pipeline/model/overlap_attention.h"

#include <gtest/gtest.h>

#include <cmath>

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
  const PositionalGeometry g1 = positional_geometry(pts, 1, 5);
  EXPECT_EQ(g1.k, 0);
  EXPECT_THROW(positional_geometry(pts, 0, 5), Error);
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

TEST(OverlapAttention, RejectsWidthNotDivisibleByHeads) {
  EXPECT_THROW(overlap_attention_init<float>(10, 4, {AttentionKind::kSelf}, 0), Error);
}

}  // namespace
}  // namespace cotreg
