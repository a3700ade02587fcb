// The custom-op example of docs/autograd.md, compiled and gradchecked.
#include <gtest/gtest.h>

#include "autograd/ops/reduce.h"
#include "tests/autograd/test_util.h"

namespace cotreg::ag {
namespace {

// y = a * x^2 (elementwise), dy/da = x^2, dy/dx = 2 a x.   a, x: (N, C) -> (N, C)
template <typename T>
TensorT<T> scaled_square(Tape& tape, const TensorT<T>& a, const TensorT<T>& x) {
  check_contiguous(a, "scaled_square");
  check_contiguous(x, "scaled_square");
  check_same_shape(a, x, "scaled_square");
  TensorT<T> out = TensorT<T>::empty(x.shape);
  for (int64_t i = 0; i < x.numel(); ++i) out.data()[i] = a.data()[i] * x.data()[i] * x.data()[i];
  tape.record("scaled_square", {a, x}, out, [a, x, out] {
    const T* dout = out.grad_data();
    if (a.requires_grad()) {
      T* da = a.grad_data();
      for (int64_t i = 0; i < x.numel(); ++i) da[i] += dout[i] * x.data()[i] * x.data()[i];
    }
    if (x.requires_grad()) {
      T* dx = x.grad_data();
      for (int64_t i = 0; i < x.numel(); ++i) dx[i] += dout[i] * 2 * a.data()[i] * x.data()[i];
    }
  });
  return out;
}

TEST(CustomOp, DocExampleBackwardMatchesFiniteDiff) {
  testing::expect_gradcheck(
      [](Tape& t, const std::vector<TensorD>& in) { return scaled_square(t, in[0], in[1]); },
      {TensorD::randn({3, 4}, 1), TensorD::randn({3, 4}, 2)});
}

TEST(CustomOp, FloatPathPrunesInputsWithoutGrad) {
  Tape tape;
  Tensor a = Tensor::randn({2, 3}, 1);
  Tensor x = Tensor::randn({2, 3}, 2).set_requires_grad();
  Tensor l = sum_all(tape, scaled_square(tape, a, x));
  backward(tape, l);
  EXPECT_FALSE(a.has_grad());
  for (int i = 0; i < 6; ++i) EXPECT_FLOAT_EQ(x.grad().data()[i], 2 * a.data()[i] * x.data()[i]);
}

}  // namespace
}  // namespace cotreg::ag
