#include "ot/coupled.h"

#include "common/check.h"
#include "common/memory.h"
#include "ot/gw.h"
#include "ot/lse.h"
#include "ot/lse_screen.h"
#include "ot/sinkhorn.h"

#include <chrono>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <type_traits>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace cotreg::ot {

CoupledOtOptions CoupledOtOptions::entropic() {
  CoupledOtOptions o;
  o.prox = false;
  o.inner_update = InnerUpdate::Joint;
  o.k_start = 1;
  o.outer_count = o.n_outer;
  o.marginals = Marginals::Normalised;
  return o;
}

void CoupledOtOptions::validate() const {
  COTREG_CHECK(std::isfinite(eps) && eps > 0, "CoupledOtOptions: eps must be finite and > 0, got " << eps);
  COTREG_CHECK(std::isfinite(tau) && tau > 0, "CoupledOtOptions: tau must be finite and > 0, got " << tau);
  COTREG_CHECK(std::isfinite(xi1) && xi1 >= 0, "CoupledOtOptions: xi1 must be >= 0, got " << xi1);
  COTREG_CHECK(std::isfinite(xi2) && xi2 >= 0, "CoupledOtOptions: xi2 must be >= 0, got " << xi2);
  // The outer-step counts are bounded (kMaxOuterSteps each), so N_O + 1 and k_start + count
  // cannot overflow an int.
  COTREG_CHECK(
      n_outer >= 1 && n_outer <= kMaxOuterSteps,
      "CoupledOtOptions: n_outer must be in [1, " << kMaxOuterSteps << "], got " << n_outer);
  COTREG_CHECK(n_inner >= 1, "CoupledOtOptions: n_inner must be >= 1, got " << n_inner);
  COTREG_CHECK(outer_count == -1 || (outer_count >= 1 && outer_count <= kMaxOuterSteps),
               "CoupledOtOptions: outer_count must be in [1, "
                   << kMaxOuterSteps << "] (or -1 for N_O + 1), got " << outer_count);
  COTREG_CHECK(
      k_start >= 0 && k_start <= kMaxOuterSteps,
      "CoupledOtOptions: k_start must be in [0, " << kMaxOuterSteps << "], got " << k_start);
  COTREG_CHECK(std::isfinite(h_factor) && h_factor >= 0, "CoupledOtOptions: h_factor must be >= 0, got " << h_factor);
  COTREG_CHECK(std::isfinite(inner_tol) && inner_tol >= 0, "CoupledOtOptions: inner_tol must be >= 0, got " << inner_tol);
  COTREG_CHECK(eps_scaling_stages >= 0 && eps_scaling_stages <= 12,
               "CoupledOtOptions: eps_scaling_stages must be in [0, 12], got " << eps_scaling_stages);
  COTREG_CHECK(std::isfinite(eps_scaling_factor) && eps_scaling_factor > 1,
               "CoupledOtOptions: eps_scaling_factor must be > 1, got " << eps_scaling_factor);
  COTREG_CHECK(std::isfinite(max_workspace_bytes) && max_workspace_bytes >= 0,
               "CoupledOtOptions: max_workspace_bytes must be >= 0 (0: the available memory), got " << max_workspace_bytes);
}

const char* coupled_options_differ(const CoupledOtOptions& a, const CoupledOtOptions& b) {
  if (a.eps != b.eps) return "eps";
  if (a.tau != b.tau) return "tau";
  if (a.xi1 != b.xi1) return "xi1";
  if (a.xi2 != b.xi2) return "xi2";
  if (a.n_outer != b.n_outer) return "n_outer";
  if (a.n_inner != b.n_inner) return "n_inner";
  if (a.resolved_outer_count() != b.resolved_outer_count()) return "outer_count";
  if (a.k_start != b.k_start) return "k_start";
  if (a.schedule != b.schedule) return "schedule";
  if (a.h_factor != b.h_factor) return "h_factor";
  if (a.warm_start != b.warm_start) return "warm_start";
  if (a.prox != b.prox) return "prox";
  if (a.inner_update != b.inner_update) return "inner_update";
  if (a.marginals != b.marginals) return "marginals";
  if (a.inner_tol != b.inner_tol) return "inner_tol";
  if (a.eps_scaling_stages != b.eps_scaling_stages) return "eps_scaling_stages";
  if (a.eps_scaling_stages > 0 && a.eps_scaling_factor != b.eps_scaling_factor)
    return "eps_scaling_factor";
  return nullptr;
}

