#include "autograd/ops/distance.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/autograd/test_util.h"

namespace cotreg::ag {
namespace {

using testing::expect_gradcheck;
using In = std::vector<TensorD>;

TEST(Cdist, MatchesNaiveDistances) {
  Tape t;
  TensorD x = TensorD::randn({5, 3}, 1), y = TensorD::randn({4, 3}, 2);
  TensorD d = cdist(t, x, y);
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 4; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += std::pow(x.data()[3 * i + k] - y.data()[3 * j + k], 2);
      EXPECT_NEAR(d.data()[4 * i + j], std::sqrt(s), 1e-12);
    }
}

TEST(Cdist, NearlyCoincidentFloatPointsGiveSmallDistancesNotNaN) {
  // |x|^2 + |y|^2 - 2 x.y for points up to ~400 from the origin moved by 1e-5 of their x (under
  // 4e-3): the true value (< 2e-5) is below float's rounding of the terms (|x|^2 up to ~1e5, ulp
  // 0.008-0.016), which lands below 0 for about half of them: clamped to 0, not sqrt(< 0).
  Tape t;
  Tensor x = Tensor::randn({300, 3}, 5, 100.f);
  Tensor y = x.clone();
  for (int i = 0; i < 300; ++i) y.data()[3 * i] += 1e-5f * y.data()[3 * i];
  const Tensor d = cdist(t, x, y);
  for (int i = 0; i < 300; ++i) {
    const float v = d.data()[i * 300 + i];
    EXPECT_TRUE(std::isfinite(v)) << i;
    EXPECT_LT(v, 0.5f) << i;  // |x|^2 up to ~1e5 here: a few float ulps (0.016) of it, square-rooted
  }
}

TEST(Cdist, BackwardMatchesFiniteDiff) {
  expect_gradcheck([](Tape& t, const In& in) { return cdist(t, in[0], in[1]); },
                   {TensorD::randn({5, 3}, 1), TensorD::randn({4, 3}, 2)});
}

TEST(Cdist, CoincidentPointsHaveZeroGradientNotNaN) {
  Tape t;
  TensorD x = TensorD::from_vector({1, 2}, {1.0, 2.0}).set_requires_grad();
  TensorD y = TensorD::from_vector({2, 2}, {1.0, 2.0, 4.0, 6.0});
  TensorD d = cdist(t, x, y);
  EXPECT_EQ(d.data()[0], 0.0);
  backward(t, d);
  EXPECT_NEAR(x.grad().data()[0], -0.6, 1e-12);  // only the second pair contributes
  EXPECT_NEAR(x.grad().data()[1], -0.8, 1e-12);
}

TEST(L2Normalize, UnitRowsAndSafeAtZero) {
  Tape t;
  TensorD x = TensorD::from_vector({2, 2}, {3, 4, 0, 0}).set_requires_grad();
  TensorD y = l2_normalize(t, x);
  EXPECT_EQ(y.to_vector(), std::vector<double>({0.6, 0.8, 0, 0}));
  backward(t, y);
  for (double g : x.grad().to_vector()) EXPECT_TRUE(std::isfinite(g));
}

TEST(L2Normalize, BackwardMatchesFiniteDiff) {
  expect_gradcheck([](Tape& t, const In& in) { return l2_normalize(t, in[0]); }, {TensorD::randn({4, 5}, 3)});
  // rows below eps are linear (x / eps)
  GradcheckOptions opt;
  opt.eps = 1e-9;
  opt.rtol = 1e-4;
  expect_gradcheck([](Tape& t, const In& in) { return l2_normalize(t, in[0], 1e-3); }, {TensorD::randn({2, 3}, 4, 1e-5)}, opt);
}

}  // namespace
}  // namespace cotreg::ag
