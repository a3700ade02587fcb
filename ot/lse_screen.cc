#include "ot/lse_screen.h"

#include "common/check.h"
#include "ot/lse.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace cotreg::ot {

template <typename T>
void screened_lse_reset(ScreenedLse<T>& s, const Mat<T>& A) {
  s.A = &A;
  s.rows = false;
  s.built = false;
}

template <typename T>
void screened_lse_reset_rows(ScreenedLse<T>& s, const Mat<T>& A) {
  s.A = &A;
  s.rows = true;
  s.built = false;
}

namespace {

// The rows r of column x (n entries) with (x_r + a_r) - m >= lo, in order, into idx / val;
// stops after the `count` of them (counted with the same expression). With AVX-512 the test
// runs on 8 doubles at a time and only the set bits are visited: late in a solve a column has
// one or two candidates among 1024 rows.
template <typename T>
void collect_column(const T* x, const T* a, long n, T m, T lo, long count, int* idx, T* val) {
  long t = 0, r = 0;
#if defined(__AVX512F__)
  if constexpr (std::is_same_v<T, double>) {
    const __m512d vm = _mm512_set1_pd(m), vlo = _mm512_set1_pd(lo);
    for (; r + 8 <= n && t < count; r += 8) {
      const __m512d v = _mm512_sub_pd(_mm512_add_pd(_mm512_loadu_pd(x + r), _mm512_loadu_pd(a + r)), vm);
      unsigned k = _mm512_cmp_pd_mask(v, vlo, _CMP_GE_OQ);
      for (; k; k &= k - 1) {
        const long q = r + __builtin_ctz(k);
        idx[t] = int(q);
        val[t++] = x[q];
      }
    }
  }
#endif
  for (; r < n && t < count; ++r)
    if (x[r] + a[r] - m >= lo) {
      idx[t] = int(r);
      val[t++] = x[r];
    }
}

// Candidate lists for reference a: rows within drop + 2 slack of each column's maximum.
template <typename T>
void build(ScreenedLse<T>& s, const Vec<T>& a) {
  const Mat<T>& A = *s.A;
  const long R = A.rows(), C = A.cols();
  const T keep = T(kScreenDrop + 2 * kScreenSlack);
  std::vector<long> count(C + 1, 0);
  Vec<T> mx(C);
  for_each_index(C, R * C, [&](long c) {
    const T m = (A.col(c).array() + a.array()).maxCoeff();
    mx[c] = m;
    count[c + 1] = m == neg_inf<T>() ? 0 : ((A.col(c).array() + a.array() - m) >= -keep).count();
  });
  for (long c = 0; c < C; ++c) count[c + 1] += count[c];
  s.ptr = count;
  s.dense = double(count[C]) > 0.25 * double(R) * double(C);
  s.ref = a;
  s.built = true;
  s.absorbed = false;
  ++s.rebuilds;
  if (s.dense) return;
  s.idx.resize(count[C]);
  s.val.resize(count[C]);
  for_each_index(C, R * C, [&](long c) {
    if (mx[c] == neg_inf<T>()) return;
    collect_column(A.col(c).data(), a.data(), R, mx[c], -keep, s.ptr[c + 1] - s.ptr[c], s.idx.data() + s.ptr[c],
                   s.val.data() + s.ptr[c]);
  });
}

// Dense mode: Kt = exp(A + alpha (+) -l) with alpha = a and l = the exact LSE for this a;
// rows where a = -inf are excluded (zeroed).
template <typename T>
void absorb(ScreenedLse<T>& s, const Mat<T>& A, const Vec<T>& a) {
  const long R = A.rows(), C = A.cols();
  lse_cols(A, a, s.l);
  s.alpha = a;  // raw (-inf kept, so the drift test ignores rows that stay empty)
  const Vec<T> af = (a.array() == neg_inf<T>()).select(T(0), a.array()).matrix();
  resize_huge(s.Kt, R, C);
  for_each_index(C, R * C, [&](long c) {
    if (s.l[c] == neg_inf<T>()) {
      s.Kt.col(c).setZero();
      return;
    }
    s.Kt.col(c) = exp_flush((A.col(c).array() + af.array() - s.l[c]).matrix());
    for (long r = 0; r < R; ++r)
      if (a[r] == neg_inf<T>()) s.Kt(r, c) = 0;
  });
  s.absorbed = true;
  ++s.absorptions;
}

// Rows mode works on kRowChunks fixed blocks of rows (a function of R and C only, so the same for
// any thread count); each block walks the columns, loads contiguous. Below the threading
// threshold one block: 16 blocks of 2 rows each made a 32 x 32 rebuild (the fine level's patch
// pairs) 1024 tiny vector operations. The lists do not depend on the blocks.
constexpr long kRowChunks = 16;

// Rows mode of build: per row r, the columns within drop + 2 slack of max_c (A_rc + a_c), in
// column order (the lists build() makes on A^T).
template <typename T>
void build_rows(ScreenedLse<T>& s, const Vec<T>& a) {
  const Mat<T>& A = *s.A;
  const long R = A.rows(), C = A.cols();
  const long nq = R * C < kLseParallelMin ? 1 : std::min(kRowChunks, std::max(R, 1L));
  const T keep = T(kScreenDrop + 2 * kScreenSlack);
  Vec<T> mx(R);
  s.ptr.assign(R + 1, 0);
  auto chunk_counts = [&](long q) {
    const long r0 = R * q / nq, n = R * (q + 1) / nq - r0;
    if (n == 0) return;
    auto m = mx.segment(r0, n).array();
    m.setConstant(neg_inf<T>());
    for (long c = 0; c < C; ++c) m = m.max(A.col(c).segment(r0, n).array() + a[c]);
    Eigen::Array<long, Eigen::Dynamic, 1> cnt = Eigen::Array<long, Eigen::Dynamic, 1>::Zero(n);
    for (long c = 0; c < C; ++c)
      cnt += ((A.col(c).segment(r0, n).array() + a[c] - m) >= -keep).template cast<long>();
    for (long i = 0; i < n; ++i) s.ptr[r0 + i + 1] = m[i] == neg_inf<T>() ? 0 : cnt[i];
  };
  for_each_index(nq, R * C, chunk_counts);
  for (long r = 0; r < R; ++r) s.ptr[r + 1] += s.ptr[r];
  s.dense = double(s.ptr[R]) > 0.25 * double(R) * double(C);
  s.ref = a;
  s.built = true;
  s.absorbed = false;
  ++s.rebuilds;
  if (s.dense) {  // the dense mode runs as on A^T (the same sums in the same order as build())
    transpose_into(A, s.At);
    return;
  }
  s.idx.resize(s.ptr[R]);
  s.val.resize(s.ptr[R]);
  auto chunk_fill = [&](long q) {
    const long r0 = R * q / nq, r1 = R * (q + 1) / nq;
    std::vector<long> pos(s.ptr.begin() + r0, s.ptr.begin() + r1);
    for (long c = 0; c < C; ++c) {
      const T* x = A.col(c).data();
      const T ac = a[c];
      long r = r0;
#if defined(__AVX512F__)
      if constexpr (std::is_same_v<T, double>) {
        const __m512d va = _mm512_set1_pd(ac), vlo = _mm512_set1_pd(-keep);
        for (; r + 8 <= r1; r += 8) {
          const __m512d v = _mm512_sub_pd(_mm512_add_pd(_mm512_loadu_pd(x + r), va), _mm512_loadu_pd(mx.data() + r));
          for (unsigned k = _mm512_cmp_pd_mask(v, vlo, _CMP_GE_OQ); k; k &= k - 1) {
            const long i = r + __builtin_ctz(k);
            const long p = pos[i - r0]++;
            s.idx[p] = int(c);
            s.val[p] = x[i];
          }
        }
      }
#endif
      for (; r < r1; ++r)
        if (x[r] + ac - mx[r] >= -keep) {
          const long p = pos[r - r0]++;
          s.idx[p] = int(c);
          s.val[p] = x[r];
        }
    }
  };
  for_each_index(nq, R * C, chunk_fill);
}

}  // namespace