const char* to_string(CoupledStatus s) {
  switch (s) {
    case CoupledStatus::Ok: return "ok";
    case CoupledStatus::EmptyInput: return "empty input";
    case CoupledStatus::NonFinite: return "non-finite plan";
    case CoupledStatus::PrecisionLoss:
      return "precision lost";
  }
  return "?";
}

namespace {

// State of one inner loop that the solver keeps across outer steps (no (N, M) allocation per
// step) and reads again for the fixed-point residuals.
template <typename T>
struct InnerWorkspace {
  ScreenedLse<T> su, sv;  // screened LSE over the rows (u) and the columns (v) of log_K
  Vec<T> lse_u, lse_v, nu_new, nv_new;
};

template <typename T>
int inner_loop(const Mat<T>& log_K, const Vec<T>& log_mu, const Vec<T>& log_nu, T rho, InnerUpdate upd,
               int max_steps, double tol, Vec<T>& log_u, Vec<T>& log_v, double* du, double* dv,
               std::vector<HalfStep<T>>* rec, InnerWorkspace<T>& w) {
  Vec<T>&lse_u = w.lse_u, &lse_v = w.lse_v, &nu_new = w.nu_new, &nv_new = w.nv_new;
  double cu = NAN, cv = NAN;
  // Screened LSE (lse_screen.h): u half-steps reduce along the rows of log_K, v along its columns.
  ScreenedLse<T>&su = w.su, &sv = w.sv;
  screened_lse_reset_rows(su, log_K);
  screened_lse_reset(sv, log_K);
  auto step_u = [&] {
    screened_lse(su, log_v, lse_u);
    half_step(log_mu, lse_u, rho, nu_new);
    if (rec) rec->push_back({true, log_v, lse_u});
    cu = double(max_change(nu_new, log_u));
    log_u.swap(nu_new);
  };
  auto step_v = [&] {
    screened_lse(sv, log_u, lse_v);
    half_step(log_nu, lse_v, rho, nv_new);
    if (rec) rec->push_back({false, log_u, lse_v});
    cv = double(max_change(nv_new, log_v));
    log_v.swap(nv_new);
  };
  int steps = 0;
  for (int t = 0; t < max_steps; ++t) {
    if (upd == InnerUpdate::Alternating) {
      if (t % 2 == 0) step_u(); else step_v();
      steps = t + 1;
      if (tol > 0 && t >= 1 && std::max(cu, cv) < tol) break;
    } else {
      step_u();
      step_v();
      steps = t + 1;
      if (tol > 0 && std::max(cu, cv) < tol) break;
    }
  }
  if (du) *du = cu;
  if (dv) *dv = cv;
  return steps;
}

}  // namespace

template <typename T>
int coupled_inner_loop(const Mat<T>& log_K, const Vec<T>& log_mu, const Vec<T>& log_nu, T rho,
                       InnerUpdate upd, int max_steps, double tol, Vec<T>& log_u, Vec<T>& log_v,
                       double* du, double* dv, std::vector<HalfStep<T>>* rec) {
  InnerWorkspace<T> w;
  return inner_loop(log_K, log_mu, log_nu, rho, upd, max_steps, tol, log_u, log_v, du, dv, rec, w);
}

