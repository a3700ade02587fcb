#include "autograd/tape.h"

#include <gtest/gtest.h>

#include <optional>
#include <string>

#include "autograd/ops/elementwise.h"
#include "autograd/ops/matmul.h"
#include "autograd/ops/reduce.h"
#include "tests/error_message.h"

namespace cotreg::ag {
namespace {

TEST(Tape, GradientsAccumulateOverReuse) {
  Tape tape;
  TensorD x = TensorD::from_vector({2}, {3.0, -2.0}).set_requires_grad();
  TensorD y = add(tape, mul(tape, x, x), x);  // y = x^2 + x, dy/dx = 2x + 1
  TensorD l = sum_all(tape, y);
  backward(tape, l);
  EXPECT_DOUBLE_EQ(x.grad().data()[0], 7.0);
  EXPECT_DOUBLE_EQ(x.grad().data()[1], -3.0);
  EXPECT_EQ(tape.size(), 0u);  // cleared after backward
}

TEST(Tape, LeafGradientsAccumulateAcrossBackwardCalls) {
  TensorD x = TensorD::from_vector({1}, {2.0}).set_requires_grad();
  for (int k = 0; k < 3; ++k) {
    Tape tape;
    TensorD l = sum_all(tape, scale(tape, x, 2.0));
    backward(tape, l);
  }
  EXPECT_DOUBLE_EQ(x.grad().item(), 6.0);
  x.zero_grad();
  EXPECT_DOUBLE_EQ(x.grad().item(), 0.0);
}

TEST(Tape, RetainedTapeGivesSameGradientsTwice) {
  Tape tape;
  TensorD x = TensorD::from_vector({2}, {1.0, 2.0}).set_requires_grad();
  TensorD l = sum_all(tape, mul(tape, exp(tape, x), x));
  backward(tape, l, /*retain=*/true);
  std::vector<double> g1 = x.grad().to_vector();
  x.zero_grad();
  backward(tape, l, true);
  std::vector<double> g2 = x.grad().to_vector();
  EXPECT_EQ(g1, g2);  // intermediate grads from pass 1 must not leak into pass 2
}

TEST(Tape, NoGradGuardRecordsNothing) {
  Tape tape;
  TensorD x = TensorD::randn({3}, 1).set_requires_grad();
  {
    NoGradGuard ng(tape);
    TensorD y = exp(tape, x);
    EXPECT_FALSE(y.requires_grad());
  }
  EXPECT_EQ(tape.size(), 0u);
  TensorD y = exp(tape, x);
  EXPECT_TRUE(y.requires_grad());
  EXPECT_EQ(tape.size(), 1u);
}

TEST(Tape, InputsWithoutGradArePruned) {
  Tape tape;
  TensorD a = TensorD::randn({2, 3}, 1), b = TensorD::randn({3, 2}, 2);
  TensorD c = matmul(tape, a, b);
  EXPECT_EQ(tape.size(), 0u);
  EXPECT_FALSE(c.requires_grad());
  b.set_requires_grad();
  TensorD l = sum_all(tape, matmul(tape, a, b));
  backward(tape, l);
  EXPECT_FALSE(a.has_grad());  // a's gradient was never computed
  EXPECT_TRUE(b.has_grad());
}

TEST(Tape, BackwardWithoutGraphFailsClearly) {
  Tape tape;
  TensorD x = TensorD::randn({3}, 1);
  TensorD y = exp(tape, x);
  const std::string msg = test::error_message([&] { backward(tape, y); });
  EXPECT_NE(msg.find("no graph"), std::string::npos) << msg;
  TensorD leaf = TensorD::randn({1}, 2).set_requires_grad();
  EXPECT_THROW(backward(tape, leaf), Error);
}

TEST(Tape, SeedGradientOfAnotherShapeIsRefused) {
  Tape tape;
  TensorD x = TensorD::randn({2, 3}, 1).set_requires_grad();
  TensorD y = exp(tape, x);
  EXPECT_THROW(backward(tape, y, TensorD::full({3, 2}, 1.0)), Error);  // same size, transposed
}

TEST(Tape, SecondBackwardWithoutRetainFails) {
  Tape tape;
  TensorD x = TensorD::randn({3}, 1).set_requires_grad();
  TensorD l = sum_all(tape, exp(tape, x));
  backward(tape, l);
  EXPECT_THROW(backward(tape, l), Error);
}

TEST(Tape, IntermediatesAreReleasedAfterBackward) {
  Tape tape;
  TensorD x = TensorD::randn({100}, 1).set_requires_grad();
  std::weak_ptr<double[]> mid_storage;
  TensorD l;
  {
    TensorD mid = exp(tape, x);
    mid_storage = mid.storage;
    l = sum_all(tape, mul(tape, mid, mid));
  }
  EXPECT_FALSE(mid_storage.expired());  // held by the tape's closures
  backward(tape, l);
  EXPECT_TRUE(mid_storage.expired());
}

// A custom op registered through tape.record, exactly as docs/autograd.md shows.
TensorD cube(Tape& tape, const TensorD& x) {
  TensorD out = TensorD::empty(x.shape);
  for (int64_t i = 0; i < x.numel(); ++i) out.data()[i] = x.data()[i] * x.data()[i] * x.data()[i];
  tape.record("cube", {x}, out, [x, out]() mutable {
    const double* dout = out.grad_data();
    double* dx = x.grad_data();
    for (int64_t i = 0; i < x.numel(); ++i) dx[i] += dout[i] * 3 * x.data()[i] * x.data()[i];
  });
  return out;
}

TEST(Tape, CustomOpBackwardRuns) {
  Tape tape;
  TensorD x = TensorD::from_vector({2}, {2.0, -1.0}).set_requires_grad();
  TensorD l = sum_all(tape, cube(tape, x));
  backward(tape, l);
  EXPECT_DOUBLE_EQ(x.grad().data()[0], 12.0);
  EXPECT_DOUBLE_EQ(x.grad().data()[1], 3.0);
}

TEST(Tape, RecordRejectsLeafOutput) {
  Tape tape;
  TensorD x = TensorD::randn({2}, 1).set_requires_grad();
  TensorD leaf = TensorD::randn({2}, 2).set_requires_grad();
  EXPECT_THROW(tape.record("bad", {x}, leaf, [] {}), Error);
}

}  // namespace
}  // namespace cotreg::ag

