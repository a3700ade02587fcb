#include "pipeline/cli/cli_common.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "common/check.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/datasets.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/npy.h"
#include "pipeline/io/ply.h"
#include "pipeline/io/transform_text.h"
#include "pipeline/registration/ransac.h"
#include "tests/error_message.h"
#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {

const std::string kModel = std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-small-v1t.bin";

// `cotreg register`'s options parsed from args (without the program name) and finalized;
// `table`: as `eval --table` finalizes them (--corr-distance is every row's RANSAC distance).
RegisterCli parse(std::vector<std::string> args, bool table = false) {
  CLI::App app{"test"};
  RegisterCli cli;
  cli.add_to(&app);
  args.insert(args.begin(), "cotreg");
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  app.parse(static_cast<int>(argv.size()), argv.data());
  cli.corr_distance_for_fpfh = table;
  cli.finalize();
  return cli;
}

// cli_parse on argv (with the program name), its output and errors in *out / *err.
std::optional<int> parse_with(CLI::App& app, std::vector<std::string> args, std::string* out,
                              std::string* err) {
  std::vector<const char*> argv;
  for (const std::string& a : args) argv.push_back(a.c_str());
  std::ostringstream o, e;
  const std::optional<int> code = cli_parse(app, static_cast<int>(argv.size()), argv.data(), o, e);
  *out = o.str();
  *err = e.str();
  return code;
}

// A bad command line exits kExitUsage (2) in every executable, whatever CLI11's own code for it
// (experiment_samples / experiment_estimators returned 109 for an unknown flag, 114 for a missing
// value, 104 for a malformed number); --help exits 0; a parsed line runs on.
TEST(CliParse, ABadCommandLineExitsTwoAndHelpZero) {
  for (const std::vector<std::string>& bad : {std::vector<std::string>{"x", "--bogus"},
                                              {"x", "--limit"},
                                              {"x", "--limit", "abc"},
                                              {"x", "extra"}}) {
    CLI::App app{"probe"};
    int limit = 0;
    app.add_option("--limit", limit);
    std::string out, err;
    EXPECT_EQ(parse_with(app, bad, &out, &err), std::optional<int>(kExitUsage)) << bad.back();
    EXPECT_FALSE(err.empty()) << bad.back();
  }
  CLI::App app{"probe"};
  int limit = 0;
  app.add_option("--limit", limit);
  std::string out, err;
  EXPECT_EQ(parse_with(app, {"x", "--help"}, &out, &err), std::optional<int>(0));
  EXPECT_NE(out.find("--limit"), std::string::npos) << out;
  EXPECT_EQ(parse_with(app, {"x", "--limit", "3"}, &out, &err), std::nullopt);
  EXPECT_EQ(limit, 3);
}

// `cotreg bogus` names the unknown subcommand and lists the valid ones (CLI11 said only "A
// subcommand is required"); a known one parses.
TEST(CliParse, AnUnknownSubcommandIsNamedWithTheValidOnes) {
  CLI::App root{"probe"};
  root.require_subcommand(1);
  root.add_subcommand("register", "");
  root.add_subcommand("eval", "");
  std::string out, err;
  EXPECT_EQ(parse_with(root, {"build/cotreg", "bogus"}, &out, &err),
            std::optional<int>(kExitUsage));
  EXPECT_EQ(err,
            "cotreg: unknown subcommand 'bogus' (one of: register, eval; --help describes them)\n");
  EXPECT_EQ(parse_with(root, {"build/cotreg", "eval"}, &out, &err), std::nullopt) << err;
  EXPECT_EQ(parse_with(root, {"build/cotreg"}, &out, &err), std::optional<int>(kExitUsage));
}

