#include "autograd/ops/index.h"

#include <gtest/gtest.h>

#include "tests/autograd/test_util.h"

namespace cotreg::ag {
namespace {

using testing::expect_gradcheck;
using In = std::vector<TensorD>;

TEST(Index, IndexSelectGathersNeighbourRowsWithPadding) {
  Tape t;
  TensorD x = TensorD::from_vector({3, 2}, {0, 1, 10, 11, 20, 21});
  Index nb = Index::from_vector({2, 2}, {2, 3, 0, 2});  // 3 = shadow (padding) neighbour
  TensorD y = index_select(t, x, nb, /*pad_index=*/3);
  EXPECT_EQ(y.shape, Shape({2, 2, 2}));
  EXPECT_EQ(y.to_vector(), std::vector<double>({20, 21, 0, 0, 0, 1, 20, 21}));
  EXPECT_THROW(index_select(t, x, nb), Error);                                   // 3 out of range without padding
  EXPECT_THROW(index_select(t, x, Index::from_vector({1}, {-1})), Error);
}

TEST(Index, GatherAndScatterAddValues) {
  Tape t;
  TensorD x = TensorD::from_vector({2, 3}, {0, 1, 2, 3, 4, 5});
  EXPECT_EQ(gather(t, x, 1, Index::from_vector({2, 2}, {2, 0, 1, 1})).to_vector(), std::vector<double>({2, 0, 4, 4}));
  TensorD src = TensorD::from_vector({3, 2}, {1, 2, 3, 4, 5, 6});
  TensorD s = scatter_add(t, src, Index::from_vector({3}, {1, 9, 1}), 2, /*pad_index=*/9);
  EXPECT_EQ(s.to_vector(), std::vector<double>({0, 0, 6, 8}));
  EXPECT_THROW(scatter_add(t, src, Index::from_vector({3}, {1, 2, 0}), 2), Error);
}

TEST(Index, BackwardMatchesFiniteDiffWithRepeatsAndPadding) {
  Index nb = Index::from_vector({3, 4}, {0, 1, 4, 1, 2, 2, 3, 0, 4, 4, 3, 1});  // repeats; 4 = pad
  expect_gradcheck([nb](Tape& t, const In& in) { return index_select(t, in[0], nb, 4); }, {TensorD::randn({4, 3}, 1)});
  Index g = Index::from_vector({2, 2, 3}, {0, 2, 1, 1, 1, 0, 2, 2, 2, 0, 1, 0});
  expect_gradcheck([g](Tape& t, const In& in) { return gather(t, in[0], 1, g); }, {TensorD::randn({2, 3, 3}, 2)});
  // gather with the same source position picked several times along the axis (column 0: 0, 0, 0)
  Index gr = Index::from_vector({1, 3, 2}, {0, 1, 0, 1, 0, 0});
  expect_gradcheck([gr](Tape& t, const In& in) { return gather(t, in[0], 1, gr); }, {TensorD::randn({1, 2, 2}, 4)});
  Index sc = Index::from_vector({5}, {1, 0, 1, 7, 2});
  expect_gradcheck([sc](Tape& t, const In& in) { return scatter_add(t, in[0], sc, 3, 7); }, {TensorD::randn({5, 2}, 3)});
}

}  // namespace
}  // namespace cotreg::ag
