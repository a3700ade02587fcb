#include "ot/coupled_grad.h"

#include <Eigen/LU>
#include <cmath>
#include <limits>

#include "common/check.h"
#include "ot/gw.h"
#include "ot/lse.h"
#include "ot/sinkhorn.h"

namespace cotreg::ot {

const char* to_string(GradMode m) {
  switch (m) {
    case GradMode::Unrolled: return "unrolled";
    case GradMode::Implicit: return "implicit";
    case GradMode::Envelope: return "envelope";
  }
  return "?";
}

namespace {

// -inf LSE (an empty row / column) -> +inf, so that exp(K + other - lse) is 0 there, not NaN.
template <typename T>
Vec<T> lse_safe(const Vec<T>& lse) {
  return (lse.array() == neg_inf<T>()).select(std::numeric_limits<T>::infinity(), lse.array()).matrix();
}

// Backward of a u half-step  log_u_i = rho (log_mu_i - LSE_j(K_ij + v_j)):
// given gu = dL/d(new log_u): gK_ij += w_i P_ij, gv_j += sum_i w_i P_ij, w = -rho gu,
// P_ij = exp(K_ij + v_j - lse_i) (the row softmax).
template <typename T>
void u_step_backward(const Mat<T>& K, const Vec<T>& v, const Vec<T>& lse, const Vec<T>& w, Mat<T>& gK, Vec<T>& gv) {
  const long N = K.rows(), M = K.cols();
  const Vec<T> ls = lse_safe(lse);
  for_each_index(M, N * M, [&](long j) {
    const Vec<T> P = exp_flush((K.col(j).array() + v[j] - ls.array()).matrix());
    gK.col(j) += (w.array() * P.array()).matrix();
    gv[j] += w.dot(P);
  });
}

// Backward of a v half-step  log_v_j = rho (log_nu_j - LSE_i(K_ij + u_i)):
// gK_ij += P_ij w_j, gu_i += sum_j P_ij w_j, w = -rho gv, P_ij = exp(K_ij + u_i - lse_j).
// Row blocks per thread (like lse_rows) so gu is summed in column order whatever the threads.
template <typename T>
void v_step_backward(const Mat<T>& K, const Vec<T>& u, const Vec<T>& lse, const Vec<T>& w, Mat<T>& gK, Vec<T>& gu) {
  const long N = K.rows(), M = K.cols();
  const Vec<T> ls = lse_safe(lse);
  for_each_row_block(N, N * M, [&](long r0, long r1) {
    const long n = r1 - r0;
    for (long j = 0; n > 0 && j < M; ++j) {
      if (w[j] == T(0)) continue;
      const Vec<T> P = exp_flush((K.col(j).segment(r0, n).array() + u.segment(r0, n).array() - ls[j]).matrix());
      gK.col(j).segment(r0, n) += w[j] * P;
      gu.segment(r0, n) += w[j] * P;
    }
  });
}

// Implicit backward of one inner solve at its fixed point (docs/ot.md, "Implicit"):
// F1 = f - rho (log mu - LSE_j(K + g)) = 0, F2 = g - rho (log nu - LSE_i(K + f)) = 0.
// With P = G / r (row-normalised), Qt = G / c (column-normalised) of the step's output plan,
// solve J^T lambda = (b1, b2), J = [[I, rho P], [rho Qt^T, I]], then
// gK -= rho (lambda1_i P_ij + lambda2_j Qt_ij), dlog mu += rho lambda1, dlog nu += rho lambda2.
template <typename T>
void inner_implicit_backward(const Mat<T>& logG, const Vec<T>& b1, const Vec<T>& b2, T rho, Mat<T>& gK,
                             Vec<T>& dlog_mu, Vec<T>& dlog_nu) {
  const long N = logG.rows(), M = logG.cols();
  Vec<T> lr, lc;
  lse_rows(logG, Vec<T>(Vec<T>::Zero(M)), lr);
  lse_cols(logG, Vec<T>(Vec<T>::Zero(N)), lc);
  const Vec<T> lrs = lse_safe(lr), lcs = lse_safe(lc);
  const Mat<T> P = exp_flush(Mat<T>(logG.colwise() - lrs));
  const Mat<T> Qt = exp_flush(Mat<T>(logG.rowwise() - lcs.transpose()));
  Vec<T> l1, l2;
  if (M <= N) {
    Mat<T> A = -rho * rho * (P.transpose() * Qt);
    A.diagonal().array() += T(1);
    l2 = Eigen::PartialPivLU<Mat<T>>(A).solve(Vec<T>(b2 - rho * (P.transpose() * b1)));
    l1 = b1 - rho * (Qt * l2);
  } else {
    Mat<T> A = -rho * rho * (Qt * P.transpose());
    A.diagonal().array() += T(1);
    l1 = Eigen::PartialPivLU<Mat<T>>(A).solve(Vec<T>(b1 - rho * (Qt * b2)));
    l2 = b2 - rho * (P.transpose() * l1);
  }
  gK.noalias() -= rho * (l1.asDiagonal() * P);
  gK.noalias() -= rho * (Qt * l2.asDiagonal());
  dlog_mu += rho * l1;
  dlog_nu += rho * l2;
}

}  // namespace

template <typename T>
CoupledOtGrads<T> coupled_ot_backward(const Mat<T>& Cpq, const Mat<T>& Cp, const Mat<T>& Cq, const Vec<T>& mu_in,
                                      const Vec<T>& nu_in, const CoupledOtOptions& opt,
                                      const CoupledOtResult<T>& fwd, const CoupledOtTrace<T>& trace,
                                      const Mat<T>& dplan, const Mat<T>& dlog_plan, GradMode mode) {
  opt.validate();
  const char* differs = coupled_options_differ(opt, trace.options);
  COTREG_CHECK(!differs, "coupled_ot_backward: options."
                             << differs << " differs from the forward's (trace.options)");
  COTREG_CHECK(opt.eps_scaling_stages == 0, "coupled_ot_backward: eps-scaling is not differentiated (set 0)");
  const long N = Cpq.rows(), M = Cpq.cols();
  const int count = opt.resolved_outer_count();
  COTREG_CHECK(fwd.plan.rows() == N && fwd.plan.cols() == M && fwd.status == CoupledStatus::Ok,
               "coupled_ot_backward: forward result does not match the inputs (or is not ok)");
  COTREG_CHECK(dplan.rows() == N && dplan.cols() == M,
               "coupled_ot_backward: dplan is " << dplan.rows() << "x" << dplan.cols() << ", expected " << N << "x" << M);
  COTREG_CHECK(dlog_plan.size() == 0 || (dlog_plan.rows() == N && dlog_plan.cols() == M),
               "coupled_ot_backward: dlog_plan shape mismatch");
  COTREG_CHECK(Cp.rows() == N && Cp.cols() == N && Cq.rows() == M && Cq.cols() == M,
               "coupled_ot_backward: Cp is " << Cp.rows() << "x" << Cp.cols() << " and Cq "
                                             << Cq.rows() << "x" << Cq.cols() << ", expected " << N
                                             << "x" << N << " and " << M << "x" << M);
  // The backward differentiates at the forward's marginals (fwd.mu, fwd.nu): mu, nu must be the
  // ones the forward was given (after the same normalisation), not merely of some size.
  auto check_marginal = [&](const char* name, const Vec<T>& in, const Vec<T>& used, long n) {
    COTREG_CHECK(
        in.size() == n && used.size() == n,
        "coupled_ot_backward: " << name << " has " << in.size() << " entries, expected " << n);
    const Vec<T> as_used = coupled_marginal_used(in, opt.marginals);
    const T tol =
        T(8) * std::numeric_limits<T>::epsilon() * (n ? used.cwiseAbs().maxCoeff() : T(0));
    for (long i = 0; i < n; ++i)
      COTREG_CHECK(std::abs(as_used[i] - used[i]) <= tol,
                   "coupled_ot_backward: " << name << " is not the forward's marginal (entry " << i
                                           << ": " << as_used[i] << ", the forward used " << used[i]
                                           << ")");
  };
  check_marginal("mu", mu_in, fwd.mu, N);
  check_marginal("nu", nu_in, fwd.nu, M);
  const int s = trace.checkpoint_every;
  COTREG_CHECK(s >= 1, "coupled_ot_backward: trace.checkpoint_every must be >= 1, got " << s);
  COTREG_CHECK(int(trace.log_u_in.size()) == count && int(trace.inner_steps.size()) == count &&
                   int(trace.log_plan_in.size()) == (count + s - 1) / s,
               "coupled_ot_backward: the trace does not come from this forward call");

  const Vec<T>& mu = fwd.mu;
  const Vec<T>& nu = fwd.nu;
  const Vec<T> log_mu = mu.array().log().matrix(), log_nu = nu.array().log().matrix();
  const T rho = T(opt.tau / (opt.tau + opt.eps)),
          te = checked_eps<T>("coupled_ot_backward", opt.eps), x1 = T(opt.xi1);
  GwWorkspace<T> ws;
  ws.prepare(Cp, Cq);

  CoupledOtGrads<T> g;
  g.dCpq = Mat<T>::Zero(N, M);
  g.dCp = Mat<T>::Zero(N, N);
  g.dCq = Mat<T>::Zero(M, M);
  Vec<T> dlog_mu = Vec<T>::Zero(N), dlog_nu = Vec<T>::Zero(M);

  // G^k and log_K of outer step `it` from its input log G^k (step 0: G^0 = mu nu^T exactly).
  auto step_inputs = [&](int it, const Mat<T>& logG_in, Mat<T>& G_in, Mat<T>& log_K) {
    G_in = it == 0 ? Mat<T>(mu * nu.transpose()) : Mat<T>(exp_flush_libm(logG_in));  // as new_plan
    Mat<T> H;
    if (it == 0) gw_h_rank1(Cp, Cq, mu, nu, ws, H); else gw_h(Cp, Cq, G_in, ws, H);  // as the forward
    const T hx = T(opt.h_factor * opt.xi2_at(opt.k_start + it));
    if (opt.prox) log_K = logG_in - (x1 * Cpq + hx * H) / te; else log_K = -(x1 * Cpq + hx * H) / te;
  };
  // Forward of one outer step (replay: exactly the recorded number of inner steps).
  auto step_forward = [&](int it, const Mat<T>& logG_in, const Mat<T>& log_K, std::vector<HalfStep<T>>* rec,
                          Mat<T>& logG_out) {
    Vec<T> lu = trace.log_u_in[it], lv = trace.log_v_in[it];
    coupled_inner_loop<T>(log_K, log_mu, log_nu, rho, opt.inner_update, trace.inner_steps[it], 0.0, lu, lv,
                          nullptr, nullptr, rec);
    logG_out = (lu.replicate(1, M) + lv.transpose().replicate(N, 1)) + log_K;
  };

  // Adjoint of the final log G.
  Mat<T> gL = (dplan.array() * fwd.plan.array()).matrix();
  if (dlog_plan.size()) gL += dlog_plan;
  Vec<T> gu = Vec<T>::Zero(N), gv = Vec<T>::Zero(M);  // adjoints of the carried log_u, log_v

  const int first = mode == GradMode::Envelope ? count - 1 : 0;
  std::vector<Mat<T>> seg;  // log G^k of the current checkpoint segment
  int seg_begin = -1;
  Mat<T> G_in, log_K, logG_out, gK, dG;
  for (int it = count - 1; it >= first; --it) {
    // log G^it: from the checkpoint of its segment, recomputing the steps in between.
    const int c = it / s;
    if (seg_begin != c * s) {
      seg_begin = c * s;
      seg.assign(1, trace.log_plan_in[c]);
      for (int t = seg_begin; t < it; ++t) {
        step_inputs(t, seg.back(), G_in, log_K);
        step_forward(t, seg.back(), log_K, nullptr, logG_out);
        seg.push_back(logG_out);
      }
    }
    const Mat<T>& logG_in = seg[it - seg_begin];
    step_inputs(it, logG_in, G_in, log_K);

    gK = gL;  // log G^{k+1} = (log_u (+) log_v) + log_K
    if (mode == GradMode::Unrolled) {
      std::vector<HalfStep<T>> rec;
      step_forward(it, logG_in, log_K, &rec, logG_out);
      gu += gL.rowwise().sum();
      gv += gL.colwise().sum().transpose();
      for (auto h = rec.rbegin(); h != rec.rend(); ++h) {
        if (h->is_u) {
          const Vec<T> w = (log_mu.array() == neg_inf<T>()).select(T(0), -rho * gu.array()).matrix();
          u_step_backward(log_K, h->other, h->lse, w, gK, gv);
          dlog_mu -= w;  // d/dlog_mu of rho (log_mu - lse) is rho: w = -rho gu
          gu.setZero();
        } else {
          const Vec<T> w = (log_nu.array() == neg_inf<T>()).select(T(0), -rho * gv.array()).matrix();
          v_step_backward(log_K, h->other, h->lse, w, gK, gu);
          dlog_nu -= w;
          gv.setZero();
        }
      }
      if (!opt.warm_start) {
        gu.setZero();
        gv.setZero();
      }
    } else {
      // this step's output log G^{k+1}: the final plan, the next checkpoint, or the segment
      const Mat<T>& lg = it == count - 1       ? fwd.log_plan
                         : (it + 1) % s == 0 ? trace.log_plan_in[(it + 1) / s]
                                             : seg[it + 1 - seg_begin];
      inner_implicit_backward<T>(lg, gL.rowwise().sum(), gL.colwise().sum().transpose(), rho, gK, dlog_mu, dlog_nu);
    }

    // log_K = [log G^k] - (xi1 Cpq + h xi2_k H(G^k)) / eps
    g.dCpq -= (x1 / te) * gK;
    const T hx = T(opt.h_factor * opt.xi2_at(opt.k_start + it));
    const bool through_centre = mode != GradMode::Envelope;
    gL = opt.prox && through_centre ? gK : Mat<T>::Zero(N, M);
    if (hx != T(0)) {
      const Mat<T> dH = (-hx / te) * gK;
      dG = Mat<T>::Zero(N, M);
      gw_h_backward<T>(Cp, Cq, G_in, dH, ws, through_centre ? &dG : nullptr, &g.dCp, &g.dCq);
      if (through_centre) gL += (dG.array() * G_in.array()).matrix();
    }
  }
  if (mode != GradMode::Envelope) {  // log G^0 = log mu (+) log nu
    dlog_mu += gL.rowwise().sum();
    dlog_nu += gL.colwise().sum().transpose();
  }

  // d mu = d log mu / mu (0 on zero entries); then through mu = mu_in / sum(mu_in) if normalised.
  g.dmu = (mu.array() > 0).select(dlog_mu.array() / mu.array(), T(0)).matrix();
  g.dnu = (nu.array() > 0).select(dlog_nu.array() / nu.array(), T(0)).matrix();
  if (opt.marginals == Marginals::Normalised) {
    g.dmu = ((g.dmu.array() - g.dmu.dot(mu)) / mu_in.sum()).matrix();
    g.dnu = ((g.dnu.array() - g.dnu.dot(nu)) / nu_in.sum()).matrix();
  }
  return g;
}

#define COTREG_GRAD_INSTANTIATE(T)                                                                           \
  template CoupledOtGrads<T> coupled_ot_backward<T>(const Mat<T>&, const Mat<T>&, const Mat<T>&, const Vec<T>&, \
                                                    const Vec<T>&, const CoupledOtOptions&,                   \
                                                    const CoupledOtResult<T>&, const CoupledOtTrace<T>&,      \
                                                    const Mat<T>&, const Mat<T>&, GradMode);
COTREG_GRAD_INSTANTIATE(float)
COTREG_GRAD_INSTANTIATE(double)
#undef COTREG_GRAD_INSTANTIATE

}  // namespace cotreg::ot
