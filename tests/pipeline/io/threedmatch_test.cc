#include "pipeline/io/threedmatch.h"

#include <gtest/gtest.h>

#include "common/check.h"
#include "tests/error_message.h"
#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {

TEST(ThreeDMatch, ReadsRealGtLogAndInfo) {
  const std::string dir = test::data_dir() + "/3dmatch/gt_subset/7-scenes-redkitchen/";
  const auto log = gt_log_read(dir + "gt.log");
  const auto info = gt_info_read(dir + "gt.info");
  ASSERT_EQ(log.size(), 5u);
  ASSERT_EQ(info.size(), 5u);
  EXPECT_EQ(log[0].target_id, 0);
  EXPECT_EQ(log[0].source_id, 6);
  EXPECT_EQ(log[0].num_fragments, 60);
  EXPECT_NEAR(log[0].T(0, 3), 0.431465304, 1e-8);  // the (0, 6) record of pairs.txt
  EXPECT_DOUBLE_EQ(info[0].info(0, 0), 5000.0);
  EXPECT_NEAR(info[0].info(0, 4), 11382.6045, 1e-3);
  EXPECT_NEAR((info[0].info - info[0].info.transpose()).cwiseAbs().maxCoeff(), 0.0, 1e-6);
}

TEST(ThreeDMatch, ReadsRealGtOverlap) {
  const auto ov = gt_overlap_read(test::data_dir() + "/3dmatch/benchmarks/3DMatch/7-scenes-redkitchen/gt_overlap.log");
  ASSERT_GT(ov.size(), 10u);
  EXPECT_EQ(ov[0].target_id, 0);
  EXPECT_EQ(ov[0].source_id, 1);
  EXPECT_NEAR(ov[0].overlap, 0.8017, 1e-9);
}

TEST(ThreeDMatch, WriteThenReadRoundTrip) {
  LogRecord r{3, 7, 60, Eigen::Matrix4d::Identity()};
  r.T(0, 3) = 1.25;
  const std::string p = test::temp_path("gt.log");
  gt_log_write(p, {r, r});
  const auto back = gt_log_read(p);
  std::remove(p.c_str());
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[1].source_id, 7);
  EXPECT_DOUBLE_EQ(back[1].T(0, 3), 1.25);
}

TEST(ThreeDMatch, MalformedRecordsRaiseErrors) {
  EXPECT_THROW(gt_log_parse("0 1 60\n1 0 0 0\n0 1 0 0\n", "g.log"), Error);          // truncated
  EXPECT_THROW(gt_log_parse("0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n", "g.log"), Error);  // bad header
  EXPECT_THROW(gt_log_parse("0 1 60\n1 0 0 0\n0 1 nan 0\n0 0 1 0\n0 0 0 1\n", "g.log"), Error);
  const std::string msg = test::error_message([&] {
    gt_log_parse(
        "0 1 60\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n0 2 60\n1 0 0 0\n0 1 0 0\n0 0 3 0\n0 0 0 1\n",
        "s.log");
  });
  EXPECT_NE(msg.find("s.log: record (0, 2): the transform is not rigid"), std::string::npos) << msg;
  EXPECT_THROW(gt_log_parse("0 1 60\n1 0 0 0 7\n0 1 0 0\n0 0 1 0\n0 0 0 1\n", "g.log"), Error);  // 5 numbers in a row
  EXPECT_THROW(gt_info_parse("0 1 60\n1 0 0 0 0 0\n", "g.info"), Error);
  EXPECT_THROW(gt_overlap_parse("0,1\n", "o.log"), Error);
  const std::string msg2 =
      test::error_message([&] { gt_log_parse("0 1 60\n1 0 0\n", "where.log"); });
  EXPECT_NE(msg2.find("where.log:2"), std::string::npos) << msg2;
}

}  // namespace
}  // namespace cotreg
