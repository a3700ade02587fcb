#include "autograd/tensor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "tests/error_message.h"

namespace cotreg::ag {
namespace {

TEST(Tensor, ContiguousStridesAndNumel) {
  Tensor t = Tensor::zeros({2, 3, 4});
  EXPECT_EQ(t.ndim(), 3);
  EXPECT_EQ(t.numel(), 24);
  EXPECT_EQ(t.strides, Shape({12, 4, 1}));
  EXPECT_TRUE(t.is_contiguous());
  EXPECT_EQ(t.dim(-1), 4);
  EXPECT_FALSE(t.requires_grad());
}

TEST(Tensor, RejectsMoreThanFourDims) {
  EXPECT_THROW(Tensor::zeros({1, 2, 3, 4, 5}), Error);
}

TEST(Tensor, FromVectorChecksCount) {
  EXPECT_THROW(Tensor::from_vector({2, 2}, {1, 2, 3}), Error);
  Tensor t = Tensor::from_vector({2, 2}, {1, 2, 3, 4});
  EXPECT_EQ(t.data()[3], 4.f);
}

TEST(Tensor, ItemRequiresOneElement) {
  EXPECT_EQ(Tensor::scalar(3.f).item(), 3.f);
  EXPECT_THROW(Tensor::zeros({2}).item(), Error);
}

TEST(Tensor, CopiesShareDataAndGradSlot) {
  Tensor a = Tensor::zeros({3});
  a.set_requires_grad();
  Tensor b = a;
  b.data()[1] = 5.f;
  b.grad_data()[2] = 7.f;
  EXPECT_EQ(a.data()[1], 5.f);
  EXPECT_EQ(a.grad().data()[2], 7.f);
  Tensor c = a.clone();
  c.data()[1] = 1.f;
  EXPECT_EQ(a.data()[1], 5.f);
  EXPECT_FALSE(c.requires_grad());
}

TEST(Tensor, RandnIsSeededAndCastRoundTrips) {
  Tensor a = Tensor::randn({10}, 42), b = Tensor::randn({10}, 42), c = Tensor::randn({10}, 43);
  EXPECT_EQ(a.to_vector(), b.to_vector());
  EXPECT_NE(a.to_vector(), c.to_vector());
  TensorD d = a.cast<double>();
  for (int i = 0; i < 10; ++i) EXPECT_EQ(static_cast<float>(d.data()[i]), a.data()[i]);
}

TEST(Tensor, RandnHasTheRequestedStandardDeviation) {
  const TensorD x = TensorD::randn({20000}, 7, 0.1);
  double s = 0, s2 = 0;
  for (double v : x.to_vector()) {
    s += v;
    s2 += v * v;
  }
  const double mean = s / 20000, sd = std::sqrt(s2 / 20000 - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.005);   // 5 standard errors
  EXPECT_NEAR(sd, 0.1, 0.0025);    // ~5 standard errors of the sample sd (0.1 / sqrt(2 * 20000))
}

TEST(Tensor, UniformDrawsWithinItsBounds) {
  const TensorD x = TensorD::uniform({20000}, 8, 0.5, 1.5);
  double lo = 1e300, hi = -1e300, s = 0;
  for (double v : x.to_vector()) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
    s += v;
  }
  EXPECT_GE(lo, 0.5);
  EXPECT_LT(lo, 0.501);
  EXPECT_LT(hi, 1.5);
  EXPECT_GT(hi, 1.499);
  EXPECT_NEAR(s / 20000, 1.0, 0.011);  // 5 standard errors (1 / sqrt(12 * 20000))
}

TEST(Tensor, NonContiguousIsRejectedByKernels) {
  Tensor t = Tensor::zeros({2, 3});
  t.strides = {1, 2};  // a transposed view
  EXPECT_FALSE(t.is_contiguous());
  EXPECT_THROW(t.to_vector(), Error);
}

TEST(Tensor, CheckFiniteNamesTheTensor) {
  Tensor t = Tensor::zeros({3});
  t.set_name("feats");
  t.data()[1] = std::numeric_limits<float>::quiet_NaN();
  set_check_finite(true);
  const std::string msg = test::error_message([&] { check_finite(t, "myop"); });
  EXPECT_NE(msg.find("feats"), std::string::npos) << msg;
  EXPECT_NE(msg.find("myop"), std::string::npos) << msg;
  set_check_finite(false);
  EXPECT_NO_THROW(check_finite(t, "myop"));
  // -inf passes only where the op allows it (masked logits into softmax / logsumexp)
  set_check_finite(true);
  t.data()[1] = -std::numeric_limits<float>::infinity();
  EXPECT_THROW(check_finite(t, "myop"), Error);
  EXPECT_NO_THROW(check_finite(t, "softmax", /*allow_neg_inf=*/true));
  set_check_finite(false);
}

}  // namespace
}  // namespace cotreg::ag

namespace cotreg::ag {
namespace {

TEST(Tensor, MemoryStatsTrackLiveAndPeakBytes) {
  const int64_t base = memory_stats().live_bytes;
  memory_reset_peak();
  {
    Tensor a = Tensor::zeros({1000});
    a.set_requires_grad();
    a.grad_data();
    EXPECT_EQ(memory_stats().live_bytes - base, 8000);
  }
  EXPECT_EQ(memory_stats().live_bytes, base);
  EXPECT_EQ(memory_stats().peak_bytes - base, 8000);
}

TEST(Tensor, DimRejectsAnAxisOutsideTheShape) {
  const Tensor t = Tensor::zeros({2, 3, 4});
  EXPECT_EQ(t.dim(2), 4);
  EXPECT_EQ(t.dim(-3), 2);
  EXPECT_THROW(t.dim(3), Error);
  EXPECT_THROW(t.dim(-4), Error);
}

TEST(Tensor, RejectsANegativeDimension) {
  EXPECT_THROW(Tensor::zeros({2, -3}), Error);
  EXPECT_THROW(TensorD::empty({-1}), Error);
  EXPECT_EQ(Tensor::zeros({0, 3}).numel(), 0);
}

TEST(Tensor, CloneCopiesEveryValue) {
  const TensorD a = TensorD::randn({7, 5}, 3);
  const TensorD c = a.clone();
  EXPECT_NE(c.data(), a.data());
  EXPECT_EQ(c.shape, a.shape);
  EXPECT_EQ(c.to_vector(), a.to_vector());
}

// detach shares the values but not the autograd slot: no requires_grad, no gradient buffer, and
// a gradient written through the copy does not reach the original.
TEST(Tensor, DetachSharesValuesButNotTheGradient) {
  Tensor a = Tensor::from_vector({3}, {1, 2, 3});
  a.set_requires_grad();
  a.grad_data()[0] = 5.f;
  Tensor d = a.detach();
  EXPECT_EQ(d.data(), a.data());
  EXPECT_FALSE(d.requires_grad());
  EXPECT_FALSE(d.has_grad());
  d.grad_data()[0] = 9.f;
  EXPECT_EQ(a.grad().data()[0], 5.f);
}

}  // namespace
}  // namespace cotreg::ag