// Every learned-path flag lands in the field register_learned reads (each set off its default).
TEST(RegisterCli, LearnedFlagsReachTheLearnedOptions) {
  const RegisterCli c = parse({"--model", kModel, "--samples", "777", "--corr-distance", "0.07", "--estimator", "lgr",
                               "--lgr-radius", "0.2", "--lgr-local", "triplets", "--matcher", "cot-mnn",
                               "--fine-extraction", "mutual", "--fine-confidence", "dual", "--max-coarse", "33",
                               "--rotation-search", "o24", "--rotation-spin", "45", "--rotation-selection", "500",
                               "--max-iterations", "1234", "--confidence", "0.9", "--seed", "11", "--refine", "icp",
                               "--voxel", "0.04"});
  ASSERT_TRUE(c.model);
  const LearnedRegisterOptions& l = c.learned;
  EXPECT_EQ(l.num_samples, 777);
  EXPECT_EQ(l.estimator, Estimator::kLgr);
  EXPECT_DOUBLE_EQ(l.ransac.max_correspondence_distance, 0.07);
  EXPECT_EQ(l.ransac.max_iterations, 1234);
  EXPECT_DOUBLE_EQ(l.ransac.confidence, 0.9);
  EXPECT_EQ(l.ransac.seed, 11u);
  EXPECT_DOUBLE_EQ(l.lgr.acceptance_radius, 0.2);
  EXPECT_EQ(l.lgr.local, LgrLocal::kTriplets);
  EXPECT_EQ(l.match.matcher, Matcher::kCoarseOtFineMnn);
  EXPECT_EQ(l.match.fine_extraction, FineExtraction::kMutual);
  EXPECT_EQ(l.match.fine_confidence, FineConfidence::kDual);
  EXPECT_EQ(l.match.max_coarse, 33);
  EXPECT_EQ(l.rotation_search.group, RotationGroup::kOctahedral);
  EXPECT_FALSE(c.rotation_search_from_model);
  EXPECT_DOUBLE_EQ(l.rotation_search.spin_deg, 45);
  EXPECT_EQ(l.rotation_search.selection_samples, 500);
  EXPECT_EQ(l.rotation_search.ransac.seed, 11u);  // the search's selection RANSAC is the same RANSAC
  EXPECT_DOUBLE_EQ(l.rotation_search.ransac.max_correspondence_distance, 0.07);
  EXPECT_TRUE(l.refine_icp);
  EXPECT_DOUBLE_EQ(l.refine.voxel, 0.04);  // ICP on the input clouds at --voxel
}

