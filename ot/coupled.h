// COTReg's coupled unbalanced optimal transport (Algorithm 1 of the paper): Wasserstein (Cpq)
// plus Gromov-Wasserstein (Cp, Cq) with KL-relaxed marginals mu_p, mu_q (overlap scores).
//
//   min_{G >= 0}  xi1 <Cpq, G> + xi2 <H(G), G> + tau KL(G 1 | mu) + tau KL(G^T 1 | nu)     (Eq. rotp)
//
// solved by proximal-point steps from G^0 = mu nu^T, for k = k_start .. k_start + count - 1:
//
//   xi2_k   = xi2 k / N_O                                        (schedule Linear; Const: xi2)
//   Cbar    = xi1 Cpq + h_factor xi2_k H(G^k)                    (gw.h)
//   log_K   = log G^k - Cbar / eps                               (prox; no prox: -Cbar / eps)
//   N_I log-domain half-steps (lse.h), u on even t and v on odd t (or u then v per step):
//       log_u = rho (log mu - LSE_j(log_K + log_v)),  log_v = rho (log nu - LSE_i(log_K + log_u))
//   log G^{k+1} = (log_u (+) log_v) + log_K,   rho = tau / (tau + eps)
//
// This is exactly the numpy reference ../shared/peers/pot_coupled_ot.py (its README lists how
// it reads each ambiguity of Algorithm 1); every reading is an option here with the same
// default. The plan is kept as log G (entries that underflow never become log 0 in the next
// step). See docs/ot.md for the derivation and docs/decisions.md (ot/) for the choices.
#pragma once

#include "ot/types.h"

#include <string>
#include <vector>

namespace cotreg::ot {

enum class InnerUpdate { Alternating, Joint };
enum class Marginals { Raw, Normalised };
enum class Schedule { Linear, Const };

struct CoupledOtOptions {
  // The bound of n_outer, outer_count and k_start (validate): no int overflow in the counts.
  static constexpr int kMaxOuterSteps = 1000000;
  double eps = 1e-3;     // entropic / proximal weight (paper 0.001)
  double tau = 5.0;      // marginal KL weight (paper 5)
  double xi1 = 1.0;      // weight of <Cpq, G> (paper 1)
  double xi2 = 1.0;      // GW weight at the end of the ramp
  int n_outer = 20;      // N_O (paper 20): xi2_k = xi2 k / N_O
  int n_inner = 100;     // N_I (paper 100): half-steps (Alternating) or u+v steps (Joint); a cap
                         // when inner_tol > 0
  int outer_count = -1;  // number of outer steps; -1 = N_O + 1 ('for k = 0 : N_O' inclusive,
                         // the reference's default); N_O gives k = 0 .. N_O - 1
  int k_start = 0;       // first k of the schedule (paper 0; the entropic variant 1)
  Schedule schedule = Schedule::Linear;
  double h_factor = 1.0;  // C = xi1 Cpq + h_factor xi2_k H (1: the paper; 2: the exact GW gradient)
  bool warm_start = true;  // carry log_u, log_v across outer steps (false: reset to 0 each step)
  bool prox = true;        // the proximal eps KL(G | G^k) term (false: plain entropy)
  InnerUpdate inner_update = InnerUpdate::Alternating;
  Marginals marginals = Marginals::Raw;  // Raw: mu = mu_p as given (the paper); Normalised: / sum
  double inner_tol = 0.0;  // > 0: stop the inner loop once the last u and the last v half-step
                           // changed log_u, log_v by less than this (then n_inner is a cap)
  // eps-scaling inside each inner solve: stages s = S..1 first run with eps * factor^s (the
  // potentials u = eps log_u carried over), then the final stage at eps. 0 = off (the paper).
  int eps_scaling_stages = 0;
  double eps_scaling_factor = 10.0;
  // Also return H(G) of the final plan in CoupledOtResult::H. Off, the last outer step, whose H
  // only enters the objective, evaluates <H(G), G> at the plan's non-zeros (gw_objective_sparse:
  // no GEMM) when the plan is sparse, and res.H is empty. The plan and the history are the same
  // either way (GW of the last step to rounding).
  bool final_h = false;
  // Refuse (cotreg::Error, before allocating) a problem whose workspace
  // (coupled_ot_workspace_bytes) exceeds this many bytes; 0: the memory this process may use
  // (physical, or a lower cgroup limit: common/memory.h). Without it such a problem is ended
  // by the kernel's OOM killer, with no message. Never changes a result.
  double max_workspace_bytes = 0;

  // The paper's Algorithm 1 as the reference reads it (these defaults).
  static CoupledOtOptions paper() { return {}; }
  // The reference's earlier "--variant entropic": plain entropy, u+v per step, k = 1 .. N_O,
  // normalised marginals.
  static CoupledOtOptions entropic();

