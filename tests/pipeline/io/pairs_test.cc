#include "pipeline/io/pairs.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "common/check.h"
#include "tests/error_message.h"
#include "tests/pipeline/test_util.h"
#include "tests/temp_dir.h"

namespace cotreg {
namespace {

TEST(Pairs, Converts3DMatchFolderWithResolvedFragments) {
  const auto pairs = pairs_convert_dataset(test::data_dir() + "/3dmatch");
  ASSERT_EQ(pairs.size(), 5u);
  EXPECT_EQ(pairs[0].source_id, 6);
  EXPECT_EQ(pairs[0].target_id, 0);
  EXPECT_EQ(pairs[0].benchmark, "3DMatch");
  EXPECT_NE(pairs[0].source.find("cloud_bin_6.ds025.ply"), std::string::npos);
  EXPECT_NEAR(pairs[0].T(0, 0), 0.955870957, 1e-9);
  EXPECT_DOUBLE_EQ(pairs[0].T(3, 3), 1.0);
}

TEST(Pairs, ConvertsOtherSharedFolders) {
  const auto bunny = pairs_convert_dataset(test::data_dir() + "/bunny");
  ASSERT_EQ(bunny.size(), 3u);
  EXPECT_NE(bunny[0].source.find("bun045.ply"), std::string::npos);
  const auto rgbd = pairs_convert_dataset(test::data_dir() + "/rgbd_sequence");
  ASSERT_EQ(rgbd.size(), 147u);
  EXPECT_NE(rgbd[0].source.find("clouds/frame-000013.ply"), std::string::npos);
  const auto av2 = pairs_convert_dataset(test::data_dir() + "/lidar_av2_pair");
  ASSERT_EQ(av2.size(), 1u);
  EXPECT_NEAR(av2[0].T(0, 3), 0.066265, 1e-6);
}

// lidar_hdl32_smallgicp has no pairs.txt: source.ply, target.ply and T_target_source.txt.
TEST(Pairs, ConvertsASinglePairFolderFromItsTransformFile) {
  const auto hdl = pairs_convert_dataset(test::data_dir() + "/lidar_hdl32_smallgicp");
  ASSERT_EQ(hdl.size(), 1u);
  EXPECT_TRUE(hdl[0].has_gt);
  EXPECT_NE(hdl[0].source.find("source.ply"), std::string::npos);
  EXPECT_NE(hdl[0].target.find("target.ply"), std::string::npos);
  EXPECT_NEAR(hdl[0].T(0, 3), 0.488882, 1e-6);   // the file's first row
  EXPECT_NEAR(hdl[0].T(1, 0), -0.0121523, 1e-7);
  EXPECT_THROW(pairs_convert_dataset(test::data_dir() + "/single_scans_unposed"), Error);  // neither layout
}

TEST(Pairs, PairListRoundTripResolvesRelativePaths) {
  std::vector<PairEntry> in(2);
  in[0].source = "a.ply"; in[0].target = "/abs/b.ply"; in[0].has_gt = true; in[0].T(1, 3) = -0.5;
  in[1].source = "c.ply"; in[1].target = "d.ply";
  const std::string p = test::temp_path("pairs.txt");
  pair_list_write(p, in);
  const auto out = pair_list_read(p);
  std::remove(p.c_str());
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].source, "/tmp/a.ply");
  EXPECT_EQ(out[0].target, "/abs/b.ply");
  EXPECT_TRUE(out[0].has_gt);
  EXPECT_DOUBLE_EQ(out[0].T(1, 3), -0.5);
  EXPECT_FALSE(out[1].has_gt);
}

