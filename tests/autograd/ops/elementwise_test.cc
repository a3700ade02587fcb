#include "autograd/ops/elementwise.h"

#include <gtest/gtest.h>

#include <cmath>

#include "autograd/ops/reduce.h"
#include "autograd/tape.h"
#include "tests/autograd/test_util.h"
#include "tests/error_message.h"

namespace cotreg::ag {
namespace {

using testing::expect_gradcheck;
using In = std::vector<TensorD>;

TEST(Elementwise, BroadcastShapes) {
  EXPECT_EQ(broadcast_shape({4, 1, 3}, {5, 1}), Shape({4, 5, 3}));
  EXPECT_EQ(broadcast_shape({3}, {}), Shape({3}));
  EXPECT_THROW(broadcast_shape({2, 3}, {4}), Error);
}

TEST(Elementwise, AddBroadcastForwardValues) {
  Tape t;
  TensorD a = TensorD::from_vector({2, 3}, {1, 2, 3, 4, 5, 6});
  TensorD b = TensorD::from_vector({3}, {10, 20, 30});
  TensorD c = add(t, a, b);
  EXPECT_EQ(c.to_vector(), std::vector<double>({11, 22, 33, 14, 25, 36}));
  TensorD col = TensorD::from_vector({2, 1}, {100, 200});
  EXPECT_EQ(sub(t, a, col).to_vector(), std::vector<double>({-99, -98, -97, -196, -195, -194}));
}

TEST(Elementwise, ShapeMismatchIsAClearError) {
  Tape t;
  const std::string msg = test::error_message([&] {
    add(t, TensorD::zeros({2, 3}), TensorD::zeros({4}));
  });
  EXPECT_NE(msg.find("(2, 3) and (4)"), std::string::npos) << msg;
}

TEST(Elementwise, NaNInputRejectedWhenDebugCheckOn) {
  Tape t;
  TensorD a = TensorD::zeros({2});
  a.data()[0] = NAN;
  set_check_finite(true);
  EXPECT_THROW(exp(t, a), Error);
  set_check_finite(false);
  EXPECT_NO_THROW(exp(t, a));
}

TEST(Elementwise, BinaryOpsBackwardMatchFiniteDiff) {
  for (auto op : {add<double>, sub<double>, mul<double>}) {
    expect_gradcheck([op](Tape& t, const In& in) { return op(t, in[0], in[1]); },
                     {TensorD::randn({3, 4}, 1), TensorD::randn({3, 4}, 2)});
    expect_gradcheck([op](Tape& t, const In& in) { return op(t, in[0], in[1]); },
                     {TensorD::randn({2, 3, 4}, 3), TensorD::randn({3, 1}, 4)});  // broadcast b
    expect_gradcheck([op](Tape& t, const In& in) { return op(t, in[0], in[1]); },
                     {TensorD::randn({1, 4}, 5), TensorD::randn({2, 3, 1}, 6)});  // both broadcast
  }
  expect_gradcheck([](Tape& t, const In& in) { return div(t, in[0], in[1]); },
                   {TensorD::randn({2, 3, 4}, 7), TensorD::uniform({4}, 8, 0.5, 2.0)});
}

TEST(Elementwise, UnaryOpsBackwardMatchFiniteDiff) {
  TensorD x = TensorD::randn({3, 5}, 11);
  TensorD pos = TensorD::uniform({3, 5}, 12, 0.2, 3.0);
  expect_gradcheck([](Tape& t, const In& in) { return neg(t, in[0]); }, {x.clone()});
  expect_gradcheck([](Tape& t, const In& in) { return scale(t, in[0], 2.5); }, {x.clone()});
  expect_gradcheck([](Tape& t, const In& in) { return add_scalar(t, in[0], 2.5); }, {x.clone()});
  expect_gradcheck([](Tape& t, const In& in) { return exp(t, in[0]); }, {x.clone()});
  expect_gradcheck([](Tape& t, const In& in) { return log(t, in[0]); }, {pos.clone()});
  expect_gradcheck([](Tape& t, const In& in) { return sqrt(t, in[0]); }, {pos.clone()});
  expect_gradcheck([](Tape& t, const In& in) { return pow(t, in[0], 2.7); }, {pos.clone()});
  expect_gradcheck([](Tape& t, const In& in) { return pow(t, in[0], 3.0); }, {x.clone()});
  expect_gradcheck([](Tape& t, const In& in) { return sigmoid(t, in[0]); }, {TensorD::randn({3, 5}, 13, 5.0)});
  expect_gradcheck([](Tape& t, const In& in) { return tanh(t, in[0]); }, {x.clone()});
  expect_gradcheck([](Tape& t, const In& in) { return softplus(t, in[0], 2.0, 20.0); }, {x.clone()});
}

TEST(Elementwise, KinkedOpsBackwardMatchFiniteDiffAwayFromKinks) {
  GradcheckOptions opt;
  opt.kink_aware = true;
  TensorD x = TensorD::from_vector({8}, {-2.0, -0.5, 0.0, 0.3, 1.0, 1.5, -1.0, 2.0});
  expect_gradcheck([](Tape& t, const In& in) { return abs(t, in[0]); }, {x.clone()}, opt);
  expect_gradcheck([](Tape& t, const In& in) { return relu(t, in[0]); }, {x.clone()}, opt);
  expect_gradcheck([](Tape& t, const In& in) { return leaky_relu(t, in[0], 0.1); }, {x.clone()}, opt);
  expect_gradcheck([](Tape& t, const In& in) { return clamp(t, in[0], -1.0, 1.0); }, {x.clone()}, opt);
}

TEST(Elementwise, LeakyReluAndSoftplusValues) {
  Tape t;
  TensorD x = TensorD::from_vector({3}, {-2.0, 0.0, 3.0});
  EXPECT_EQ(leaky_relu(t, x, 0.1).to_vector(), std::vector<double>({-0.2, 0.0, 3.0}));
  TensorD sp = softplus(t, TensorD::from_vector({2}, {0.0, 50.0}));
  EXPECT_NEAR(sp.data()[0], std::log(2.0), 1e-15);
  EXPECT_EQ(sp.data()[1], 50.0);  // linear regime above the threshold
  // beta 2: softplus(x) = log(1 + exp(2x)) / 2, linear (x, not beta x) once beta x > 20
  TensorD sb = softplus(t, TensorD::from_vector({2}, {0.5, 15.0}), 2.0, 20.0);
  EXPECT_NEAR(sb.data()[0], std::log1p(std::exp(1.0)) / 2, 1e-15);
  EXPECT_EQ(sb.data()[1], 15.0);
}

// x reaches the output through two unary ops and directly: the gradients add up.
TEST(Elementwise, UnaryBackwardAddsToAnInputUsedTwice) {
  expect_gradcheck(
      [](Tape& t, const In& in) { return add(t, add(t, exp(t, in[0]), tanh(t, in[0])), in[0]); },
      {TensorD::randn({3, 4}, 21)});
}

// Above the threshold softplus is x itself, so its gradient is 1 (not beta); below it sigmoid(beta
// x).
TEST(Elementwise, SoftplusGradientIsOneInTheLinearRegime) {
  Tape t;
  TensorD x = TensorD::from_vector({3}, {15.0, 12.0, -0.3});
  x.set_requires_grad();
  TensorD loss = sum_all(t, softplus(t, x, 2.0, 20.0));
  backward(t, loss);
  const TensorD g = x.grad();
  EXPECT_NEAR(g.data()[0], 1.0, 1e-12);  // beta x = 30 > 20
  EXPECT_NEAR(g.data()[1], 1.0, 1e-12);  // beta x = 24 > 20
  EXPECT_NEAR(g.data()[2], 1.0 / (1.0 + std::exp(0.6)), 1e-12);
}

// pow(x, 0) = 1 is constant: zero gradient everywhere, also at x = 0 (not 0 * 0^-1 = NaN).
TEST(Elementwise, PowZeroHasAZeroGradientAtZero) {
  Tape t;
  TensorD x = TensorD::from_vector({2}, {0.0, 2.0});
  x.set_requires_grad();
  TensorD loss = sum_all(t, pow(t, x, 0.0));
  backward(t, loss);
  EXPECT_EQ(x.grad().to_vector(), std::vector<double>({0.0, 0.0}));
}

TEST(Elementwise, NaNInEitherInputOfABinaryOpRejectedWhenDebugCheckOn) {
  Tape t;
  TensorD ok = TensorD::zeros({2}), bad = TensorD::zeros({2});
  bad.data()[1] = NAN;
  set_check_finite(true);
  EXPECT_THROW(add(t, bad, ok), Error);
  EXPECT_THROW(mul(t, ok, bad), Error);
  set_check_finite(false);
}

}  // namespace
}  // namespace cotreg::ag
