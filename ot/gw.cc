#include "ot/gw.h"

#include "common/check.h"
#include "ot/gemm.h"

namespace cotreg::ot {

template <typename T>
void GwWorkspace<T>::prepare(const Mat<T>& Cp, const Mat<T>& Cq) {
  Cp2 = Cp.cwiseAbs2();
  Cq2 = Cq.cwiseAbs2();
}

template <typename T>
void gw_h(const Mat<T>& Cp, const Mat<T>& Cq, const Mat<T>& G, GwWorkspace<T>& ws, Mat<T>& H) {
  const long N = G.rows(), M = G.cols();
  COTREG_CHECK(Cp.rows() == N && Cp.cols() == N && Cq.rows() == M && Cq.cols() == M,
               "gw_h: plan is " << N << "x" << M << " but Cp is " << Cp.rows() << "x" << Cp.cols()
                                << " and Cq " << Cq.rows() << "x" << Cq.cols());
  COTREG_CHECK(ws.Cp2.rows() == N && ws.Cq2.rows() == M, "gw_h: workspace not prepared for these sizes");
  const Vec<T> r = G.rowwise().sum(), c = G.colwise().sum().transpose();
  gemm<T>(false, false, T(1), G, Cq, T(0), ws.tmp);    // tmp = G Cq            (N, M)
  gemm<T>(true, false, T(-2), Cp, ws.tmp, T(0), H);    // H = -2 Cp^T G Cq      (N, M)
  const Vec<T> a = ws.Cp2.transpose() * r, b = ws.Cq2.transpose() * c;
  H.colwise() += a;
  H.rowwise() += b.transpose();
}

template <typename T>
void gw_h_rank1(const Mat<T>& Cp, const Mat<T>& Cq, const Vec<T>& mu, const Vec<T>& nu, GwWorkspace<T>& ws,
                Mat<T>& H) {
  COTREG_CHECK(Cp.rows() == mu.size() && Cq.rows() == nu.size() && ws.Cp2.rows() == mu.size() &&
                   ws.Cq2.rows() == nu.size(),
               "gw_h_rank1: shape mismatch");
  const Vec<T> r = mu * nu.sum(), c = nu * mu.sum();
  const Vec<T> x = Cp.transpose() * mu, y = Cq.transpose() * nu;
  const Vec<T> a = ws.Cp2.transpose() * r, b = ws.Cq2.transpose() * c;
  H = T(-2) * x * y.transpose();
  H.colwise() += a;
  H.rowwise() += b.transpose();
}

template <typename T>
Mat<T> gw_h(const Mat<T>& Cp, const Mat<T>& Cq, const Mat<T>& G) {
  GwWorkspace<T> ws;
  ws.prepare(Cp, Cq);
  Mat<T> H;
  gw_h(Cp, Cq, G, ws, H);
  return H;
}

template <typename T>
void gw_h_backward(const Mat<T>& Cp, const Mat<T>& Cq, const Mat<T>& G, const Mat<T>& dH,
                   GwWorkspace<T>& ws, Mat<T>* dG, Mat<T>* dCp, Mat<T>* dCq) {
  const long N = G.rows(), M = G.cols();
  COTREG_CHECK(dH.rows() == N && dH.cols() == M, "gw_h_backward: dH shape mismatch");
  const Vec<T> hr = dH.rowwise().sum(), hc = dH.colwise().sum().transpose();
  if (dG) {
    gemm<T>(false, true, T(1), dH, Cq, T(0), ws.tmp);   // tmp = dH Cq^T          (N, M)
    gemm<T>(false, false, T(-2), Cp, ws.tmp, T(1), *dG);  // dG += -2 Cp dH Cq^T
    dG->colwise() += ws.Cp2 * hr;
    dG->rowwise() += (ws.Cq2 * hc).transpose();
  }
  if (dCp) {
    const Vec<T> r = G.rowwise().sum();
    gemm<T>(false, false, T(1), G, Cq, T(0), ws.tmp);     // tmp = G Cq             (N, M)
    gemm<T>(false, true, T(-2), ws.tmp, dH, T(1), *dCp);  // dCp += -2 G Cq dH^T    (N, N)
    dCp->array() += T(2) * Cp.array() * (r * hr.transpose()).array();
  }
  if (dCq) {
    const Vec<T> c = G.colwise().sum().transpose();
    gemm<T>(false, false, T(1), Cp, dH, T(0), ws.tmp);     // tmp = Cp dH            (N, M)
    gemm<T>(true, false, T(-2), G, ws.tmp, T(1), *dCq);   // (M, M)
    dCq->array() += T(2) * Cq.array() * (c * hc.transpose()).array();
  }
}

#define COTREG_GW_INSTANTIATE(T)                                                                   \
  template struct GwWorkspace<T>;                                                                  \
  template void gw_h<T>(const Mat<T>&, const Mat<T>&, const Mat<T>&, GwWorkspace<T>&, Mat<T>&);    \
  template Mat<T> gw_h<T>(const Mat<T>&, const Mat<T>&, const Mat<T>&);                            \
  template void gw_h_rank1<T>(const Mat<T>&, const Mat<T>&, const Vec<T>&, const Vec<T>&, GwWorkspace<T>&, \
                              Mat<T>&);                                                            \
  template void gw_h_backward<T>(const Mat<T>&, const Mat<T>&, const Mat<T>&, const Mat<T>&,       \
                                 GwWorkspace<T>&, Mat<T>*, Mat<T>*, Mat<T>*);
COTREG_GW_INSTANTIATE(float)
COTREG_GW_INSTANTIATE(double)
#undef COTREG_GW_INSTANTIATE

}  // namespace cotreg::ot
