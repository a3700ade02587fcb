#include "ot/lse_screen.h"

#include "common/check.h"
#include "ot/lse.h"

#include <cmath>

namespace cotreg::ot {

template <typename T>
void screened_lse_reset(ScreenedLse<T>& s, const Mat<T>& A) {
  s.A = &A;
  s.built = false;
}

namespace {

// Candidate lists for reference a: rows within drop + 2 slack of each column's maximum.
template <typename T>
void build(ScreenedLse<T>& s, const Vec<T>& a) {
  const Mat<T>& A = *s.A;
  const long R = A.rows(), C = A.cols();
  const T keep = T(kScreenDrop + 2 * kScreenSlack);
  std::vector<long> count(C + 1, 0);
  Vec<T> mx(C);
#ifdef COTREG_HAVE_OPENMP
#pragma omp parallel for schedule(static) if (R * C >= kLseParallelMin)
#endif
  for (long c = 0; c < C; ++c) {
    const T m = (A.col(c).array() + a.array()).maxCoeff();
    mx[c] = m;
    count[c + 1] = m == neg_inf<T>() ? 0 : ((A.col(c).array() + a.array() - m) >= -keep).count();
  }
  for (long c = 0; c < C; ++c) count[c + 1] += count[c];
  s.ptr = count;
  s.dense = double(count[C]) > 0.25 * double(R) * double(C);
  s.ref = a;
  s.built = true;
  ++s.rebuilds;
  if (s.dense) return;
  s.idx.resize(count[C]);
  s.val.resize(count[C]);
#ifdef COTREG_HAVE_OPENMP
#pragma omp parallel for schedule(static) if (R * C >= kLseParallelMin)
#endif
  for (long c = 0; c < C; ++c) {
    if (mx[c] == neg_inf<T>()) continue;
    long t = s.ptr[c];
    for (long r = 0; r < R; ++r)
      if (A(r, c) + a[r] - mx[c] >= -keep) {
        s.idx[t] = int(r);
        s.val[t] = A(r, c);
        ++t;
      }
  }
}

}  // namespace

template <typename T>
void screened_lse(ScreenedLse<T>& s, const Vec<T>& a, Vec<T>& out) {
  COTREG_CHECK(s.A != nullptr, "screened_lse: call screened_lse_reset first");
  const Mat<T>& A = *s.A;
  const long R = A.rows(), C = A.cols();
  COTREG_CHECK(a.size() == R, "screened_lse: vector has " << a.size() << " entries, matrix " << R << " rows");
  ++s.calls;
  if (!s.built || max_change(a, s.ref) > T(kScreenSlack)) build(s, a);
  if (s.dense) {
    lse_cols(A, a, out);
    return;
  }
  out.resize(C);
  const long work = s.ptr[C] + C;  // entries touched: thread only when it pays
#ifdef COTREG_HAVE_OPENMP
#pragma omp parallel if (work >= kLseParallelMin)
#endif
  {
    std::vector<T> buf;
#ifdef COTREG_HAVE_OPENMP
#pragma omp for schedule(static)
#endif
    for (long c = 0; c < C; ++c) {
      const long b = s.ptr[c], n = s.ptr[c + 1] - b;
      if (n == 0) {
        out[c] = neg_inf<T>();
        continue;
      }
      buf.resize(n);
      T m = neg_inf<T>();
      for (long t = 0; t < n; ++t) {
        buf[t] = s.val[b + t] + a[s.idx[b + t]];
        m = std::max(m, buf[t]);
      }
      if (m == neg_inf<T>()) {
        out[c] = neg_inf<T>();
        continue;
      }
      Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>> x(buf.data(), n);
      out[c] = std::log(((x - m).max(lse_floor<T>())).exp().sum()) + m;
    }
  }
}

template void screened_lse_reset<float>(ScreenedLse<float>&, const Mat<float>&);
template void screened_lse_reset<double>(ScreenedLse<double>&, const Mat<double>&);
template void screened_lse<float>(ScreenedLse<float>&, const Vec<float>&, Vec<float>&);
template void screened_lse<double>(ScreenedLse<double>&, const Vec<double>&, Vec<double>&);

}  // namespace cotreg::ot
