#include "pipeline/cli/cli_common.h"

#include <unistd.h>

#include <cstdio>
#include <iostream>
#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include "common/check.h"
#include "common/parallel.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/npy.h"
#include "pipeline/io/transform_text.h"
#include "pipeline/model/config_json.h"
#include "pipeline/model/model_io.h"

namespace cotreg {

std::optional<int> cli_parse(CLI::App& app, int argc, const char* const* argv, std::ostream& out,
                             std::ostream& err) {
  const std::vector<CLI::App*> subs = app.get_subcommands([](CLI::App*) { return true; });
  if (!subs.empty() && argc > 1 && argv[1][0] != '-') {
    std::string names;
    bool known = false;
    for (const CLI::App* s : subs) {
      known = known || s->check_name(argv[1]);
      names += (names.empty() ? "" : ", ") + s->get_name();
    }
    if (!known) {
      const std::string prog = argv[0];
      err << prog.substr(prog.find_last_of('/') + 1) << ": unknown subcommand '" << argv[1]
          << "' (one of: " << names << "; --help describes them)\n";
      return kExitUsage;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e, out, err);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e, out, err);
  } catch (const CLI::ParseError& e) {
    app.exit(e, out, err);
    return kExitUsage;
  }
  return std::nullopt;
}

void RegisterCli::add_to(CLI::App* app) {
  app->add_option("--voxel", opts.voxel, "voxel size in metres; normals, FPFH, RANSAC and ICP radii scale with it")->capture_default_str();
  features_option = app->add_option("--features", features,
                                    "descriptor: fpfh (classical) or cotreg (needs --model)")
                        ->check(CLI::IsMember({"fpfh", "cotreg"}))
                        ->capture_default_str();
  model_option = app->add_option("--model", model_path,
                                 "trained COTReg model file (implies --features cotreg)");
  learned_only.push_back(app->add_option("--ot-override", ot_override,
                  "learned path: JSON that changes the model's OT solvers at inference, e.g. "
                  "'{\"coarse_ot\": {\"eps\": 0.01, \"n_inner\": 1000, \"inner_tol\": 1e-6}}' (keys of coarse_ot / fine_ot: "
                  "eps, tau, n_inner, n_outer, xi1, xi2, inner_tol; docs/cli.md)"));
  learned_only.push_back(app->add_option("--samples", num_samples, "learned path: keep the n most confident correspondences (0 = all)")->capture_default_str());
  corr_distance_option =
      app->add_option("--corr-distance", corr_distance,
                      "learned path: RANSAC inlier distance in metres (eval --table: every row's, "
                      "the FPFH rows' too; the FPFH path elsewhere uses 1.5 x --voxel)")
          ->capture_default_str();
  learned_only.push_back(
      app->add_option("--data-voxel", data_voxel,
                      "learned path: the voxel (m) of the data that the model's first voxel should "
                      "see: both clouds are multiplied by first_voxel / this before the network "
                      "(e.g. 0.3 for LiDAR under a 5 cm indoor model); --corr-distance, "
                      "--lgr-radius, --voxel (ICP) and the pose stay in the data's metres. "
                      "0 = the clouds as given")
          ->capture_default_str());
  learned_only.push_back(app->add_option("--matcher", matcher, "learned path: cot (coupled OT, the paper), mnn (mutual nearest neighbours on the same features) cot-pm (coupled OT with xi2 = 0: pointwise matching only), cot-mnn (coarse OT, fine mutual NN) or mnn-cot (coarse mutual NN, fine OT)")
      ->check(CLI::IsMember({"cot", "mnn", "cot-pm", "cot-mnn", "mnn-cot"}))->capture_default_str());
  learned_only.push_back(app->add_option("--fine-extraction", fine_extraction,
                  "learned path: correspondences from each fine OT plan: union (row argmax U column argmax, CoFiNet) or "
                  "mutual (entries that are both)")
      ->check(CLI::IsMember({"union", "mutual"}))->capture_default_str());
  learned_only.push_back(app->add_option("--max-coarse", max_coarse,
                  "learned path: keep the K most confident coarse (superpoint) matches before the fine level (0 = all; "
                  "GeoTransformer keeps 256)")->capture_default_str());
  learned_only.push_back(app->add_option("--fine-confidence", fine_confidence,
                  "learned path: confidence of a fine correspondence (times the coarse score): patch-max (G_kl / max G of "
                  "its patch pair) or dual (G_kl^2 / (row sum x column sum), ranks across patch pairs)")
      ->check(CLI::IsMember({"patch-max", "dual"}))->capture_default_str());
  learned_only.push_back(app->add_option("--rotation-search", rotation_search,
                  "learned path: test-time rotation search: run the network on the source turned by every rotation of "
                  "this set and keep the hypothesis with the most RANSAC inliers: none, t12, o24 or i60 (rotation groups, "
                  "covering radius 90 / 63 / 44 deg) or plane (the source's dominant plane normal onto each of the "
                  "target's three, both signs, spun in --rotation-spin steps: 73 at 30 deg); the cost is that many "
                  "forward passes. Default: the model file's stored setting (`cotreg retune --rotation-search`; none "
                  "if it stores none); none is the paper's one-pass protocol")
      ->check(CLI::IsMember({"none", "t12", "o24", "i60", "plane"})));
  learned_only.push_back(app->add_option("--rotation-spin", rotation_spin, "learned path, --rotation-search plane: spin step in degrees (divides 360)")
      ->capture_default_str());
  learned_only.push_back(app->add_option("--rotation-selection", rotation_selection,
                  "learned path, with --rotation-search: the most confident correspondences of each hypothesis the "
                  "selection RANSAC sees (0 = all)")->capture_default_str());
  app->add_option("--estimator", estimator, "pose estimator on the matches")->check(CLI::IsMember({"ransac", "svd", "lgr"}))->capture_default_str();
  learned_only.push_back(app->add_option("--lgr-radius", lgr_radius,
                  "learned path, --estimator lgr: inlier radius (m) that scores the per-patch hypotheses and refines the best")
      ->capture_default_str());
  learned_only.push_back(app->add_option("--lgr-local", lgr_local,
                  "learned path, --estimator lgr: a patch pair's hypotheses: fit (one weighted fit of its matches, "
                  "GeoTransformer) or triplets (every triplet of its 8 most confident matches)")
      ->check(CLI::IsMember({"fit", "triplets"}))->capture_default_str());
  app->add_option("--refine", refine, "refinement after the estimator")->check(CLI::IsMember({"none", "icp"}))->capture_default_str();
  app->add_option("--max-iterations", opts.ransac.max_iterations, "RANSAC iterations")->capture_default_str();
  app->add_option("--confidence", opts.ransac.confidence, "RANSAC confidence (1 = never stop early)")->capture_default_str();
  app->add_option("--seed", opts.ransac.seed, "RANSAC seed")->capture_default_str();
  fpfh_only.push_back(app->add_option("--top-k", opts.match.top_k,
                                      "FPFH: keep the k best feature matches (0 = all)")
                          ->capture_default_str());
  fpfh_only.push_back(app->add_flag("!--no-mutual", opts.match.mutual,
                                    "FPFH: disable the mutual filter on feature matches"));
  app->add_option("--threads", threads, "OpenMP threads (0 = OMP_NUM_THREADS / all)")->capture_default_str();
}

