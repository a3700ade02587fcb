#include "autograd/ops/norm.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/autograd/test_util.h"

namespace cotreg::ag {
namespace {

using testing::expect_gradcheck;
using In = std::vector<TensorD>;

// The n values p[0], p[stride], ... have mean 0 and (biased) variance 1.
void expect_standardised(const double* p, int n, int stride) {
  double m = 0, v = 0;
  for (int k = 0; k < n; ++k) m += p[k * stride] / n;
  for (int k = 0; k < n; ++k) v += std::pow(p[k * stride] - m, 2) / n;
  EXPECT_NEAR(m, 0.0, 1e-12);
  EXPECT_NEAR(v, 1.0, 1e-9);
}

TEST(Norm, LayerNormRowsHaveZeroMeanUnitVariance) {
  Tape t;
  TensorD y = layer_norm(t, TensorD::randn({4, 16}, 1, 3.0), TensorD{}, TensorD{}, 1e-12);
  for (int r = 0; r < 4; ++r) expect_standardised(y.data() + 16 * r, 16, 1);
}

TEST(Norm, InstanceNormNormalisesEachChannelOverPoints) {
  Tape t;
  TensorD y = instance_norm(t, TensorD::randn({50, 3}, 2, 2.0), TensorD{}, TensorD{}, 1e-12);
  for (int c = 0; c < 3; ++c) expect_standardised(y.data() + c, 50, 3);
}

TEST(Norm, BadShapesAreClearErrors) {
  Tape t;
  EXPECT_THROW(group_norm(t, TensorD::zeros({4, 6}), 4, TensorD{}, TensorD{}), Error);  // 6 % 4
  EXPECT_THROW(layer_norm(t, TensorD::zeros({4, 6}), TensorD::zeros({5}), TensorD::zeros({5})), Error);
  EXPECT_THROW(layer_norm(t, TensorD::zeros({4, 6}), TensorD::zeros({6}), TensorD{}), Error);
  EXPECT_THROW(instance_norm(t, TensorD::zeros({6}), TensorD{}, TensorD{}), Error);
}

TEST(Norm, BackwardMatchesFiniteDiff) {
  TensorD w = TensorD::randn({6}, 10), b = TensorD::randn({6}, 11);
  expect_gradcheck([](Tape& t, const In& in) { return layer_norm(t, in[0], in[1], in[2]); },
                   {TensorD::randn({5, 6}, 1), w.clone(), b.clone()});
  expect_gradcheck([](Tape& t, const In& in) { return layer_norm(t, in[0], TensorD{}, TensorD{}); },
                   {TensorD::randn({2, 3, 6}, 2)});
  expect_gradcheck([](Tape& t, const In& in) { return instance_norm(t, in[0], in[1], in[2]); },
                   {TensorD::randn({7, 6}, 3), w.clone(), b.clone()});
  expect_gradcheck([](Tape& t, const In& in) { return instance_norm(t, in[0], TensorD{}, TensorD{}); },
                   {TensorD::randn({2, 7, 6}, 4)});
  expect_gradcheck([](Tape& t, const In& in) { return group_norm(t, in[0], 3, in[1], in[2]); },
                   {TensorD::randn({2, 5, 6}, 5), w.clone(), b.clone()});
}

}  // namespace
}  // namespace cotreg::ag
