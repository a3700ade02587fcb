// cotreg ransac CORR.npy: RANSAC alone on a K x 6 correspondence file (the input format of
// ../shared/peers/open3d_ransac_corr.py), timing the call, for side-by-side comparisons.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <optional>

#include "common/check.h"
#include "pipeline/cli/cli_common.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/cloud_coords.h"
#include "pipeline/io/npy.h"
#include "pipeline/io/transform_text.h"

namespace cotreg {

Subcommand cli_add_ransac(CLI::App& root) {
  struct Args {
    std::string corr, gt, checkers = "edge+distance";
    RansacOptions ransac;
    int repeat = 1, threads = 0;
    bool json = false, no_refit = false;
  };
  auto args = std::make_shared<Args>();
  args->ransac.max_correspondence_distance = 0.05;
  args->ransac.confidence = 1.0;  // the peers' (50000, 1000) criteria: every iteration runs
  CLI::App* app = root.add_subcommand("ransac", "RANSAC on a K x 6 .npy of correspondences [src xyz | tgt xyz] (peer format)");
  app->add_option("corr", args->corr, "K x 6 .npy")->required();
  app->add_option("--distance", args->ransac.max_correspondence_distance, "inlier distance (m)")->capture_default_str();
  app->add_option("--ransac-n", args->ransac.ransac_n, "points per hypothesis")->capture_default_str();
  app->add_option("--max-iterations", args->ransac.max_iterations, "iterations")->capture_default_str();
  app->add_option("--confidence", args->ransac.confidence, "early-exit confidence (1 = never)")->capture_default_str();
  app->add_option("--checkers", args->checkers, "checkers")->check(CLI::IsMember({"edge+distance", "edge", "none"}))->capture_default_str();
  app->add_option("--edge-similarity", args->ransac.edge_length_similarity, "edge-length checker similarity")->capture_default_str();
  app->add_option("--seed", args->ransac.seed, "seed")->capture_default_str();
  app->add_option("--repeat", args->repeat, "repeat the call, report the median time")->capture_default_str();
  app->add_option("--threads", args->threads, "OpenMP threads (0 = default)")->capture_default_str();
  app->add_option("--gt", args->gt, "ground-truth 4x4 text file");
  app->add_flag("--no-refit", args->no_refit, "skip the final refit on the inliers");
  app->add_flag("--json", args->json, "print a JSON summary as the last line");
  return {app, [args](const std::string&) {
            RegisterCli threads_only;
            threads_only.threads = args->threads;
            threads_only.finalize();
            RansacOptions o = args->ransac;
            if (args->checkers == "none") o.edge_length_similarity = 0;
            o.distance_check = args->checkers == "edge+distance";
            o.refit = !args->no_refit;
            COTREG_CHECK(args->repeat >= 1, "--repeat must be >= 1");
            // The ground truth is read before the work (a bad file fails at once, not after the
            // RANSAC runs).
            std::optional<Transform> T_gt_file;
            if (!args->gt.empty()) T_gt_file = transform_text_read(args->gt);
            const MatchFile matches = cli_read_matches(args->corr);
            const LocalCloud& src_local = matches.src;
            const LocalCloud& tgt_local = matches.tgt;
            const Eigen::Index K = src_local.cloud.size();
            const PointsF& src = src_local.cloud.points;
            const PointsF& tgt = tgt_local.cloud.points;
            std::vector<double> times;
            RansacResult r;
            for (int i = 0; i < args->repeat; ++i) {
              const auto t0 = std::chrono::steady_clock::now();
              r = ransac_register(src, tgt, o);
              times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
            }
            std::sort(times.begin(), times.end());
            const double t_med = times[times.size() / 2];
            const KdTree tree(tgt);
            const Open3dScore o3d_final = open3d_fitness(src, tree, r.T, o.max_correspondence_distance);
            const Open3dScore o3d_hyp = open3d_fitness(src, tree, r.T_hypothesis, o.max_correspondence_distance);
            std::printf("K = %lld correspondences, %d iterations (%d valid hypotheses), status %s\n", static_cast<long long>(K),
                        r.iterations, r.valid_hypotheses, ransac_status_name(r.status));
            std::printf("correspondence inliers: %d (%.4f) final, %d best hypothesis; Open3D fitness %.4f (rmse %.4f) final, %.4f hypothesis\n",
                        r.inliers, r.inlier_ratio, r.inliers_hypothesis, o3d_final.fitness, o3d_final.inlier_rmse, o3d_hyp.fitness);
            const Transform T_file = transform_from_local(r.T, src_local.origin, tgt_local.origin);
            std::printf("time %.4f s (median of %d)\nT:\n%s", t_med, args->repeat,
                        transform_text_format(T_file).c_str());
            nlohmann::json j = {{"K", K}, {"status", ransac_status_name(r.status)}, {"iterations", r.iterations},
                                {"valid_hypotheses", r.valid_hypotheses}, {"corr_inliers", r.inliers},
                                {"corr_inliers_hypothesis", r.inliers_hypothesis}, {"corr_inlier_ratio", r.inlier_ratio},
                                {"open3d_fitness", o3d_final.fitness}, {"open3d_inlier_rmse", o3d_final.inlier_rmse},
                                {"open3d_fitness_hypothesis", o3d_hyp.fitness}, {"time_s", t_med}, {"repeat", args->repeat},
                                {"refit_applied", r.refit_applied}};
            if (T_gt_file) {
              const Eigen::Matrix4d T_gt =
                  transform_to_local(*T_gt_file, src_local.origin, tgt_local.origin);
              j["rre_deg"] = metrics_rre_deg(r.T, T_gt);
              j["rte_m"] = metrics_rte(r.T, T_gt);
              j["gt_inlier_ratio"] = metrics_inlier_ratio(src, tgt, T_gt, o.max_correspondence_distance);
              std::printf("vs ground truth: RRE %.3f deg, RTE %.4f m\n", j["rre_deg"].get<double>(), j["rte_m"].get<double>());
            }
            if (args->json) std::cout << j.dump() << "\n";
            return r.status == RansacStatus::kOk ? kExitOk : kExitNotRegistered;
          }};
}

}  // namespace cotreg