// Without --rotation-search the model file's stored setting is used (v1t stores none; v2ts
// stores plane); --ot-override changes the loaded model's solvers.
TEST(RegisterCli, TheModelsStoredSearchIsTheDefaultAndOtOverrideChangesTheSolvers) {
  const RegisterCli v1t = parse({"--model", kModel});
  EXPECT_TRUE(v1t.rotation_search_from_model);
  EXPECT_EQ(v1t.learned.rotation_search.group, RotationGroup::kNone);
  const RegisterCli v2ts = parse({"--model", std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-wide-v2ts.bin"});
  EXPECT_TRUE(v2ts.rotation_search_from_model);
  EXPECT_EQ(v2ts.learned.rotation_search.group, RotationGroup::kPlane);
  const RegisterCli o = parse({"--model", kModel, "--ot-override", R"({"coarse_ot": {"eps": 0.02}})"});
  EXPECT_DOUBLE_EQ(o.model->config.coarse_ot.eps, 0.02);
  EXPECT_EQ(o.model->config.fine_ot.eps, v1t.model->config.fine_ot.eps);
}

// The FPFH path: the RANSAC distance is the factor x --voxel; learned-only flags are refused
// rather than ignored, as is lgr (FPFH matches have no patch groups).
TEST(RegisterCli, FpfhPathScalesWithTheVoxelAndRefusesLearnedFlags) {
  const RegisterCli c = parse({"--voxel", "0.05", "--estimator", "svd", "--no-mutual", "--top-k", "9"});
  EXPECT_FALSE(c.model);
  EXPECT_EQ(c.opts.estimator, Estimator::kSvd);
  EXPECT_DOUBLE_EQ(ransac_options_of(c.opts).max_correspondence_distance, 0.075);
  EXPECT_FALSE(c.opts.match.mutual);
  EXPECT_EQ(c.opts.match.top_k, 9);
  for (const std::vector<std::string>& bad :
       {std::vector<std::string>{"--samples", "100"}, {"--matcher", "mnn"}, {"--rotation-search", "o24"},
        {"--estimator", "lgr"}, {"--features", "cotreg"}}) {
    try {
      parse(bad);
      ADD_FAILURE() << bad[0] << " was accepted without --model";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(bad[0] == "--features" ? "--model" : bad[0]), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(parse({"--model", kModel, "--ot-override", "{not json"}), Error);
}

// `cotreg eval --table`: the table's options from the register flags and the table's own.
TEST(EvalTableCli, TableOptionsComeFromTheRegisterFlagsAndTheTableFlags) {
  const RegisterCli reg = parse({"--model", kModel, "--corr-distance", "0.07", "--voxel", "0.04", "--seed", "5",
                                 "--max-iterations", "999", "--lgr-radius", "0.2", "--lgr-local", "triplets",
                                 "--fine-extraction", "mutual", "--fine-confidence", "dual", "--max-coarse", "40",
                                 "--rotation-search", "plane", "--rotation-spin", "60", "--rotation-selection", "300"});
  TableArgs t;
  t.samples = {1000, 250};
  t.matchers = {"cot", "cot-pm"};
  t.estimators = {"svd", "lgr"};
  t.coarse_radius = 0.3;
  t.no_fpfh = true;
  const EvalTableOptions o = eval_table_options_of(reg, t);
  EXPECT_EQ(o.samples, (std::vector<int>{1000, 250}));
  EXPECT_EQ(o.matchers, (std::vector<Matcher>{Matcher::kCoupledOt, Matcher::kCoupledOtPointwise}));
  EXPECT_EQ(o.estimators, (std::vector<Estimator>{Estimator::kSvd, Estimator::kLgr}));
  EXPECT_FALSE(o.fpfh);
  EXPECT_DOUBLE_EQ(o.coarse_radius, 0.3);
  EXPECT_DOUBLE_EQ(o.ransac.max_correspondence_distance, 0.07);
  EXPECT_EQ(o.ransac.seed, 5u);
  EXPECT_EQ(o.ransac.max_iterations, 999);
  EXPECT_DOUBLE_EQ(o.lgr.acceptance_radius, 0.2);
  EXPECT_EQ(o.lgr.local, LgrLocal::kTriplets);
  EXPECT_DOUBLE_EQ(o.fpfh_options.voxel, 0.04);
  EXPECT_EQ(o.fine_extraction, FineExtraction::kMutual);
  EXPECT_EQ(o.fine_confidence, FineConfidence::kDual);
  EXPECT_EQ(o.max_coarse, 40);
  EXPECT_EQ(o.rotation_group, RotationGroup::kPlane);
  EXPECT_DOUBLE_EQ(o.rotation_spin_deg, 60);
  EXPECT_EQ(o.rotation_selection_samples, 300);

  // Without a model: FPFH rows only; the tables have no ICP; estimators are checked by name.
  const RegisterCli fpfh = parse({"--voxel", "0.05"});
  const EvalTableOptions f = eval_table_options_of(fpfh, TableArgs{});
  EXPECT_TRUE(f.matchers.empty());
  EXPECT_TRUE(f.fpfh);
  EXPECT_DOUBLE_EQ(f.fpfh_options.voxel, 0.05);
  EXPECT_EQ(f.samples, (std::vector<int>{5000, 2500, 1000, 500, 250}));
  EXPECT_THROW(eval_table_options_of(parse({"--refine", "icp"}), TableArgs{}), Error);
  TableArgs bad;
  bad.estimators = {"icp"};
  EXPECT_THROW(eval_table_options_of(fpfh, bad), Error);
}

// eval --table runs RANSAC at --corr-distance on every row, so without --model the flag sets the
// FPFH row's distance (it was refused as a learned-path option); register and eval without
// --table, whose FPFH RANSAC distance is 1.5 x --voxel, still refuse it without --model.
TEST(EvalTableCli, CorrDistanceWithoutAModelIsTheFpfhRowsRansacDistance) {
  const EvalTableOptions o =
      eval_table_options_of(parse({"--corr-distance", "0.1"}, /*table=*/true), TableArgs{});
  EXPECT_TRUE(o.fpfh);
  EXPECT_TRUE(o.matchers.empty());
  EXPECT_DOUBLE_EQ(o.ransac.max_correspondence_distance, 0.1);
  const std::string error = test::error_message([] { parse({"--corr-distance", "0.1"}); });
  EXPECT_NE(error.find("--corr-distance is a learned-path option: it needs --model FILE"),
            std::string::npos)
      << error;
  EXPECT_NE(error.find("1.5 x --voxel"), std::string::npos) << error;
}

// The FPFH row demo runs beside the learned one: under --estimator lgr (the learned row's) it runs
// RANSAC, since FPFH matches have no patch groups (the demo failed at that row before); svd and
// ransac are kept, and so is the rest of the FPFH options.
TEST(RegisterCli, TheFpfhRowBesideTheModelRunsRansacUnderLgr) {
  const RegisterCli lgr =
      parse({"--model", kModel, "--estimator", "lgr", "--voxel", "0.04", "--seed", "3"});
  const RegisterOptions f = cli_fpfh_row_options(lgr);
  EXPECT_EQ(f.estimator, Estimator::kRansac);
  EXPECT_DOUBLE_EQ(f.voxel, 0.04);
  EXPECT_EQ(f.ransac.seed, 3u);
  EXPECT_EQ(cli_fpfh_row_options(parse({"--model", kModel, "--estimator", "svd"})).estimator,
            Estimator::kSvd);
}

// The real LiDAR pair written as double PLYs moved to UTM-like coordinates (x ~ 5e5, y ~ 5e6,
// where float32 resolves 0.5 m): `register` re-centres each cloud, so the voxelised clouds keep the
// unmoved pair's detail (float32 alone would have merged ~18 % of the voxels), registers it as
// well, and reports the pose, the written matches and the origins in the files' frames.
TEST(RegisterEntry, AFarPairIsRegisteredAboutItsOriginsAndReportedInTheFilesFrame) {
  const std::string dir = test::temp_path("cli_far_pair");
  std::filesystem::create_directories(dir);
  const std::string data = test::data_dir() + "/lidar_hdl32_smallgicp";
  const Eigen::Vector3d offset(512345.678, 5401234.567, 321.0);
  test::write_moved_double_ply(data + "/source.ply", dir + "/source.ply", offset);
  test::write_moved_double_ply(data + "/target.ply", dir + "/target.ply", offset);
  auto entry = [](const std::string& folder, const Transform& T) {
    PairEntry e;
    e.source = folder + "/source.ply";
    e.target = folder + "/target.ply";
    e.has_gt = true;
    e.T = T;
    return e;
  };
  const PairEntry near = entry(data, transform_text_read(data + "/T_target_source.txt"));
  const PairEntry far = entry(dir, transform_from_local(near.T, offset, offset));
  const RegisterCli cli = parse({"--voxel", "0.3"});
  const PairReport rn = cli_register_entry(near, cli, nullptr);
  const PairReport rf = cli_register_entry(far, cli, nullptr);
  ASSERT_FALSE(rn.recentred());
  ASSERT_TRUE(rf.recentred());
  EXPECT_LT((rf.origin_src - offset).norm(), 60);  // the source's bounding-box centre
  EXPECT_NEAR(static_cast<double>(rf.reg.src.down.size()),
              static_cast<double>(rn.reg.src.down.size()), 0.005 * rn.reg.src.down.size());
  EXPECT_NEAR(static_cast<double>(rf.reg.tgt.down.size()),
              static_cast<double>(rn.reg.tgt.down.size()), 0.005 * rn.reg.tgt.down.size());
  for (const PairReport* r : {&rn, &rf}) {
    EXPECT_TRUE(r->ok);
    EXPECT_LT(r->metrics.rre_deg, 1.5);  // KITTI's success is 5 deg / 2 m
    EXPECT_LT(r->metrics.rte_m, 0.5);
  }
  // The reported pose is the local one in the files' frames: it puts the source's centre where the
  // moved ground truth does (to the registration's error, not the 5e6 m lever of the origin).
  EXPECT_TRUE(rf.T == transform_from_local(rf.reg.T, rf.origin_src, rf.origin_tgt));
  const Eigen::Vector3d c = rf.origin_src;
  const Eigen::Vector3d est = rf.T.topLeftCorner<3, 3>() * c + rf.T.topRightCorner<3, 1>();
  const Eigen::Vector3d gt = far.T.topLeftCorner<3, 3>() * c + far.T.topRightCorner<3, 1>();
  EXPECT_LT((est - gt).norm(), 0.5);
  EXPECT_TRUE(cli_report_json(rf).contains("origins"));
  EXPECT_FALSE(cli_report_json(rn).contains("origins"));
  // The matches in the files' frames: float64 for the far pair (on the moved clouds), float32 as
  // before.
  cli_save_correspondences(dir + "/far.npy", rf);
  cli_save_correspondences(dir + "/near.npy", rn);
  const NpyArray a = npy_read(dir + "/far.npy");
  EXPECT_EQ(a.dtype, "<f8");
  EXPECT_EQ(npy_read(dir + "/near.npy").dtype, "<f4");
  ASSERT_GT(a.shape[0], 0);
  for (int col = 0; col < 6; ++col)
    EXPECT_LT(std::fabs(a.values[col] - offset[col % 3]), 70) << col;
  // `cotreg ransac` reads that file back about each side's centre and finds the pose again.
  const MatchFile m = cli_read_matches(dir + "/far.npy");
  ASSERT_EQ(m.src.cloud.size(), a.shape[0]);
  EXPECT_LT((m.src.origin - offset).norm(), 70);
  EXPECT_LT(m.src.cloud.points.cwiseAbs().maxCoeff(), 70);
  EXPECT_TRUE(cli_read_matches(dir + "/near.npy").src.origin.isZero(0));
  RansacOptions ro;
  ro.max_correspondence_distance = 0.6;  // 2 voxels
  const RansacResult rr = ransac_register(m.src.cloud.points, m.tgt.cloud.points, ro);
  const Transform T = transform_from_local(rr.T, m.src.origin, m.tgt.origin);
  EXPECT_LT(rotation_error_deg(T.topLeftCorner<3, 3>(), far.T.topLeftCorner<3, 3>()), 1.5);
  EXPECT_LT((T.topLeftCorner<3, 3>() * c + T.topRightCorner<3, 1>() - gt).norm(), 0.5);
  // gt.info's recall error: with the information matrix of the source points in their file's
  // frame (test::threedmatch_info) e^2 is, to first order, the mean squared point error, ~RMSE^2.
  // Taken in the files' frame the far pair's e^2 was 1843 m^2 (the second-order term); about the
  // source's origin, with the matrix re-expressed there, it is RMSE^2 like the near pair's.
  const PointsD near_src = cloud_read(near.source).points.cast<double>();
  const Eigen::Matrix<double, 6, 6> info_near = test::threedmatch_info(near_src);
  const Eigen::Matrix<double, 6, 6> info_far =
      test::threedmatch_info(near_src.rowwise() + offset.transpose());
  const PairReport in = cli_register_entry(near, cli, &info_near);
  const PairReport inf = cli_register_entry(far, cli, &info_far);
  for (const PairReport* r : {&in, &inf}) {
    ASSERT_TRUE(r->metrics.has_info);
    EXPECT_NEAR(r->metrics.error2, r->metrics.rmse_m * r->metrics.rmse_m,
                0.05 * r->metrics.rmse_m * r->metrics.rmse_m);
  }
  std::filesystem::remove_all(dir);
}

// --data-voxel: the model's distances follow the scale, which needs the model (its first voxel);
// 0.6 m so that the search's scaled distance (0.1 m) is not its 5 cm default.
TEST(RegisterCli, DataVoxelScalesTheLearnedDistancesAndNeedsAModel) {
  const RegisterCli c = parse({"--model", kModel, "--data-voxel", "0.3", "--corr-distance", "0.6",
                               "--lgr-radius", "0.6", "--voxel", "0.3", "--refine", "icp"});
  const double s = c.model->config.backbone.pyramid.first_voxel / 0.3;
  EXPECT_DOUBLE_EQ(c.scale, s);
  EXPECT_DOUBLE_EQ(c.learned.ransac.max_correspondence_distance, 0.6 * s);
  EXPECT_DOUBLE_EQ(c.learned.rotation_search.ransac.max_correspondence_distance, 0.6 * s);
  EXPECT_DOUBLE_EQ(c.learned.lgr.acceptance_radius, 0.6 * s);
  // ICP's metric settings too: the Huber scale and the translation tolerance (its distance
  // follows the voxel).
  EXPECT_DOUBLE_EQ(c.learned.refine.icp.loss_scale, c.opts.icp.loss_scale * s);
  EXPECT_DOUBLE_EQ(c.learned.refine.icp.translation_tolerance,
                   c.opts.icp.translation_tolerance * s);
  EXPECT_DOUBLE_EQ(c.learned.refine.icp.rotation_tolerance_deg, c.opts.icp.rotation_tolerance_deg);
  EXPECT_DOUBLE_EQ(c.learned.refine.voxel, 0.3 * s);
  EXPECT_EQ(parse({"--model", kModel}).scale, 1.0);
  EXPECT_NE(test::error_message([] {
              parse({"--model", kModel, "--data-voxel", "-1"});
            }).find("--data-voxel"),
            std::string::npos);
  EXPECT_NE(test::error_message([] {
              parse({"--data-voxel", "0.3"});
            }).find("learned-path option"),
            std::string::npos);
  TableArgs t;
  EXPECT_NE(test::error_message([&] {
              eval_table_options_of(parse({"--model", kModel, "--data-voxel", "0.3"}), t);
            }).find("--data-voxel"),
            std::string::npos);
}

// The real 3DMatch pair 6 -> 0 blown up 6 times (its 2.5 cm spacing now 15 cm, like a LiDAR scan
// to an indoor model) and registered with --data-voxel 0.3: the model sees it at its own 5 cm
// scale again (x 1/6, up to float rounding: the same voxel counts) and the pose comes back in the
// data's units, registered against the ground truth with its translation x 6.
TEST(PairReport, WarningsArePrintedAndInTheJson) {
  PairReport r;
  EXPECT_FALSE(cli_report_json(r).contains("warnings"));
  r.reg.warnings = {"the source cloud: 10 of 10 points (100 %) ...", "the target cloud: ..."};
  const nlohmann::json j = cli_report_json(r);
  ASSERT_TRUE(j.contains("warnings"));
  EXPECT_EQ(j["warnings"].get<std::vector<std::string>>(), r.reg.warnings);
  std::ostringstream text;
  cli_print_report(r, text);
  EXPECT_NE(text.str().find("\nwarning: the source cloud: 10 of 10 points (100 %) ...\nwarning: "
                            "the target cloud: ...\n"),
            std::string::npos)
      << text.str();
}

TEST(RegisterEntry, DataVoxelFeedsTheModelItsScaleAndMapsThePoseBack) {
  const std::string dir = test::temp_path("cli_data_voxel");
  std::filesystem::create_directories(dir);
  const std::string frag = test::data_dir() + "/3dmatch/fragments/7-scenes-redkitchen/";
  PairEntry e =
      dataset_open(test::data_dir() + "/3dmatch").pairs.at(0);  // 6 -> 0 with its ground truth
  ASSERT_EQ(e.source, frag + "cloud_bin_6.ds025.ply");
  PairEntry big = e;
  big.T.topRightCorner<3, 1>() *= 6;
  big.source = dir + "/src6.ply";
  big.target = dir + "/tgt6.ply";
  for (const auto& [in, out] : {std::pair{e.source, big.source}, std::pair{e.target, big.target}}) {
    PointCloud c = cloud_read(in);
    c.points *= 6.f;
    ply_write(out, c);
  }
  const RegisterCli plain = parse({"--model", kModel, "--rotation-search", "none"});
  const RegisterCli scaled = parse({"--model", kModel, "--rotation-search", "none", "--data-voxel",
                                    "0.3", "--corr-distance", "0.3"});
  const PairReport a = cli_register_entry(e, plain, nullptr),
                   b = cli_register_entry(big, scaled, nullptr);
  ASSERT_TRUE(a.ok && b.ok);
  EXPECT_NEAR(b.scale, plain.model->config.backbone.pyramid.first_voxel / 0.3, 1e-12);
  EXPECT_NEAR(static_cast<double>(b.reg.src.down.size()),
              static_cast<double>(a.reg.src.down.size()), 0.01 * a.reg.src.down.size());
  // Both register (seen: 3.4 deg / 2.0 cm unscaled, 1.5 deg / 22.6 cm = 3.8 cm x 6 scaled; the
  // float rounding of x 6 x 1/6 moves a few voxels, so the two poses are not the same bits).
  EXPECT_LT(a.metrics.rre_deg, 5);
  EXPECT_LT(a.metrics.rte_m, 0.05);
  EXPECT_LT(b.metrics.rre_deg, 5);
  EXPECT_LT(b.metrics.rte_m, 6 * 0.05);
  EXPECT_TRUE(cli_report_json(b).contains("scale"));
  // RANSAC's inlier RMSE is reported in the data's units too (reg's is in the model's: / scale),
  // so about 6 x the unscaled run's (the inliers are the same voxels' matches, blown up).
  const double rmse_a = cli_report_json(a)["ransac"]["inlier_rmse"].get<double>(),
               rmse_b = cli_report_json(b)["ransac"]["inlier_rmse"].get<double>();
  EXPECT_NEAR(rmse_b, b.reg.ransac.inlier_rmse / b.scale, 1e-12);
  EXPECT_GT(rmse_b, 4 * rmse_a);
  EXPECT_LT(rmse_b, 9 * rmse_a);
  std::ostringstream text;
  cli_print_report(b, text);
  char line[64];
  std::snprintf(line, sizeof line, "inlier RMSE %.4f m", rmse_b);
  EXPECT_NE(text.str().find(line), std::string::npos) << text.str();
  // --save-corr writes the matches in the data's units: on the blown-up clouds, not the model's.
  cli_save_correspondences(dir + "/corr.npy", b);
  const NpyArray m = npy_read(dir + "/corr.npy");
  const PointCloud big_src = cloud_read(big.source);
  ASSERT_GT(m.shape[0], 20);
  for (int k = 0; k < 20; ++k) {
    const Eigen::Vector3f q(m.values[k * 6], m.values[k * 6 + 1], m.values[k * 6 + 2]);
    const float nearest = (big_src.points.rowwise() - q.transpose()).rowwise().norm().minCoeff();
    EXPECT_LT(nearest, 6 * 0.05) << k;  // a voxel barycentre lies within a voxel of its points
  }
  EXPECT_FALSE(cli_report_json(a).contains("scale"));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cotreg