  int resolved_outer_count() const { return outer_count < 0 ? n_outer + 1 : outer_count; }
  double xi2_at(int k) const { return schedule == Schedule::Linear ? xi2 * k / n_outer : xi2; }
  void validate() const;  // throws cotreg::Error naming the bad field
};

// The first option whose values in a and b make coupled_ot run other iterations (every field but
// final_h and max_workspace_bytes, which never change the plan), or nullptr when there is none.
const char* coupled_options_differ(const CoupledOtOptions& a, const CoupledOtOptions& b);

// The marginal the solver uses (CoupledOtResult::mu, nu): `in`, or in / sum(in) under
// Marginals::Normalised (an empty vector as given). coupled_ot and its backward share it.
template <typename T>
Vec<T> coupled_marginal_used(const Vec<T>& in, Marginals m) {
  return m == Marginals::Normalised && in.size() > 0 ? Vec<T>(in / in.sum()) : in;
}

// Per outer step (the reference's history record, same names).
struct CoupledOuterDiag {
  int k = 0;
  double xi2 = 0;
  double E = 0;           // xi1 W + xi2_k GW + tau (KL_row + KL_col)   (Eq. rotp)
  double E_xi2_end = 0;   // the same with the final xi2 (comparable across steps)
  double E_entropic = 0;  // E + eps negent
  double W = 0, GW = 0, negent = 0, KL_row = 0, KL_col = 0;
  double prox_kl = 0;     // KL(G^{k+1} | G^k)
  double mass = 0, row_l1 = 0, col_l1 = 0;  // sum G, |G 1 - mu|_1, |G^T 1 - nu|_1
  int inner_steps = 0;
  double du = 0, dv = 0;        // change made by the last u and the last v half-step
  double res_u = 0, res_v = 0;  // fixed-point residuals of both inner equations (log units)
  double seconds = 0;
  // Where the step's time went: building log_K, the inner loop, the new plan (log G, G), the H
  // step of the new plan, the objective and residuals (eps-scaling stages, when on, are in
  // `seconds` only). plan_nnz: non-zeros of G^{k+1}; h_nnz: the entries its H step used (those
  // at or above gw_h_support_floor on the sparse path, all N M on the dense one);
  // h_sparse: its H step took the sparse path (gw.h); h_objective_only: the step formed no H,
  // only <H(G), G> (the last step without final_h, sparse plan; t_h is then that evaluation).
  double t_kernel = 0, t_inner = 0, t_plan = 0, t_h = 0, t_diag = 0;
  long plan_nnz = 0, h_nnz = 0;
  bool h_sparse = false, h_objective_only = false;
};

// PrecisionLoss: the potentials grew so large (tiny eps against the costs) that log G = log_u +
// log_v + log_K is rounded by more than 1/16 in log units (potentials_lose_precision, sinkhorn.h):
// the plan is meaningless; raise eps or scale the costs down.
enum class CoupledStatus { Ok, EmptyInput, NonFinite, PrecisionLoss };
const char* to_string(CoupledStatus s);

template <typename T>
struct CoupledOtResult {
  Mat<T> plan;      // (N, M) G
  Mat<T> log_plan;  // (N, M) log G (-inf on empty rows / columns)
  Vec<T> log_u, log_v;
  Mat<T> H;         // (N, M) H(G) of the final plan with options.final_h, else empty (0 x 0)
  Vec<T> mu, nu;    // the marginals used (after normalisation)
  std::vector<CoupledOuterDiag> history;
  CoupledStatus status = CoupledStatus::Ok;
  std::string message;
  double seconds = 0;
  size_t workspace_bytes = 0;  // solver working memory (matrices), excluding inputs
};

// Forward state kept for the backward passes (coupled_grad.h); filled when passed to
// coupled_ot. Memory: one (N, M) matrix per checkpoint plus O(count (N + M)) vectors.
template <typename T>
struct CoupledOtTrace {
  int checkpoint_every = 1;           // set before the call: log G^k stored every this many steps
  CoupledOtOptions options;           // the forward's (the backward refuses others)
  std::vector<Mat<T>> log_plan_in;    // log G^k at outer steps it % checkpoint_every == 0
  std::vector<Vec<T>> log_u_in, log_v_in;  // per outer step
  std::vector<int> inner_steps;       // per outer step
};

// The most bytes coupled_ot's own matrices take on an (N, M) problem (CoupledOtResult::
// workspace_bytes is at most this; the inputs are not counted): 9 (N, M) matrices (log G and
// its previous value, G, H, log K, the GEMM scratch and the screened LSE's dense kernels) and
// 2 (N, N) + 2 (M, M) (Cp o Cp, Cq o Cq and the transposed copies), sizeof(T) bytes an entry.
template <typename T>
double coupled_ot_workspace_bytes(long N, long M) {
  return double(sizeof(T)) * (9.0 * double(N) * double(M) + 2.0 * (double(N) * double(N) + double(M) * double(M)));
}

// Cpq: (N, M), Cp: (N, N), Cq: (M, M) finite; mu: (N), nu: (M) >= 0, each with some mass.
// Throws cotreg::Error on bad input or options (also an eps that is not a normal positive T),
// or a workspace beyond max_workspace_bytes; N == 0 or M == 0 returns an empty plan with status
// EmptyInput. A NaN / Inf plan gets status NonFinite, a plan whose potentials lost the precision
// of log G status PrecisionLoss (message: eps, the bound B and T); neither plan is usable.
template <typename T>
CoupledOtResult<T> coupled_ot(const Mat<T>& Cpq, const Mat<T>& Cp, const Mat<T>& Cq, const Vec<T>& mu,
                              const Vec<T>& nu, const CoupledOtOptions& opt,
                              CoupledOtTrace<T>* trace = nullptr);

// ---- internals shared with coupled_grad.cc -----------------------------------------------

// One recorded half-step: Update U read `other` = log_v and produced log_u = rho (log_mu - lse).
template <typename T>
struct HalfStep {
  bool is_u = true;
  Vec<T> other;  // the potential it read
  Vec<T> lse;    // the LSE it computed
};

// The inner loop on log_K from (log_u, log_v), updated in place. max_steps: half-steps
// (Alternating) or u+v steps (Joint). Returns the steps run; du, dv: last changes. rec, if
// given, receives every half-step.
template <typename T>
int coupled_inner_loop(const Mat<T>& log_K, const Vec<T>& log_mu, const Vec<T>& log_nu, T rho,
                       InnerUpdate upd, int max_steps, double tol, Vec<T>& log_u, Vec<T>& log_v,
                       double* du, double* dv, std::vector<HalfStep<T>>* rec);

}  // namespace cotreg::ot
