// The Gromov-Wasserstein term of COTReg (Eq. 8 of the paper) by the square-loss decomposition
// (Peyre, Cuturi, Solomon 2016, Prop. 1) with the plan's own marginals (the plan is unbalanced,
// so POT's init_matrix with the fixed marginals would be wrong):
//
//   H(Cp, Cq, G)_kl = sum_ij (Cp_ik - Cq_jl)^2 G_ij
//                   = [(Cp o Cp)^T r]_k + [(Cq o Cq)^T c]_l - 2 (Cp^T G Cq)_kl,   r = G 1, c = G^T 1
//
// Two GEMMs: 2 N^2 M + 2 N M^2 flops. Cp, Cq need not be symmetric. When the plan is sparse
// (at most kGwSparseFraction of its entries non-zero, as at eps = 0.001 after the first outer
// steps, where exp underflows to exact zeros) G Cq is formed from the non-zeros only
// (2 nnz M flops) and only the Cp^T (G Cq) GEMM stays dense. "Non-zero" means at or above
// gw_h_support_floor: the entries skipped are exact zeros or hold together at most
// 2^-(digits + 8) of the largest entry, so the result differs from the dense form by less than
// its own rounding (gw_h_support_floor says why).
#pragma once

#include "ot/types.h"

#include <cmath>
#include <limits>
#include <vector>

