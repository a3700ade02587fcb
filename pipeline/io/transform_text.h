// 4x4 transforms as text: the last four lines holding exactly 4 numbers (so a one-record
// 3DMatch .log or a numpy savetxt file works, as the peers read them), or one line of 16
// numbers (row-major). The last row must be 0 0 0 1 and the transform rigid (transform_expect_rigid).
#pragma once

#include <Eigen/Core>
#include <string>
#include <string_view>

namespace cotreg {

// A ground-truth transform read from a file must be rigid to kGtRigidTolerance
// (transform_rigid_deviation): loose enough for the real files' rounding (3DMatch's gt.log
// entries deviate by up to 7e-4, its 8 printed digits), tight enough to refuse a scaled,
// sheared or garbled matrix, which would silently make every metric wrong. Throws
// cotreg::Error naming `where` (file and line) and the deviation.
constexpr double kGtRigidTolerance = 1e-2;
void transform_expect_rigid(const Eigen::Matrix4d& T, const std::string& where);

Eigen::Matrix4d transform_text_parse(std::string_view text, const std::string& name);
Eigen::Matrix4d transform_text_read(const std::string& path);
std::string transform_text_format(const Eigen::Matrix4d& T);  // 4 lines, %.10f
void transform_text_write(const std::string& path, const Eigen::Matrix4d& T);  // atomic

}  // namespace cotreg
