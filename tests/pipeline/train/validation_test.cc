#include "pipeline/train/validation.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "common/check.h"
#include "pipeline/io/file_util.h"
#include "pipeline/model/model_io.h"
#include "pipeline/train/trainer.h"
#include "tests/error_message.h"
#include "tests/pipeline/model/tiny_config.h"
#include "tests/pipeline/test_util.h"
#include "tests/temp_dir.h"

namespace cotreg {
namespace {

// An untrained 15 cm model: small enough for a test.
CotregModel tiny_model() { return cotreg_model_make(test::tiny_cotreg_config()); }

// A pair list of one cloud against itself, one line per ground truth (16 numbers, or none).
std::string write_pair_list(const std::string& name, const std::vector<std::string>& T16s) {
  static const test::TempDir dir("validation");  // shared by this file's tests, removed at exit
  const std::string cloud = std::string(COTREG_DATA_DIR) + "/single_scans_unposed/sunrgbd_000017_view.ply";
  const std::string path = dir.file(name);
  std::string text;
  for (const std::string& T16 : T16s) text += cloud + " " + cloud + (T16.empty() ? "" : " " + T16) + "\n";
  io_write_file_atomic(path, text);
  return path;
}
const char kIdentity[] = "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1";
const char kShifted[] = "1 0 0 5 0 1 0 0 0 0 1 0 0 0 0 1";  // 5 m along x

// A cloud against itself: identical features on both sides, so the matches are (nearly) the
// identity. Scored against the true (identity) ground truth they are inliers and the pose is a
// success; scored against a ground truth shifted by 5 m none is. This checks that validation
// scores the model's output against the pair's ground truth, and only there.
TEST(TrainValidate, ScoresTheModelAgainstThePairsGroundTruth) {
  const CotregModel model = tiny_model();
  ValidationOptions o;
  o.dataset = write_pair_list("identity.txt", {kIdentity});
  const ValidationResult good = train_validate(model, o);
  ASSERT_EQ(good.evaluated, 1);
  EXPECT_EQ(good.errors, 0);
  EXPECT_GT(good.pairs[0].correspondences, 10);
  EXPECT_GT(good.mean_ir, 0.9);
  EXPECT_DOUBLE_EQ(good.fmr, 1.0);
  EXPECT_EQ(good.success_rmse, 1);
  EXPECT_LT(good.pairs[0].rre_deg, 1.0);
  EXPECT_EQ(good.rr_official, -1);  // no gt.info in a pair list

  o.dataset = write_pair_list("shifted.txt", {kShifted});
  const ValidationResult bad = train_validate(model, o);
  ASSERT_EQ(bad.evaluated, 1);
  EXPECT_EQ(bad.mean_ir, 0.0);
  EXPECT_EQ(bad.fmr, 0.0);
  EXPECT_EQ(bad.success_rmse, 0);
  // The model's output itself does not depend on the ground truth.
  EXPECT_EQ(bad.pairs[0].correspondences, good.pairs[0].correspondences);

  // Both pairs in one list: the IR is the mean over pairs, the FMR their share with IR > 5 %;
  // max_pairs 1 keeps the first only.
  o.dataset = write_pair_list("both.txt", {kIdentity, kShifted});
  const ValidationResult both = train_validate(model, o);
  ASSERT_EQ(both.evaluated, 2);
  EXPECT_DOUBLE_EQ(both.mean_ir, 0.5 * good.mean_ir);
  EXPECT_DOUBLE_EQ(both.fmr, 0.5);
  EXPECT_EQ(both.success_rmse, 1);
  // The same cloud far from its file's origin (moved 5 km, in double) validates about its own
  // origin: the same registration, scored in the local frames (it was refused before).
  const std::string far_list = write_pair_list("far.txt", {kIdentity});
  const std::string far_cloud = std::filesystem::path(far_list).parent_path().string() + "/far.ply";
  test::write_moved_double_ply(
      std::string(COTREG_DATA_DIR) + "/single_scans_unposed/sunrgbd_000017_view.ply", far_cloud,
      Eigen::Vector3d(5000.5, 3000.25, -20));
  io_write_file_atomic(far_list, far_cloud + " " + far_cloud + " " + kIdentity + "\n");
  o.dataset = far_list;
  const ValidationResult far = train_validate(model, o);
  ASSERT_EQ(far.evaluated, 1) << far.pairs[0].error;
  EXPECT_NEAR(far.mean_ir, good.mean_ir, 0.05);
  EXPECT_EQ(far.success_rmse, 1);
  EXPECT_LT(far.pairs[0].rte_m, 0.05);
  // A pair that raises an error stays in the denominators as a failure: IR 0, no FMR.
  const std::string list = write_pair_list("with_error.txt", {kIdentity});
  const std::string broken = std::filesystem::path(list).parent_path().string() + "/broken.ply";
  io_write_file_atomic(broken, "ply\nformat ascii 1.0\nelement vertex 9\n");
  io_write_file_atomic(list, io_read_file(list) + broken + " " + broken + " " + kIdentity + "\n");
  o.dataset = list;
  const ValidationResult with_error = train_validate(model, o);
  ASSERT_EQ(with_error.evaluated, 1);
  EXPECT_EQ(with_error.errors, 1);
  EXPECT_DOUBLE_EQ(with_error.mean_ir, 0.5 * good.mean_ir);
  EXPECT_DOUBLE_EQ(with_error.fmr, 0.5);
  o.dataset = write_pair_list("both.txt", {kIdentity, kShifted});
  o.max_pairs = 1;
  const ValidationResult first = train_validate(model, o);
  ASSERT_EQ(first.evaluated, 1);
  EXPECT_EQ(first.pairs.size(), 1u);
  EXPECT_DOUBLE_EQ(first.mean_ir, good.mean_ir);
}

// Validation on the 3DMatch folder itself, as every training config sets it: the folder has
// gt.info, so the official recall is filled (over all 5 pairs, one scene) and agrees pair by pair
// with each pair's own success; the FMR is the share of pairs with IR > 5 %. The shipped v1t in
// one pass (RANSAC seed 0) registers 6 -> 0, the first pair (docs/models/README.md).
TEST(TrainValidate, OnTheThreeDMatchFolderGivesTheOfficialRecall) {
  const CotregModel model = cotreg_model_load(std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-small-v1t.bin");
  ValidationOptions o;
  o.dataset = std::string(COTREG_DATA_DIR) + "/3dmatch";
  const ValidationResult r = train_validate(model, o);
  ASSERT_EQ(r.evaluated, 5);
  EXPECT_EQ(r.errors, 0);
  EXPECT_EQ(r.rr_counted, 5);
  int succeeded = 0, fmr_pass = 0;
  for (const ValidationPair& p : r.pairs) {
    EXPECT_TRUE(p.has_info) << p.name;
    succeeded += p.success_rr;
    fmr_pass += p.inlier_ratio > 0.05;
  }
  EXPECT_EQ(r.rr_succeeded, succeeded);
  EXPECT_DOUBLE_EQ(r.rr_official, succeeded / 5.0);
  EXPECT_DOUBLE_EQ(r.fmr, fmr_pass / 5.0);
  EXPECT_TRUE(r.pairs[0].success_rr) << r.pairs[0].name << ": RRE " << r.pairs[0].rre_deg << " deg";
}

TEST(TrainValidate, RejectsPairsWithoutGroundTruthAndBadOptions) {
  const CotregModel model = tiny_model();
  ValidationOptions o;
  o.dataset = write_pair_list("nogt.txt", {""});
  const std::string msg = test::error_message([&] { train_validate(model, o); });
  EXPECT_NE(msg.find("no ground truth"), std::string::npos) << msg;
  o.every_epochs = 0;
  EXPECT_THROW(o.validate(), Error);
  ValidationOptions none;
  EXPECT_THROW(train_validate(model, none), Error);
}

TEST(TrainValidate, ConfigKeysParseAndBadEstimatorIsNamed) {
  nlohmann::json j = train_config_to_json(TrainConfig{[] {
    TrainConfig c;
    c.scans = {"single_scans_unposed/sunrgbd_000017_view.ply"};
    return c;
  }()});
  EXPECT_FALSE(j.contains("validation"));  // off: not written, so old checkpoints still resume
  j["validation"] = {{"dataset", "3dmatch"}, {"every_epochs", 2}, {"samples", 1000}, {"estimator", "svd"}};
  const TrainConfig c = train_config_from_json(j, "v.json");
  EXPECT_EQ(c.validation.dataset, "3dmatch");
  EXPECT_EQ(c.validation.every_epochs, 2);
  EXPECT_EQ(c.validation.reg.num_samples, 1000);
  EXPECT_EQ(c.validation.reg.estimator, Estimator::kSvd);
  EXPECT_EQ(train_config_to_json(c)["validation"]["estimator"], "svd");
  j["validation"]["estimator"] = "icp";
  const std::string msg = test::error_message([&] { train_config_from_json(j, "v.json"); });
  EXPECT_NE(msg.find("validation.estimator"), std::string::npos) << msg;
}

}  // namespace
}  // namespace cotreg
