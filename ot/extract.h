// Correspondences from a transport plan (or its log: every rule here depends only on the order
// of the entries, so log G gives the same answer and survives underflow).
//
//   row argmax: for each source i, j = argmax_j G_ij         (ties: the lowest j)
//   col argmax: for each target j, i = argmax_i G_ij         (ties: the lowest i)
//   mutual NN:  pairs (i, j) that are both                   (the paper's coarse matches)
//   top-k:      the k largest entries, by descending score   (ties: column-major index order)
#pragma once

#include "ot/types.h"

#include <vector>

namespace cotreg::ot {

template <typename T>
struct Match {
  int i = 0, j = 0;  // source, target
  T score = 0;       // G_ij (or log G_ij)
};

template <typename T>
std::vector<Match<T>> extract_row_argmax(const Mat<T>& plan);
template <typename T>
std::vector<Match<T>> extract_col_argmax(const Mat<T>& plan);
// Mutual nearest neighbours, ordered by source index.
template <typename T>
std::vector<Match<T>> extract_mutual(const Mat<T>& plan);
// The k largest entries (k > N M gives all); entries equal to -inf or NaN are never returned.
template <typename T>
std::vector<Match<T>> extract_top_k(const Mat<T>& plan, long k);

}  // namespace cotreg::ot
