// experiment_lidar: the KITTI protocol of the paper's Table 3 (success iff RRE < 5 deg and
// RTE < 2 m; RR, mean RRE / RTE over the successful pairs), on
//  (a) the KITTI registration benchmark (test pairs of ../shared/data/kitti/geotransformer_pairs,
//      ICP-refined T) when an official odometry folder is given (--kitti-root, containing
//      sequences/XX/velodyne/*.bin): a user with KITTI runs this unchanged;
//  (b) the real LiDAR pairs present in ../shared/data (always): KITTI sequence 00 frames 94/95
//      and 198/199 (GT from the official poses through our loader), the Argoverse 2 pair (map
//      poses), and two pairs with reference (ICP) alignments only, reported separately.
// Rows: FPFH + RANSAC-50k at the paper's 30 cm voxel, and the learned model (trained indoors at
// 5 cm) fed clouds scaled by first_voxel / 0.30 so its receptive field sees 30 cm LiDAR voxels.
#include <cmath>
#include <iostream>
#include <map>

#include "common/check.h"
#include "experiments/common/experiment.h"
#include "experiments/lidar/kitti_odometry.h"
#include "experiments/lidar/lidar_pairs.h"
#include "experiments/lidar/lidar_table.h"
#include "pipeline/io/plot.h"
#include "pipeline/metrics/metrics.h"

