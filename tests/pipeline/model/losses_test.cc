#include "pipeline/model/losses.h"

#include <gtest/gtest.h>

#include <cmath>

#include "autograd/gradcheck.h"
#include "autograd/ops.h"
#include "common/check.h"
#include "common/rng.h"

namespace cotreg {
namespace {

using ag::Tape;
using ag::TensorD;

double softplus_ref(double x) { return x > 0 ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x)); }

// One row, a positive at j = 0 and a negative at j = 1; no column has both, so the loss is
// half the row term: softplus(γ(dp - Δp)(dp - Op) + γ(Δn - dn)(On - dn)) / γ / 2.
TEST(CircleLoss, MatchesHandComputedValue) {
  Tape tape;
  const double dp = 0.9, dn = 0.5;
  const TensorD D = TensorD::from_vector({1, 2}, {dp, dn});
  CircleLossOptions o;
  CircleLossResult info;
  const TensorD loss = circle_loss(tape, D, std::vector<double>{1.0, 0.0}, {0, 1}, o, &info);
  const double g = o.log_scale;
  const double expect = softplus_ref(g * (dp - 0.1) * (dp - 0.1) + g * (1.4 - dn) * (1.4 - dn)) / g / 2;
  EXPECT_NEAR(loss.data()[0], expect, 1e-12);
  EXPECT_EQ(info.rows_used, 1);
  EXPECT_EQ(info.cols_used, 0);
}

// The coarse loss is overlap-weighted (Eq. 20): a positive's weight carries its overlap ratio, so
// two positives at the same distance with overlaps 1 and 0.25 enter the row's positive LSE as
// gamma r_k (d - dp)(d - Op) with r_k = 1 and 0.25. One row, negative at j = 2; no column has both.
TEST(CircleLoss, PositiveWeightsCarryTheOverlapRatio) {
  Tape tape;
  const double d1 = 0.8, d2 = 0.6, dn = 0.5;
  const TensorD D = TensorD::from_vector({1, 3}, {d1, d2, dn});
  CircleLossOptions o;
  const TensorD loss = circle_loss(tape, D, std::vector<double>{1.0, 0.25, 0.0}, {0, 0, 1}, o);
  const double g = o.log_scale;
  const double lp1 = g * 1.0 * (d1 - o.pos_margin) * (d1 - o.pos_optimal);
  const double lp2 = g * 0.25 * (d2 - o.pos_margin) * (d2 - o.pos_optimal);
  const double ln = g * (o.neg_margin - dn) * (o.neg_optimal - dn);
  const double expect = softplus_ref(std::log(std::exp(lp1) + std::exp(lp2)) + ln) / g / 2;
  EXPECT_NEAR(loss.data()[0], expect, 1e-12);
}

// Perfect features (positives at distance 0, negatives at 2) sit at the loss's minimum: every
// weight is 0, the gradient vanishes and the value is the constant log(1 + P·N)/γ per side.
TEST(CircleLoss, PerfectFeaturesGiveTheMinimumAndZeroGradient) {
  Tape tape;
  // 2 x 2: diagonal positives, off-diagonal negatives.
  TensorD D = TensorD::from_vector({2, 2}, {0.0, 2.0, 2.0, 0.0});
  D.set_requires_grad();
  CircleLossOptions o;
  TensorD loss = circle_loss(tape, D, std::vector<double>{1, 0, 0, 1}, {0, 1, 1, 0}, o);
  EXPECT_NEAR(loss.data()[0], std::log(2.0) / o.log_scale, 1e-12);  // ½(row + col), each log 2 / γ
  ag::backward(tape, loss);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(D.grad_data()[k], 0.0);

  Tape t2;
  const TensorD bad = TensorD::from_vector({2, 2}, {1.5, 0.2, 0.2, 1.5});  // swapped
  const TensorD l2 = circle_loss(t2, bad, std::vector<double>{1, 0, 0, 1}, {0, 1, 1, 0}, o);
  EXPECT_GT(l2.data()[0], 50 * loss.data()[0]);
}