namespace {

// sum x log(x / y) - x + y over entries (0 log 0 = 0).
template <typename T>
double kl_gen(const Vec<T>& x, const Vec<T>& y) {
  double s = 0;
  for (long i = 0; i < x.size(); ++i) {
    const double xi = x[i], yi = y[i];
    s += (xi > 0 ? xi * (std::log(xi) - std::log(yi)) : 0.0) - xi + yi;
  }
  return s;
}

// The objective terms of G^{k+1} (Eq. rotp) from its non-zeros: zero entries add nothing to W,
// GW, the entropy or the prox KL's g log(g / g_prev) part, whose -g + g_prev part is
// mass_prev - mass. each(fn) calls fn(i, j, g) for the non-zeros in column order. r, c: G 1, G^T 1.
// GW = <H, G> from H = H(G^{k+1}), or gw_given when not null (then H is not read).
template <typename T, typename Each>
void outer_diagnostics(Each&& each, const Mat<T>& Cpq, const Mat<T>& logG, const Mat<T>& H, const Mat<T>& logG_prev,
                       const Vec<T>& r, const Vec<T>& c, double mass_prev, const Vec<T>& mu, const Vec<T>& nu,
                       const CoupledOtOptions& opt, double xi2_k, double xi2_end, const double* gw_given,
                       CoupledOuterDiag& d) {
  double W = 0, GW = 0, negent = 0, pkl = 0;
  const bool use_h = gw_given == nullptr;
  each([&](long i, long j, double g) {
    const double lg = logG(i, j);
    W += double(Cpq(i, j)) * g;
    if (use_h) GW += double(H(i, j)) * g;
    negent += g * (lg - 1.0);
    pkl += g * (lg - double(logG_prev(i, j)));
  });
  if (!use_h) GW = *gw_given;
  d.mass = double(r.sum());
  pkl += mass_prev - d.mass;
  d.W = W;
  d.GW = GW;
  d.negent = negent;
  d.KL_row = kl_gen(r, mu);
  d.KL_col = kl_gen(c, nu);
  const double klm = opt.tau * (d.KL_row + d.KL_col);
  d.E = opt.xi1 * W + xi2_k * GW + klm;
  d.E_xi2_end = opt.xi1 * W + xi2_end * GW + klm;
  d.E_entropic = opt.xi1 * W + xi2_k * GW + opt.eps * negent + klm;
  d.prox_kl = pkl;
  d.row_l1 = double((r - mu).cwiseAbs().sum());
  d.col_l1 = double((c - nu).cwiseAbs().sum());
}

// g = exp_flush_libm(x) on one column of n entries (types.h); returns its non-zeros. With AVX-512 in
// double the underflow test runs on 8 entries at a time and exp only where it does not underflow
// (late in a solve about one entry per column); NaN stays NaN (and counts).
template <typename T>
long exp_flush_column(const T* x, T* g, long n) {
#if defined(__AVX512F__)
  if constexpr (std::is_same_v<T, double>) {
    long r = 0, nnz = 0;
    const double lo = ExpFlushOp<double>::lo();  // as exp_flush_libm
    const __m512d vlo = _mm512_set1_pd(lo);
    for (; r + 8 <= n; r += 8) {
      unsigned k = _mm512_cmp_pd_mask(_mm512_loadu_pd(x + r), vlo, _CMP_NLT_UQ);  // !(x < lo)
      _mm512_storeu_pd(g + r, _mm512_setzero_pd());
      for (; k; k &= k - 1, ++nnz) g[r + __builtin_ctz(k)] = std::exp(x[r + __builtin_ctz(k)]);
    }
    for (; r < n; ++r) {
      g[r] = x[r] < lo ? 0.0 : std::exp(x[r]);
      nnz += g[r] != 0.0;
    }
    return nnz;
  }
#endif
  Eigen::Map<Vec<T>> gm(g, n);
  gm = exp_flush_libm(Eigen::Map<const Vec<T>>(x, n));
  return (gm.array() != T(0)).count();
}

// The new plan in one pass over the columns: log G = (log_u (+) log_v) + log_K (the reference's
// op order) and G = exp_flush_libm(log G); nnz receives G's non-zeros. When at most kGwSparseFraction
// of G is at or above gw_h_support_floor, S receives those entries (column order) and true is
// returned: the H step and the objective then work on them only.
template <typename T>
bool new_plan(const Mat<T>& log_K, const Vec<T>& log_u, const Vec<T>& log_v, Mat<T>& logG, Mat<T>& G,
              SparsePlan<T>& S, long& nnz) {
  const long N = log_K.rows(), M = log_K.cols();
  resize_huge(logG, N, M);
  resize_huge(G, N, M);
  std::vector<long>& count = S.col_ptr;  // scratch for the per-column non-zeros (sparse_plan_from refills it)
  count.assign(M, 0);
  std::vector<T> col_max(M);  // max of each column while it is in cache (no extra pass over G)
  auto column = [&](long j) {
    logG.col(j) = (log_u.array() + log_v[j]).matrix() + log_K.col(j);
    count[j] = exp_flush_column(logG.col(j).data(), G.col(j).data(), N);
    col_max[j] = N ? G.col(j).maxCoeff() : T(0);  // G >= 0: max |G|
  };
  for_each_index(M, N * M, column);
  nnz = 0;
  T g_max = 0;
  for (long j = 0; j < M; ++j) {
    nnz += count[j];
    g_max = std::max(g_max, col_max[j]);
  }
  const long max_sparse = long(kGwSparseFraction * double(N) * double(M));
  return sparse_plan_from(G, S, gw_h_support_floor(g_max, N, M), max_sparse);
}

}  // namespace