void RegisterCli::finalize() {
  COTREG_CHECK(estimator_parse(estimator, &opts.estimator),
               "--estimator: unknown estimator '" << estimator << "'");
  opts.refine_icp = refine == "icp";
  set_thread_count(threads);
  opts.validate();
  ransac_options_of(opts).validate();
  COTREG_CHECK(
      !(features_option && model_option && features_option->count() > 0 &&
        model_option->count() > 0 && features == "fpfh"),
      "--features fpfh contradicts --model FILE (which means --features cotreg): give one");
  if (!model_path.empty()) features = "cotreg";
  if (features != "cotreg")
    for (const CLI::Option* o : learned_only)
      COTREG_CHECK(o->count() == 0, o->get_name() << " is a learned-path option: it needs --model FILE "
                                                   "(the FPFH path has no use for it)");
  COTREG_CHECK(
      features == "cotreg" || corr_distance_for_fpfh || !corr_distance_option ||
          corr_distance_option->count() == 0,
      "--corr-distance is a learned-path option: it needs --model FILE (the FPFH path's RANSAC "
      "inlier distance is 1.5 x --voxel; only eval --table runs every row, FPFH's too, at "
      "--corr-distance)");
  if (features != "cotreg" && rotation_search.empty()) rotation_search = "none";
  COTREG_CHECK(opts.estimator != Estimator::kLgr || features == "cotreg",
               "--estimator lgr needs the learned path (--model FILE): FPFH matches have no patch groups");
  if (features == "cotreg") {
    if (model_path.empty()) throw Error("--features cotreg needs --model FILE");
    CotregModel m = cotreg_model_load(model_path);
    if (!ot_override.empty()) {
      nlohmann::json j;
      try {
        j = nlohmann::json::parse(ot_override);
      } catch (const nlohmann::json::exception& e) {
        throw Error(std::string("--ot-override: not valid JSON: ") + e.what());
      }
      cotreg_config_override_ot(m.config, j, "--ot-override");
    }
    model = std::make_shared<const CotregModel>(std::move(m));
    COTREG_CHECK(data_voxel >= 0 && std::isfinite(data_voxel),
                 "--data-voxel must be >= 0, got " << data_voxel);
    scale = data_voxel > 0 ? model->config.backbone.pyramid.first_voxel / data_voxel : 1.0;
    learned.num_samples = num_samples;
    learned.estimator = opts.estimator;
    learned.ransac = opts.ransac;
    // The learned distances in the units of the clouds the model sees (x scale).
    learned.ransac.max_correspondence_distance = corr_distance * scale;
    learned.lgr.acceptance_radius = lgr_radius * scale;
    COTREG_CHECK(lgr_local_parse(lgr_local, &learned.lgr.local), "--lgr-local: unknown mode '" << lgr_local << "'");
    learned.match.matcher = matcher_parse(matcher);
    learned.match.fine_extraction = fine_extraction_parse(fine_extraction);
    learned.match.fine_confidence = fine_confidence_parse(fine_confidence);
    learned.match.max_coarse = max_coarse;
    if (rotation_search.empty()) {  // the model's stored default
      rotation_search = model->config.rotation_search;
      rotation_search_from_model = true;
    }
    learned.rotation_search.group = rotation_group_parse(rotation_search);
    learned.rotation_search.selection_samples = rotation_selection;
    learned.rotation_search.spin_deg = rotation_spin;
    learned.rotation_search.ransac = learned.ransac;
    learned.refine_icp = opts.refine_icp;
    learned.refine = opts;  // --voxel and the ICP settings
    learned.refine.voxel = opts.voxel * scale;  // ICP's distance follows the voxel
    learned.refine.icp.loss_scale = opts.icp.loss_scale * scale;
    learned.refine.icp.translation_tolerance = opts.icp.translation_tolerance * scale;
    learned.validate();
  }
}

