#include "ot/sinkhorn.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <type_traits>

#include "common/check.h"
#include "ot/lse.h"
#include "ot/lse_screen.h"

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
const char* type_name() {
  return std::is_same_v<T, float> ? "float" : "double";
}

template <typename T>
T checked_eps(const char* who, double eps) {
  const T e = T(eps);
  COTREG_CHECK(std::isnormal(e) && e > T(0),
               who << ": eps = " << eps << " is not a normal positive " << type_name<T>()
                   << " (it becomes " << e << "); use a larger eps or double");
  return e;
}

template <typename T>
double potential_bound(const Vec<T>& log_u, const Vec<T>& log_v) {
  auto max_finite = [](const Vec<T>& x) {
    double m = 0;
    for (long i = 0; i < x.size(); ++i)
      if (std::isfinite(x[i])) m = std::max(m, double(std::abs(x[i])));
    return m;
  };
  return max_finite(log_u) + max_finite(log_v);
}

template <typename T>
std::string precision_loss_message(const char* who, double eps, double B) {
  std::ostringstream os;
  os << who << ": precision lost at eps = " << eps
     << ": the potentials reach |log_u| + |log_v| = " << B << " (beyond 1/16 / epsilon of "
     << type_name<T>() << " = " << 1.0 / 16 / double(std::numeric_limits<T>::epsilon())
     << "), so log G = log_u + log_v + log_K cancels catastrophically and the plan is "
        "meaningless; raise eps or scale the costs down";
  return os.str();
}

