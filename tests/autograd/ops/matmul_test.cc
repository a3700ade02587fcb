#include "autograd/ops/matmul.h"

#include <gtest/gtest.h>

#include "autograd/ops/elementwise.h"

#include "tests/autograd/test_util.h"

namespace cotreg::ag {
namespace {

using testing::expect_gradcheck;
using In = std::vector<TensorD>;

TEST(Matmul, ForwardMatchesNaive) {
  Tape t;
  TensorD a = TensorD::randn({3, 4}, 1), b = TensorD::randn({4, 5}, 2);
  TensorD c = matmul(t, a, b);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 5; ++j) {
      double s = 0;
      for (int k = 0; k < 4; ++k) s += a.data()[i * 4 + k] * b.data()[k * 5 + j];
      EXPECT_NEAR(c.data()[i * 5 + j], s, 1e-12);
    }
}

TEST(Matmul, BackwardMatchesFiniteDiffForAllTransposeFlags) {
  for (int ta = 0; ta < 2; ++ta)
    for (int tb = 0; tb < 2; ++tb) {
      TensorD a = TensorD::randn(ta ? Shape{4, 3} : Shape{3, 4}, 1 + ta);
      TensorD b = TensorD::randn(tb ? Shape{5, 4} : Shape{4, 5}, 3 + tb);
      expect_gradcheck([ta, tb](Tape& t, const In& in) { return matmul(t, in[0], in[1], ta, tb); }, {a, b});
    }
}

TEST(Matmul, InnerDimensionMismatchIsAClearError) {
  Tape t;
  EXPECT_THROW(matmul(t, TensorD::zeros({3, 4}), TensorD::zeros({5, 2})), Error);
  EXPECT_THROW(matmul(t, TensorD::zeros({3, 4, 1}), TensorD::zeros({4, 2})), Error);
}

TEST(Bmm, BackwardMatchesFiniteDiffForAllTransposeFlags) {
  for (int ta = 0; ta < 2; ++ta)
    for (int tb = 0; tb < 2; ++tb) {
      TensorD a = TensorD::randn(ta ? Shape{2, 4, 3} : Shape{2, 3, 4}, 5 + ta);
      TensorD b = TensorD::randn(tb ? Shape{2, 5, 4} : Shape{2, 4, 5}, 7 + tb);
      expect_gradcheck([ta, tb](Tape& t, const In& in) { return bmm(t, in[0], in[1], ta, tb); }, {a, b});
    }
}

TEST(Bmm, EachBatchIsAMatmul) {
  Tape t;
  TensorD a = TensorD::randn({2, 3, 4}, 1), b = TensorD::randn({2, 4, 2}, 2);
  TensorD c = bmm(t, a, b);
  for (int i = 0; i < 2; ++i) {
    TensorD ai = TensorD::from_vector({3, 4}, std::vector<double>(a.data() + 12 * i, a.data() + 12 * (i + 1)));
    TensorD bi = TensorD::from_vector({4, 2}, std::vector<double>(b.data() + 8 * i, b.data() + 8 * (i + 1)));
    TensorD ci = matmul(t, ai, bi);
    for (int k = 0; k < 6; ++k) EXPECT_NEAR(c.data()[6 * i + k], ci.data()[k], 1e-12);
  }
}

TEST(Bmm, BatchSizeMismatchIsAClearError) {
  Tape t;
  EXPECT_THROW(bmm(t, TensorD::zeros({2, 3, 4}), TensorD::zeros({3, 4, 5})), Error);
}

TEST(Linear, WeightUsedTwiceGetsBothGradients) {
  // One weight and bias in two products: the second backward must add to the first's dW.
  expect_gradcheck(
      [](Tape& t, const In& in) { return add(t, linear(t, in[0], in[2], in[3]), linear(t, in[1], in[2], in[3])); },
      {TensorD::randn({4, 3}, 1), TensorD::randn({4, 3}, 2), TensorD::randn({5, 3}, 3), TensorD::randn({5}, 4)});
}

TEST(Linear, BackwardMatchesFiniteDiffWithAndWithoutBias) {
  expect_gradcheck([](Tape& t, const In& in) { return linear(t, in[0], in[1], in[2]); },
                   {TensorD::randn({5, 4}, 1), TensorD::randn({3, 4}, 2), TensorD::randn({3}, 3)});
  expect_gradcheck([](Tape& t, const In& in) { return linear(t, in[0], in[1], TensorD{}); },
                   {TensorD::randn({5, 4}, 1), TensorD::randn({3, 4}, 2)});
}

TEST(Linear, BadBiasShapeIsAClearError) {
  Tape t;
  EXPECT_THROW(linear(t, TensorD::zeros({5, 4}), TensorD::zeros({3, 4}), TensorD::zeros({4})), Error);
}

}  // namespace
}  // namespace cotreg::ag
