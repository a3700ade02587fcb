#include "autograd/ops/select.h"

#include <gtest/gtest.h>

#include "tests/autograd/test_util.h"

namespace cotreg::ag {
namespace {

using testing::expect_gradcheck;
using In = std::vector<TensorD>;

TEST(Select, MaskedFillBroadcastsTrailingMask) {
  Tape t;
  TensorD x = TensorD::from_vector({2, 1, 3}, {1, 2, 3, 4, 5, 6});
  Mask m = Mask::from_vector({1, 3}, {0, 1, 0});
  EXPECT_EQ(masked_fill(t, x, m, -9.0).to_vector(), std::vector<double>({1, -9, 3, 4, -9, 6}));
  EXPECT_THROW(masked_fill(t, x, Mask::from_vector({2}, {0, 1}), 0.0), Error);
}

TEST(Select, WhereValues) {
  Tape t;
  TensorD a = TensorD::from_vector({3}, {1, 2, 3}), b = TensorD::from_vector({3}, {-1, -2, -3});
  EXPECT_EQ(where(t, Mask::from_vector({3}, {1, 0, 1}), a, b).to_vector(), std::vector<double>({1, -2, 3}));
}

TEST(Select, BackwardMatchesFiniteDiff) {
  Mask m = Mask::from_vector({3, 4}, {0, 1, 0, 0, 1, 1, 0, 0, 0, 0, 0, 1});
  expect_gradcheck([m](Tape& t, const In& in) { return masked_fill(t, in[0], m, 5.0); }, {TensorD::randn({2, 3, 4}, 1)});
  expect_gradcheck([m](Tape& t, const In& in) { return where(t, m, in[0], in[1]); },
                   {TensorD::randn({3, 4}, 2), TensorD::randn({3, 4}, 3)});
}

}  // namespace
}  // namespace cotreg::ag
