#include "pipeline/cli/cli_common.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "common/check.h"

namespace cotreg {
namespace {

const std::string kModel = std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-small-v1t.bin";

// `cotreg register`'s options parsed from args (without the program name) and finalized.
RegisterCli parse(std::vector<std::string> args) {
  CLI::App app{"test"};
  RegisterCli cli;
  cli.add_to(&app);
  args.insert(args.begin(), "cotreg");
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  app.parse(static_cast<int>(argv.size()), argv.data());
  cli.finalize();
  return cli;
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

}  // namespace
}  // namespace cotreg
