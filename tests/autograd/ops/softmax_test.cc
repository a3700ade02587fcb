#include "autograd/ops/softmax.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "tests/autograd/test_util.h"

namespace cotreg::ag {
namespace {

using testing::expect_gradcheck;
using In = std::vector<TensorD>;

TEST(Softmax, RowsSumToOneAndAreStableForLargeLogits) {
  Tape t;
  TensorD x = TensorD::from_vector({2, 3}, {1000, 1001, 1002, -5, 0, 5});
  TensorD y = softmax(t, x, 1);
  for (int r = 0; r < 2; ++r) EXPECT_NEAR(y.data()[3 * r] + y.data()[3 * r + 1] + y.data()[3 * r + 2], 1.0, 1e-15);
  EXPECT_NEAR(y.data()[2], std::exp(2.0) / (1 + std::exp(1.0) + std::exp(2.0)), 1e-15);
  TensorD l = logsumexp(t, x, 1);
  EXPECT_NEAR(l.data()[0], 1002 + std::log(1 + std::exp(-1.0) + std::exp(-2.0)), 1e-12);
  TensorD ls = log_softmax(t, x, 1);
  EXPECT_NEAR(ls.data()[2], 1002 - l.data()[0], 1e-12);
}

TEST(Softmax, FullyMaskedRowGivesZerosNotNaN) {
  Tape t;
  const double ninf = -std::numeric_limits<double>::infinity();
  TensorD x = TensorD::from_vector({2, 2}, {ninf, ninf, 0.0, ninf});
  TensorD y = softmax(t, x, 1);
  EXPECT_EQ(y.to_vector(), std::vector<double>({0, 0, 1, 0}));
  EXPECT_EQ(logsumexp(t, x, 1).data()[0], ninf);
}

TEST(Softmax, FullyMaskedSliceAlongAnInnerAxisGivesZerosNotNaN) {
  // softmax over axis 0 of a (2, 2): column 1 all -inf (the strided path, not the rows one)
  Tape t;
  const double ninf = -std::numeric_limits<double>::infinity();
  TensorD x = TensorD::from_vector({2, 2}, {0.0, ninf, 0.0, ninf});
  TensorD y = softmax(t, x, 0);
  EXPECT_EQ(y.to_vector(), std::vector<double>({0.5, 0, 0.5, 0}));
}

TEST(Softmax, BackwardMatchesFiniteDiffOverEachAxis) {
  for (int axis : {0, 1, -1}) {
    TensorD x = TensorD::randn({3, 4, 5}, 20 + axis, 2.0);
    expect_gradcheck([axis](Tape& t, const In& in) { return softmax(t, in[0], axis); }, {x.clone()});
    expect_gradcheck([axis](Tape& t, const In& in) { return log_softmax(t, in[0], axis); }, {x.clone()});
    expect_gradcheck([axis](Tape& t, const In& in) { return logsumexp(t, in[0], axis, axis == 0); }, {x.clone()});
  }
}

TEST(Softmax, FloatMatchesDouble) {
  Tape t;
  TensorD xd = TensorD::randn({7, 33}, 3, 3.0);
  Tensor xf = xd.cast<float>();
  TensorD yd = softmax(t, xd, -1);
  Tensor yf = softmax(t, xf, -1);
  for (int64_t i = 0; i < yd.numel(); ++i) EXPECT_NEAR(yf.data()[i], yd.data()[i], 1e-6 * std::max(1.0, yd.data()[i]));
}

}  // namespace
}  // namespace cotreg::ag
