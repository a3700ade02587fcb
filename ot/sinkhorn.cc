#include "ot/sinkhorn.h"

#include "common/check.h"
#include "ot/lse.h"
#include "ot/lse_screen.h"

#include <cmath>

namespace cotreg::ot {

void SinkhornOptions::validate() const {
  COTREG_CHECK(std::isfinite(eps) && eps > 0, "SinkhornOptions: eps must be finite and > 0, got " << eps);
  COTREG_CHECK(tau > 0 && !std::isnan(tau), "SinkhornOptions: tau must be > 0 (inf = balanced), got " << tau);
  COTREG_CHECK(max_iter >= 1, "SinkhornOptions: max_iter must be >= 1, got " << max_iter);
  COTREG_CHECK(tol >= 0 && std::isfinite(tol), "SinkhornOptions: tol must be finite and >= 0, got " << tol);
}

template <typename T>
void check_ot_inputs(const char* who, const Mat<T>& C, const Vec<T>& a, const Vec<T>& b) {
  COTREG_CHECK(C.rows() == a.size() && C.cols() == b.size(),
               who << ": cost is " << C.rows() << "x" << C.cols() << " but the marginals have "
                   << a.size() << " and " << b.size() << " entries");
  COTREG_CHECK(C.allFinite(), who << ": the cost matrix has NaN or Inf entries");
  COTREG_CHECK(a.allFinite() && b.allFinite(), who << ": a marginal has NaN or Inf entries");
  COTREG_CHECK((a.array() >= 0).all() && (b.array() >= 0).all(),
               who << ": marginals must be >= 0 (min " << (a.size() ? a.minCoeff() : T(0)) << ", "
                   << (b.size() ? b.minCoeff() : T(0)) << ")");
  COTREG_CHECK(a.size() == 0 || a.sum() > 0, who << ": the source marginal is all zero");
  COTREG_CHECK(b.size() == 0 || b.sum() > 0, who << ": the target marginal is all zero");
}

template <typename T>
int sinkhorn_iterate(const Mat<T>& log_K, const Vec<T>& log_a, const Vec<T>& log_b, T rho,
                     int max_iter, T tol, Vec<T>& log_u, Vec<T>& log_v, T* last_change) {
  const long N = log_K.rows(), M = log_K.cols();
  if (log_u.size() != N) log_u = Vec<T>::Zero(N);
  if (log_v.size() != M) log_v = Vec<T>::Zero(M);
  Vec<T> lse_u(N), lse_v(M), new_u(N), new_v(M);
  const Mat<T> log_Kt = log_K.transpose();  // u half-steps reduce over its columns
  ScreenedLse<T> su, sv;
  screened_lse_reset(su, log_Kt);
  screened_lse_reset(sv, log_K);
  T change = std::numeric_limits<T>::infinity();
  int it = 0;
  while (it < max_iter) {
    screened_lse(su, log_v, lse_u);
    half_step(log_a, lse_u, rho, new_u);
    screened_lse(sv, new_u, lse_v);
    half_step(log_b, lse_v, rho, new_v);
    change = std::max(max_change(new_u, log_u), max_change(new_v, log_v));
    log_u.swap(new_u);
    log_v.swap(new_v);
    ++it;
    if (tol > 0 && change < tol) break;
  }
  if (last_change) *last_change = change;
  return it;
}

template <typename T>
SinkhornResult<T> sinkhorn_log(const Mat<T>& C, const Vec<T>& a, const Vec<T>& b,
                               const SinkhornOptions& opt) {
  opt.validate();
  check_ot_inputs("sinkhorn_log", C, a, b);
  const long N = C.rows(), M = C.cols();
  SinkhornResult<T> res;
  if (N == 0 || M == 0) {  // an empty set: the honest answer is an empty plan
    res.plan.resize(N, M);
    res.log_plan.resize(N, M);
    res.log_u = Vec<T>::Zero(N);
    res.log_v = Vec<T>::Zero(M);
    res.converged = true;
    return res;
  }
  const T eps = T(opt.eps);
  const T rho = std::isinf(opt.tau) ? T(1) : T(opt.tau / (opt.tau + opt.eps));
  const Vec<T> log_a = a.array().log().matrix(), log_b = b.array().log().matrix();
  Mat<T> log_K = -C / eps;
  if (opt.reference == Reference::Product) log_K += log_a.replicate(1, M) + log_b.transpose().replicate(N, 1);
  res.iterations = sinkhorn_iterate<T>(log_K, log_a, log_b, rho, opt.max_iter, T(opt.tol), res.log_u,
                                       res.log_v, &res.last_change);
  res.converged = opt.tol > 0 && res.last_change < T(opt.tol);
  res.log_plan = (log_K.colwise() + res.log_u).rowwise() + res.log_v.transpose();
  res.plan = exp_flush(res.log_plan);
  Vec<T> lse, next;
  lse_rows(log_K, res.log_v, lse);
  half_step(log_a, lse, rho, next);
  res.residual_u = max_change(next, res.log_u);
  lse_cols(log_K, res.log_u, lse);
  half_step(log_b, lse, rho, next);
  res.residual_v = max_change(next, res.log_v);
  res.row_l1 = (res.plan.rowwise().sum() - a).cwiseAbs().sum();
  res.col_l1 = (res.plan.colwise().sum().transpose() - b).cwiseAbs().sum();
  return res;
}

#define COTREG_OT_INSTANTIATE(T)                                                                  \
  template void check_ot_inputs<T>(const char*, const Mat<T>&, const Vec<T>&, const Vec<T>&);    \
  template int sinkhorn_iterate<T>(const Mat<T>&, const Vec<T>&, const Vec<T>&, T, int, T, Vec<T>&, \
                                   Vec<T>&, T*);                                                  \
  template SinkhornResult<T> sinkhorn_log<T>(const Mat<T>&, const Vec<T>&, const Vec<T>&,         \
                                             const SinkhornOptions&);
COTREG_OT_INSTANTIATE(float)
COTREG_OT_INSTANTIATE(double)
#undef COTREG_OT_INSTANTIATE

}  // namespace cotreg::ot