template <typename T>
void screened_lse(ScreenedLse<T>& s, const Vec<T>& a, Vec<T>& out) {
  COTREG_CHECK(s.A != nullptr, "screened_lse: call screened_lse_reset first");
  const Mat<T>& A = *s.A;
  // R: entries of a (reduced over), C: outputs; swapped in rows mode
  const long R = s.rows ? A.cols() : A.rows(), C = s.rows ? A.rows() : A.cols();
  COTREG_CHECK(a.size() == R, "screened_lse: vector has " << a.size() << " entries, matrix " << A.rows() << "x"
                                                          << A.cols() << (s.rows ? " (rows mode)" : ""));
  ++s.calls;
  if (!s.built || (!s.dense && max_change(a, s.ref) > T(kScreenSlack))) {
    if (s.rows) build_rows(s, a); else build(s, a);
  }
  if (s.dense) {
    if (!s.absorbed || max_change(a, s.alpha) > T(absorb_drift<T>())) {
      absorb(s, s.rows ? s.At : A, a);
      out = s.l;  // exact at the absorption point
      return;
    }
    // w: (R) within e^+-absorb_drift; 0 on rows that are -inf (empty). The exps and then the logs
    // of the column sums in packets (a select() would run glibc's exp entry by entry).
    Vec<T>& w = s.w;
    w = exp_flush(a - s.alpha);
    for (long r = 0; r < R; ++r)
      if (a[r] == neg_inf<T>()) w[r] = 0;  // -inf - -inf would be NaN
    out.resize(C);
    for_each_index(C, R * C, [&](long c) { out[c] = s.Kt.col(c).dot(w); });
    out.array() = s.l.array() + log_fast(out.array());
    for (long c = 0; c < C; ++c)
      if (s.l[c] == neg_inf<T>()) out[c] = neg_inf<T>();
    return;
  }
  out.resize(C);
  const long work = s.ptr[C] + C;  // entries touched: thread only when it pays
  // Columns [c0, c1) in four passes, so that exp and log run in full packets over all the
  // columns with several candidates instead of one glibc call per candidate (such a column holds
  // 2-8 late in a solve, too few for packets of its own): (1) each column's terms minus its
  // maximum, floored, appended to one buffer (a column with one candidate is that term, exactly,
  // and needs no exp or log); (2) exp over the buffer; (3) each column's sum, in candidate order;
  // (4) log over the sums. exp_flush and log_fast give an entry the same bits wherever it falls
  // in a buffer, so a column's result does not depend on the range it was computed in (the
  // thread count).
  auto columns = [&](long c0, long c1, LseScratch<T>& sc) {
    // Raw pointers: through the vectors and Eigen objects GCC reloaded every base pointer for
    // every column (the stores to out might alias them), which was most of a one-candidate column.
    const long* ptr = s.ptr.data();
    const int* idx = s.idx.data();
    const T* val = s.val.data();
    const T* pa = a.data();
    T* po = out.data();
    sc.x.resize(ptr[c1] - ptr[c0]);
    sc.col.resize(c1 - c0);
    sc.m.resize(c1 - c0);
    T* xs = sc.x.data();
    long* cols = sc.col.data();
    T* ms = sc.m.data();
    long pos = 0, K = 0;
    for (long c = c0; c < c1; ++c) {
      const long b = ptr[c], n = ptr[c + 1] - b;
      if (n < 2) {  // none (-inf) or one candidate: LSE = the term
        po[c] = n == 0 ? neg_inf<T>() : val[b] + pa[idx[b]];
        continue;
      }
      // The terms are formed twice (for the maximum, then for the buffer) rather than stored and
      // re-read: the buffer's vector loads of just-stored scalars missed store forwarding, a
      // quarter of this function's time at 2-8 candidates per column (perf annotate).
      T m = neg_inf<T>();
      for (long t = 0; t < n; ++t) m = std::max(m, val[b + t] + pa[idx[b + t]]);
      if (m == neg_inf<T>()) {
        po[c] = m;
        continue;
      }
      T* x = xs + pos;
      for (long t = 0; t < n; ++t) x[t] = std::max((val[b + t] + pa[idx[b + t]]) - m, lse_floor<T>());
      cols[K] = c;
      ms[K++] = m;
      pos += n;
    }
    if (K == 0) return;
    Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>> X(xs, pos);
    X = exp_flush(X);  // the floor keeps every term in exp's normal range
    sc.sum.resize(K);
    T* sums = sc.sum.data();
    pos = 0;
    for (long k = 0; k < K; ++k) {
      const long n = ptr[cols[k] + 1] - ptr[cols[k]];
      T sum = 0;
      for (long t = 0; t < n; ++t) sum += xs[pos + t];
      sums[k] = sum;
      pos += n;
    }
    Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>> S(sums, K);
    S = log_fast(S);
    for (long k = 0; k < K; ++k) po[cols[k]] = sums[k] + ms[k];
  };
  // Small work (or a call inside a parallel region) runs outside any OpenMP region: even a
  // one-thread region costs futex calls (about 3 us each on this machine), more than the whole
  // half-step at N = 128.
  if (!threaded(work)) {
    columns(0, C, s.scratch);
    return;
  }
  for_each_row_block(C, work, [&](long c0, long c1) {  // a block of columns per thread
    LseScratch<T> sc;
    if (c1 > c0) columns(c0, c1, sc);
  });
}

