#include "autograd/ops/reduce.h"

#include <gtest/gtest.h>

#include "tests/autograd/test_util.h"

namespace cotreg::ag {
namespace {

using testing::expect_gradcheck;
using In = std::vector<TensorD>;

TEST(Reduce, SumMeanMaxMinValues) {
  Tape t;
  TensorD x = TensorD::from_vector({2, 3}, {1, 5, 3, -4, 2, 0});
  EXPECT_EQ(sum(t, x, 0).to_vector(), std::vector<double>({-3, 7, 3}));
  EXPECT_EQ(sum(t, x, -1, true).shape, Shape({2, 1}));
  EXPECT_EQ(mean(t, x, 1).to_vector(), std::vector<double>({3, -2.0 / 3}));
  EXPECT_EQ(max(t, x, 1).to_vector(), std::vector<double>({5, 2}));
  EXPECT_EQ(min(t, x, 0).to_vector(), std::vector<double>({-4, 2, 0}));
  EXPECT_EQ(sum_all(t, x).item(), 7.0);
  EXPECT_EQ(sum_all(t, x).ndim(), 0);
  EXPECT_DOUBLE_EQ(mean_all(t, x).item(), 7.0 / 6);
}

TEST(Reduce, BackwardMatchesFiniteDiffOverEachAxis) {
  for (int axis : {0, 1, 2, -1}) {
    TensorD x = TensorD::randn({2, 3, 4}, 10 + axis);
    expect_gradcheck([axis](Tape& t, const In& in) { return sum(t, in[0], axis); }, {x.clone()});
    expect_gradcheck([axis](Tape& t, const In& in) { return mean(t, in[0], axis, true); }, {x.clone()});
    // random values have no ties, so max/min are differentiable there
    expect_gradcheck([axis](Tape& t, const In& in) { return max(t, in[0], axis); }, {x.clone()});
    expect_gradcheck([axis](Tape& t, const In& in) { return min(t, in[0], axis); }, {x.clone()});
  }
  expect_gradcheck([](Tape& t, const In& in) { return sum_all(t, in[0]); }, {TensorD::randn({3, 2}, 1)});
  expect_gradcheck([](Tape& t, const In& in) { return mean_all(t, in[0]); }, {TensorD::randn({3, 2}, 1)});
}

TEST(Reduce, MaxAndMinTiesSendGradientToFirstIndex) {
  for (const bool is_max : {true, false}) {
    Tape t;
    TensorD x = TensorD::from_vector({3}, is_max ? std::vector<double>{2, 2, 1} : std::vector<double>{1, 3, 1})
                    .set_requires_grad();
    TensorD m = is_max ? max(t, x, 0) : min(t, x, 0);
    backward(t, m);
    EXPECT_EQ(x.grad().to_vector(), std::vector<double>({1, 0, 0})) << (is_max ? "max" : "min");
  }
}

TEST(Reduce, BadAxisIsAClearError) {
  Tape t;
  EXPECT_THROW(sum(t, TensorD::zeros({2, 3}), 2), Error);
}

}  // namespace
}  // namespace cotreg::ag
