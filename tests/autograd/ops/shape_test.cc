#include "autograd/ops/shape.h"

#include <gtest/gtest.h>

#include "autograd/ops/elementwise.h"

#include "tests/autograd/test_util.h"

namespace cotreg::ag {
namespace {

using testing::expect_gradcheck;
using In = std::vector<TensorD>;

TEST(Shape, ReshapeIsAViewAndInfersMinusOne) {
  Tape t;
  TensorD x = TensorD::randn({2, 6}, 1);
  TensorD y = reshape(t, x, {3, -1});
  EXPECT_EQ(y.shape, Shape({3, 4}));
  EXPECT_EQ(y.storage.get(), x.storage.get());
  EXPECT_THROW(reshape(t, x, {5, -1}), Error);
  EXPECT_THROW(reshape(t, x, {-1, -1}), Error);
}

TEST(Shape, PermuteValues) {
  Tape t;
  TensorD x = TensorD::from_vector({2, 3}, {0, 1, 2, 3, 4, 5});
  EXPECT_EQ(transpose(t, x, 0, 1).to_vector(), std::vector<double>({0, 3, 1, 4, 2, 5}));
  TensorD z = TensorD::randn({2, 3, 4}, 2);
  TensorD p = permute(t, z, {2, 0, 1});
  EXPECT_EQ(p.shape, Shape({4, 2, 3}));
  EXPECT_EQ(p.data()[1 * 6 + 1 * 3 + 2], z.data()[1 * 12 + 2 * 4 + 1]);  // p[1,1,2] = z[1,2,1]
  EXPECT_THROW(permute(t, z, {0, 0, 1}), Error);
}

TEST(Shape, ConcatAndSliceValues) {
  Tape t;
  TensorD a = TensorD::from_vector({2, 2}, {1, 2, 3, 4}), b = TensorD::from_vector({2, 1}, {9, 8});
  EXPECT_EQ(concat(t, {a, b}, 1).to_vector(), std::vector<double>({1, 2, 9, 3, 4, 8}));
  EXPECT_EQ(concat(t, {a, a}, 0).shape, Shape({4, 2}));
  EXPECT_THROW(concat(t, {a, b}, 0), Error);
  EXPECT_EQ(slice(t, a, 1, 1, 2).to_vector(), std::vector<double>({2, 4}));
  EXPECT_EQ(slice(t, a, 0, 1, 2).to_vector(), std::vector<double>({3, 4}));
  EXPECT_THROW(slice(t, a, 0, 1, 3), Error);
}

TEST(Shape, BackwardMatchesFiniteDiff) {
  expect_gradcheck([](Tape& t, const In& in) { return reshape(t, in[0], {4, 3}); }, {TensorD::randn({2, 6}, 1)});
  // x reaches the output through two reshapes (and directly): the views' gradients add up
  expect_gradcheck([](Tape& t, const In& in) {
    return add(t, add(t, reshape(t, in[0], {4, 3}), scale(t, reshape(t, in[0], {4, 3}), 2.0)), reshape(t, in[0], {4, 3}));
  }, {TensorD::randn({2, 6}, 8)});
  expect_gradcheck([](Tape& t, const In& in) { return permute(t, in[0], {2, 0, 1}); }, {TensorD::randn({2, 3, 4}, 2)});
  expect_gradcheck([](Tape& t, const In& in) { return transpose(t, in[0], -1, -2); }, {TensorD::randn({2, 3, 4, 2}, 3)});
  expect_gradcheck([](Tape& t, const In& in) { return concat(t, {in[0], in[1], in[0]}, 1); },
                   {TensorD::randn({2, 3, 2}, 4), TensorD::randn({2, 1, 2}, 5)});
  expect_gradcheck([](Tape& t, const In& in) { return slice(t, in[0], 1, 1, 3); }, {TensorD::randn({2, 4, 3}, 6)});
  expect_gradcheck([](Tape& t, const In& in) { return slice(t, in[0], 0, 1, 3); }, {TensorD::randn({4, 3}, 7)});
}

// A permute's gradient adds to one the input already has (here from a second permute of it).
TEST(Shape, PermuteBackwardAddsToAnExistingGradient) {
  expect_gradcheck(
      [](Tape& t, const In& in) {
        return add(t, permute(t, in[0], {2, 0, 1}), scale(t, permute(t, in[0], {2, 0, 1}), 3.0));
      },
      {TensorD::randn({2, 3, 4}, 9)});
}

// Views of views: a slice of a slice and a reshape of a slice read from the inner view's offset,
// forward and backward.
TEST(Shape, ViewsOfAViewKeepItsOffset) {
  Tape t;
  TensorD x = TensorD::from_vector({4, 2}, {0, 1, 2, 3, 4, 5, 6, 7});
  const TensorD rows = slice(t, x, 0, 1, 4);  // rows 1..3, a view at offset 2
  EXPECT_EQ(slice(t, rows, 0, 1, 2).to_vector(), std::vector<double>({4, 5}));
  EXPECT_EQ(reshape(t, rows, {-1}).to_vector(), std::vector<double>({2, 3, 4, 5, 6, 7}));
  expect_gradcheck(
      [](Tape& t, const In& in) { return slice(t, slice(t, in[0], 0, 1, 4), 0, 1, 3); },
      {TensorD::randn({5, 3}, 10)});
  expect_gradcheck(
      [](Tape& t, const In& in) {
        return reshape(t, slice(t, in[0], 0, 2, 4), {3, 2});
      },
      {TensorD::randn({4, 3}, 11)});
}

TEST(Shape, RejectsAReversedSliceAndMinusOneBesideAZeroDimension) {
  Tape t;
  TensorD a = TensorD::from_vector({2, 2}, {1, 2, 3, 4});
  EXPECT_THROW(slice(t, a, 0, 2, 1), Error);  // the view path (outer 1)
  EXPECT_THROW(slice(t, a, 1, 2, 1), Error);  // the copy path
  EXPECT_EQ(slice(t, a, 0, 1, 1).numel(), 0);
  EXPECT_THROW(reshape(t, TensorD::zeros({0, 3}), {0, -1}), Error);  // -1 is any size: ambiguous
  EXPECT_EQ(reshape(t, TensorD::zeros({0, 3}), {-1, 3}).shape, Shape({0, 3}));
}

}  // namespace
}  // namespace cotreg::ag