template <typename T>
CoupledOtResult<T> coupled_ot(const Mat<T>& Cpq, const Mat<T>& Cp, const Mat<T>& Cq, const Vec<T>& mu_in,
                              const Vec<T>& nu_in, const CoupledOtOptions& opt, CoupledOtTrace<T>* trace) {
  using clock = std::chrono::steady_clock;
  const auto t_all = clock::now();
  opt.validate();
  check_ot_inputs("coupled_ot", Cpq, mu_in, nu_in);
  const long N = Cpq.rows(), M = Cpq.cols();
  COTREG_CHECK(Cp.rows() == N && Cp.cols() == N,
               "coupled_ot: Cp is " << Cp.rows() << "x" << Cp.cols() << ", expected " << N << "x" << N);
  COTREG_CHECK(Cq.rows() == M && Cq.cols() == M,
               "coupled_ot: Cq is " << Cq.rows() << "x" << Cq.cols() << ", expected " << M << "x" << M);
  COTREG_CHECK(Cp.allFinite() && Cq.allFinite(), "coupled_ot: Cp or Cq has NaN or Inf entries");
  checked_eps<T>("coupled_ot", opt.eps);
  if (opt.eps_scaling_stages > 0)  // the largest stage's eps must be a finite T as well
    checked_eps<T>("coupled_ot (first eps-scaling stage)",
                   opt.eps * std::pow(opt.eps_scaling_factor, opt.eps_scaling_stages));
  if (trace) {
    COTREG_CHECK(trace->checkpoint_every >= 1, "coupled_ot: trace checkpoint_every must be >= 1");
    trace->log_plan_in.clear();
    trace->log_u_in.clear();
    trace->log_v_in.clear();
    trace->inner_steps.clear();
    trace->options = opt;
  }

  CoupledOtResult<T> res;
  res.mu = coupled_marginal_used(mu_in, opt.marginals);
  res.nu = coupled_marginal_used(nu_in, opt.marginals);
  if (N == 0 || M == 0) {
    res.plan.resize(N, M);
    res.log_plan.resize(N, M);
    res.H.resize(N, M);
    res.log_u = Vec<T>::Zero(N);
    res.log_v = Vec<T>::Zero(M);
    res.status = CoupledStatus::EmptyInput;
    res.message = "empty point set: the plan is empty";
    return res;
  }
  const double need = coupled_ot_workspace_bytes<T>(N, M);
  const double limit = opt.max_workspace_bytes > 0 ? opt.max_workspace_bytes : memory_available_bytes();
  if (need > limit) {
    std::ostringstream os;
    os << std::fixed << std::setprecision(2) << "coupled_ot: a " << N << " x " << M << " problem needs about "
       << need / double(1 << 30) << " GiB of workspace, more than the " << limit / double(1 << 30) << " GiB "
       << (opt.max_workspace_bytes > 0 ? "of max_workspace_bytes" : "this process may use");
    throw Error(os.str());
  }
  const Vec<T>& mu = res.mu;
  const Vec<T>& nu = res.nu;
  const Vec<T> log_mu = mu.array().log().matrix(), log_nu = nu.array().log().matrix();

  GwWorkspace<T> ws;
  ws.prepare(Cp, Cq);
  Mat<T> logG, G, H, log_K, logG_prev;
  for (Mat<T>* m : {&logG, &G, &H, &log_K}) resize_huge(*m, N, M);
  logG = log_mu.replicate(1, M) + log_nu.transpose().replicate(N, 1);  // log G^0
  G = mu * nu.transpose();                                            // G^0 = mu nu^T
  double mass_prev = double(G.sum());
  gw_h_rank1(Cp, Cq, mu, nu, ws, H);  // H(G^0), G^0 rank one
  Vec<T> log_u = Vec<T>::Zero(N), log_v = Vec<T>::Zero(M), r, c;
  InnerWorkspace<T> iw;
  SparsePlan<T> sp;

  const int count = opt.resolved_outer_count();
  const double xi2_end = opt.xi2_at(opt.k_start + count - 1);
  const double eps = opt.eps;
  const T rho = T(opt.tau / (opt.tau + opt.eps));
  res.history.reserve(count);
  for (int it = 0; it < count; ++it) {
    const auto t0 = clock::now();
    const int k = opt.k_start + it;
    const double xi2_k = opt.xi2_at(k);
    const T hx = T(opt.h_factor * xi2_k), x1 = T(opt.xi1), te = T(eps);
    if (!opt.warm_start) {
      log_u.setZero();
      log_v.setZero();
    }
    if (trace) {
      if (it % trace->checkpoint_every == 0) trace->log_plan_in.push_back(logG);
      trace->log_u_in.push_back(log_u);
      trace->log_v_in.push_back(log_v);
    }
    CoupledOuterDiag d;
    // eps-scaling stages (off by default): the same step at a larger eps, u = eps log_u kept.
    double eps_prev = eps;
    for (int s = opt.eps_scaling_stages; s >= 1; --s) {
      const double eps_s = eps * std::pow(opt.eps_scaling_factor, s);
      log_u *= T(eps_prev / eps_s);
      log_v *= T(eps_prev / eps_s);
      const T tes = T(eps_s);
      if (opt.prox) log_K = logG - (x1 * Cpq + hx * H) / tes; else log_K = -(x1 * Cpq + hx * H) / tes;
      inner_loop<T>(log_K, log_mu, log_nu, T(opt.tau / (opt.tau + eps_s)), opt.inner_update, opt.n_inner,
                    opt.inner_tol, log_u, log_v, nullptr, nullptr, nullptr, iw);
      eps_prev = eps_s;
    }
    if (eps_prev != eps) {
      log_u *= T(eps_prev / eps);
      log_v *= T(eps_prev / eps);
    }
    auto lap = [&, t = clock::now()]() mutable {
      const auto now = clock::now();
      const double dt = std::chrono::duration<double>(now - t).count();
      t = now;
      return dt;
    };
    // Cbar = xi1 Cpq + h xi2_k H(G^k); log_K = log G^k - Cbar / eps   (the reference's op order)
    if (opt.prox) log_K = logG - (x1 * Cpq + hx * H) / te; else log_K = -(x1 * Cpq + hx * H) / te;
    d.t_kernel = lap();
    d.inner_steps = inner_loop<T>(log_K, log_mu, log_nu, rho, opt.inner_update, opt.n_inner, opt.inner_tol,
                                  log_u, log_v, &d.du, &d.dv, nullptr, iw);
    d.t_inner = lap();
    if (trace) trace->inner_steps.push_back(d.inner_steps);
    logG_prev.swap(logG);
    long plan_nnz = 0;
    const bool sparse = new_plan(log_K, log_u, log_v, logG, G, sp, plan_nnz);
    d.t_plan = lap();
    const bool last = it + 1 == count;
    double gw_last = 0;
    // The last step's H would serve the objective only: <H, G> at the non-zeros instead. H's
    // storage (H(G^k), already in log_K) is the scratch for G Cq.
    const bool objective_only = last && sparse && !opt.final_h;
    if (objective_only) {
      sparse_plan_sums(sp, r, c);
      gw_last = gw_objective_sparse(Cp, Cq, sp, r, c, ws, H);
    } else if (sparse) {  // H and the objective from the non-zeros
      sparse_plan_sums(sp, r, c);
      gw_h_sparse(Cp, Cq, sp, r, c, ws, H);  // for the objective and the next outer step
    } else {  // new_plan found G dense against the support floor: the two-GEMM form, no second test
      r = G.rowwise().sum();
      c = G.colwise().sum().transpose();
      gw_h_dense(Cp, Cq, G, r, c, ws, H);
    }
    d.t_h = lap();
    d.plan_nnz = plan_nnz;
    d.h_sparse = ws.last_sparse;
    d.h_nnz = ws.last_nnz;
    d.h_objective_only = objective_only;
    auto each_nonzero = [&](auto&& fn) {
      if (sparse) {
        for (long j = 0; j < M; ++j)
          for (long t = sp.col_ptr[j]; t < sp.col_ptr[j + 1]; ++t) fn(long(sp.row[t]), j, double(sp.val[t]));
        return;
      }
      for (long j = 0; j < M; ++j)
        for (long i = 0; i < N; ++i)
          if (G(i, j) != T(0)) fn(i, j, double(G(i, j)));
    };
    outer_diagnostics(each_nonzero, Cpq, logG, H, logG_prev, r, c, mass_prev, mu, nu, opt, xi2_k, xi2_end,
                      objective_only ? &gw_last : nullptr, d);
    mass_prev = d.mass;
    {
      // Fixed-point residuals from the inner loop's screened LSE (exact to its e^-50 bound)
      // instead of two dense passes: iw.su reduces log_K + log_v over j, iw.sv log_K + log_u over i.
      Vec<T> lse, next;
      screened_lse(iw.su, log_v, lse);
      half_step(log_mu, lse, rho, next);
      d.res_u = double(max_change(next, log_u));
      screened_lse(iw.sv, log_u, lse);
      half_step(log_nu, lse, rho, next);
      d.res_v = double(max_change(next, log_v));
    }
    d.t_diag = lap();
    d.k = k;
    d.xi2 = xi2_k;
    d.seconds = std::chrono::duration<double>(clock::now() - t0).count();
    res.history.push_back(d);
  }
  // The matrices the solver held at the end (all live until it returns).
  res.workspace_bytes = sizeof(T) * size_t(logG.size() + logG_prev.size() + G.size() + log_K.size() + H.size() +
                                           iw.su.Kt.size() + iw.su.At.size() + iw.sv.Kt.size() + ws.tmp.size() +
                                           ws.Cp2.size() + ws.Cq2.size() + ws.CqT.size() + ws.CpT.size());
  res.plan = std::move(G);
  res.log_plan = std::move(logG);
  res.log_u = std::move(log_u);
  res.log_v = std::move(log_v);
  if (opt.final_h) res.H = std::move(H);  // else H holds scratch or an earlier step's H: dropped
  if (!res.plan.allFinite() || (res.log_plan.array().isNaN()).any()) {
    res.status = CoupledStatus::NonFinite;
    res.message = "the plan has NaN or Inf entries (costs too large for this eps?)";
  } else if (const double B = potential_bound(res.log_u, res.log_v);
             potentials_lose_precision<T>(B)) {
    res.status = CoupledStatus::PrecisionLoss;
    res.message = precision_loss_message<T>("coupled_ot", opt.eps, B);
  }
  res.seconds = std::chrono::duration<double>(clock::now() - t_all).count();
  return res;
}

#define COTREG_COUPLED_INSTANTIATE(T)                                                              \
  template int coupled_inner_loop<T>(const Mat<T>&, const Vec<T>&, const Vec<T>&, T, InnerUpdate, int, \
                                     double, Vec<T>&, Vec<T>&, double*, double*,                   \
                                     std::vector<HalfStep<T>>*);                                   \
  template CoupledOtResult<T> coupled_ot<T>(const Mat<T>&, const Mat<T>&, const Mat<T>&, const Vec<T>&, \
                                            const Vec<T>&, const CoupledOtOptions&, CoupledOtTrace<T>*);
COTREG_COUPLED_INSTANTIATE(float)
COTREG_COUPLED_INSTANTIATE(double)
#undef COTREG_COUPLED_INSTANTIATE

}  // namespace cotreg::ot