void RegisterCli::refuse_fpfh_only() const {
  if (!model) return;
  for (const CLI::Option* o : fpfh_only)
    COTREG_CHECK(
        o->count() == 0, o->get_name()
                             << " is an FPFH option: the learned path (--model) has no use for it");
}

RegisterOptions cli_fpfh_row_options(const RegisterCli& reg) {
  RegisterOptions o = reg.opts;
  if (o.estimator == Estimator::kLgr) o.estimator = Estimator::kRansac;
  return o;
}

EvalTableOptions eval_table_options_of(const RegisterCli& reg, const TableArgs& t) {
  COTREG_CHECK(!reg.opts.refine_icp,
               "--table: the paper's tables have no refinement; --refine icp is for eval without --table and register");
  COTREG_CHECK(reg.data_voxel == 0,
               "--table: --data-voxel is for register and eval without --table");
  EvalTableOptions o;
  o.samples = t.samples;
  o.matchers.clear();
  if (reg.model)
    for (const auto& m : t.matchers) o.matchers.push_back(matcher_parse(m));
  o.fpfh = !t.no_fpfh;
  o.estimators.clear();
  for (const auto& name : t.estimators) {
    Estimator e;
    COTREG_CHECK(estimator_parse(name, &e), "--estimators: unknown estimator '" << name << "'");
    o.estimators.push_back(e);
  }
  o.ransac = reg.opts.ransac;
  o.ransac.max_correspondence_distance = reg.corr_distance;
  o.lgr = reg.learned.lgr;
  o.fpfh_options = reg.opts;
  o.coarse_radius = t.coarse_radius;
  o.fine_extraction = fine_extraction_parse(reg.fine_extraction);
  o.fine_confidence = fine_confidence_parse(reg.fine_confidence);
  o.max_coarse = reg.max_coarse;
  o.rotation_group = rotation_group_parse(reg.rotation_search);
  o.rotation_selection_samples = reg.rotation_selection;
  o.rotation_spin_deg = reg.rotation_spin;
  o.validate();
  return o;
}

