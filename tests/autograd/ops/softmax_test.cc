#include "autograd/ops/softmax.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "autograd/ops/elementwise.h"
#include "autograd/ops/reduce.h"
#include "autograd/ops/select.h"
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

TEST(Softmax, LogSoftmaxOfAFullyMaskedInnerSliceIsMinusInfWithZeroGradientAsOnTheLastAxis) {
  // The same data over axis 0 of a (3, 2) (the strided path) and over the last axis of its
  // transpose (2, 3) (the rows path): column / row 1 fully masked, the other with one -inf.
  // The rows path gives log_softmax -inf and gradient 0 on the masked slice; the strided one
  // must too (it gave -inf - -inf = NaN, and NaN gradients), and the same values elsewhere.
  const double ninf = -std::numeric_limits<double>::infinity();
  const std::vector<double> rows = {0.1, ninf, 0.3, ninf, ninf, ninf};  // (2, 3), row 1 masked
  std::vector<double> cols(6);                                          // (3, 2): its transpose
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c) cols[2 * c + r] = rows[3 * r + c];
  // Upstream gradient 1 everywhere (sum_all), masked entries included: the last axis drops it.
  for (const bool masked_fill_first : {false, true}) {
    Tape t;
    TensorD a = TensorD::from_vector({2, 3}, rows), b = TensorD::from_vector({3, 2}, cols);
    a.set_requires_grad();
    b.set_requires_grad();
    TensorD ya = log_softmax(t, a, -1), yb = log_softmax(t, b, 0);
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 3; ++c)
        EXPECT_EQ(yb.data()[2 * c + r], ya.data()[3 * r + c]) << r << ", " << c;
    EXPECT_EQ(yb.data()[1], ninf);
    if (masked_fill_first) {  // the usual pattern: zero the -inf outputs, then reduce
      std::vector<uint8_t> ma(6), mb(6);
      for (int k = 0; k < 6; ++k) ma[k] = ya.data()[k] == ninf, mb[k] = yb.data()[k] == ninf;
      TensorD s = add(t, sum_all(t, masked_fill(t, ya, Mask::from_vector({2, 3}, ma), 0.0)),
                      sum_all(t, masked_fill(t, yb, Mask::from_vector({3, 2}, mb), 0.0)));
      backward(t, s);
    } else {
      TensorD s = add(t, sum_all(t, ya), sum_all(t, yb));
      backward(t, s);
    }
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 3; ++c) {
        const double ga = a.grad().data()[3 * r + c], gb = b.grad().data()[2 * c + r];
        EXPECT_TRUE(std::isfinite(gb)) << r << ", " << c;
        // The same formula in another summation order: a few ulp of values of order 1.
        EXPECT_NEAR(gb, ga, 1e-15) << r << ", " << c;
        if (r == 1) {
          EXPECT_EQ(gb, 0.0) << c;
        }
      }
  }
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
