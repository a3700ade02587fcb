#include "autograd/ops/distance.h"

#include <cmath>

#include "autograd/gemm.h"

namespace cotreg::ag {

template <typename T>
TensorT<T> cdist(Tape& tape, const TensorT<T>& x, const TensorT<T>& y) {
  check_contiguous(x, "cdist");
  check_contiguous(y, "cdist");
  check_finite(x, "cdist");
  check_finite(y, "cdist");
  COTREG_CHECK(x.ndim() == 2 && y.ndim() == 2 && x.shape[1] == y.shape[1],
               "cdist: expects (N, D) and (M, D), got " << shape_str(x.shape) << " and " << shape_str(y.shape));
  const int64_t N = x.shape[0], M = y.shape[0], D = x.shape[1];
  ConstMatMap<T> X(x.data(), N, D), Y(y.data(), M, D);
  const Eigen::Matrix<T, Eigen::Dynamic, 1> xn = X.rowwise().squaredNorm(), yn = Y.rowwise().squaredNorm();
  TensorT<T> out = TensorT<T>::empty({N, M});
  T* po = out.data();
  gemm<T>(false, true, N, M, D, T(-2), x.data(), D, y.data(), D, T(0), po, M);
#pragma omp parallel for if (N * M > 65536) schedule(static)
  for (int64_t i = 0; i < N; ++i)
    for (int64_t j = 0; j < M; ++j) po[i * M + j] = std::sqrt(std::max(po[i * M + j] + xn[i] + yn[j], T(0)));
  tape.record("cdist", {x, y}, out, [x, y, out, N, M, D] {
    // G' = g / d (0 where d == 0); dX = rowsum(G') X - G' Y; dY = colsum(G') Y - G'^T X.
    const T* g = out.grad_data();
    const T* d = out.data();
    TensorT<T> gp = TensorT<T>::empty({N, M});
    T* pg = gp.data();
#pragma omp parallel for if (N * M > 65536) schedule(static)
    for (int64_t k = 0; k < N * M; ++k) pg[k] = d[k] > T(0) ? g[k] / d[k] : T(0);
    ConstMatMap<T> Gp(pg, N, M), X(x.data(), N, D), Y(y.data(), M, D);
    if (x.requires_grad()) {
      MatMap<T> dX(x.grad_data(), N, D);
      dX += Gp.rowwise().sum().asDiagonal() * X;
      gemm<T>(false, false, N, D, M, T(-1), pg, M, y.data(), D, T(1), x.grad_data(), D);
    }
    if (y.requires_grad()) {
      MatMap<T> dY(y.grad_data(), M, D);
      dY += Gp.colwise().sum().transpose().asDiagonal() * Y;
      gemm<T>(true, false, M, D, N, T(-1), pg, M, x.data(), D, T(1), y.grad_data(), D);
    }
  });
  return out;
}

template <typename T>
TensorT<T> l2_normalize(Tape& tape, const TensorT<T>& x, T eps) {
  check_contiguous(x, "l2_normalize");
  check_finite(x, "l2_normalize");
  COTREG_CHECK(x.ndim() >= 1 && eps > T(0), "l2_normalize: needs >= 1 dim and eps > 0");
  const int64_t C = x.shape.back(), R = x.numel() / std::max<int64_t>(C, 1);
  TensorT<T> out = TensorT<T>::empty(x.shape);
  auto norms = std::make_shared<std::vector<T>>(R);  // max(||x_r||, eps)
  ConstMatMap<T> X(x.data(), R, C);
  MatMap<T> Y(out.data(), R, C);
  for (int64_t r = 0; r < R; ++r) {
    (*norms)[r] = std::max(X.row(r).norm(), eps);
    Y.row(r) = X.row(r) / (*norms)[r];
  }
  tape.record("l2_normalize", {x}, out, [x, out, norms, R, C, eps] {
    ConstMatMap<T> G(out.grad_data(), R, C), Y(out.data(), R, C);
    MatMap<T> dX(x.grad_data(), R, C);
    for (int64_t r = 0; r < R; ++r) {
      const T n = (*norms)[r];
      if (n > eps) dX.row(r) += (G.row(r) - Y.row(r) * G.row(r).dot(Y.row(r))) / n;  // (I - y y^T) g / ||x||
      else dX.row(r) += G.row(r) / eps;                                                // y = x / eps (linear)
    }
  });
  return out;
}

#define COTREG_INSTANTIATE(T)                                                     \
  template TensorT<T> cdist<T>(Tape&, const TensorT<T>&, const TensorT<T>&);      \
  template TensorT<T> l2_normalize<T>(Tape&, const TensorT<T>&, T);
COTREG_INSTANTIATE(float)
COTREG_INSTANTIATE(double)
#undef COTREG_INSTANTIATE

}  // namespace cotreg::ag