namespace {

// Dense fast path of sinkhorn_iterate (large eps: the screened lists would hold most entries).
// One kernel with both potentials absorbed (Schmitzer 2019), rows contiguous:
//   Kr(j, i) = exp(log_K_ij + alpha_i + beta_j),  u~ = exp(log_u - alpha),  v~ = exp(log_v - beta)
//   LSE_j(log_K_ij + log_v_j) = log (Kr^T v~)_i - alpha_i,  LSE_i(log_K_ij + log_u_i) = log (Kr u~)_j - beta_j
// and one sweep over the rows per iteration. Rows go in blocks of fused_block_rows(M) (that
// fill about L1): the block's dot products with v~ are one GEMV (Kr_block^T v~), the new
// u_i and weights u~_i follow in one vector log and exp, and the same rows, still in L1, are
// added into the column sums by a second GEMV (acc += Kr_block u~_block). The kernel is read
// once per u+v iteration instead of twice, and no scalar log / exp runs per row. Rows are cut
// into fixed chunks (a function of N and M only: one below kFusedParallelMin, else kChunks),
// each with its own column accumulator, summed in chunk order: the result does not depend on
// the thread count. Re-absorbs when a potential drifts by more than D = absorb_drift<T>() from
// the absorbed one (200 in double, 30 in float), so u~, v~ stay within e^+-D. Kr is the plan at
// the absorption; once a half-step has run its rows and columns carry about their marginals, and
// a drift of D scales a row's largest term by at least e^-D (e^-200 a_i / M in double: far above
// the underflow at e^-708, the argument of the screened dense mode in lse_screen.h). Session 20:
// D = 30 in double as well had cost 4 absorptions of 64K exps per 1000-iteration call at N = 256.
// A row whose largest term at the absorption is within ~e^42 of the flush (the starting or
// warm-start potentials, which need not carry the marginals; a marginal entry of 1e-300) is
// absorbed row-normalised instead (fused_absorb), so no half-step sums a truncated row. A column
// sum small enough to have lost terms that count (a far column, a tiny target weight) is redone
// exactly from log_K (fused_tiny_columns: one min over the sums per iteration).
// Returns false (the caller falls back to the screened path) if a row or column sum underflows
// to 0 or is not finite.
template <typename T>
struct FusedDense {
  static constexpr long kChunks = 16;
  static constexpr long kMaxBlock = 32;  // rows per GEMV block, at most
  Mat<T> Kr;           // (M, N)
  Vec<T> alpha, beta;  // (N), (M): the absorbed potentials (-inf rows / columns: empty)
  Mat<T> acc;          // (M, chunks): per-chunk column sums
  Vec<T> vt, colsum;   // (M), (M): v~ and the summed column sums (scratch)
  bool absorbed = false;
  bool regular = false;  // no empty row or column (marginals and potentials finite): vector checks
  long absorptions = 0;  // diagnostics
};

// Work (N * M entries) below which the fused sweep runs on one thread. Measured with
// `ot_bench --benchmark_filter=BM_SinkhornIterate_Eps01` at a threshold of 2^15 (docs/benchmarks.md,
// ot/, "Session 7"): 1 vs 2 threads 11.7 vs 31.0 us per iteration at N = M = 256, 54.8 vs 61.0 at
// 512, 206 vs 147 at 1024. Below 1024 the kernel fits in cache and the sweep is tens of
// microseconds, so the fork/join and the merge of 16 accumulators dominate.
constexpr long kFusedParallelMin = 1L << 19;

// Rows per block of the fused sweep: as many as fill 32 KB (L1 here), a multiple of 8 up to
// kMaxBlock, so that the second GEMV finds the block's rows still in L1 (a function of M only,
// so not of the thread count). Where 8 rows do not fit but 4 do (double, 512 < M <= 1024): 4 rows,
// the block's vector log / exp still over 8 lanes (the tail padded). Beyond that 8: 4 rows of
// M = 2048 do not fit either, and twice the blocks cost more.
// `scripts/ab_ot_bench.sh` on BM_SinkhornIterate_Eps01, double (docs/benchmarks.md, ot/): session 19,
// 16 rows against 8 took 0.92x / 0.90x / 1.46x the time at M = 128 / 256 / 512, and 32 rows
// against 16 0.90x / 1.27x / 1.12x; session 21, 4 rows against 8 at M = 1024 0.915x / 0.76x /
// 0.97x in three A/Bs, at M = 2048 1.04x (2 rows: 1.35x).
template <typename T>
long fused_block_rows(long M) {
  constexpr long kL1Bytes = 32 * 1024;
  const long rows = kL1Bytes / (std::max<long>(M, 1) * long(sizeof(T)));
  if (rows < 8) return rows >= 4 && std::is_same_v<T, double> ? 4 : 8;  // measured in double only
  return std::min<long>(rows & ~7L, FusedDense<T>::kMaxBlock);  // a multiple of 8: whole packets
}

// Every entry of d finite with |d| <= bound, in two vectorised reductions (no per-entry branch):
// d - d is 0 for a finite entry and NaN for an infinite or NaN one, and NaN carries through the sum.
template <typename Derived>
bool is_finite_within(const Eigen::ArrayBase<Derived>& d, typename Derived::Scalar bound) {
  using T = typename Derived::Scalar;
  return (d - d).sum() == T(0) && d.abs().maxCoeff() <= bound;
}

// Kr = exp(log_K + alpha + beta) with the potentials of now (alpha = log_u, beta = log_v). An
// empty row (log_u = -inf) is zero; an empty column (log_v = -inf) gives -inf in the sum and
// exp_flush maps it to 0. A row whose largest term is below M 4 min / epsilon (e^-666 at M = 90
// in double, e^-65 in float) may have lost terms to the flush (each below 2 min: e^-708.3,
// e^-87.3) that count next to it, and the next u half-step would sum what is left (the starting
// potentials, or a warm start, need not make the rows carry their marginals). Such a row is
// absorbed row-normalised instead, alpha_i = -max_j(log_K_ij + log_v_j) (largest term 1, as
// the screened dense mode's columns in lse_screen.h): then u~_i = exp(log_u_i - alpha_i) != 1
// (fused_iteration never reads the old u~; the drifted pass below weighs such a row by it).
// Other rows keep alpha_i = log_u_i, so their bits are those of the plain absorption.
template <typename T>
void fused_absorb(FusedDense<T>& f, const Mat<T>& log_Kt, const Vec<T>& log_a, const Vec<T>& log_b,
                  const Vec<T>& log_u, const Vec<T>& log_v) {
  const long M = log_Kt.rows(), N = log_Kt.cols();  // log_Kt: (M, N) = log_K^T, rows of log_K contiguous
  f.alpha = log_u;
  f.beta = log_v;
  resize_huge(f.Kr, M, N);
  const T floor = T(4) * T(M) * std::numeric_limits<T>::min() / std::numeric_limits<T>::epsilon();
  auto row = [&](long i) {
    auto k = f.Kr.col(i);  // (M)
    if (log_u[i] == neg_inf<T>()) {
      k.setZero();
      return;
    }
    k = exp_flush((log_Kt.col(i).array() + log_u[i] + log_v.array()).matrix());
    if (k.maxCoeff() >= floor) return;
    const T mx = (log_Kt.col(i).array() + log_v.array()).maxCoeff();
    if (mx == neg_inf<T>()) return;  // no finite term: the zero sum hands over to the screened path
    f.alpha[i] = -mx;
    k = exp_flush((log_Kt.col(i).array() + f.alpha[i] + log_v.array()).matrix());
  };
  for_each_index(N, N * M, row);
  f.regular = log_a.allFinite() && log_b.allFinite() && log_u.allFinite() && log_v.allFinite();
  f.absorbed = true;
  ++f.absorptions;
}

// The v half-step's column sums S_j = sum_i Kr_ij w_i, w_i = exp(new_u_i - alpha_i), miss the
// terms whose Kr_ij flushed to 0 (each below 1.1 min: the absorbed kernel need not make a column
// carry its mass; a column about 700 eps further from every source than the sources' nearest
// targets, or a target weight of 1e-300), a w below min (only in a row-normalised row, whose Kr
// entries are at most 1) and the rounding of subnormal products. All of them together are below
// 2 N min (W + 1), W = max_i w_i, so a sum of at least 4 N min (W + 1) / epsilon (e^-666 at
// N = 100, W = 1, in double) has lost less than half an ulp. One min over the sums per iteration,
// first against W <= e^D (the sweep kept every |new_u - alpha| within D, unless the drifted pass
// re-absorbed: then W is taken); a column below it is redone, with the actual W, from log_K as the
// naive half-step does (lse_cols), O(N) per such column. A sum that is 0 still hands over to the
// screened path (checked before). cmin: the least sum over the non-empty columns.
template <typename T>
void fused_tiny_columns(const FusedDense<T>& f, const Mat<T>& log_K, const Vec<T>& log_b, T rho,
                        const Vec<T>& new_u, bool drifted, T cmin, Vec<T>& new_v) {
  const long N = log_K.rows(), M = log_K.cols();
  const T tiny = T(4) * T(N) * std::numeric_limits<T>::min() / std::numeric_limits<T>::epsilon();
  auto max_weight = [&] {
    T m = neg_inf<T>();
    for (long i = 0; i < N; ++i) {
      const T d = new_u[i] - f.alpha[i];
      if (d > m) m = d;  // an empty row's NaN (-inf - -inf) is skipped
    }
    return std::exp(m);
  };
  T W = drifted ? max_weight() : std::exp(T(absorb_drift<T>()));
  if (cmin >= tiny * (W + 1)) return;
  if (!drifted) W = max_weight();
  const T floor = tiny * (W + 1), lf = lse_floor<T>();
  for (long j = 0; j < M; ++j) {
    if (log_b[j] == neg_inf<T>() || !(f.colsum[j] < floor)) continue;
    const auto t = log_K.col(j).array() + new_u.array();  // as lse_cols
    const T mx = t.maxCoeff();
    new_v[j] = rho * (log_b[j] - (std::log(((t - mx).max(lf)).exp().sum()) + mx));
  }
}

// One u then v iteration; false: a sum underflowed (nothing was updated).
template <typename T>
bool fused_iteration(FusedDense<T>& f, const Mat<T>& log_K, const Mat<T>& log_Kt,
                     const Vec<T>& log_a, const Vec<T>& log_b, T rho, const Vec<T>& log_u,
                     const Vec<T>& log_v, Vec<T>& new_u, Vec<T>& new_v) {
  using Block = Eigen::Array<T, FusedDense<T>::kMaxBlock, 1>;
  const long N = log_Kt.cols(), M = log_Kt.rows(), B = fused_block_rows<T>(M);
  const long L = std::max<long>(B, 8);  // lanes of the block's vector log / exp: whole packets
  const T drift = T(absorb_drift<T>());
  // log_u is the previous call's new u, which the sweep below kept within drift of alpha (or
  // absorbed); only v can have left the range.
  if (!f.absorbed || max_change(log_v, f.beta) > drift) fused_absorb(f, log_Kt, log_a, log_b, log_u, log_v);
  f.vt = exp_flush(log_v - f.beta);
  if (!f.regular)
    for (long j = 0; j < M; ++j)
      if (log_v[j] == neg_inf<T>()) f.vt[j] = 0;  // an empty column (-inf - -inf would be NaN)
  new_u.resize(N);
  // Chunks are a function of the size only, never of the thread count: one below the threading
  // threshold (no column accumulators to clear and merge), else kChunks.
  const long nc = N * M < kFusedParallelMin ? 1 : std::min<long>(FusedDense<T>::kChunks, N);
  f.acc.setZero(M, nc);
  bool ok = true, drifted = false;
  auto chunk = [&](long c) {
    const long i0 = N * c / nc, i1 = N * (c + 1) / nc;
    auto acc = f.acc.col(c);
    bool chunk_ok = true, chunk_drift = false;
    Block s, la, al, nu, d, w;
    for (long ib = i0; ib < i1; ib += B) {
      const long nb = std::min(B, i1 - ib);
      // s: (nb) = Kr_block^T v~, the rows' sums; a short block's tail is padded (log 1 = 0).
      s.head(nb).matrix().noalias() = f.Kr.middleCols(ib, nb).transpose() * f.vt;
      la.head(nb) = log_a.segment(ib, nb).array();
      al.head(nb) = f.alpha.segment(ib, nb).array();
      if (nb < L) {
        s.segment(nb, L - nb).setOnes();
        la.segment(nb, L - nb).setZero();
        al.segment(nb, L - nb).setZero();
      }
      nu.head(L) = rho * (la.head(L) - (log_fast(s.head(L)) - al.head(L)));  // half_step()
      d.head(L) = nu.head(L) - al.head(L);                                 // the drift from alpha
      w.head(L) = exp_flush(d.head(L));                                     // u~ of the new u
      // No empty row, and every nu finite and within drift of alpha (a sum that is 0, inf or NaN
      // makes its nu inf or NaN, and then d - d is NaN): the per-row checks below would keep
      // every nu and w as they are. Two vectorised reductions for the whole block.
      if (f.regular && is_finite_within(d.head(L), drift)) {
        new_u.segment(ib, nb) = nu.head(nb).matrix();
        if (!chunk_drift) acc.noalias() += f.Kr.middleCols(ib, nb) * w.head(nb).matrix();
        continue;
      }
      for (long k = 0; k < nb; ++k) {
        const long i = ib + k;
        if (la[k] == neg_inf<T>() || al[k] == neg_inf<T>()) {  // an empty row
          new_u[i] = la[k] == neg_inf<T>() ? neg_inf<T>() : T(0);
          chunk_ok = chunk_ok && la[k] == neg_inf<T>();
          w[k] = 0;
          continue;
        }
        if (!(s[k] > T(0)) || !std::isfinite(s[k])) {
          chunk_ok = false;
          w[k] = 0;
          continue;
        }
        new_u[i] = nu[k];
        if (std::abs(d[k]) > drift) chunk_drift = true;  // u~ out of range: second pass below
      }
      if (!chunk_drift) acc.noalias() += f.Kr.middleCols(ib, nb) * w.head(nb).matrix();
    }
    return std::make_pair(chunk_ok, chunk_drift);
  };
  if (!threaded(N * M, kFusedParallelMin)) {
    for (long c = 0; c < nc; ++c) {
      const auto r = chunk(c);
      ok = ok && r.first;
      drifted = drifted || r.second;
    }
  } else {
#ifdef COTREG_HAVE_OPENMP
#pragma omp parallel for schedule(static) reduction(&& : ok) reduction(|| : drifted)
#endif
    for (long c = 0; c < nc; ++c) {
      const auto r = chunk(c);
      ok = ok && r.first;
      drifted = drifted || r.second;
    }
  }
  if (!ok) return false;
  if (drifted) {  // the new u left the absorbed range: absorb it, then the v half-step alone
    fused_absorb(f, log_Kt, log_a, log_b, new_u, log_v);
    f.acc.setZero(M, nc);
    auto chunk2 = [&](long c) {
      const long i0 = N * c / nc, i1 = N * (c + 1) / nc;
      for (long i = i0; i < i1; ++i) {
        if (new_u[i] == neg_inf<T>()) continue;
        if (f.alpha[i] == new_u[i]) {
          f.acc.col(c).noalias() += f.Kr.col(i);  // u~ = 1 after absorbing
        } else {  // a row-normalised row (fused_absorb): u~ = exp(u - alpha)
          f.acc.col(c).noalias() += ExpFlushOp<T>()(new_u[i] - f.alpha[i]) * f.Kr.col(i);
        }
      }
    };
    for_each_index(nc, N * M, chunk2);
  }
  // The column sums, chunk by chunk in index order (the same order for any thread count).
  f.colsum = f.acc.col(0);
  for (long c = 1; c < nc; ++c) f.colsum += f.acc.col(c);
  new_v = (rho * (log_b.array() - (log_fast(f.colsum.array()) - f.beta.array()))).matrix();
  if (f.regular) {
    // A sum 0, inf or NaN: the screened path takes over.
    if (!is_finite_within(new_v.array(), std::numeric_limits<T>::max())) return false;
    fused_tiny_columns(f, log_K, log_b, rho, new_u, drifted, f.colsum.minCoeff(), new_v);
    return true;
  }
  T cmin = std::numeric_limits<T>::infinity();
  for (long j = 0; j < M; ++j) {
    if (log_b[j] == neg_inf<T>()) {
      new_v[j] = neg_inf<T>();
      continue;
    }
    const T sj = f.colsum[j];
    if (f.beta[j] == neg_inf<T>() || !(sj > T(0)) || !std::isfinite(sj)) return false;
    cmin = std::min(cmin, sj);
  }
  fused_tiny_columns(f, log_K, log_b, rho, new_u, drifted, cmin, new_v);
  return true;
}

}  // namespace

