#include "autograd/gradcheck.h"

#include <gtest/gtest.h>

#include <cmath>

#include "autograd/ops/elementwise.h"

namespace cotreg::ag {
namespace {

// An op whose backward is deliberately wrong (2x instead of 3x^2): gradcheck must catch it.
TensorD wrong_cube(Tape& tape, const TensorD& x) {
  TensorD out = TensorD::empty(x.shape);
  for (int64_t i = 0; i < x.numel(); ++i) out.data()[i] = x.data()[i] * x.data()[i] * x.data()[i];
  tape.record("wrong_cube", {x}, out, [x, out]() mutable {
    for (int64_t i = 0; i < x.numel(); ++i) x.grad_data()[i] += out.grad_data()[i] * 2 * x.data()[i];
  });
  return out;
}

TEST(Gradcheck, DetectsAWrongBackward) {
  GradcheckResult r = gradcheck([](Tape& t, const std::vector<TensorD>& in) { return wrong_cube(t, in[0]); },
                                {TensorD::uniform({5}, 1, 0.5, 2.0)});
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.checked, 5);
  EXPECT_NE(r.report.find("flat index"), std::string::npos) << r.report;
}

// x^3 with a backward of the wrong sign (-3x^2): the same magnitude, so only a signed comparison sees it.
TensorD negated_cube(Tape& tape, const TensorD& x) {
  TensorD out = TensorD::empty(x.shape);
  for (int64_t i = 0; i < x.numel(); ++i) out.data()[i] = x.data()[i] * x.data()[i] * x.data()[i];
  tape.record("negated_cube", {x}, out, [x, out]() mutable {
    for (int64_t i = 0; i < x.numel(); ++i) x.grad_data()[i] -= out.grad_data()[i] * 3 * x.data()[i] * x.data()[i];
  });
  return out;
}

TEST(Gradcheck, DetectsABackwardOfTheWrongSign) {
  GradcheckResult r = gradcheck([](Tape& t, const std::vector<TensorD>& in) { return negated_cube(t, in[0]); },
                                {TensorD::uniform({4}, 2, 0.5, 2.0)});
  EXPECT_FALSE(r.ok) << r.report;
}

// x^2 whose backward writes NaN into one element: a NaN error must fail, not pass the comparison.
TensorD nan_square(Tape& tape, const TensorD& x) {
  TensorD out = TensorD::empty(x.shape);
  for (int64_t i = 0; i < x.numel(); ++i) out.data()[i] = x.data()[i] * x.data()[i];
  tape.record("nan_square", {x}, out, [x, out]() mutable {
    for (int64_t i = 0; i < x.numel(); ++i) x.grad_data()[i] += out.grad_data()[i] * 2 * x.data()[i];
    x.grad_data()[1] = std::nan("");
  });
  return out;
}

TEST(Gradcheck, DetectsANaNGradient) {
  GradcheckResult r = gradcheck([](Tape& t, const std::vector<TensorD>& in) { return nan_square(t, in[0]); },
                                {TensorD::uniform({3}, 3, 0.5, 2.0)});
  EXPECT_FALSE(r.ok) << r.report;
  EXPECT_NE(r.report.find("flat index 1"), std::string::npos) << r.report;
}

// y = x - mean(x) with no backward at all: under weights of one the true gradient of sum(y) is
// zero too, so gradcheck must contract with unequal weights to see the missing backward.
TensorD centre_without_backward(Tape& tape, const TensorD& x) {
  TensorD out = TensorD::empty(x.shape);
  double m = 0;
  for (int64_t i = 0; i < x.numel(); ++i) m += x.data()[i] / double(x.numel());
  for (int64_t i = 0; i < x.numel(); ++i) out.data()[i] = x.data()[i] - m;
  tape.record("centre_without_backward", {x}, out, [] {});
  return out;
}

TEST(Gradcheck, ContractsWithUnequalWeightsSoAZeroSumGradientIsChecked) {
  GradcheckResult r = gradcheck([](Tape& t, const std::vector<TensorD>& in) { return centre_without_backward(t, in[0]); },
                                {TensorD::randn({6}, 4)});
  EXPECT_FALSE(r.ok) << r.report;
}

TEST(Gradcheck, PassesACorrectBackwardWithTinyError) {
  GradcheckResult r = gradcheck([](Tape& t, const std::vector<TensorD>& in) { return mul(t, in[0], in[1]); },
                                {TensorD::randn({3, 4}, 1), TensorD::randn({3, 4}, 2)});
  EXPECT_TRUE(r.ok) << r.report;
  EXPECT_EQ(r.checked, 24);
  EXPECT_LT(r.max_abs_err, 1e-8);
}

TEST(Gradcheck, KinkAwareSkipsPointsAtTheKink) {
  // relu at exactly 0: the central difference gives 0.5, the analytic rule 0.
  TensorD x = TensorD::from_vector({4}, {-1.0, 0.0, 1.0, 2.0});
  auto f = [](Tape& t, const std::vector<TensorD>& in) { return relu(t, in[0]); };
  GradcheckResult strict = gradcheck(f, {x.clone()});
  EXPECT_FALSE(strict.ok);
  GradcheckOptions opt;
  opt.kink_aware = true;
  GradcheckResult aware = gradcheck(f, {x.clone()}, opt);
  EXPECT_TRUE(aware.ok) << aware.report;
  EXPECT_EQ(aware.skipped_kinks, 1);
  EXPECT_EQ(aware.checked, 3);
}

TEST(Gradcheck, FourPointStencilIsMoreAccurate) {
  auto f = [](Tape& t, const std::vector<TensorD>& in) { return exp(t, in[0]); };
  GradcheckOptions o2, o4;
  o2.eps = o4.eps = 1e-3;
  o2.rtol = o4.rtol = 1.0;  // only compare the errors
  o4.four_point = true;
  GradcheckResult r2 = gradcheck(f, {TensorD::randn({6}, 3)}, o2);
  GradcheckResult r4 = gradcheck(f, {TensorD::randn({6}, 3)}, o4);
  EXPECT_LT(r4.max_abs_err, 1e-3 * r2.max_abs_err);
}

TEST(Gradcheck, OnlyChecksInputsMarkedRequiresGrad) {
  TensorD a = TensorD::randn({3}, 1).set_requires_grad();
  TensorD b = TensorD::randn({3}, 2);
  GradcheckResult r = gradcheck([](Tape& t, const std::vector<TensorD>& in) { return mul(t, in[0], in[1]); }, {a, b});
  EXPECT_TRUE(r.ok) << r.report;
  EXPECT_EQ(r.checked, 3);
}

TEST(Gradcheck, RejectsInvalidOptions) {
  GradcheckOptions o;
  o.eps = 0;
  EXPECT_THROW(o.validate(), Error);
}

}  // namespace
}  // namespace cotreg::ag