TEST(CircleLoss, GradcheckWithWeightsHeldFixed) {
  // Features -> normalise -> cdist -> weighted circle loss, all in double.
  const int n = 5, m = 6;
  Rng rng(11);
  std::vector<double> wp(n * m, 0), wn(n * m, 0);
  std::vector<uint8_t> is_pos(n * m, 0), is_neg(n * m, 0);
  for (int k = 0; k < n * m; ++k) {
    const double u = rng.uniform();
    if (u < 0.3) {
      is_pos[k] = 1;
      wp[k] = rng.uniform(1.0, 10.0);
    } else if (u < 0.8) {
      is_neg[k] = 1;
      wn[k] = rng.uniform(1.0, 10.0);
    }
  }
  CircleLossOptions o;
  ag::GradcheckOptions gopt;
  gopt.kink_aware = true;
  auto f = [&](Tape& t, const std::vector<TensorD>& in) {
    const TensorD d = ag::cdist(t, ag::l2_normalize(t, in[0]), ag::l2_normalize(t, in[1]));
    return circle_loss_weighted(t, d, wp, wn, is_pos, is_neg, o);
  };
  const ag::GradcheckResult r = ag::gradcheck(f, {TensorD::randn({n, 4}, 1), TensorD::randn({m, 4}, 2)}, gopt);
  EXPECT_TRUE(r.ok) << r.report;
  EXPECT_GT(r.checked, 0);
}

// A row with a positive but no negative (row 1) is not a usable row: the loss and rows_used
// are row 0's alone, as with row 1 absent (the hand value of MatchesHandComputedValue).
TEST(CircleLoss, RowsWithPositivesButNoNegativeAreLeftOut) {
  Tape tape;
  const double dp = 0.9, dn = 0.5;
  const TensorD D = TensorD::from_vector({2, 2}, {dp, dn, 0.7, 0.3});
  CircleLossOptions o;
  CircleLossResult info;
  const TensorD loss = circle_loss(tape, D, std::vector<double>{1.0, 0.0, 1.0, 0.0}, {0, 1, 0, 0}, o, &info);
  const double g = o.log_scale;
  EXPECT_NEAR(loss.data()[0], softplus_ref(g * (dp - 0.1) * (dp - 0.1) + g * (1.4 - dn) * (1.4 - dn)) / g / 2, 1e-12);
  EXPECT_EQ(info.rows_used, 1);
  EXPECT_EQ(info.cols_used, 0);
}

TEST(CircleLoss, NoUsableRowOrColumnGivesZero) {
  Tape tape;
  const TensorD D = TensorD::from_vector({2, 2}, {0.5, 0.5, 0.5, 0.5});
  CircleLossResult info;
  const TensorD loss = circle_loss(tape, D, std::vector<double>{0, 0, 0, 0}, {1, 1, 1, 1}, {}, &info);
  EXPECT_EQ(loss.data()[0], 0.0);
  EXPECT_EQ(info.rows_used + info.cols_used, 0);
}

TEST(CircleLoss, RejectsBadShapesAndValues) {
  Tape tape;
  const TensorD D = TensorD::from_vector({2, 2}, {0.5, 0.5, 0.5, 0.5});
  EXPECT_THROW(circle_loss(tape, D, std::vector<double>{1, 0, 0}, {0, 1, 1, 0}, {}), Error);
  const TensorD bad = TensorD::from_vector({2, 2}, {0.5, NAN, 0.5, 0.5});
  EXPECT_THROW(circle_loss(tape, bad, std::vector<double>{1, 0, 0, 1}, {0, 1, 1, 0}, {}), Error);
  CircleLossOptions o;
  o.log_scale = 0;
  EXPECT_THROW(o.validate(), Error);
}