// A dataset opened by a relative path gives paths relative to the working directory; the list
// `cotreg convert` writes elsewhere must still find those files (it wrote them as given, and
// the reader took them relative to the list's folder: every pair "cannot open").
TEST(Pairs, ARebasedListFindsTheSameFilesFromItsOwnFolder) {
  namespace fs = std::filesystem;
  const fs::path cwd = fs::current_path();
  const fs::path data = fs::path(test::data_dir()).lexically_normal();
  const test::TempDir dir("rebased_lists");
  fs::create_directories(dir.file("sub"));
  const std::string list = dir.file("sub/pairs.txt");
  // From the data's parent folder, the dataset by a relative path, as on a command line.
  fs::current_path(data.parent_path());
  const std::vector<PairEntry> pairs = pairs_convert_dataset(data.filename().string() + "/3dmatch");
  pair_list_write(list, pair_list_rebase(pairs, list));
  fs::current_path(cwd);
  ASSERT_FALSE(fs::path(pairs[0].source).is_absolute()) << pairs[0].source;
  const std::vector<PairEntry> back = pair_list_read(list);  // read from another working directory
  ASSERT_EQ(back.size(), pairs.size());
  for (size_t k = 0; k < pairs.size(); ++k) {
    EXPECT_TRUE(fs::equivalent(back[k].source, data.parent_path() / pairs[k].source)) << back[k].source;
    EXPECT_TRUE(fs::equivalent(back[k].target, data.parent_path() / pairs[k].target)) << back[k].target;
    EXPECT_TRUE(back[k].T.isApprox(pairs[k].T, 1e-12));
  }
  std::vector<PairEntry> abs(1);
  abs[0].source = "/abs/a.ply";
  abs[0].target = "/abs/b.ply";
  EXPECT_EQ(pair_list_rebase(abs, list)[0].source, "/abs/a.ply");  // absolute paths stay
}

// A list is whitespace-separated: a path with a space (or tab) could not be read back, so the
// writer refuses it and writes nothing.
TEST(Pairs, WriterRefusesPathsWithWhitespace) {
  const test::TempDir dir("pairs_space");
  PairEntry e;
  e.source = "/data/my scan.ply";
  e.target = "/data/b.ply";
  EXPECT_THROW(pair_list_write(dir.file("l.txt"), {e}), Error);
  e.source = "/data/a.ply";
  e.target = "/data/b\t.ply";
  EXPECT_THROW(pair_list_write(dir.file("l.txt"), {e}), Error);
  EXPECT_FALSE(std::filesystem::exists(dir.file("l.txt")));
}

// A 3DMatch line is "scene target_id source_id ...": each fragment is named by its own id.
TEST(Pairs, ThreeDMatchLinesNameEachFragmentByItsOwnId) {
  const auto p = pairs_parse_3dmatch(
      "kitchen 3 7 3DLoMatch 0.2 0.2 NA 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n", "p.txt");
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].target, "cloud_bin_3");
  EXPECT_EQ(p[0].source, "cloud_bin_7");
  EXPECT_EQ(p[0].target_id, 3);
  EXPECT_EQ(p[0].source_id, 7);
}

// '#' starts a comment line, with or without a space after it, in every format.
TEST(Pairs, AHashStartsACommentWithOrWithoutASpace) {
  const std::string id = " 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n";
  EXPECT_EQ(pair_list_parse("#source target\n# note\na b" + id, "l.txt", "").size(), 1u);
  EXPECT_EQ(pairs_parse_generic("#source target T\na b" + id, "p.txt").size(), 1u);
  EXPECT_EQ(pairs_parse_3dmatch("#scene i j\ns 0 6 3DMatch 0 0 NA" + id, "p.txt").size(), 1u);
}

TEST(Pairs, MalformedLinesRaiseErrors) {
  EXPECT_THROW(pair_list_parse("a b 1 2 3\n", "l.txt", ""), Error);
  EXPECT_THROW(pairs_parse_generic("a b 1 2\n", "p.txt"), Error);
  EXPECT_THROW(pairs_parse_3dmatch("scene 0 x 3DMatch 0 0 NA 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n", "p.txt"), Error);
  EXPECT_THROW(pairs_resolve_cloud("/nonexistent", "x"), Error);
  // A non-rigid ground truth, in every pair format, names the file and line.
  const std::string scaled = " 2 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n";
  for (const auto& parse : {+[](const std::string& t) { return pair_list_parse(t, "l.txt", ""); },
                            +[](const std::string& t) { return pairs_parse_generic(t, "l.txt"); }}) {
    const std::string msg = test::error_message([&] { parse("# header\na b" + scaled); });
    EXPECT_NE(msg.find("l.txt:2: the transform is not rigid"), std::string::npos) << msg;
  }
  EXPECT_THROW(pairs_parse_3dmatch("scene 0 6 3DMatch 0 0 NA" + scaled, "p.txt"), Error);
  EXPECT_EQ(pairs_parse_3dmatch("scene 0 6 3DMatch 0 0 NA 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n", "p.txt").size(), 1u);
}

}  // namespace
}  // namespace cotreg
