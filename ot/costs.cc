#include "ot/costs.h"

#include "common/check.h"
#include "ot/gemm.h"
#include "ot/lse.h"

#include <cmath>

namespace cotreg::ot {

template <typename T>
Mat<T> cost_normalise_rows(const Mat<T>& X) {
  COTREG_CHECK(X.allFinite(), "cost_normalise_rows: features have NaN or Inf entries");
  const Vec<T> n = X.rowwise().norm();
  for (long i = 0; i < n.size(); ++i)
    COTREG_CHECK(n[i] > 0, "cost_normalise_rows: feature row " << i << " is zero (cannot normalise)");
  return n.cwiseInverse().asDiagonal() * X;
}

template <typename T>
Mat<T> cost_euclidean(const Mat<T>& X, const Mat<T>& Y) {
  COTREG_CHECK(X.cols() == Y.cols(), "cost_euclidean: dimensions differ (" << X.cols() << " vs " << Y.cols() << ")");
  COTREG_CHECK(X.allFinite() && Y.allFinite(), "cost_euclidean: points have NaN or Inf entries");
  const long N = X.rows(), M = Y.rows();
  const Vec<T> xx = X.rowwise().squaredNorm(), yy = Y.rowwise().squaredNorm();
  Mat<T> D;
  gemm<T>(false, true, T(-2), X, Y, T(0), D);  // -2 X Y^T
  for_each_index(M, N * M, [&](long j) {
    for (long i = 0; i < N; ++i) {
      const T scale = xx[i] + yy[j];
      T d2 = D(i, j) + scale;
      if (d2 < T(1e-4) * scale) d2 = (X.row(i) - Y.row(j)).squaredNorm();  // cancellation guard
      D(i, j) = std::sqrt(std::max(d2, T(0)));
    }
  });
  return D;
}

template <typename T>
Mat<T> cost_feature(const Mat<T>& f, const Mat<T>& g) {
  return cost_euclidean<T>(cost_normalise_rows<T>(f), cost_normalise_rows<T>(g));
}

template <typename T>
Mat<T> cost_structure(const Mat<T>& p, const Mat<T>& f, double lam) {
  COTREG_CHECK(lam >= 0 && lam <= 1, "cost_structure: lam must be in [0, 1], got " << lam);
  COTREG_CHECK(p.rows() == f.rows(), "cost_structure: " << p.rows() << " coordinates but " << f.rows() << " features");
  const Mat<T> fn = cost_normalise_rows<T>(f);
  const Mat<T> dp = cost_euclidean<T>(p, p), df = cost_euclidean<T>(fn, fn);
  return (T(lam) * T(2) * dp.array().tanh() + T(1 - lam) * df.array()).matrix();
}

#define COTREG_COST_INSTANTIATE(T)                                 \
  template Mat<T> cost_normalise_rows<T>(const Mat<T>&);           \
  template Mat<T> cost_euclidean<T>(const Mat<T>&, const Mat<T>&); \
  template Mat<T> cost_feature<T>(const Mat<T>&, const Mat<T>&);   \
  template Mat<T> cost_structure<T>(const Mat<T>&, const Mat<T>&, double);
COTREG_COST_INSTANTIATE(float)
COTREG_COST_INSTANTIATE(double)
#undef COTREG_COST_INSTANTIATE

}  // namespace cotreg::ot