// o = (ratio_pq + ratio_qp^T) / 2 = [[0.2, 0.035], [0, 0.04]] at the paper's 10 %: (0, 0) is a
// positive of weight 0.2, (1, 0) the only negative (no overlap either way), the rest ignored
// (some overlap, below 10 %).
TEST(CircleLabels, CoarsePositivesAreSymmetricOverlapAtLeastTenPercentNegativesNone) {
  Eigen::MatrixXf pq(2, 2), qp(2, 2);
  pq << 0.3f, 0.05f, 0.0f, 0.08f;
  qp << 0.1f, 0.0f, 0.02f, 0.0f;
  const CircleLabels l = coarse_circle_labels(pq, qp, 0.1);
  ASSERT_EQ(l.pos_weight.size(), 4u);
  EXPECT_NEAR(l.pos_weight[0], 0.2f, 1e-7);
  EXPECT_EQ(l.pos_weight[1], 0.0f);
  EXPECT_EQ(l.pos_weight[2], 0.0f);
  EXPECT_EQ(l.pos_weight[3], 0.0f);
  EXPECT_EQ(l.neg, (std::vector<uint8_t>{0, 0, 1, 0}));
  // exactly at the threshold is a positive ("at least"): 0.25 is exact in float
  Eigen::MatrixXf at(1, 1);
  at << 0.25f;
  EXPECT_EQ(coarse_circle_labels(at, at, 0.25).pos_weight, (std::vector<float>{0.25f}));
  EXPECT_THROW(coarse_circle_labels(pq, Eigen::MatrixXf(3, 2), 0.1), Error);
  EXPECT_THROW(coarse_circle_labels(pq, qp, 0.0), Error);
}

// Target points 2, 5 and 20 cm from the moved source point at 3DMatch's r_p = 3.75 cm, r_n = 10
// cm: a positive, an ignored pair (the safe band) and a negative; P and Q index the clouds.
TEST(CircleLabels, FinePositivesWithinRpNegativesBeyondRn) {
  PointsF moved(2, 3), tgt(4, 3);
  moved << 9, 9, 9, 1, 0, 0;
  tgt << 7, 7, 7, 1.02f, 0, 0, 1, 0.05f, 0, 1, 0, 0.2f;
  const CircleLabels l = fine_circle_labels(moved, {1}, tgt, {1, 2, 3}, 0.0375, 0.10);
  EXPECT_EQ(l.pos_weight, (std::vector<float>{1, 0, 0}));
  EXPECT_EQ(l.neg, (std::vector<uint8_t>{0, 0, 1}));
  EXPECT_THROW(fine_circle_labels(moved, {1}, tgt, {1}, 0.2, 0.1), Error);
  EXPECT_THROW(fine_circle_labels(moved, {2}, tgt, {1}, 0.0375, 0.1), Error);  // no source point 2
  EXPECT_THROW(fine_circle_labels(moved, {1}, tgt, {-1}, 0.0375, 0.1), Error);
}

TEST(BceWithLogits, MatchesDefinitionIncludingSoftLabels) {
  Tape tape;
  const std::vector<double> x = {-30.0, -1.0, 0.0, 2.5, 40.0};
  const std::vector<double> y = {0.0, 1.0, 0.5, 0.25, 1.0};
  const TensorD loss = bce_with_logits(tape, TensorD::from_vector({5}, x), y);
  double expect = 0;
  for (int i = 0; i < 5; ++i) {
    const double p = 1 / (1 + std::exp(-x[i]));
    const double lp = x[i] < -20 ? x[i] : std::log(p);
    const double l1p = x[i] > 20 ? -x[i] : std::log1p(-p);
    expect += -(y[i] * lp + (1 - y[i]) * l1p);
  }
  EXPECT_NEAR(loss.data()[0], expect / 5, 1e-9);
}

TEST(BceWithLogits, Gradcheck) {
  const std::vector<double> y = {0.0, 1.0, 0.3, 0.9, 0.5, 0.0};
  auto f = [&](Tape& t, const std::vector<TensorD>& in) { return bce_with_logits(t, in[0], y); };
  const ag::GradcheckResult r = ag::gradcheck(f, {TensorD::randn({6}, 5, 3.0)});
  EXPECT_TRUE(r.ok) << r.report;
}

TEST(BceWithLogits, RejectsBadLabels) {
  Tape tape;
  EXPECT_THROW(bce_with_logits(tape, TensorD::from_vector({2}, {0.0, 1.0}), {0.0, 1.5}), Error);
  EXPECT_THROW(bce_with_logits(tape, TensorD::from_vector({2}, {0.0, 1.0}), {0.0}), Error);
}

}  // namespace
}  // namespace cotreg
