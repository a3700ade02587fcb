// Screened log-sum-exp over the columns of a fixed matrix: out_c = LSE_r(A_rc + a_r), for a
// sequence of vectors a (the inner Sinkhorn loop: A = log_K or its transpose is fixed for a
// whole outer step, a = the other potential changes every half-step).
//
// At small eps nearly every term A_rc + a_r lies hundreds of units below its column maximum m_c
// (exp of it is below 1e-300). Terms more than kScreenDrop = 50 below m_c add at most
// R e^-50 < 1e-18 relative to the sum (below half an ulp of double for R < 2^18), so they can
// be left out. Each column keeps the candidate rows within kScreenDrop + 2 kScreenSlack of its
// maximum for a reference vector a_ref; while max |a - a_ref| <= kScreenSlack no other row can
// come within kScreenDrop of the maximum (the maximum itself moves by at most the drift), so the
// LSE is exact to that bound from the candidates alone. A larger drift rebuilds the lists (one
// dense pass without exp). When the lists hold more than a quarter of the entries (large eps)
// the column sums run in the scaling domain instead, with the potentials absorbed into the
// kernel (the stabilised Sinkhorn of Schmitzer 2019):
//   Kt_rc = exp(A_rc + alpha_r - l_c),  alpha = a, l = LSE at the last absorption,
//   out_c = l_c + log sum_r Kt_rc exp(a_r - alpha_r)
// which is one GEMV and R exps per call instead of R C exps. The kernel is re-absorbed (R C exps)
// when max |a - alpha| exceeds D = absorb_drift<T>(), so w = exp(a - alpha) stays within e^+-D.
// Each column of Kt has its maximum in [1/R, 1]; after a drift of at most D its largest term is
// at least e^-D / R, and a term within e^-kScreenDrop of that has Kt >= e^(-2D - kScreenDrop) / R,
// which must not underflow: D = 200 in double (e^-457 / R), 30 in float (as before; float plans are
// approximate anyway). In dense mode the lists are not rebuilt (they are not read); the next
// outer step starts afresh.
//
// Results are deterministic (the same calls give the same bits for any thread count) and
// differ from the dense kernel only by the left-out terms.
#pragma once

#include "ot/types.h"

#include <type_traits>
#include <vector>

namespace cotreg::ot {

constexpr double kScreenDrop = 50.0;   // terms below m_c - 50 are left out
constexpr double kScreenSlack = 80.0;  // drift of a allowed before the lists are rebuilt

// Dense mode of the screened LSE and the fused dense Sinkhorn (sinkhorn.cc): drift of a potential
// allowed before re-absorbing (see above).
template <typename T>
constexpr double absorb_drift() {
  return std::is_same_v<T, float> ? 30.0 : 200.0;
}

// Per-thread scratch of the list-mode sums (screened_lse).
template <typename T>
struct LseScratch {
  std::vector<T> x;       // candidates of the range's columns with several: terms minus their maximum, then exps
  std::vector<long> col;  // (K) those columns
  std::vector<T> m, sum;  // (K) their maxima and sums (then logs)
};

template <typename T>
struct ScreenedLse {
  const Mat<T>* A = nullptr;  // (R, C), not owned; must outlive the calls
  bool rows = false;          // reduce along the rows instead: out_r = LSE_c(A_rc + a_c)
  std::vector<long> ptr;      // (C + 1) CSC offsets into idx / val ((R + 1), CSR, in rows mode)
  std::vector<int> idx;       // candidate rows per column (columns per row)
  std::vector<T> val;         // A_rc of the candidates (contiguous per column / row)
  Vec<T> ref;                 // a at the last build
  bool built = false;
  bool dense = false;         // lists too full: scaling-domain kernel below
  Mat<T> Kt;                  // dense mode: (R, C) absorbed kernel ((C, R) of A^T in rows mode)
  Mat<T> At;                  // rows mode, dense: A^T, formed when the lists turn out dense
  Vec<T> alpha, l;            // dense mode: a and the LSE at the last absorption
  Vec<T> w;                   // dense mode: (R) exp(a - alpha), scratch
  bool absorbed = false;
  LseScratch<T> scratch;      // one-thread scratch
  long rebuilds = 0;          // diagnostics
  long absorptions = 0;
  long calls = 0;
};

// Start on a new matrix A (R, C): the next call builds the lists.
template <typename T>
void screened_lse_reset(ScreenedLse<T>& s, const Mat<T>& A);

// The same over the rows of A (out_r = LSE_c(A_rc + a_c)), without forming A^T: the u half-steps
// on log_K. Lists and results are those of screened_lse_reset on A^T (same candidates, same
// order, same sums); only the dense mode forms A^T.
template <typename T>
void screened_lse_reset_rows(ScreenedLse<T>& s, const Mat<T>& A);

// out: (C) = LSE_r(A_rc + a_r); a: (R). -inf columns give -inf. Rows mode: out (R), a (C).
template <typename T>
void screened_lse(ScreenedLse<T>& s, const Vec<T>& a, Vec<T>& out);

// Whether the lists for a are too full (dense mode), without any LSE: builds them if needed,
// as the next screened_lse call would, but neither absorbs the kernel nor sums (sinkhorn.cc
// decides with it between its fused dense sweep and the screened half-steps).
template <typename T>
bool screened_lse_dense(ScreenedLse<T>& s, const Vec<T>& a);

}  // namespace cotreg::ot
