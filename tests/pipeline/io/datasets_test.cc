#include "pipeline/io/datasets.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "common/check.h"
#include "tests/error_message.h"
#include "tests/pipeline/test_util.h"

namespace cotreg {
namespace {

TEST(Datasets, Opens3DMatchFolderWithInfoRecords) {
  const Dataset ds = dataset_open(test::data_dir() + "/3dmatch");
  EXPECT_EQ(ds.layout, "3dmatch");
  ASSERT_EQ(ds.pairs.size(), 5u);
  EXPECT_EQ(ds.info.size(), 5u);
  EXPECT_EQ(ds.info.count({"7-scenes-redkitchen", 0, 6}), 1u);
  // The files it read, each once: the pair list, then each scene's gt.info.
  ASSERT_GE(ds.files.size(), 2u);
  EXPECT_EQ(ds.files[0], test::data_dir() + "/3dmatch/pairs.txt");
  for (size_t k = 1; k < ds.files.size(); ++k) {
    EXPECT_EQ(ds.files[k].rfind(test::data_dir() + "/3dmatch/gt_subset/", 0), 0u) << ds.files[k];
    EXPECT_EQ(std::count(ds.files.begin(), ds.files.end(), ds.files[k]), 1) << ds.files[k];
  }
}

TEST(Datasets, OpensOfficialSceneLayoutAndSharedPairs) {
  // The official metadata folder has gt.log/gt.info per scene (no clouds here: only the pairs).
  const Dataset off = dataset_open(test::data_dir() + "/3dmatch/benchmarks/3DMatch");
  EXPECT_EQ(off.layout, "3dmatch-official");
  EXPECT_EQ(off.pairs.size(), 1623u);  // peer-spec §6.1: 1623 3DMatch pairs over 8 scenes
  for (const PairEntry& e : {off.pairs.front(), off.pairs.back()}) {  // gt.log's "i j n": target i, source j
    EXPECT_EQ(e.source, test::data_dir() + "/3dmatch/benchmarks/3DMatch/" + e.scene + "/cloud_bin_" +
                            std::to_string(e.source_id) + ".ply");
    EXPECT_EQ(e.target, test::data_dir() + "/3dmatch/benchmarks/3DMatch/" + e.scene + "/cloud_bin_" +
                            std::to_string(e.target_id) + ".ply");
    EXPECT_NE(e.source_id, e.target_id);
  }
  EXPECT_EQ(off.files.size(), 16u);  // 8 scenes: gt.log and gt.info each
  EXPECT_EQ(std::count_if(off.files.begin(), off.files.end(),
                          [](const std::string& f) { return f.size() > 7 && f.substr(f.size() - 7) == "/gt.log"; }), 8);
  const Dataset bunny = dataset_open(test::data_dir() + "/bunny");
  EXPECT_EQ(bunny.layout, "shared-pairs");
  EXPECT_EQ(bunny.pairs.size(), 3u);
  EXPECT_EQ(bunny.files, std::vector<std::string>{test::data_dir() + "/bunny/pairs.txt"});
  const Dataset hdl = dataset_open(test::data_dir() + "/lidar_hdl32_smallgicp");
  EXPECT_EQ(hdl.files, std::vector<std::string>{test::data_dir() + "/lidar_hdl32_smallgicp/T_target_source.txt"});
  EXPECT_EQ(hdl.layout, "single-pair");
  ASSERT_EQ(hdl.pairs.size(), 1u);
  EXPECT_TRUE(hdl.pairs[0].has_gt);
  EXPECT_THROW(dataset_open("/nonexistent/folder"), Error);
}

// One scene folder of the official layout opened directly (`cotreg eval .../3DMatch/SCENE/`): the
// folder's name is the scene, its gt.info records are keyed by it; the pairs are those the
// benchmark folder gives for that scene. A folder that is no dataset is refused by name.
TEST(Datasets, OpensOneOfficialSceneFolderAndRefusesAFolderThatIsNoDataset) {
  const std::string bench = test::data_dir() + "/3dmatch/benchmarks/3DMatch";
  const std::string scene = "7-scenes-redkitchen";
  const Dataset one = dataset_open(bench + "/" + scene + "/");  // a trailing slash, as shells complete it
  const Dataset all = dataset_open(bench);
  EXPECT_EQ(one.layout, "3dmatch-official");
  size_t n = 0;
  for (const PairEntry& e : all.pairs) n += e.scene == scene;
  ASSERT_GT(n, 0u);
  ASSERT_EQ(one.pairs.size(), n);
  for (const PairEntry& e : one.pairs) {
    EXPECT_EQ(e.scene, scene);
    const auto same = std::find_if(all.pairs.begin(), all.pairs.end(), [&](const PairEntry& a) {
      return a.scene == scene && a.target_id == e.target_id && a.source_id == e.source_id;
    });
    ASSERT_NE(same, all.pairs.end()) << e.target_id << " " << e.source_id;
    EXPECT_TRUE(same->T == e.T);
  }
  EXPECT_EQ(one.info.count({scene, one.pairs[0].target_id, one.pairs[0].source_id}), 1u);
  const std::string msg =
      test::error_message([&] { dataset_open(test::data_dir() + "/single_scans_unposed"); });
  EXPECT_NE(msg.find("single_scans_unposed: not a dataset"), std::string::npos) << msg;
}

}  // namespace
}  // namespace cotreg
