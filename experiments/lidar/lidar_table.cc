#include "experiments/lidar/lidar_table.h"

#include "pipeline/metrics/metrics.h"

namespace cotreg {

bool lidar_success(double rre_deg, double rte_m) {
  return rre_deg < kLidarRreMaxDeg && rte_m < kLidarRteMaxM;
}

nlohmann::json lidar_identity_item(const LidarPair& p) {
  const double rre = metrics_rre_deg(p.T, Eigen::Matrix4d::Identity()),
               rte = p.T.block<3, 1>(0, 3).norm();
  return {{"set", p.set}, {"method", "identity (no registration)"}, {"rre_deg", rre},
          {"rte_m", rte}, {"success", lidar_success(rre, rte)},     {"t_total_s", 0.0}};
}

std::vector<std::vector<std::string>> lidar_table_rows(const std::vector<RecallRow>& recall) {
  std::vector<std::vector<std::string>> rows;
  for (const RecallRow& r : recall)
    rows.push_back({r.method, r.method.rfind("identity", 0) == 0 ? "-" : "RANSAC-50k",
                    fmt(100 * r.mean_rte_m, 1), fmt(r.mean_rre_deg, 2), fmt(r.rr_percent, 1),
                    std::to_string(r.pairs), r.group});
  return rows;
}

}  // namespace cotreg
