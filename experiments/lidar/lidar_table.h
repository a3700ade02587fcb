// The Table 3 protocol of experiment_lidar (lidar.cc): its success rule, the identity row (what no
// registration gives) and our rows of the paper's table layout.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "experiments/common/experiment.h"
#include "experiments/lidar/lidar_pairs.h"

namespace cotreg {

constexpr double kLidarRreMaxDeg = 5.0,
                 kLidarRteMaxM = 2.0;  // Table 3: success iff RRE < 5 deg and RTE < 2 m

bool lidar_success(double rre_deg, double rte_m);

// The item of the method "identity (no registration)" on `p`: the RRE (deg) and RTE (m) of the
// identity against p.T, success by lidar_success, time 0, and p's set.
nlohmann::json lidar_identity_item(const LidarPair& p);

// Our rows of the Table 3 layout, one per recall row: method, estimator ("-" for the identity
// rows, else "RANSAC-50k"), mean RTE (cm, 1 decimal), mean RRE (deg, 2 decimals), RR (%, 1
// decimal), pairs, data (the row's group).
std::vector<std::vector<std::string>> lidar_table_rows(const std::vector<RecallRow>& recall);

}  // namespace cotreg