template <typename T>
bool screened_lse_dense(ScreenedLse<T>& s, const Vec<T>& a) {
  COTREG_CHECK(s.A != nullptr, "screened_lse_dense: call screened_lse_reset first");
  const long R = s.rows ? s.A->cols() : s.A->rows();
  COTREG_CHECK(a.size() == R, "screened_lse_dense: vector has " << a.size() << " entries, the reduced side " << R);
  if (!s.built) {
    if (s.rows) build_rows(s, a); else build(s, a);
  }
  return s.dense;
}

template void screened_lse_reset<float>(ScreenedLse<float>&, const Mat<float>&);
template void screened_lse_reset<double>(ScreenedLse<double>&, const Mat<double>&);
template void screened_lse_reset_rows<float>(ScreenedLse<float>&, const Mat<float>&);
template void screened_lse_reset_rows<double>(ScreenedLse<double>&, const Mat<double>&);
template void screened_lse<float>(ScreenedLse<float>&, const Vec<float>&, Vec<float>&);
template void screened_lse<double>(ScreenedLse<double>&, const Vec<double>&, Vec<double>&);
template bool screened_lse_dense<float>(ScreenedLse<float>&, const Vec<float>&);
template bool screened_lse_dense<double>(ScreenedLse<double>&, const Vec<double>&);

}  // namespace cotreg::ot
