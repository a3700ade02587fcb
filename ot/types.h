// Shared Eigen aliases and small helpers of the ot/ module.
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <limits>

namespace cotreg::ot {

template <typename T>
using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;  // column-major
template <typename T>
using Vec = Eigen::Matrix<T, Eigen::Dynamic, 1>;
template <typename T>
using MatRef = Eigen::Ref<const Mat<T>>;
template <typename T>
using VecRef = Eigen::Ref<const Vec<T>>;

template <typename T>
constexpr T neg_inf() {
  return -std::numeric_limits<T>::infinity();
}

// Floor for the shifted log-sum-exp arguments x - max (see lse.h): the reference raises them to
// -700 in double. Any floored term is below 1e-304 next to the row's exp(0) = 1, so sums are
// unchanged, but exp stays off its slow underflow path. float: exp(-87) is the smallest normal.
template <typename T>
constexpr T lse_floor() {
  return std::is_same_v<T, float> ? T(-87) : T(-700);
}

template <typename T>
bool all_finite(const Eigen::MatrixBase<T>& x) {
  return x.allFinite();
}

}  // namespace cotreg::ot
