#include "autograd/ops/dropout.h"

#include <gtest/gtest.h>

#include "tests/autograd/test_util.h"

namespace cotreg::ag {
namespace {

using In = std::vector<TensorD>;

TEST(Dropout, SeededMaskKeepsExpectedFractionAndScales) {
  Tape t;
  TensorD x = TensorD::full({10000}, 1.0);
  TensorD y = dropout(t, x, 0.3, 7);
  int kept = 0;
  for (double v : y.to_vector()) {
    EXPECT_TRUE(v == 0.0 || std::abs(v - 1 / 0.7) < 1e-12);
    kept += v != 0.0;
  }
  EXPECT_NEAR(kept / 10000.0, 0.7, 0.02);
  EXPECT_EQ(dropout(t, x, 0.3, 7).to_vector(), y.to_vector());
  EXPECT_NE(dropout(t, x, 0.3, 8).to_vector(), y.to_vector());
  EXPECT_EQ(dropout(t, x, 0.3, 7, /*training=*/false).to_vector(), x.to_vector());
  EXPECT_THROW(dropout(t, x, 1.0, 7), Error);
}

TEST(Dropout, BackwardMatchesFiniteDiff) {
  testing::expect_gradcheck([](Tape& t, const In& in) { return dropout(t, in[0], 0.5, 3); }, {TensorD::randn({4, 5}, 1)});
}

}  // namespace
}  // namespace cotreg::ag