namespace cotreg::ag {
namespace {

TEST(Tape, NonLeafGradientsAreFreedUnlessRetained) {
  TensorD x = TensorD::randn({4}, 1).set_requires_grad();
  {
    Tape tape;
    TensorD mid = exp(tape, x);
    TensorD l = sum_all(tape, mul(tape, mid, mid));
    backward(tape, l);
    EXPECT_FALSE(mid.has_grad());
    EXPECT_TRUE(x.has_grad());
  }
  Tape tape;
  TensorD mid = exp(tape, x);
  TensorD l = sum_all(tape, mul(tape, mid, mid));
  backward(tape, l, /*retain=*/true);
  ASSERT_TRUE(mid.has_grad());
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(mid.grad().data()[i], 2 * mid.data()[i], 1e-12);  // d(sum m^2)/dm
}

// y on tape A, sum on tape B, backward on B: B's walk never reaches mul, so x got a zero
// gradient silently. Recording an input produced on another tape is refused, naming the op.
TEST(Tape, AnInputProducedOnAnotherTapeIsRefusedNamingTheOp) {
  Tape a, b;
  TensorD x = TensorD::from_vector({2}, {3.0, -2.0}).set_requires_grad();
  TensorD y = mul(a, x, x);
  const std::string msg = test::error_message([&] { sum_all(b, y); });
  EXPECT_NE(msg.find("tape.record(sum_all): an input was produced on another tape"),
            std::string::npos)
      << msg;
  EXPECT_EQ(b.size(), 0u);
  TensorD l = sum_all(a, add(a, y, x));  // leaves (x) may be used on any tape; y on its own
  backward(a, l);
  EXPECT_DOUBLE_EQ(x.grad().data()[0], 7.0);
  NoGradGuard ng(b);
  EXPECT_NO_THROW(sum_all(b, y));  // nothing is recorded
}

// Tapes are told apart by an id, not by their address: a tape made where a destroyed one lived
// does not accept (or run backward on) the old one's tensors.
TEST(Tape, ATapeAtADestroyedTapesAddressIsAnotherTape) {
  TensorD x = TensorD::randn({3}, 1).set_requires_grad();
  std::optional<Tape> t;
  t.emplace();
  const uint64_t first = t->id();
  TensorD y = exp(*t, x);
  t.emplace();  // same storage, a new tape
  EXPECT_NE(t->id(), first);
  EXPECT_NE(test::error_message([&] { sum_all(*t, y); }).find("produced on another tape"),
            std::string::npos);
  EXPECT_NE(test::error_message([&] { backward(*t, y); }).find("not produced on this tape"),
            std::string::npos);
}

}  // namespace
}  // namespace cotreg::ag
