// The coupled solver (coupled.h) as one autograd op on the autograd/ tape: the forward runs
// coupled_ot and returns the plan G; the backward calls coupled_ot_backward (coupled_grad.h)
// and accumulates into the gradients of Cpq, Cp, Cq, mu_p and mu_q (whichever require one).
// Tensors are autograd/'s row-major contiguous tensors; shapes:
//   Cpq (N, M), Cp (N, N), Cq (M, M), mu (N), nu (M)  ->  plan (N, M)
#pragma once

#include "autograd/tape.h"
#include "autograd/tensor.h"
#include "ot/coupled_grad.h"

#include <memory>

namespace cotreg::ot {

struct CoupledOtOpOptions {
  CoupledOtOptions solver;            // Algorithm 1's options (paper defaults)
  GradMode mode = GradMode::Unrolled;  // which backward (coupled_grad.h)
  int checkpoint_every = 1;           // Unrolled/Implicit memory: log G^k kept every s steps
  void validate() const;
};

// diag, if given, receives the forward's result (history, log plan, status). A forward whose
// status is not Ok throws cotreg::Error (there is nothing to differentiate).
template <typename T>
ag::TensorT<T> coupled_ot_op(ag::Tape& tape, const ag::TensorT<T>& Cpq, const ag::TensorT<T>& Cp,
                             const ag::TensorT<T>& Cq, const ag::TensorT<T>& mu, const ag::TensorT<T>& nu,
                             const CoupledOtOpOptions& opt, CoupledOtResult<T>* diag = nullptr);

}  // namespace cotreg::ot
