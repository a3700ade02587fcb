// 3DMatch benchmark metadata: gt.log, gt.info, gt_overlap.log.
// gt.log record: "i j n" then a 4x4 T mapping cloud_bin_j (source) into cloud_bin_i (target).
// gt.info record: "i j n" then the 6x6 information matrix of the official recall metric.
// gt_overlap.log: "i,j,overlap" per line.
#pragma once

#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

namespace cotreg {

struct LogRecord {
  int target_id = 0;  // i
  int source_id = 0;  // j
  int num_fragments = 0;
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();  // p_target = T p_source
};

struct InfoRecord {
  int target_id = 0;
  int source_id = 0;
  int num_fragments = 0;
  Eigen::Matrix<double, 6, 6> info = Eigen::Matrix<double, 6, 6>::Zero();
};

struct OverlapRecord {
  int target_id = 0;
  int source_id = 0;
  double overlap = 0;
};

// Throw cotreg::Error "<name>:<line>: <problem>" on malformed or truncated input.
std::vector<LogRecord> gt_log_parse(std::string_view text, const std::string& name);
std::vector<InfoRecord> gt_info_parse(std::string_view text, const std::string& name);
std::vector<OverlapRecord> gt_overlap_parse(std::string_view text, const std::string& name);
std::vector<LogRecord> gt_log_read(const std::string& path);
std::vector<InfoRecord> gt_info_read(const std::string& path);
std::vector<OverlapRecord> gt_overlap_read(const std::string& path);

// Writes records in the official format (atomically).
void gt_log_write(const std::string& path, const std::vector<LogRecord>& records);

}  // namespace cotreg
