// .npy arrays as Eigen matrices / vectors for the OT fixtures (tests/) and saved peer bundles
// (ot/bench/ot_compare.cc), on top of the one .npy reader (pipeline/io/npy.h). NaN/Inf are
// accepted: the reference stores them on purpose (e.g. outer_diag of unfinished iterations).
// Errors name the file.
#pragma once

#include "common/check.h"
#include "ot/types.h"
#include "pipeline/io/npy.h"

#include <string>

namespace cotreg::ot {

inline Mat<double> npy_matrix(const std::string& path) {
  const NpyArray a = cotreg::npy_read(path, /*allow_nonfinite=*/true);
  COTREG_CHECK(a.shape.size() == 2, "npy_matrix: " << path << " is not 2-D");
  Mat<double> m(a.shape[0], a.shape[1]);
  for (long i = 0; i < m.rows(); ++i)
    for (long j = 0; j < m.cols(); ++j) m(i, j) = a.values[i * m.cols() + j];
  return m;
}

inline Vec<double> npy_vector(const std::string& path) {
  const NpyArray a = cotreg::npy_read(path, /*allow_nonfinite=*/true);
  COTREG_CHECK(a.shape.size() == 1, "npy_vector: " << path << " is not 1-D");
  return Eigen::Map<const Vec<double>>(a.values.data(), static_cast<long>(a.values.size()));
}

}  // namespace cotreg::ot
