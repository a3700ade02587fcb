// experiment_cross_source: the 3DCSR protocol of the paper's Table 4 (success iff RRE < 15 deg and
// RTE < 0.3; RR, mean RRE / RTE over successes), on
//  (a) the 3DCSR benchmark when --csr-root points at it (layout in csr.h): a user with 3DCSR
//      runs this unchanged;
//  (b) always, the proxy here: single raw Kinect frames of 7-Scenes redkitchen
//      (../shared/data/rgbd_sequence, 1 cm subsample of one depth image) registered against the
//      TSDF-fused 3DMatch fragments of the same kitchen (cloud_bin_{0,6,34}.ds025): different
//      density, noise and extent, ground truth chained through the poses and gt.log (csr.h),
//      verified by overlap before use. Each frame gets a seeded random rotation (up to 180 deg,
//      GT updated), as the 3DCSR loader's random-transform variant does, so the near-identity
//      capture poses give nothing away.
#include <iostream>

#include "common/check.h"
#include "experiments/common/experiment.h"
#include "experiments/cross_source/csr.h"
#include "experiments/cross_source/csr_table.h"
#include "pipeline/io/plot.h"

int main(int argc, char** argv) {
  using namespace cotreg;
  std::string csr_root;
  double voxel = 0.025, rotate_deg = 180, min_overlap = 0.10;
  int frame_stride = 10;
  std::string rotation_search = "none";
  CsrThresholds th;
  ExperimentDef def;
  def.name = "cross_source";
  def.description = "3DCSR protocol (paper Table 4): RR (RRE < 15 deg, RTE < 0.3), on 3DCSR or the Kinect-frame vs fused-fragment proxy";
  def.add_options = [&](CLI::App& app) {
    app.add_option("--csr-root", csr_root, "3DCSR benchmark folder (kinect_sfm/, kinect_lidar/)");
    app.add_option("--voxel", voxel, "FPFH voxel in metres (3DMatch setting)")->capture_default_str();
    app.add_option("--rotate-deg", rotate_deg, "random rotation of each proxy source, max degrees")->capture_default_str();
    app.add_option("--frame-stride", frame_stride, "proxy: every n-th frame at small scale (--full: all 42)")->capture_default_str();
    app.add_option("--min-overlap", min_overlap, "proxy: drop pairs with less overlap (3.75 cm) under GT")->capture_default_str();
    app.add_option("--rre-max", th.rre_deg, "success: RRE below (deg)")->capture_default_str();
    app.add_option("--rte-max", th.rte, "success: RTE below (m)")->capture_default_str();
    experiment_add_rotation_search_option(app, &rotation_search);
  };
  def.config = [&] {
    nlohmann::json j = {{"voxel", voxel}, {"csr_root", csr_root}, {"rotate_deg", rotate_deg}, {"frame_stride", frame_stride},
                        {"min_overlap", min_overlap}, {"rre_max_deg", th.rre_deg}, {"rte_max", th.rte}};
    if (rotation_search != "none") j["rotation_search"] = rotation_search;  // absent: one pass
    return j;
  };
  def.run = [&](Experiment& e) {
    COTREG_CHECK(voxel > 0 && frame_stride >= 1 && rotate_deg >= 0 && rotate_deg <= 180 && th.rre_deg > 0 && th.rte > 0,
                 "cross_source: bad options");
    const std::string& data = e.args.data_dir;
    std::vector<CsrRegistrationPair> pairs;
    // (a) 3DCSR itself
    if (!csr_root.empty())
      for (const CsrPair& p : csr_find_pairs(csr_root)) pairs.push_back({"3dcsr/" + p.name, "3DCSR " + p.category, p.entry.source, p.entry.target, p.entry.T, Eigen::Matrix4d::Identity(), 0});
    // (b) the proxy: verify the chain first
    const int step = e.args.full ? 1 : frame_stride;
    std::vector<int> frames;
    for (int f = 8; f <= 49; f += step) frames.push_back(f);
    std::cerr << "cross_source: estimating and checking the world -> fragment 0 chain (ICP) ...\n";
    const CsrChain chain = csr_proxy_chain(data, frames);
    for (const CsrFrameCheck& c : chain.checks)
      COTREG_CHECK(c.within_1cm > 0.8, "cross_source: the chain does not align frame " << c.frame << " with cloud_bin_0 ("
                                                                                        << c.within_1cm << " of its points within 1 cm)");
    nlohmann::json chain_json = {{"X_world_to_fragment0", std::vector<double>(chain.X.data(), chain.X.data() + 16)},
                                 {"icp_fitness_1cm", chain.icp_fitness}, {"icp_rmse_m", chain.icp_rmse}, {"frames", nlohmann::json::array()}};
    for (const CsrFrameCheck& c : chain.checks)
      chain_json["frames"].push_back({{"frame", c.frame}, {"within_1cm", c.within_1cm}, {"within_2cm", c.within_2cm},
                                      {"median_mm", 1000 * c.median_m}, {"identity_within_1cm", c.identity_within_1cm}});
    std::vector<std::pair<std::string, double>> dropped_pairs;
    CsrProxyOptions po;
    po.rotate_deg = rotate_deg;
    po.min_overlap = min_overlap;
    po.seed = e.args.seed;
    for (CsrRegistrationPair& p : csr_proxy_pairs(data, frames, chain, po, &dropped_pairs)) pairs.push_back(std::move(p));
    nlohmann::json dropped = nlohmann::json::array();
    for (const auto& [key, overlap] : dropped_pairs) dropped.push_back({{"pair", key}, {"overlap", overlap}});
    if (e.args.limit > 0 && pairs.size() > static_cast<std::size_t>(e.args.limit)) pairs.resize(e.args.limit);
    COTREG_CHECK(!pairs.empty(), "cross_source: no pairs");

    std::vector<Method> methods;
    methods.push_back(method_fpfh("FPFH + RANSAC (ours)", voxel, e.args.seed));
    methods.push_back(method_learned("COTReg " + experiment_model_name(e.args.model_path) +
                                         experiment_rotation_search_suffix(rotation_search) + " (ours)",
                                     e.args.model_path, 5000, 0.05, 0, e.args.seed, rotation_search));
    std::vector<ExperimentPair> todo;
    for (const CsrRegistrationPair& p : pairs) {
      ExperimentPair x;
      x.key = p.key;
      x.T = p.T;
      x.load = [p](PointCloud* s, PointCloud* t) { csr_registration_pair_load(p, s, t); };
      x.info = {{"set", p.set}, {"overlap_3p75cm", p.overlap}};
      todo.push_back(std::move(x));
    }
    const std::vector<nlohmann::json> items = experiment_register_pairs(
        e, todo, methods, [&](double rre, double rte) { return csr_success(rre, rte, th); });
    const std::vector<RecallRow> recall = experiment_recall(items, "set", true);
    std::vector<std::vector<std::string>> rows = {
        {"FCGF (paper)", "RANSAC", "7.47", "0.21", "49.6", "3DCSR"}, {"D3Feat (paper)", "RANSAC", "6.41", "0.26", "52.0", "3DCSR"},
        {"SpinNet (paper)", "RANSAC", "6.56", "0.24", "53.5", "3DCSR"}, {"Predator (paper)", "RANSAC", "6.26", "0.27", "54.6", "3DCSR"},
        {"CoFiNet (paper)", "RANSAC", "5.76", "0.26", "57.3", "3DCSR"}, {"GeoTrans (paper)", "RANSAC", "5.60", "0.24", "60.2", "3DCSR"},
        {"**COTReg (paper)**", "RANSAC", "**5.49**", "**0.21**", "**63.4**", "3DCSR"}};
    const nlohmann::json summary = experiment_recall_json(recall);
    for (std::vector<std::string>& r : csr_table_rows(recall)) rows.push_back(std::move(r));
    plot_write_png(csr_rr_plot(recall), experiment_path(e, "rr.png"));

    std::string md = "# cross_source: the 3DCSR protocol (paper Table 4) on a cross-density proxy\n\n"
                     "Success iff RRE < " + fmt(th.rre_deg, 0) + " deg and RTE < " + fmt(th.rte, 2) + " m; RR = successes / pairs; RRE / RTE are "
                     "means over the successful pairs. The paper's rows are on 3DCSR (Kinect vs LiDAR and Kinect vs SfM clouds) with a "
                     "3DMatch-trained GPU model. Ours are on the proxy: raw single Kinect frames of 7-Scenes redkitchen against fused "
                     "3DMatch fragments of the same kitchen, each frame turned by a seeded random rotation of up to " + fmt(rotate_deg, 0) +
                     " deg. Caveat: this kitchen is a 3DMatch *test* scene and these frames were not in the model's training set "
                     "(configs/), but frames 8-49 are the raw input of fragment 0, so the 'inside' set is easy.\n\n";
    md += "## Table 4 layout\n\n" + md_table({"Method", "Estimator", "RRE (deg)", "RTE (m)", "RR (%)", "data"}, rows);
    md += "\nThe paper's RTE column is headed 'cm' but its values (0.21-0.27) only make sense in metres next to its 0.3 threshold; "
          "see docs/decisions.md.\n\n![RR per pair set](rr.png)\n";
    md += "\n## Ground-truth chain check\n\nX (world -> fragment 0) by point-to-plane ICP of every third frame (1 cm voxels, world "
          "frame) against cloud_bin_0.ply: fitness " + fmt(chain.icp_fitness, 3) + " within 1 cm, inlier RMSE " + fmt(1000 * chain.icp_rmse, 1) +
          " mm. Each frame against cloud_bin_0 (full resolution) under X P_i, and with no transform:\n\n";
    std::vector<std::vector<std::string>> cr;
    for (const CsrFrameCheck& c : chain.checks)
      cr.push_back({std::to_string(c.frame), fmt(c.within_1cm, 3), fmt(c.within_2cm, 3), fmt(1000 * c.median_m, 1), fmt(c.identity_within_1cm, 3)});
    md += md_table({"frame", "within 1 cm", "within 2 cm", "median (mm)", "identity: within 1 cm"}, cr);
    md += "\n(The rgbd_sequence README reports 0.895-0.907 within 1 cm and a 4.0-4.1 mm median with the repository's own frame-50 "
          "pose; the chain reproduces that.) Fragments 6, 34 (and 21 when it overlaps) follow through gt.log.\n";
    if (!dropped.empty()) {
      md += "\nDropped for overlap < " + fmt(min_overlap, 2) + ": ";
      for (const auto& d : dropped) md += d["pair"].get<std::string>() + " (" + fmt(d["overlap"].get<double>(), 3) + ") ";
      md += "\n";
    }
    std::vector<std::vector<std::string>> per;
    for (const auto& j : items)
      per.push_back({j["pair"].get<std::string>(), j["method"].get<std::string>(), fmt(j["overlap_3p75cm"].get<double>(), 3),
                     fmt(j["rre_deg"].get<double>(), 2), fmt(j["rte_m"].get<double>(), 3), j["success"].get<bool>() ? "yes" : "no",
                     fmt(j["t_total_s"].get<double>(), 2)});
    md += "\n## Per pair\n\n" + md_table({"pair", "method", "overlap", "RRE (deg)", "RTE (m)", "success", "time (s)"}, per);
    experiment_write_results(e, md, {{"rows", summary}, {"chain", chain_json}, {"dropped", dropped}});
    for (const auto& s : summary) std::cout << s.dump() << "\n";
    std::cout << "wrote " << e.dir << "/results.md\n";
    return 0;
  };
  return experiment_main(argc, argv, def);
}
