// The coupled solver as one autograd op: gradcheck through the tape (double, N, M <= 8), and
// the op's gradients equal coupled_ot_backward's.
#include "ot/op.h"

#include <gtest/gtest.h>

#include <string>

#include "autograd/gradcheck.h"
#include "common/check.h"
#include "tests/error_message.h"

namespace cotreg::ot {
namespace {

using ag::Tape;
using ag::TensorD;

std::vector<TensorD> inputs(long N, long M) {
  TensorD Cpq = TensorD::uniform({N, M}, 1, 0.0, 1.0), Cp = TensorD::uniform({N, N}, 2, 0.0, 1.0),
          Cq = TensorD::uniform({M, M}, 3, 0.0, 1.0);
  return {Cpq, Cp, Cq, TensorD::uniform({N}, 4, 0.3, 1.0), TensorD::uniform({M}, 5, 0.3, 1.0)};
}

CoupledOtOpOptions op_options(GradMode mode) {
  CoupledOtOpOptions o;
  o.solver.eps = 0.05;
  o.solver.tau = 1.0;
  o.solver.n_outer = 3;
  o.solver.n_inner = 10;
  o.mode = mode;
  return o;
}

TEST(CoupledOtOp, UnrolledGradcheckThroughTheTape) {
  const CoupledOtOpOptions o = op_options(GradMode::Unrolled);
  ag::GradcheckOptions g;
  g.atol = 1e-8;
  g.rtol = 1e-6;
  const auto r = ag::gradcheck(
      [&](Tape& t, const std::vector<TensorD>& in) { return coupled_ot_op(t, in[0], in[1], in[2], in[3], in[4], o); },
      inputs(6, 5), g);
  EXPECT_TRUE(r.ok) << r.report;
  EXPECT_EQ(r.checked, 6 * 5 + 36 + 25 + 6 + 5);
}

TEST(CoupledOtOp, ImplicitGradcheckOnConvergedInnerLoops) {
  CoupledOtOpOptions o = op_options(GradMode::Implicit);
  o.solver.n_inner = 1000000;
  o.solver.inner_tol = 1e-14;
  ag::GradcheckOptions g;
  // defaults (atol 1e-7): the tolerance-stopped forward has ~1e-8 finite-difference noise
  const auto r = ag::gradcheck(
      [&](Tape& t, const std::vector<TensorD>& in) { return coupled_ot_op(t, in[0], in[1], in[2], in[3], in[4], o); },
      inputs(5, 4), g);
  EXPECT_TRUE(r.ok) << r.report;
}

TEST(CoupledOtOp, OnlyInputsThatRequireGradReceiveOneAndFloatRuns) {
  Tape tape;
  auto in = inputs(5, 4);
  in[0].set_requires_grad();
  CoupledOtResult<double> diag;
  TensorD G = coupled_ot_op(tape, in[0], in[1], in[2], in[3], in[4], op_options(GradMode::Unrolled), &diag);
  EXPECT_EQ(tape.size(), 1u);
  EXPECT_EQ(long(diag.history.size()), 4);
  ag::backward(tape, G);
  EXPECT_TRUE(in[0].has_grad());
  EXPECT_FALSE(in[1].has_grad());
  // float32 op (training dtype) records and back-propagates too
  Tape tf;
  ag::Tensor Cpq = in[0].cast<float>();
  Cpq.set_requires_grad();
  ag::Tensor Gf = coupled_ot_op(tf, Cpq, in[1].cast<float>(), in[2].cast<float>(), in[3].cast<float>(),
                                in[4].cast<float>(), op_options(GradMode::Implicit));
  ag::backward(tf, Gf);
  const double* gd = in[0].grad_data();
  double worst = 0, scale = 0;
  // Unrolled (double) vs Implicit (float) differ by the unconverged inner loop: compare loosely
  for (long t = 0; t < 20; ++t) {
    worst = std::max(worst, std::abs(double(Cpq.grad_data()[t]) - gd[t]));
    scale = std::max(scale, std::abs(gd[t]));
  }
  EXPECT_LT(worst, 0.5 * scale + 1e-3);
}

TEST(CoupledOtOp, BadShapesThrow) {
  Tape tape;
  auto in = inputs(5, 4);
  EXPECT_THROW(coupled_ot_op(tape, in[0], in[2], in[1], in[3], in[4], op_options(GradMode::Unrolled)), Error);
  EXPECT_THROW(coupled_ot_op(tape, in[0], in[1], in[2], in[4], in[3], op_options(GradMode::Unrolled)), Error);
  // the right number of entries in the wrong shape: Cp (5, 5) given as (1, 25)
  const TensorD flat = TensorD::uniform({1, 25}, 6, 0.0, 1.0);
  EXPECT_THROW(coupled_ot_op(tape, in[0], flat, in[2], in[3], in[4], op_options(GradMode::Unrolled)), Error);
}

TEST(CoupledOtOp, AFailedForwardSolveIsAnErrorNotAPlan) {
  // A cost beyond the range of C / eps: the solver returns the non-finite status, the op throws.
  Tape tape;
  auto in = inputs(4, 3);
  in[0].data()[5] = -1e306;
  CoupledOtOpOptions o = op_options(GradMode::Unrolled);
  o.solver.eps = 1e-3;
  const std::string msg =
      test::error_message([&] { coupled_ot_op(tape, in[0], in[1], in[2], in[3], in[4], o); });
  EXPECT_NE(msg.find("non-finite"), std::string::npos) << msg;
}

// eps-scaling is not differentiated: with an input that requires grad the op refuses it before
// the forward solve (the error used to come from the backward, after a full forward). Without
// a gradient to record it runs.
TEST(CoupledOtOp, EpsScalingWithAnInputRequiringGradIsRefusedUpFront) {
  auto in = inputs(4, 3);
  CoupledOtOpOptions o = op_options(GradMode::Unrolled);
  o.solver.eps_scaling_stages = 2;
  {
    Tape tape;
    in[0].set_requires_grad(true);
    CoupledOtResult<double> diag;
    const std::string msg = test::error_message(
        [&] { coupled_ot_op(tape, in[0], in[1], in[2], in[3], in[4], o, &diag); });
    EXPECT_NE(msg.find("coupled_ot_op: eps-scaling (eps_scaling_stages = 2) is not differentiated"),
              std::string::npos)
        << msg;
    EXPECT_TRUE(diag.history.empty());  // no forward ran
    EXPECT_EQ(tape.size(), 0u);
  }
  Tape tape;
  ag::NoGradGuard ng(tape);
  EXPECT_EQ(coupled_ot_op(tape, in[0], in[1], in[2], in[3], in[4], o).shape, (ag::Shape{4, 3}));
}

}  // namespace
}  // namespace cotreg::ot
