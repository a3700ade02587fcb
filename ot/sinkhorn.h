// Log-domain entropic optimal transport: balanced Sinkhorn and unbalanced Sinkhorn with KL
// marginal penalties (Chizat et al. 2018; the paper's Theorem 3 u/v updates).
//
//   min_G  <C, G> + eps KL(G | R) + tau KL(G 1 | a) + tau KL(G^T 1 | b)      (generalised KL)
//
// R is the reference measure: a b^T (POT's reg_type='kl', the default here) or 1 (plain entropy
// eps sum G (log G - 1), POT's reg_type='entropy'). tau = +inf gives the balanced problem
// (G 1 = a, G^T 1 = b). With log_K = log R - C / eps and rho = tau / (tau + eps) (1 if balanced):
//
//   log_u_i = rho (log a_i - LSE_j(log_K_ij + log_v_j))      (u half-step)
//   log_v_j = rho (log b_j - LSE_i(log_K_ij + log_u_i))      (v half-step)
//   log G   = log_u (+) log_v + log_K
//
// Each iteration is one u then one v half-step, from log_u = log_v = 0 (or the given warm start).
#pragma once

#include <limits>
#include <string>

#include "ot/types.h"

namespace cotreg::ot {

enum class Reference { Product, Uniform };  // R = a b^T (KL) or R = 1 (entropy)

struct SinkhornOptions {
  double eps = 0.05;                                        // entropic weight, > 0
  double tau = std::numeric_limits<double>::infinity();     // marginal KL weight; inf = balanced
  Reference reference = Reference::Product;
  int max_iter = 1000;                                      // u+v iterations, >= 1
  double tol = 1e-9;  // stop once one iteration changes log_u and log_v by less (0: run max_iter)
  void validate() const;
};

template <typename T>
struct SinkhornResult {
  Mat<T> plan;      // (N, M) G
  Mat<T> log_plan;  // (N, M) log G (-inf where a row or column is empty)
  Vec<T> log_u;     // (N) log scalings (the paper's u / eps)
  Vec<T> log_v;     // (M)
  int iterations = 0;
  T last_change = 0;    // max change of log_u, log_v made by the last iteration
  T residual_u = 0;     // fixed-point residuals: the change the next u (v) half-step would make
  T residual_v = 0;
  T row_l1 = 0;         // |G 1 - a|_1, |G^T 1 - b|_1
  T col_l1 = 0;
  bool converged = false;  // last_change < tol
};

// C: (N, M) finite; a: (N), b: (M) finite, >= 0, not all zero. Throws cotreg::Error otherwise,
// on an eps that is not a normal positive number in T (checked_eps), and after the solve when
// the potentials are so large that log G = log_u + log_v + log_K has lost its precision
// (potentials_lose_precision: tiny eps against the costs; the message names eps, the bound and
// T). There is no status field: a plan that lost its precision is never returned.
template <typename T>
SinkhornResult<T> sinkhorn_log(const Mat<T>& C, const Vec<T>& a, const Vec<T>& b,
                               const SinkhornOptions& opt);

// Iterate on a prepared log kernel: log_K (N, M) may hold -inf; log_u, log_v are the warm start
// (resized and zeroed if empty) and are updated in place. Returns the number of iterations run.
// This is the inner loop shared by sinkhorn_log and the coupled solver's tests.
template <typename T>
int sinkhorn_iterate(const Mat<T>& log_K, const Vec<T>& log_a, const Vec<T>& log_b, T rho,
                     int max_iter, T tol, Vec<T>& log_u, Vec<T>& log_v, T* last_change);

// Shared input checks (finite costs, non-negative marginals with some mass, matching shapes).
template <typename T>
void check_ot_inputs(const char* who, const Mat<T>& C, const Vec<T>& a, const Vec<T>& b);

// "float" or "double", for messages.
template <typename T>
const char* type_name();

// T(eps), refused (cotreg::Error naming who, eps and T) unless it is a normal positive number:
// eps = 1e-40 is 0 or subnormal in float, and -C / eps then gives a NaN plan.
template <typename T>
T checked_eps(const char* who, double eps);

// B = max |log_u| + max |log_v| over the finite entries (the -inf of empty rows / columns are
// skipped). log G = log_u + log_v + log_K is then rounded by about B epsilon(T) in log units:
// past 1/16 (B > 2^48 in double, 2^20 in float) the plan is meaningless.
template <typename T>
double potential_bound(const Vec<T>& log_u, const Vec<T>& log_v);
template <typename T>
bool potentials_lose_precision(double B) {
  return B * double(std::numeric_limits<T>::epsilon()) > 1.0 / 16;
}
// The message for that case: "<who>: precision lost at eps <eps>: potentials reach B = <B>
// (> 1/16 / epsilon of <T>), ...; raise eps or scale the costs down".
template <typename T>
std::string precision_loss_message(const char* who, double eps, double B);

}  // namespace cotreg::ot
