#include "ot/gw.h"

#include "common/check.h"
#include "ot/gemm.h"
#include "ot/lse.h"

namespace cotreg::ot {

template <typename T>
void GwWorkspace<T>::prepare(const Mat<T>& Cp, const Mat<T>& Cq) {
  resize_huge(Cp2, Cp.rows(), Cp.cols());
  resize_huge(Cq2, Cq.rows(), Cq.cols());
  Cp2 = Cp.cwiseAbs2();
  Cq2 = Cq.cwiseAbs2();
  transpose_into(Cq, CqT);
  // H's dense GEMM reads Cp^T: a column-major copy packs faster than Eigen's transposed view.
  if (is_symmetric(Cp)) CpT.resize(0, 0); else transpose_into(Cp, CpT);
}

namespace {

// H = [(Cp o Cp)^T r]_k + [(Cq o Cq)^T c]_l, the GEMM term is then accumulated into it (no
// separate zeroing and addition passes over H).
// a = (Cp o Cp)^T r (N), b = (Cq o Cq)^T c (M): H's marginal terms, H_kl = a_k + b_l - 2 (...)_kl.
template <typename T>
void gw_marginal_vectors(const Vec<T>& r, const Vec<T>& c, const GwWorkspace<T>& ws, Vec<T>& a, Vec<T>& b) {
  a.noalias() = ws.Cp2.transpose() * r;
  b.noalias() = ws.Cq2.transpose() * c;
}

template <typename T>
void gw_h_marginal_terms(const Vec<T>& r, const Vec<T>& c, const GwWorkspace<T>& ws, Mat<T>& H) {
  Vec<T> a, b;
  gw_marginal_vectors(r, c, ws, a, b);
  resize_huge(H, a.size(), b.size());
  for (long j = 0; j < b.size(); ++j) H.col(j) = (a.array() + b[j]).matrix();
}

}  // namespace

template <typename T>
bool sparse_plan_from(const Mat<T>& G, SparsePlan<T>& S, T floor, long max_nnz) {
  const long N = G.rows(), M = G.cols();
  auto keep = [floor](T g) { return g != T(0) && !(std::abs(g) < floor); };
  S.rows = N;
  S.cols = M;
  S.col_ptr.assign(M + 1, 0);
  auto count = [&](long j) {
    const T* g = G.col(j).data();
    long n = 0;
    for (long i = 0; i < N; ++i) n += keep(g[i]);
    S.col_ptr[j + 1] = n;
  };
  for_each_index(M, N * M, count);
  for (long j = 0; j < M; ++j) S.col_ptr[j + 1] += S.col_ptr[j];
  if (S.nnz() > max_nnz) return false;
  S.row.resize(S.nnz());
  S.val.resize(S.nnz());
  auto fill = [&](long j) {
    long t = S.col_ptr[j];
    if (S.col_ptr[j + 1] == t) return;
    const T* g = G.col(j).data();
    for (long i = 0; i < N; ++i)
      if (keep(g[i])) {
        S.row[t] = int(i);
        S.val[t++] = g[i];
      }
  };
  for_each_index(M, N * M, fill);
  return true;
}

template <typename T>
void sparse_plan_sums(const SparsePlan<T>& S, Vec<T>& r, Vec<T>& c) {
  r.setZero(S.rows);
  c.resize(S.cols);
  for (long j = 0; j < S.cols; ++j) {
    T cj = 0;
    for (long t = S.col_ptr[j]; t < S.col_ptr[j + 1]; ++t) {
      r[S.row[t]] += S.val[t];
      cj += S.val[t];
    }
    c[j] = cj;
  }
}

namespace {

// ws.tmp = (G Cq)^T (M, N) from S: CSR of G by rows (a counting sort of the column-ordered
// entries, each row stays in column order), then per row i one thread's sequence of axpys
// ws.tmp(:, i) = sum_j G_ij Cq(j, :)^T, so the result does not depend on the thread count.
template <typename T>
void sparse_g_cq_transposed(const Mat<T>& Cp, const Mat<T>& Cq, const SparsePlan<T>& S, GwWorkspace<T>& ws,
                            const char* who) {
  const long N = S.rows, M = S.cols;
  COTREG_CHECK(Cp.rows() == N && Cq.rows() == M && ws.CqT.rows() == M && long(S.col_ptr.size()) == M + 1,
               who << ": plan is " << N << "x" << M << " but Cp is " << Cp.rows() << "x" << Cp.cols()
                   << " and Cq " << Cq.rows() << "x" << Cq.cols());
  const long nnz = S.nnz();
  ws.row_ptr.assign(N + 1, 0);
  for (long t = 0; t < nnz; ++t) ++ws.row_ptr[S.row[t] + 1];
  for (long i = 0; i < N; ++i) ws.row_ptr[i + 1] += ws.row_ptr[i];
  ws.col_idx.resize(nnz);
  ws.val.resize(nnz);
  std::vector<long> pos(ws.row_ptr.begin(), ws.row_ptr.end() - 1);
  for (long j = 0; j < M; ++j)
    for (long t = S.col_ptr[j]; t < S.col_ptr[j + 1]; ++t) {
      const long p = pos[S.row[t]]++;
      ws.col_idx[p] = int(j);
      ws.val[p] = S.val[t];
    }
  resize_huge(ws.tmp, M, N);
  for_each_index(N, nnz * M, [&](long i) {
    auto t = ws.tmp.col(i);
    t.setZero();
    for (long k = ws.row_ptr[i]; k < ws.row_ptr[i + 1]; ++k) t.noalias() += ws.val[k] * ws.CqT.col(ws.col_idx[k]);
  }, 1L << 16);
}

}  // namespace

template <typename T>
void gw_h_sparse(const Mat<T>& Cp, const Mat<T>& Cq, const SparsePlan<T>& S, const Vec<T>& r, const Vec<T>& c,
                 GwWorkspace<T>& ws, Mat<T>& H) {
  sparse_g_cq_transposed(Cp, Cq, S, ws, "gw_h_sparse");
  gw_h_marginal_terms(r, c, ws, H);
  gemm<T>(false, true, T(-2), ws.CpT.size() ? ws.CpT : Cp, ws.tmp, T(1), H);  // H += -2 Cp^T G Cq
  ws.last_nnz = S.nnz();
  ws.last_sparse = true;
}

template <typename T>
double gw_objective_sparse(const Mat<T>& Cp, const Mat<T>& Cq, const SparsePlan<T>& S, const Vec<T>& r,
                           const Vec<T>& c, GwWorkspace<T>& ws, Mat<T>& X) {
  const long N = S.rows, M = S.cols;
  COTREG_CHECK(r.size() == N && c.size() == M && ws.Cp2.rows() == N && ws.Cq2.rows() == M,
               "gw_objective_sparse: marginals or workspace do not match the " << N << "x" << M << " plan");
  sparse_g_cq_transposed(Cp, Cq, S, ws, "gw_objective_sparse");
  transpose_into(ws.tmp, X);  // X = G Cq (N, M): its columns are what the dots read
  Vec<T> a, b;
  gw_marginal_vectors(r, c, ws, a, b);
  // H_kl = (a_k + b_l) - 2 Cp(:, k)^T X(:, l) at each entry of S, formed as gw_h_sparse forms it:
  // the cancellation (a + b is ~2000 times H on the paper's problems) stays per entry, as in H,
  // instead of between two global sums (which lost three more digits, docs/ot.md section 2).
  std::vector<double> col_sum(M, 0.0);
  auto column = [&](long l) {
    double s = 0;
    for (long t = S.col_ptr[l]; t < S.col_ptr[l + 1]; ++t) {
      const long k = S.row[t];
      const T h = (a[k] + b[l]) + T(-2) * Cp.col(k).dot(X.col(l));
      s += double(S.val[t]) * double(h);
    }
    col_sum[l] = s;
  };
  for_each_index(M, S.nnz() * N, column);
  double gw = 0;
  for (long l = 0; l < M; ++l) gw += col_sum[l];
  ws.last_nnz = S.nnz();
  ws.last_sparse = true;
  return gw;
}

template <typename T>
void gw_h(const Mat<T>& Cp, const Mat<T>& Cq, const Mat<T>& G, GwWorkspace<T>& ws, Mat<T>& H) {
  const long N = G.rows(), M = G.cols();
  COTREG_CHECK(Cp.rows() == N && Cp.cols() == N && Cq.rows() == M && Cq.cols() == M,
               "gw_h: plan is " << N << "x" << M << " but Cp is " << Cp.rows() << "x" << Cp.cols()
                                << " and Cq " << Cq.rows() << "x" << Cq.cols());
  COTREG_CHECK(ws.Cp2.rows() == N && ws.Cq2.rows() == M, "gw_h: workspace not prepared for these sizes");
  const long max_sparse = long(kGwSparseFraction * double(N) * double(M));
  const T floor = G.size() ? gw_h_support_floor(G.cwiseAbs().maxCoeff(), N, M) : T(0);
  if (ws.CqT.rows() == M && sparse_plan_from(G, ws.plan, floor, max_sparse)) {
    Vec<T> r, c;
    sparse_plan_sums(ws.plan, r, c);
    gw_h_sparse(Cp, Cq, ws.plan, r, c, ws, H);
    return;
  }
  gw_h_dense<T>(Cp, Cq, G, G.rowwise().sum(), G.colwise().sum().transpose(), ws, H);
}

template <typename T>
void gw_h_dense(const Mat<T>& Cp, const Mat<T>& Cq, const Mat<T>& G, const Vec<T>& r, const Vec<T>& c,
                GwWorkspace<T>& ws, Mat<T>& H) {
  const long N = G.rows(), M = G.cols();
  resize_huge(ws.tmp, N, M);
  gemm<T>(false, false, T(1), G, Cq, T(0), ws.tmp);  // tmp = G Cq            (N, M)
  gw_h_marginal_terms(r, c, ws, H);
  gemm<T>(true, false, T(-2), Cp, ws.tmp, T(1), H);  // H += -2 Cp^T G Cq     (N, M)
  ws.last_nnz = G.size();
  ws.last_sparse = false;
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
  template bool sparse_plan_from<T>(const Mat<T>&, SparsePlan<T>&, T, long);                       \
  template void sparse_plan_sums<T>(const SparsePlan<T>&, Vec<T>&, Vec<T>&);                       \
  template void gw_h_sparse<T>(const Mat<T>&, const Mat<T>&, const SparsePlan<T>&, const Vec<T>&,  \
                               const Vec<T>&, GwWorkspace<T>&, Mat<T>&);                           \
  template double gw_objective_sparse<T>(const Mat<T>&, const Mat<T>&, const SparsePlan<T>&, const Vec<T>&, \
                                         const Vec<T>&, GwWorkspace<T>&, Mat<T>&);                 \
  template void gw_h<T>(const Mat<T>&, const Mat<T>&, const Mat<T>&, GwWorkspace<T>&, Mat<T>&);    \
  template void gw_h_dense<T>(const Mat<T>&, const Mat<T>&, const Mat<T>&, const Vec<T>&, const Vec<T>&, \
                              GwWorkspace<T>&, Mat<T>&);                                           \
  template Mat<T> gw_h<T>(const Mat<T>&, const Mat<T>&, const Mat<T>&);                            \
  template void gw_h_rank1<T>(const Mat<T>&, const Mat<T>&, const Vec<T>&, const Vec<T>&, GwWorkspace<T>&, \
                              Mat<T>&);                                                            \
  template void gw_h_backward<T>(const Mat<T>&, const Mat<T>&, const Mat<T>&, const Mat<T>&,       \
                                 GwWorkspace<T>&, Mat<T>*, Mat<T>*, Mat<T>*);
COTREG_GW_INSTANTIATE(float)
COTREG_GW_INSTANTIATE(double)
#undef COTREG_GW_INSTANTIATE

}  // namespace cotreg::ot