namespace cotreg::ot {

// Squares and scratch reused across calls (no allocation in the solver's outer loop).
constexpr double kGwSparseFraction = 1.0 / 4;  // crossover measured at N = 1024 (docs/decisions.md, ot/)

// A plan's non-zeros in column order (CSC): column j holds rows row[col_ptr[j] .. col_ptr[j + 1])
// in increasing order with values val[...]. The solver fills it while it forms the plan.
template <typename T>
struct SparsePlan {
  long rows = 0, cols = 0;
  std::vector<long> col_ptr;  // (cols + 1)
  std::vector<int> row;
  std::vector<T> val;
  long nnz() const { return col_ptr.empty() ? 0 : col_ptr.back(); }
};

template <typename T>
struct GwWorkspace {
  Mat<T> Cp2, Cq2;  // (N, N), (M, M): Cp o Cp, Cq o Cq
  Mat<T> CqT;       // (M, M): Cq^T, columns = rows of Cq (sparse path)
  Mat<T> CpT;       // (N, N): Cp^T, empty when Cp is exactly symmetric (then Cp itself is used)
  Mat<T> tmp;       // (N, M), or (M, N) = (G Cq)^T on the sparse path
  std::vector<long> row_ptr;  // sparse path: CSR of G, (N + 1)
  std::vector<int> col_idx;
  std::vector<T> val;
  SparsePlan<T> plan;         // gw_h's own copy of G's non-zeros (sparse path)
  long last_nnz = -1;         // diagnostics: entries of the last plan H used (all, if dense)
  bool last_sparse = false;
  void prepare(const Mat<T>& Cp, const Mat<T>& Cq);
};

// The smallest plan entry H uses, for a plan G: (N, M) whose largest |entry| is g_max:
//   floor = g_max 2^-(digits + 8) / (N M)      (digits = 53 in double, 24 in float).
// The entries below it hold at most 2^-(digits + 8) g_max together, so leaving them out moves
// each H_kl = sum_ij (Cp_ik - Cq_jl)^2 G_ij by at most 2^-(digits + 8) g_max D^2, D = the largest
// |Cp_ik - Cq_jl|: 256 times less than one unit roundoff of g_max D^2, the size of H's largest
// terms. At the paper's eps = 0.001 the plan after the first outer step has half
// its entries above exp's underflow but 1.3 % above this floor (N = M = 1024, docs/ot.md), so
// every outer step's H takes the one-GEMM path (by non-zeros alone, the first two took two).
template <typename T>
T gw_h_support_floor(T g_max, long N, long M) {
  return g_max * std::ldexp(T(1), -(std::numeric_limits<T>::digits + 8)) / (T(N) * T(M));
}

// S = the entries of G that are non-zero and not below floor in magnitude (NaN counts as kept),
// column by column, when there are at most max_nnz of them; returns false (S unfilled) otherwise.
template <typename T>
bool sparse_plan_from(const Mat<T>& G, SparsePlan<T>& S, T floor = T(0),
                      long max_nnz = std::numeric_limits<long>::max());

// r = G 1 (N), c = G^T 1 (M) from the non-zeros, each entry summed in column order.
template <typename T>
void sparse_plan_sums(const SparsePlan<T>& S, Vec<T>& r, Vec<T>& c);

// H from the plan's non-zeros: (G Cq)^T by 2 nnz M flops, then the one dense GEMM
// -2 Cp^T (G Cq), plus the marginal terms with r, c = the plan's marginals (sparse_plan_sums).
template <typename T>
void gw_h_sparse(const Mat<T>& Cp, const Mat<T>& Cq, const SparsePlan<T>& S, const Vec<T>& r, const Vec<T>& c,
                 GwWorkspace<T>& ws, Mat<T>& H);

// <H(G), G> = sum_kl H(G)_kl G_kl over the plan's non-zeros S without forming H (the solver's
// last outer step, where H is needed for the objective only): H only at S's entries,
//   H_kl = a_k + b_l - 2 Cp(:, k)^T X(:, l),   a = (Cp o Cp)^T r,  b = (Cq o Cq)^T c,  X = G Cq (N, M)
// X by 2 nnz M flops as in gw_h_sparse, then one dot of length N per entry of S (2 nnz N flops):
// no 2 N^2 M GEMM. r, c: the plan's marginals (sparse_plan_sums). X: (N, M) scratch (receives
// G Cq). Summed in double, per column and then in column order (thread-count independent).
template <typename T>
double gw_objective_sparse(const Mat<T>& Cp, const Mat<T>& Cq, const SparsePlan<T>& S, const Vec<T>& r,
                           const Vec<T>& c, GwWorkspace<T>& ws, Mat<T>& X);

// H: (N, M). Cp: (N, N), Cq: (M, M), G: (N, M); ws prepared for Cp, Cq. Takes the sparse path
// (sparse_plan_from, gw_h_sparse) when at most kGwSparseFraction of G is at or above
// gw_h_support_floor.
template <typename T>
void gw_h(const Mat<T>& Cp, const Mat<T>& Cq, const Mat<T>& G, GwWorkspace<T>& ws, Mat<T>& H);

// H of a rank-one plan G = mu nu^T (the solver's G^0) by two GEMVs instead of two GEMMs:
// Cp^T G Cq = (Cp^T mu)(Cq^T nu)^T, r = mu sum(nu), c = nu sum(mu).
template <typename T>
void gw_h_rank1(const Mat<T>& Cp, const Mat<T>& Cq, const Vec<T>& mu, const Vec<T>& nu, GwWorkspace<T>& ws,
                Mat<T>& H);

// The two-GEMM form alone, with r = G 1, c = G^T 1 given: what gw_h runs when the plan is not
// sparse. The solver calls it directly once new_plan has found the plan dense.
template <typename T>
void gw_h_dense(const Mat<T>& Cp, const Mat<T>& Cq, const Mat<T>& G, const Vec<T>& r, const Vec<T>& c,
                GwWorkspace<T>& ws, Mat<T>& H);

// Convenience form (allocates).
template <typename T>
Mat<T> gw_h(const Mat<T>& Cp, const Mat<T>& Cq, const Mat<T>& G);

// Backward of H: given dH (N, M), accumulates dG (N, M), dCp (N, N), dCq (M, M):
//   dG_ij  += (Cp2 dH 1)_i + (Cq2 dH^T 1)_j - 2 (Cp dH Cq^T)_ij
//   dCp_ik += 2 Cp_ik r_i (dH 1)_k - 2 (G Cq dH^T)_ik,  dCq_jl += 2 Cq_jl c_j (dH^T 1)_l - 2 (G^T Cp dH)_jl
// Any of dG, dCp, dCq may be null (not needed).
template <typename T>
void gw_h_backward(const Mat<T>& Cp, const Mat<T>& Cq, const Mat<T>& G, const Mat<T>& dH,
                   GwWorkspace<T>& ws, Mat<T>* dG, Mat<T>* dCp, Mat<T>* dCq);

}  // namespace cotreg::ot
