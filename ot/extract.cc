#include "ot/extract.h"

#include "common/check.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace cotreg::ot {

namespace {
// NaN is refused; so is a negative entry of a Linear plan (G >= 0): it is most likely log G
// passed as Linear, whose entries would all look massless (no match, no error).
template <typename T>
void check_plan(const char* who, const Mat<T>& P, PlanScale scale) {
  COTREG_CHECK(!P.array().isNaN().any(), who << ": the plan has NaN entries");
  COTREG_CHECK(scale != PlanScale::Linear || P.size() == 0 || P.minCoeff() >= T(0),
               who << ": PlanScale::Linear but the plan has negative entries (min " << P.minCoeff()
                   << "): it looks like log G; pass PlanScale::Log");
}

// Whether an entry carries mass: G_ij > 0, log G_ij > -inf. No mass is the bottom of either
// range, so a row (column) has mass iff its maximum has.
template <typename T>
bool has_mass(T x, PlanScale scale) {
  return scale == PlanScale::Linear ? x > T(0) : x > neg_inf<T>();
}
}  // namespace

template <typename T>
std::vector<Match<T>> extract_row_argmax(const Mat<T>& P, PlanScale scale) {
  check_plan("extract_row_argmax", P, scale);
  std::vector<Match<T>> out;
  if (P.cols() == 0) return out;
  out.reserve(P.rows());
  for (long i = 0; i < P.rows(); ++i) {
    long jb = 0;
    for (long j = 1; j < P.cols(); ++j)
      if (P(i, j) > P(i, jb)) jb = j;
    if (has_mass(P(i, jb), scale)) out.push_back({int(i), int(jb), P(i, jb)});  // else an empty row
  }
  return out;
}

template <typename T>
std::vector<Match<T>> extract_col_argmax(const Mat<T>& P, PlanScale scale) {
  check_plan("extract_col_argmax", P, scale);
  std::vector<Match<T>> out;
  if (P.rows() == 0) return out;
  out.reserve(P.cols());
  for (long j = 0; j < P.cols(); ++j) {
    long ib = 0;
    P.col(j).maxCoeff(&ib);  // Eigen returns the first maximum
    if (has_mass(P(ib, j), scale))
      out.push_back({int(ib), int(j), P(ib, j)});  // else an empty column
  }
  return out;
}

template <typename T>
std::vector<Match<T>> extract_mutual(const Mat<T>& P, PlanScale scale) {
  check_plan("extract_mutual", P, scale);
  const auto rows = extract_row_argmax(P, scale);
  std::vector<int> col_best(P.cols(), -1);  // (M) each column's argmax row, -1: an empty column
  for (const auto& m : extract_col_argmax(P, scale)) col_best[m.j] = m.i;
  std::vector<Match<T>> out;
  for (const auto& m : rows)
    if (col_best[m.j] == m.i) out.push_back(m);
  return out;
}

template <typename T>
std::vector<Match<T>> extract_top_k(const Mat<T>& P, long k, PlanScale scale) {
  check_plan("extract_top_k", P, scale);
  COTREG_CHECK(k >= 0, "extract_top_k: k must be >= 0, got " << k);
  std::vector<long> idx;
  idx.reserve(P.size());
  for (long t = 0; t < P.size(); ++t)
    if (has_mass(P.data()[t], scale)) idx.push_back(t);
  k = std::min<long>(k, long(idx.size()));
  auto by_score = [&](long a, long b) {
    const T sa = P.data()[a], sb = P.data()[b];
    return sa > sb || (sa == sb && a < b);
  };
  std::partial_sort(idx.begin(), idx.begin() + k, idx.end(), by_score);
  std::vector<Match<T>> out;
  out.reserve(k);
  for (long t = 0; t < k; ++t)
    out.push_back({int(idx[t] % P.rows()), int(idx[t] / P.rows()), P.data()[idx[t]]});
  return out;
}

#define COTREG_EXTRACT_INSTANTIATE(T)                                             \
  template std::vector<Match<T>> extract_row_argmax<T>(const Mat<T>&, PlanScale); \
  template std::vector<Match<T>> extract_col_argmax<T>(const Mat<T>&, PlanScale); \
  template std::vector<Match<T>> extract_mutual<T>(const Mat<T>&, PlanScale);     \
  template std::vector<Match<T>> extract_top_k<T>(const Mat<T>&, long, PlanScale);
COTREG_EXTRACT_INSTANTIATE(float)
COTREG_EXTRACT_INSTANTIATE(double)
#undef COTREG_EXTRACT_INSTANTIATE

}  // namespace cotreg::ot