namespace {
using Estimate = std::function<RegisterResult(const PointCloud&, const PointCloud&)>;

PointCloud scaled(const PointCloud& c, double scale) {
  PointCloud s = c;
  s.points *= static_cast<float>(scale);
  return s;
}

// Runs `estimate` (it sees no ground truth) on the clouds multiplied by `scale`, maps the pose
// back to the clouds' units and the files' frames, and evaluates against T_gt (files' frames).
PairReport register_clouds(const LocalCloud& src, const LocalCloud& tgt, double scale,
                           const Eigen::Matrix4d* T_gt, const Eigen::Matrix<double, 6, 6>* info,
                           const Estimate& estimate) {
  PairReport r;
  r.origin_src = src.origin;
  r.origin_tgt = tgt.origin;
  r.scale = scale;
  r.reg = scale == 1.0 ? estimate(src.cloud, tgt.cloud)
                       : estimate(scaled(src.cloud, scale), scaled(tgt.cloud, scale));
  r.ok = r.reg.ok;
  r.status = r.reg.status;
  Transform T_local = r.reg.T;
  T_local.block<3, 1>(0, 3) /= scale;  // p_t s = R p_s s + t_s  ->  p_t = R p_s + t_s / s
  r.T = transform_from_local(T_local, r.origin_src, r.origin_tgt);
  if (T_gt) {
    r.has_gt = true;
    PointsF cs, ct;
    correspondences_points(r.reg.src.down.points, r.reg.tgt.down.points, r.reg.matches.corr, &cs, &ct);
    if (scale != 1.0) {
      cs /= static_cast<float>(scale);
      ct /= static_cast<float>(scale);
    }
    r.metrics = metrics_evaluate_pair_about(r.origin_src, r.origin_tgt, src.cloud.points, T_local,
                                            *T_gt, cs, ct, info);
    // No pose is a failure, however close the identity left in T is (0.5 m / 1.2 deg passes
    // KITTI's test): the errors describe T, the successes need an estimate.
    if (!r.ok) r.metrics.success_rmse = r.metrics.success_rr = r.metrics.success_kitti = false;
  }
  return r;
}

Estimate estimate_of(const RegisterCli& cli) {
  if (cli.model)
    return [&cli](const PointCloud& s, const PointCloud& t) {
      return register_learned(*cli.model, s, t, cli.learned);
    };
  return [&cli](const PointCloud& s, const PointCloud& t) { return register_pair(s, t, cli.opts); };
}

// Reads the pair about each cloud's origin (cloud_read_local), registers and evaluates it.
PairReport register_entry(const PairEntry& e, double scale, const Eigen::Matrix<double, 6, 6>* info,
                          const Estimate& estimate) {
  const LocalCloud src = cloud_read_local(e.source);
  const LocalCloud tgt = cloud_read_local(e.target);
  PairReport r;
  try {
    r = register_clouds(src, tgt, scale, e.has_gt ? &e.T : nullptr, info, estimate);
  } catch (const Error& err) {  // name the pair: "the source cloud has 0 points" says not which
    throw Error(e.source + " -> " + e.target + ": " + err.what());
  }
  r.source = e.source;
  r.target = e.target;
  r.scene = e.scene;
  r.source_id = e.source_id;
  r.target_id = e.target_id;
  return r;
}
}  // namespace

PairReport cli_register_entry(const PairEntry& e, const RegisterOptions& opts, const Eigen::Matrix<double, 6, 6>* info) {
  return register_entry(e, 1.0, info, [&](const PointCloud& s, const PointCloud& t) {
    return register_pair(s, t, opts);
  });
}

PairReport cli_register_entry(const PairEntry& e, const RegisterCli& cli, const Eigen::Matrix<double, 6, 6>* info) {
  return register_entry(e, cli.scale, info, estimate_of(cli));
}

PairReport cli_register_clouds(const LocalCloud& src, const LocalCloud& tgt, const RegisterCli& cli,
                               const Eigen::Matrix4d* T_gt,
                               const Eigen::Matrix<double, 6, 6>* info) {
  return register_clouds(src, tgt, cli.scale, T_gt, info, estimate_of(cli));
}

