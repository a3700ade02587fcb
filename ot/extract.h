// Correspondences from a transport plan (or its log: every rule here depends only on the order
// of the entries and on which entries carry no mass, so log G gives the same answer and
// survives underflow).
//
//   row argmax: for each source i, j = argmax_j G_ij         (ties: the lowest j)
//   col argmax: for each target j, i = argmax_i G_ij         (ties: the lowest i)
//   mutual NN:  pairs (i, j) that are both                   (the paper's coarse matches)
//   top-k:      the k largest entries, by descending score   (ties: column-major index order)
//
// An entry without mass (G_ij = 0, log G_ij = -inf) is never matched: an empty row or column (a
// zero marginal entry) has no argmax, and top-k leaves such entries out. Which value means "no
// mass" is not in the entries (log G_ij = 0 is G_ij = 1), so the caller says what it passes.
// Score matrices where larger is better (e.g. negative squared distances) go as Log.
#pragma once

#include "ot/types.h"

#include <vector>

namespace cotreg::ot {

template <typename T>
struct Match {
  int i = 0, j = 0;  // source, target
  T score = 0;       // G_ij (or log G_ij)
};

// What the (N, M) matrix holds: G (>= 0; 0: no mass) or log G (-inf: no mass). Every extract_*
// refuses NaN, and a negative entry under Linear (log G passed as G), with a cotreg::Error.
enum class PlanScale { Linear, Log };

// One match per non-empty row (column), in row (column) order: index the result by m.i / m.j,
// not by position.
template <typename T>
std::vector<Match<T>> extract_row_argmax(const Mat<T>& plan, PlanScale scale);
template <typename T>
std::vector<Match<T>> extract_col_argmax(const Mat<T>& plan, PlanScale scale);
// Mutual nearest neighbours, ordered by source index.
template <typename T>
std::vector<Match<T>> extract_mutual(const Mat<T>& plan, PlanScale scale);
// The k largest entries with mass (k past their number gives all of them). NaN is refused.
template <typename T>
std::vector<Match<T>> extract_top_k(const Mat<T>& plan, long k, PlanScale scale);

}  // namespace cotreg::ot
