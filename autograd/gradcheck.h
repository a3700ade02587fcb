// Finite-difference gradient checker for any function of double tensors.
//
//   GradcheckResult r = gradcheck(
//       [](Tape& t, const std::vector<TensorD>& in) { return mul(t, in[0], in[1]); },
//       {TensorD::randn({3, 4}, 1), TensorD::randn({3, 4}, 2)});
//   EXPECT_TRUE(r.ok) << r.report;
//
// The output y (any shape) is contracted with fixed random weights w (seeded): L = sum(w * y).
// The analytic gradient dL/dx comes from backward() seeded with w; the numeric one from central
// differences (L(x+h) - L(x-h)) / 2h per element, or the 4-point stencil. Inputs whose
// requires_grad is set are checked; if none is set, all are. With kink_aware, elements where the
// one-sided differences (L(x+h)-L(x))/h and (L(x)-L(x-h))/h disagree (a kink within h, e.g. relu
// at 0, max ties, clamp bounds) are skipped and counted instead of failing.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "autograd/tape.h"
#include "autograd/tensor.h"

namespace cotreg::ag {

struct GradcheckOptions {
  double eps = 1e-6;         // finite-difference step h (per op: pass a larger one for rough ops)
  double atol = 1e-7;        // pass if |analytic - numeric| <= atol + rtol * |numeric|
  double rtol = 1e-5;
  bool four_point = false;   // 4-point stencil (error O(h^4)) instead of central (O(h^2))
  bool kink_aware = false;   // skip elements where the function is not differentiable within h
  double kink_tol = 1e-3;    // one-sided slopes differing by more than this (relative) => kink
  int64_t max_per_input = -1;  // check at most this many elements per input (evenly spaced), -1 = all
  uint64_t seed = 1234;      // seed of the contraction weights w
  void validate() const;
};

struct GradcheckResult {
  bool ok = true;
  int64_t checked = 0;        // elements compared
  int64_t skipped_kinks = 0;  // elements skipped by kink_aware
  double max_abs_err = 0.0;
  double max_rel_err = 0.0;
  std::string report;         // first failures: input, flat index, analytic, numeric
};

using GradFn = std::function<TensorD(Tape&, const std::vector<TensorD>&)>;

GradcheckResult gradcheck(const GradFn& f, std::vector<TensorD> inputs, const GradcheckOptions& options = {});

}  // namespace cotreg::ag