nlohmann::json cli_report_json(const PairReport& r) {
  nlohmann::json j;
  j["source"] = r.source;
  j["target"] = r.target;
  if (!r.scene.empty()) {
    j["scene"] = r.scene;
    j["source_id"] = r.source_id;
    j["target_id"] = r.target_id;
  }
  if (!r.error.empty()) {
    j["error"] = r.error;
    return j;
  }
  j["ok"] = r.ok;
  j["status"] = r.status;
  std::vector<std::vector<double>> T(4, std::vector<double>(4));
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b) T[a][b] = r.T(a, b);
  j["T"] = T;
  if (r.scale != 1.0) j["scale"] = r.scale;  // --data-voxel: the clouds the model saw, x this
  if (r.recentred()) {  // the local frames the clouds were registered (and the metrics taken) in
    j["origins"] = {{"source", {r.origin_src[0], r.origin_src[1], r.origin_src[2]}},
                    {"target", {r.origin_tgt[0], r.origin_tgt[1], r.origin_tgt[2]}}};
  }
  const RegisterResult& g = r.reg;
  j["n_points"] = {{"src_down", g.src.down.size()}, {"tgt_down", g.tgt.down.size()}};
  if (!g.warnings.empty()) j["warnings"] = g.warnings;
  if (g.src_superpoints > 0) {
    j["n_points"]["src_superpoints"] = g.src_superpoints;
    j["n_points"]["tgt_superpoints"] = g.tgt_superpoints;
  }
  j["matches"] = {{"n", g.matches.corr.size()}, {"n_mutual", g.matches.num_mutual}, {"mutual_fell_back", g.matches.mutual_fell_back}};
  if (g.ransac.status == RansacStatus::kOk || g.ransac.iterations > 0)
    j["ransac"] = {{"iterations", g.ransac.iterations},
                   {"valid_hypotheses", g.ransac.valid_hypotheses},
                   {"best_iteration", g.ransac.best_iteration},
                   {"inliers", g.ransac.inliers},
                   {"inliers_hypothesis", g.ransac.inliers_hypothesis},
                   {"inlier_ratio", g.ransac.inlier_ratio},
                   {"inlier_rmse", g.ransac.inlier_rmse / r.scale},
                   {"refit_applied", g.ransac.refit_applied}};
  if (g.icp.iterations > 0)
    j["icp"] = {{"status", icp_status_name(g.icp.status)},
                {"iterations", g.icp.iterations},
                {"fitness", g.icp.fitness},
                {"inlier_rmse", g.icp.inlier_rmse / r.scale}};
  j["times_s"] = {{"downsample", g.src.t_downsample + g.tgt.t_downsample}, {"normals", g.src.t_normals + g.tgt.t_normals},
                  {"fpfh", g.src.t_features + g.tgt.t_features}, {"match", g.t_match}, {"estimate", g.t_estimate},
                  {"icp", g.t_icp}, {"total", g.t_total}};
  if (r.has_gt) {
    const PairMetrics& m = r.metrics;
    j["metrics"] = {{"rre_deg", m.rre_deg}, {"rte_m", m.rte_m}, {"rmse_m", m.rmse_m}, {"inlier_ratio_10cm", m.inlier_ratio},
                    {"success_rmse20", m.success_rmse}, {"success_kitti", m.success_kitti}};
    if (m.has_info) {
      j["metrics"]["rr_error2"] = m.error2;
      j["metrics"]["success_rr"] = m.success_rr;
    }
  }
  return j;
}

