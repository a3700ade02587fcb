#include "pipeline/io/datasets.h"

#include <gtest/gtest.h>

#include "common/check.h"
#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {

TEST(Datasets, Opens3DMatchFolderWithInfoRecords) {
  const Dataset ds = dataset_open(test::data_dir() + "/3dmatch");
  EXPECT_EQ(ds.layout, "3dmatch");
  ASSERT_EQ(ds.pairs.size(), 5u);
  EXPECT_EQ(ds.info.size(), 5u);
  EXPECT_EQ(ds.info.count({"7-scenes-redkitchen", 0, 6}), 1u);
}

TEST(Datasets, OpensOfficialSceneLayoutAndSharedPairs) {
  // The official metadata folder has gt.log/gt.info per scene (no clouds here: only the pairs).
  const Dataset off = dataset_open(test::data_dir() + "/3dmatch/benchmarks/3DMatch");
  EXPECT_EQ(off.layout, "3dmatch-official");
  EXPECT_EQ(off.pairs.size(), 1623u);  // peer-spec §6.1: 1623 3DMatch pairs over 8 scenes
  EXPECT_NE(off.pairs[0].source.find("cloud_bin_"), std::string::npos);
  const Dataset bunny = dataset_open(test::data_dir() + "/bunny");
  EXPECT_EQ(bunny.layout, "shared-pairs");
  EXPECT_EQ(bunny.pairs.size(), 3u);
  const Dataset hdl = dataset_open(test::data_dir() + "/lidar_hdl32_smallgicp");
  EXPECT_EQ(hdl.layout, "single-pair");
  ASSERT_EQ(hdl.pairs.size(), 1u);
  EXPECT_TRUE(hdl.pairs[0].has_gt);
  EXPECT_THROW(dataset_open("/nonexistent/folder"), Error);
}

}  // namespace
}  // namespace cotreg
