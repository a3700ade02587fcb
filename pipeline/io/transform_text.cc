#include "pipeline/io/transform_text.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <vector>

#include "common/check.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/file_util.h"

namespace cotreg {

Eigen::Matrix4d transform_text_parse(std::string_view text, const std::string& name) {
  std::vector<std::array<double, 4>> rows;
  std::vector<double> sixteen;
  const auto lines = io_split_lines(text);
  for (std::size_t li = 0; li < lines.size(); ++li) {
    const auto tok = io_split_tokens(lines[li], true);
    if (tok.size() == 4) {
      std::array<double, 4> r;
      bool ok = true;
      for (int k = 0; k < 4 && ok; ++k) ok = io_parse_double(tok[k], &r[k]);
      if (ok) rows.push_back(r);
      else if (rows.size() < 4) {
        // a 4-token line that is not numeric (or has NaN/Inf) inside the matrix
        for (const auto& t : tok) io_expect_double(t, name, li + 1, "transform");
      }
    } else if (tok.size() == 16 && sixteen.empty()) {
      for (const auto& t : tok) sixteen.push_back(io_expect_double(t, name, li + 1, "transform"));
    }
  }
  Eigen::Matrix4d T;
  if (rows.size() >= 4) {
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) T(r, c) = rows[rows.size() - 4 + r][c];
  } else if (sixteen.size() == 16) {
    for (int k = 0; k < 16; ++k) T(k / 4, k % 4) = sixteen[k];
  } else {
    throw Error(name + ": no 4x4 transform found (need 4 rows of 4 numbers or one row of 16)");
  }
  if ((T.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-6)
    throw Error(name + ": the last row of the transform is not [0 0 0 1]");
  transform_expect_rigid(T, name);
  return T;
}

void transform_expect_rigid(const Eigen::Matrix4d& T, const std::string& where) {
  const double d = transform_rigid_deviation(T);
  if (d <= kGtRigidTolerance) return;
  char buf[128];
  std::snprintf(buf, sizeof buf, "deviation %.3g in R^T R = I, det R = 1 or the last row; allowed %g", d, kGtRigidTolerance);
  throw Error(where + ": the transform is not rigid (" + buf + ")");
}

Eigen::Matrix4d transform_text_read(const std::string& path) { return transform_text_parse(io_read_file(path), path); }

std::string transform_text_format(const Eigen::Matrix4d& T) {
  std::string out;
  char buf[160];
  for (int r = 0; r < 4; ++r) {
    std::snprintf(buf, sizeof buf, "%.10f %.10f %.10f %.10f\n", T(r, 0), T(r, 1), T(r, 2), T(r, 3));
    out += buf;
  }
  return out;
}

void transform_text_write(const std::string& path, const Eigen::Matrix4d& T) { io_write_file_atomic(path, transform_text_format(T)); }

}  // namespace cotreg