void cli_print_report(const PairReport& r, std::ostream& os) {
  const RegisterResult& g = r.reg;
  char buf[512];
  os << "source " << r.source << "\ntarget " << r.target << "\n";
  std::snprintf(buf, sizeof buf, "downsampled %lld / %lld points", static_cast<long long>(g.src.down.size()),
                static_cast<long long>(g.tgt.down.size()));
  os << buf;
  if (g.src_superpoints > 0) {
    std::snprintf(buf, sizeof buf, " (%lld / %lld superpoints)", static_cast<long long>(g.src_superpoints),
                  static_cast<long long>(g.tgt_superpoints));
    os << buf;
  }
  std::snprintf(buf, sizeof buf, ", %zu matches (%d mutual), status %s\n", g.matches.corr.size(), g.matches.num_mutual,
                r.status.c_str());
  os << buf;
  for (const std::string& w : g.warnings) os << "warning: " << w << "\n";
  if (g.ransac.iterations > 0) {
    std::snprintf(
        buf, sizeof buf,
        "RANSAC: %d iterations, %d valid hypotheses, %d inliers (%.2f %%), inlier RMSE %.4f m\n",
        g.ransac.iterations, g.ransac.valid_hypotheses, g.ransac.inliers,
        100 * g.ransac.inlier_ratio, g.ransac.inlier_rmse / r.scale);
    os << buf;
  }
  if (g.icp.iterations > 0) {
    std::snprintf(buf, sizeof buf,
                  "ICP: %s after %d iterations, fitness %.4f, inlier RMSE %.4f m\n",
                  icp_status_name(g.icp.status), g.icp.iterations, g.icp.fitness,
                  g.icp.inlier_rmse / r.scale);
    os << buf;
  }
  std::snprintf(buf, sizeof buf, "time: %.3f s (features %.3f, match %.3f, estimate %.3f, icp %.3f)\n", g.t_total,
                g.src.t_downsample + g.tgt.t_downsample + g.src.t_normals + g.tgt.t_normals + g.src.t_features + g.tgt.t_features,
                g.t_match, g.t_estimate, g.t_icp);
  os << buf;
  if (r.scale != 1.0) {
    std::snprintf(buf, sizeof buf,
                  "the model saw the clouds x %.6g (--data-voxel); T and the errors are in the "
                  "data's units\n",
                  r.scale);
    os << buf;
  }
  if (r.recentred()) {
    std::snprintf(buf, sizeof buf,
                  "far from the files' origin: registered about source origin "
                  "(%.17g, %.17g, %.17g) and target origin (%.17g, %.17g, %.17g); T is in the "
                  "files' frames, the errors below in these local ones\n",
                  r.origin_src[0], r.origin_src[1], r.origin_src[2], r.origin_tgt[0],
                  r.origin_tgt[1], r.origin_tgt[2]);
    os << buf;
  }
  os << "T (source -> target):\n" << transform_text_format(r.T);
  if (r.has_gt) {
    const PairMetrics& m = r.metrics;
    std::snprintf(buf, sizeof buf,
                  "vs ground truth: RRE %.3f deg, RTE %.4f m, RMSE %.4f m, IR@10cm %.3f%s\n",
                  m.rre_deg, m.rte_m, m.rmse_m, m.inlier_ratio,
                  !r.ok            ? "  (no pose: failure)"
                  : m.success_rmse ? "  (RMSE < 0.2 m: success)"
                                   : "  (RMSE >= 0.2 m: failure)");
    os << buf;
    if (m.has_info) {
      std::snprintf(buf, sizeof buf, "official 3DMatch error^2 %.5f (%s, threshold 0.04)\n", m.error2, m.success_rr ? "registered" : "not registered");
      os << buf;
    }
  }
}

void cli_save_correspondences(const std::string& path, const PairReport& r) {
  PointsF cs, ct;
  correspondences_points(r.reg.src.down.points, r.reg.tgt.down.points, r.reg.matches.corr, &cs,
                         &ct);
  std::vector<double> rows(cs.rows() * 6);
  for (Eigen::Index k = 0; k < cs.rows(); ++k)
    for (int c = 0; c < 3; ++c) {
      rows[k * 6 + c] = r.origin_src[c] + cs(k, c) / r.scale;
      rows[k * 6 + 3 + c] = r.origin_tgt[c] + ct(k, c) / r.scale;
    }
  npy_write(path, {cs.rows(), 6}, rows.data(), r.recentred() ? "<f8" : "<f4");
}

MatchFile cli_read_matches(const std::string& path) {
  const NpyArray a = npy_read(path);
  if (a.shape.size() != 2 || a.shape[1] != 6) throw Error(path + ": expected a K x 6 array");
  const Eigen::Index K = a.shape[0];
  CloudCoords src, tgt;
  src.points.resize(K, 3);
  tgt.points.resize(K, 3);
  for (Eigen::Index k = 0; k < K; ++k)
    for (int c = 0; c < 3; ++c) {
      src.points(k, c) = a.values[k * 6 + c];
      tgt.points(k, c) = a.values[k * 6 + 3 + c];
    }
  return {cloud_coords_local(std::move(src)), cloud_coords_local(std::move(tgt))};
}

void cli_progress(int done, int total, const std::string& label) {
  const int width = 30;
  const int fill = total > 0 ? done * width / total : width;
  std::string bar(fill, '=');
  if (fill < width) bar += '>' + std::string(width - fill - 1, ' ');
  const bool tty = ::isatty(STDERR_FILENO);
  std::fprintf(stderr, "%s[%s] %d/%d %s%s", tty ? "\r\033[K" : "", bar.c_str(), done, total, label.c_str(), tty ? "" : "\n");
  if (tty && done == total) std::fprintf(stderr, "\n");
  std::fflush(stderr);
}

}  // namespace cotreg
