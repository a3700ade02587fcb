// Backward passes of coupled_ot (Algorithm 1): dL/dG of the final plan -> dL/dCpq, dCp, dCq,
// dmu_p, dmu_q. Plain functions on Eigen matrices; autograd/ wraps them as one op (ot/op.h).
// The math is in docs/ot.md.
//
//   Unrolled  the exact reverse-mode gradient of the iterations actually run (every outer step,
//             every inner half-step, the warm start, the H(G^k) and log G^k dependencies).
//             Memory: the forward stores log G^k every trace.checkpoint_every outer steps; the
//             backward recomputes the others and each step's inner iterates (vectors only), so
//             it costs about two forward passes and O((count / s + s) N M) memory.
//   Implicit  each inner solve is differentiated at its fixed point (implicit function
//             theorem on the two half-step equations: one (min(N, M))^2 linear solve per outer
//             step) and the outer steps are chained exactly. Equals Unrolled in the limit of
//             converged inner loops; no inner iterates are recomputed.
//   Envelope  the last proximal step only, with its centre G^K (and H(G^K)'s dependence on
//             G^K) held fixed: the Jacobian-free "envelope" form for the outer proximal step.
//             At an outer fixed point G* = S(theta, G*) it replaces (I - dS/dG)^{-1} dS/dtheta
//             by dS/dtheta (see docs/ot.md). Cheapest; an approximation, not a gradient of the
//             iterations.
//
// Zero marginal entries (empty rows / columns) get gradient 0 (log 0 is not differentiable).
#pragma once

#include "ot/coupled.h"

namespace cotreg::ot {

enum class GradMode { Unrolled, Implicit, Envelope };
const char* to_string(GradMode m);

template <typename T>
struct CoupledOtGrads {
  Mat<T> dCpq;  // (N, M)
  Mat<T> dCp;   // (N, N)
  Mat<T> dCq;   // (M, M)
  Vec<T> dmu;   // (N) w.r.t. mu_p as passed to coupled_ot (before any normalisation)
  Vec<T> dnu;   // (M)
};

// Inputs and options exactly as given to the forward coupled_ot(..., &trace) that produced fwd.
// dplan: (N, M) dL/dG; dlog_plan: (N, M) dL/d log G or empty (0x0) when unused.
template <typename T>
CoupledOtGrads<T> coupled_ot_backward(const Mat<T>& Cpq, const Mat<T>& Cp, const Mat<T>& Cq, const Vec<T>& mu,
                                      const Vec<T>& nu, const CoupledOtOptions& opt,
                                      const CoupledOtResult<T>& fwd, const CoupledOtTrace<T>& trace,
                                      const Mat<T>& dplan, const Mat<T>& dlog_plan, GradMode mode);

}  // namespace cotreg::ot
