// COTReg cost matrices (Eq. 10-11 of the paper), as the reference pot_coupled_ot.py builds them:
//
//   Cpq_ij = | f_i/|f_i| - g_j/|g_j| |                                             (N, M)
//   Cp_ik  = lam 2 tanh(|p_i - p_k|) + (1 - lam) | f_i/|f_i| - f_k/|f_k| |         (N, N)
//   Cq_jl  = lam 2 tanh(|q_j - q_l|) + (1 - lam) | g_j/|g_j| - g_l/|g_l| |         (M, M)
//
// Distances go through one GEMM (|x|^2 + |y|^2 - 2 x.y); entries whose squared distance is
// below 1e-4 of the operands' scale are recomputed as a direct sum of squared differences, so
// small distances (and the zero diagonal) carry no cancellation error.
#pragma once

#include "ot/types.h"

namespace cotreg::ot {

// Rows scaled to unit L2 norm. X: (N, d); a zero or non-finite row throws cotreg::Error.
template <typename T>
Mat<T> cost_normalise_rows(const Mat<T>& X);

// D_ij = |x_i - y_j| (Euclidean). X: (N, d), Y: (M, d).
template <typename T>
Mat<T> cost_euclidean(const Mat<T>& X, const Mat<T>& Y);

// Cpq (N, M) from raw features f: (N, d), g: (M, d) (normalised inside).
template <typename T>
Mat<T> cost_feature(const Mat<T>& f, const Mat<T>& g);

// Cp (N, N) from coordinates p: (N, 3) and raw features f: (N, d); lam in [0, 1] (paper: 0.1).
template <typename T>
Mat<T> cost_structure(const Mat<T>& p, const Mat<T>& f, double lam);

}  // namespace cotreg::ot
