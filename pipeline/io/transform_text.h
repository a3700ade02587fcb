// 4x4 transforms as text: the last four lines holding exactly 4 numbers (so a one-record
// 3DMatch .log or a numpy savetxt file works, as the peers read them), or one line of 16
// numbers (row-major). The last row must be 0 0 0 1.
#pragma once

#include <Eigen/Core>
#include <string>
#include <string_view>

namespace cotreg {

Eigen::Matrix4d transform_text_parse(std::string_view text, const std::string& name);
Eigen::Matrix4d transform_text_read(const std::string& path);
std::string transform_text_format(const Eigen::Matrix4d& T);  // 4 lines, %.10f
void transform_text_write(const std::string& path, const Eigen::Matrix4d& T);  // atomic

}  // namespace cotreg