template <typename T>
int sinkhorn_iterate(const Mat<T>& log_K, const Vec<T>& log_a, const Vec<T>& log_b, T rho,
                     int max_iter, T tol, Vec<T>& log_u, Vec<T>& log_v, T* last_change) {
  const long N = log_K.rows(), M = log_K.cols();
  if (log_u.size() != N) log_u = Vec<T>::Zero(N);
  if (log_v.size() != M) log_v = Vec<T>::Zero(M);
  Vec<T> lse_u(N), lse_v(M), new_u(N), new_v(M);
  Mat<T> log_Kt;  // u half-steps of the screened path reduce over its columns
  ScreenedLse<T> su, sv;
  FusedDense<T> fused;
  // The fused dense path until a fused sum underflows; decided once, before the first half-step:
  // the screened lists of the first u half-step tell whether the kernel is dense.
  bool use_fused = false;
  if (max_iter > 0) {
    transpose_into(log_K, log_Kt);
    screened_lse_reset(su, log_Kt);
    screened_lse_reset(sv, log_K);
    use_fused = screened_lse_dense(su, log_v);
  }
  T change = std::numeric_limits<T>::infinity();
  int it = 0;
  while (it < max_iter) {
    bool done = false;
    if (use_fused) {
      done = fused_iteration(fused, log_K, log_Kt, log_a, log_b, rho, log_u, log_v, new_u, new_v);
      if (!done) {
        use_fused = false;
        fused.Kr.resize(0, 0);
      }
    }
    if (!done) {
      screened_lse(su, log_v, lse_u);
      half_step(log_a, lse_u, rho, new_u);
      screened_lse(sv, new_u, lse_v);
      half_step(log_b, lse_v, rho, new_v);
    }
    ++it;
    if (tol > 0 || it == max_iter) change = std::max(max_change(new_u, log_u), max_change(new_v, log_v));
    log_u.swap(new_u);
    log_v.swap(new_v);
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
  const T eps = checked_eps<T>("sinkhorn_log", opt.eps);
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
  const T rho = std::isinf(opt.tau) ? T(1) : T(opt.tau / (opt.tau + opt.eps));
  const Vec<T> log_a = a.array().log().matrix(), log_b = b.array().log().matrix();
  Mat<T> log_K;
  resize_huge(log_K, N, M);
  for (Mat<T>* m : {&res.log_plan, &res.plan}) resize_huge(*m, N, M);
  log_K = -C / eps;
  if (opt.reference == Reference::Product) log_K += log_a.replicate(1, M) + log_b.transpose().replicate(N, 1);
  res.iterations = sinkhorn_iterate<T>(log_K, log_a, log_b, rho, opt.max_iter, T(opt.tol), res.log_u,
                                       res.log_v, &res.last_change);
  res.converged = opt.tol > 0 && res.last_change < T(opt.tol);
  const double B = potential_bound(res.log_u, res.log_v);
  COTREG_CHECK(!potentials_lose_precision<T>(B),
               precision_loss_message<T>("sinkhorn_log", opt.eps, B));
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

#define COTREG_OT_INSTANTIATE(T)                                                              \
  template const char* type_name<T>();                                                        \
  template T checked_eps<T>(const char*, double);                                             \
  template double potential_bound<T>(const Vec<T>&, const Vec<T>&);                           \
  template std::string precision_loss_message<T>(const char*, double, double);                \
  template void check_ot_inputs<T>(const char*, const Mat<T>&, const Vec<T>&, const Vec<T>&); \
  template int sinkhorn_iterate<T>(const Mat<T>&, const Vec<T>&, const Vec<T>&, T, int, T,    \
                                   Vec<T>&, Vec<T>&, T*);                                     \
  template SinkhornResult<T> sinkhorn_log<T>(const Mat<T>&, const Vec<T>&, const Vec<T>&,     \
                                             const SinkhornOptions&);
COTREG_OT_INSTANTIATE(float)
COTREG_OT_INSTANTIATE(double)
#undef COTREG_OT_INSTANTIATE

}  // namespace cotreg::ot