int main(int argc, char** argv) {
  using namespace cotreg;
  std::string kitti_root, pairs_file;
  double voxel = 0.30;
  int bench_small = 20;
  bool no_learned = false, no_yaw = false;
  std::string rotation_search = "none";
  ExperimentDef def;
  def.name = "lidar";
  def.description = "KITTI protocol (paper Table 3): RR (RRE < 5 deg, RTE < 2 m), mean RRE/RTE over successes";
  def.add_options = [&](CLI::App& app) {
    app.add_option("--kitti-root", kitti_root, "official KITTI odometry folder (sequences/XX/velodyne/*.bin, poses/XX.txt)");
    app.add_option("--pairs", pairs_file, "KITTI pair list (default <data>/kitti/geotransformer_pairs/test_pairs.txt)");
    app.add_option("--voxel", voxel, "voxel size in metres (paper: 0.30)")->capture_default_str();
    app.add_option("--bench-pairs", bench_small, "KITTI benchmark pairs at small scale (--full: all)")->capture_default_str();
    app.add_flag("--no-learned", no_learned, "FPFH rows only");
    app.add_flag("--no-yaw", no_yaw, "skip the yaw-rotated copies of the official-GT pairs");
    experiment_add_rotation_search_option(app, &rotation_search);
  };
  def.config = [&] {
    nlohmann::json j = {{"voxel", voxel},
                        {"kitti_root", kitti_root},
                        {"pairs", pairs_file},
                        {"bench_pairs", bench_small},
                        {"learned", !no_learned},
                        {"yaw_copies", !no_yaw},
                        {"rre_max_deg", kLidarRreMaxDeg},
                        {"rte_max_m", kLidarRteMaxM}};
    if (rotation_search != "none") j["rotation_search"] = rotation_search;  // absent: one pass
    return j;
  };
  def.run = [&](Experiment& e) {
    COTREG_CHECK(voxel > 0, "--voxel must be > 0");
    nlohmann::json checks = nlohmann::json::object();
    std::vector<LidarPair> pairs;
    // (a) the benchmark, when KITTI is present
    const std::string root = kitti_root.empty() ? e.args.data_dir + "/kitti" : kitti_root;
    if (pairs_file.empty()) pairs_file = e.args.data_dir + "/kitti/geotransformer_pairs/test_pairs.txt";
    if (kitti_has_odometry(root)) {
      std::vector<KittiPair> list = kitti_pairs_read(pairs_file);
      const std::size_t n = e.args.full ? list.size() : std::min<std::size_t>(list.size(), bench_small);
      list.resize(n);
      for (const KittiResolved& r : kitti_resolve(root, list, e.args.data_dir + "/kitti/calib_Tr_velo_to_cam.txt")) {
        const std::string s = r.entry.source, t = r.entry.target;
        LidarPair p{"kitti" + s.substr(s.find("sequences/") + 10, 2) + "/" + s.substr(s.size() - 10, 6) + "->" + t.substr(t.size() - 10, 6),
                    kLidarSetBench, s, t, r.entry.T, "pair list (ICP-refined)", false};
        if (r.has_pose_T) checks[p.key] = {{"list_vs_poses_rre_deg", metrics_rre_deg(r.entry.T, r.pose_T)},
                                           {"list_vs_poses_rte_m", metrics_rte(r.entry.T, r.pose_T)}};
        pairs.push_back(p);
      }
    } else {
      std::cerr << "lidar: no KITTI odometry folder at " << root << " (sequences/ missing): running on the real pairs here only\n";
    }
    // (b) the real pairs here
    const std::vector<LidarPair> here = lidar_pairs_here(e.args.data_dir, &checks);
    pairs.insert(pairs.end(), here.begin(), here.end());
    // The same official-GT pairs with the source turned by a seeded random yaw in [-180, 180) deg.
    if (!no_yaw) {
      const std::vector<LidarPair> yaw = lidar_yaw_copies(here, e.args.seed);
      pairs.insert(pairs.end(), yaw.begin(), yaw.end());
    }
    if (e.args.limit > 0 && pairs.size() > static_cast<std::size_t>(e.args.limit)) pairs.resize(e.args.limit);
    COTREG_CHECK(!pairs.empty(), "lidar: no LiDAR pairs found under " << e.args.data_dir);

    std::vector<Method> methods;
    methods.push_back(method_fpfh("FPFH + RANSAC (ours)", voxel, e.args.seed));
    if (!no_learned) {
      Method m = method_learned("COTReg " + experiment_model_name(e.args.model_path) + ", indoor 5 cm model" +
                                    experiment_rotation_search_suffix(rotation_search) + " (ours)",
                                e.args.model_path, 0, 0.30, voxel, e.args.seed, rotation_search);  // inliers at 30 cm
      methods.push_back(std::move(m));
    }
    std::vector<ExperimentPair> todo;
    for (const LidarPair& p : pairs) {
      ExperimentPair x;
      x.key = p.key;
      x.T = p.T;
      x.load = [p](PointCloud* s, PointCloud* t) { lidar_pair_load(p, s, t); };
      x.info = {{"set", p.set}, {"gt", p.gt}, {"gt_motion_m", p.T.block<3, 1>(0, 3).norm()},
                {"gt_rotation_deg", metrics_rre_deg(p.T, Eigen::Matrix4d::Identity())}};
      todo.push_back(std::move(x));
    }
    const std::vector<nlohmann::json> items = experiment_register_pairs(
        e, todo, methods, [](double rre, double rte) { return lidar_success(rre, rte); });

    // ---- summary from this run's items (resumed ones included), plus what no registration gives
    std::vector<nlohmann::json> with_identity = items;
    for (const LidarPair& p : pairs) with_identity.push_back(lidar_identity_item(p));
    const std::vector<RecallRow> recall = experiment_recall(with_identity, "set", false);
    std::vector<std::vector<std::string>> rows = {
        {"FCGF (paper)", "RANSAC", "9.5", "0.30", "96.6", "555", "KITTI 08-10"},
        {"D3Feat (paper)", "RANSAC", "7.2", "0.30", "99.8", "555", "KITTI 08-10"},
        {"SpinNet (paper)", "RANSAC", "9.9", "0.47", "99.1", "555", "KITTI 08-10"},
        {"Predator (paper)", "RANSAC", "6.8", "0.27", "99.8", "555", "KITTI 08-10"},
        {"CoFiNet (paper)", "RANSAC", "8.5", "0.41", "99.8", "555", "KITTI 08-10"},
        {"GeoTrans (paper)", "RANSAC", "7.4", "0.27", "99.8", "555", "KITTI 08-10"},
        {"**COTReg (paper)**", "RANSAC", "**4.9**", "**0.22**", "**99.8**", "555", "KITTI 08-10"}};
    for (std::vector<std::string>& r : lidar_table_rows(recall)) rows.push_back(std::move(r));
    std::string md = "# lidar: the KITTI protocol (paper Table 3)\n\n"
                     "Success iff RRE < 5 deg and RTE < 2 m; RR = successes / pairs; RTE and RRE are means over the "
                     "successful pairs (Predator / CoFiNet protocol). Voxel " + fmt(voxel, 2) + " m. The learned model is the "
                     "indoor `" + e.config["model"].get<std::string>() + "` (trained at 5 cm on indoor scans), fed clouds scaled by "
                     "first_voxel / voxel so that its 5 cm voxels see " + fmt(100 * voxel, 0) + " cm of LiDAR; it has never seen a LiDAR scan.\n\n";
    md += "## Table 3 layout (paper rows: 555 KITTI test pairs, GPU-trained KITTI models)\n\n";
    md += md_table({"Method", "Estimator", "RTE (cm)", "RRE (deg)", "RR (%)", "pairs", "data"}, rows);
    md += "\nThe paper's rows are on the KITTI odometry test split (sequences 08-10, 555 pairs at least 10 m apart). Ours are on the "
          "pairs present here: consecutive scans 0.07-0.7 m apart, where even no registration at all (the identity row) passes the "
          "5 deg / 2 m test. The 'yaw-rotated' set turns each official-GT source by a seeded random yaw (up to 180 deg, GT updated), "
          "which makes the pairs a real, if still easy, test. A handful of pairs: a smoke test of the protocol and the pipeline, not an "
          "accuracy comparison. Reference-GT pairs are only good to a few cm.\n";
    std::vector<std::vector<std::string>> per;
    for (const auto& j : items)
      per.push_back({j["pair"].get<std::string>(), j["method"].get<std::string>(), fmt(j["gt_motion_m"].get<double>(), 3),
                     fmt(j["gt_rotation_deg"].get<double>(), 1), fmt(j["rre_deg"].get<double>(), 3), fmt(100 * j["rte_m"].get<double>(), 1),
                     j["success"].get<bool>() ? "yes" : "no", std::to_string(j["n_src_down"].get<int>()) + " / " + std::to_string(j["n_tgt_down"].get<int>()),
                     fmt(j["t_total_s"].get<double>(), 2), j["gt"].get<std::string>()});
    md += "\n## Per pair\n\n" + md_table({"pair", "method", "GT motion (m)", "GT rotation (deg)", "RRE (deg)", "RTE (cm)", "success", "points (down)", "time (s)", "ground truth"}, per);
    if (!checks.empty()) {
      md += "\n## Ground-truth checks\n\nOur KITTI loader (poses + Tr) against each folder's own transform:\n\n";
      std::vector<std::vector<std::string>> cr;
      for (const auto& [k, v] : checks.items()) {
        const bool here = v.contains("vs_pairs_txt_rre_deg");
        cr.push_back({k, here ? "kitti_seq00_scancontext/pairs.txt" : "pair list vs poses",
                      fmt(v[here ? "vs_pairs_txt_rre_deg" : "list_vs_poses_rre_deg"].get<double>(), 5),
                      fmt(100 * v[here ? "vs_pairs_txt_rte_m" : "list_vs_poses_rte_m"].get<double>(), 3)});
      }
      md += md_table({"pair", "compared with", "rotation diff (deg)", "translation diff (cm)"}, cr);
    }
    const nlohmann::json summary = experiment_recall_json(recall);
    // ---- plot: RTE vs RRE per pair and method, thresholds dashed
    PlotSpec ps;
    ps.title = "LiDAR pairs: rotation vs translation error";
    ps.xlabel = "RTE (m)";
    ps.ylabel = "RRE (deg)";
    ps.log_x = ps.log_y = true;
    std::map<std::string, int> idx;
    for (const auto& j : items) {
      const std::string m = j["method"];
      if (!idx.count(m)) {
        idx[m] = static_cast<int>(ps.series.size());
        PlotSeries s{m, {}, {}};
        s.style.line = false;
        s.style.marker = idx[m] == 0 ? PlotMarker::kCircle : PlotMarker::kTriangle;
        s.style.marker_size = 5;
        ps.series.push_back(s);
      }
      PlotSeries& s = ps.series[idx[m]];
      s.x.push_back(std::max(1e-3, j["rte_m"].get<double>()));
      s.y.push_back(std::max(1e-3, j["rre_deg"].get<double>()));
    }
    double xmax = kLidarRteMaxM * 2, ymax = kLidarRreMaxDeg * 2;
    for (const auto& s : ps.series)
      for (std::size_t k = 0; k < s.x.size(); ++k) xmax = std::max(xmax, s.x[k] * 1.5), ymax = std::max(ymax, s.y[k] * 1.5);
    PlotSeries th{"success region (RTE < 2 m, RRE < 5 deg)",
                  {1e-3, kLidarRteMaxM, kLidarRteMaxM},
                  {kLidarRreMaxDeg, kLidarRreMaxDeg, 1e-3}};
    th.style.dashed = true;
    th.style.marker = PlotMarker::kNone;
    th.style.color = 7;
    ps.series.push_back(th);
    ps.x_min = ps.y_min = 1e-3;
    ps.x_max = xmax, ps.y_max = ymax;
    ps.legend = PlotLegend::kTopLeft;
    plot_write_png(ps, experiment_path(e, "rre_rte.png"));
    md += "\n## Plot\n\n![RRE vs RTE per pair](rre_rte.png)\n\nErrors below 1e-3 are drawn at 1e-3.\n";
    experiment_write_results(e, md, {{"rows", summary}, {"gt_checks", checks}});
    for (const auto& s : summary) std::cout << s.dump() << "\n";
    std::cout << "wrote " << e.dir << "/results.md\n";
    return 0;
  };
  return experiment_main(argc, argv, def);
}
