#include "pipeline/eval/eval_table.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string>

#include "../test_util.h"
#include "common/check.h"
#include "eval_test_data.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/file_util.h"
#include "pipeline/io/transform_text.h"
#include "pipeline/metrics/metrics.h"
#include "tests/error_message.h"
#include "tests/file_size_limit.h"
#include "tests/pipeline/model/tiny_config.h"
#include "tests/temp_dir.h"

namespace cotreg {
namespace {

using test::copy_file;
using test::fragments_dir;
using test::kScene;
using test::make_dirs;
using test::make_folder_with_gt;

// An untrained model on a 15 cm grid (a few hundred superpoints per fragment): inference is
// deterministic whatever the weights, which is all these tests need.
const CotregModel& small_model() {
  static const CotregModel model = [] {
    CotregConfig c = test::tiny_cotreg_config();
    c.backbone.pyramid.neighbor_limits = {20, 20, 20};
    c.coarse_ot.n_outer = 4;
    c.fine_ot.n_outer = 2;
    c.fine_ot.n_inner = 30;
    c.seed = 7;
    return cotreg_model_make(c);
  }();
  return model;
}

const Eigen::Vector3d kNoOrigin = Eigen::Vector3d::Zero();  // a target cloud in its file's frame

EvalTableOptions small_options() {
  EvalTableOptions o;
  o.samples = {400, 100};
  o.ransac.max_iterations = 2000;
  o.fpfh_options.voxel = 0.1;
  return o;
}

// The same two clouds in a folder with no ground-truth file at all: a 2-column pair list.
std::string make_list_without_gt(const std::string& root) {
  make_dirs(root);
  for (const char* id : {"0", "6"})
    copy_file(fragments_dir() + "/cloud_bin_" + id + ".ds025.ply",
              root + "/cloud_bin_" + id + ".ply");
  io_write_file_atomic(root + "/list.txt", "cloud_bin_6.ply cloud_bin_0.ply\n");
  return root + "/list.txt";
}

TEST(EvalTable, InferenceIsBitIdenticalWithAndWithoutGroundTruthFiles) {
  const test::TempDir base("eval_gt");
  const Dataset with = dataset_open(make_folder_with_gt(base.file("with")));
  const Dataset without = dataset_open(make_list_without_gt(base.file("without")));
  ASSERT_EQ(with.pairs.size(), 1u);
  ASSERT_TRUE(with.pairs[0].has_gt);
  ASSERT_FALSE(without.pairs[0].has_gt);
  ASSERT_EQ(with.info.count({kScene, 0, 6}), 1u);
  const EvalTableOptions o = small_options();
  const auto a = eval_table_run(with, &small_model(), o, {}, {});
  const auto b = eval_table_run(without, &small_model(), o, {}, {});
  ASSERT_EQ(a.size(), 1u);
  ASSERT_EQ(b.size(), 1u);
  ASSERT_TRUE(a[0].error.empty()) << a[0].error;
  ASSERT_TRUE(b[0].error.empty()) << b[0].error;
  EXPECT_TRUE(a[0].has_gt && a[0].has_info && a[0].official);
  EXPECT_FALSE(b[0].has_gt || b[0].has_info);
  ASSERT_EQ(a[0].methods.size(), 3u);  // cot, mnn, fpfh
  ASSERT_EQ(b[0].methods.size(), 3u);
  for (size_t m = 0; m < 3; ++m) {
    const EvalMethodRecord& x = a[0].methods[m];
    const EvalMethodRecord& y = b[0].methods[m];
    EXPECT_EQ(x.method, y.method);
    EXPECT_GT(x.n_corr, 0) << x.method;
    EXPECT_EQ(x.n_corr, y.n_corr) << x.method;
    EXPECT_EQ(x.n_coarse, y.n_coarse) << x.method;
    EXPECT_EQ(x.digest, y.digest)
        << x.method;  // same correspondences, order and weights, bit for bit
    ASSERT_EQ(x.cells.size(), y.cells.size());
    for (size_t c = 0; c < x.cells.size(); ++c) {
      EXPECT_EQ(x.cells[c].n, y.cells[c].n);
      for (size_t e = 0; e < x.cells[c].estimates.size(); ++e) {
        EXPECT_EQ(x.cells[c].estimates[e].status, y.cells[c].estimates[e].status);
        EXPECT_TRUE(x.cells[c].estimates[e].T == y.cells[c].estimates[e].T)
            << x.method << " cell " << c << " estimate " << e;
      }
    }
  }
  // Only the run with ground truth is scored.
  EXPECT_GT(a[0].methods[0].cells[0].estimates[0].rmse_m, 0.0);
  EXPECT_EQ(b[0].methods[0].cells[0].estimates[0].rmse_m, 0.0);
}

TEST(EvalTable, CellsTakeTheMostConfidentCorrespondences) {
  const test::TempDir dir("eval_topn");
  const Dataset ds = dataset_open(make_folder_with_gt(dir.path));
  const PairEntry& e = ds.pairs[0];
  EvalTableOptions o = small_options();
  o.estimators = {Estimator::kSvd};
  const EvalPairInference inf =
      eval_table_infer(&small_model(), cloud_read(e.source), cloud_read(e.target), o);
  ASSERT_EQ(inf.methods.size(), 3u);
  for (const EvalMethodInference& m : inf.methods) {
    ASSERT_EQ(m.weight.size(), static_cast<size_t>(m.src.rows()));
    for (size_t k = 1; k < m.weight.size(); ++k)
      ASSERT_LE(m.weight[k], m.weight[k - 1]) << m.record.method;
    ASSERT_EQ(m.record.cells.size(), 2u);
    for (const EvalCell& c : m.record.cells) EXPECT_EQ(c.n, std::min(c.samples, m.record.n_corr));
    if (m.record.method == kEvalMethodFpfh) {
      for (float w : m.weight) EXPECT_EQ(w, 1.0f);
      EXPECT_EQ(m.coarse_src.rows(), 0);
      // FPFH has no confidence: best first is the smallest feature distance (ties: match order).
      const PreparedCloud ps = register_prepare(cloud_read(e.source), o.fpfh_options);
      const PreparedCloud pt = register_prepare(cloud_read(e.target), o.fpfh_options);
      const Correspondences mc = features_match(ps.features, pt.features, o.fpfh_options.match).corr;
      std::vector<size_t> order(mc.size());
      for (size_t k = 0; k < order.size(); ++k) order[k] = k;
      std::stable_sort(order.begin(), order.end(),
                       [&](size_t a, size_t b) { return mc.feature_dist[a] < mc.feature_dist[b]; });
      ASSERT_EQ(static_cast<size_t>(m.src.rows()), order.size());
      for (size_t k = 0; k < order.size(); ++k)
        ASSERT_EQ(m.src.row(k), ps.down.points.row(mc.src[order[k]])) << "row " << k;
    } else {
      EXPECT_EQ(m.coarse_src.rows(), m.record.n_coarse) << m.record.method;
      EXPECT_EQ(m.coarse_tgt.rows(), m.record.n_coarse) << m.record.method;
      EXPECT_NEAR(m.coarse_radius, 0.15 * 4, 1e-12);  // the 3-stage test model's superpoint voxel
      EXPECT_GT(m.weight.front(), 0.0f);
      EXPECT_LE(m.weight.front(), 1.0f);
    }
  }
  // The weighted SVD of the top 100 is the Kabsch fit of exactly those rows.
  const EvalMethodInference& cot = inf.methods[0];
  const int n = cot.record.cells[1].n;
  Eigen::VectorXd w(n);
  for (int k = 0; k < n; ++k) w[k] = cot.weight[k];
  const KabschResult ref = kabsch_solve(cot.src.topRows(n), cot.tgt.topRows(n), w);
  EXPECT_TRUE(ref.T.isApprox(cot.record.cells[1].estimates[0].T, 1e-12));
}

// A source inside one voxel of the model's grid (100 copies of one point): the learned rows get
// status too_few_points in every cell, no correspondences and no forward pass (as
// register_learned; the network on one point against one point aborted the process before), the
// FPFH row is still computed; with the target inside one voxel as well.
TEST(EvalTable, ACloudInsideOneVoxelGivesTheLearnedRowsNoPose) {
  const test::TempDir dir("eval_lump");
  const Dataset ds = dataset_open(make_folder_with_gt(dir.path));
  const PointCloud target = cloud_read(ds.pairs[0].target);
  PointCloud lump;
  lump.points = PointsF(100, 3);
  for (Eigen::Index r = 0; r < 100; ++r) lump.points.row(r) = target.points.row(0);
  for (const bool both : {false, true}) {
    const EvalPairInference inf = eval_table_infer(&small_model(), lump, both ? lump : target, small_options());
    ASSERT_EQ(inf.methods.size(), 3u);
    EXPECT_EQ(inf.forward_s, 0.0);
    for (const EvalMethodInference& m : inf.methods) {
      const bool learned = m.record.method != kEvalMethodFpfh;
      EXPECT_EQ(m.record.status, learned ? "too_few_points" : "ok") << m.record.method;
      if (learned) {
        EXPECT_EQ(m.record.n_corr, 0);
      }
      ASSERT_EQ(m.record.cells.size(), 2u);
      for (const EvalCell& c : m.record.cells)
        for (const EvalEstimate& est : c.estimates) {
          EXPECT_FALSE(est.ok) << m.record.method;
          if (learned) {
            EXPECT_EQ(est.status, "too_few_points");
          }
        }
    }
    EXPECT_EQ(inf.methods[0].record.method, eval_method_id(Matcher::kCoupledOt));
    EXPECT_EQ(inf.methods[1].record.method, eval_method_id(Matcher::kMutualNn));
  }
}

TEST(EvalTable, InferenceIsIdenticalForOneAndTwoThreads) {
  const test::TempDir dir("eval_threads");
  const Dataset ds = dataset_open(make_folder_with_gt(dir.path));
  const PairEntry& e = ds.pairs[0];
  const PointCloud src = cloud_read(e.source), tgt = cloud_read(e.target);
  auto run_with = [&](int threads) {
#ifdef COTREG_HAVE_OPENMP
    const int saved = omp_get_max_threads();
    omp_set_num_threads(threads);
#endif
    EvalPairInference inf = eval_table_infer(&small_model(), src, tgt, small_options());
#ifdef COTREG_HAVE_OPENMP
    omp_set_num_threads(saved);
#endif
    return inf;
  };
  const EvalPairInference one = run_with(1), two = run_with(2);
  ASSERT_EQ(one.methods.size(), two.methods.size());
  for (size_t m = 0; m < one.methods.size(); ++m) {
    EXPECT_EQ(one.methods[m].record.digest, two.methods[m].record.digest)
        << one.methods[m].record.method;
    for (size_t c = 0; c < one.methods[m].record.cells.size(); ++c)
      for (size_t k = 0; k < one.methods[m].record.cells[c].estimates.size(); ++k)
        EXPECT_TRUE(one.methods[m].record.cells[c].estimates[k].T ==
                    two.methods[m].record.cells[c].estimates[k].T);
  }
}

// The small options with only the COT row (no FPFH): one forward per pair, for the resume tests.
EvalTableOptions cot_only_options() {
  EvalTableOptions o = small_options();
  o.matchers = {Matcher::kCoupledOt};
  o.fpfh = false;
  return o;
}

TEST(EvalTable, ResumesWithoutRedoingFinishedPairs) {
  const test::TempDir dir("eval_resume");
  const std::string root = make_folder_with_gt(dir.path);
  // Two pairs: (0, 6) and the same pair again under another index.
  const std::string pairs = io_read_file(root + "/pairs.txt");
  const std::string last(io_split_lines(pairs).back());
  io_write_file_atomic(root + "/pairs.txt", pairs + last + "\n");
  const Dataset ds = dataset_open(root);
  ASSERT_EQ(ds.pairs.size(), 2u);
  const EvalTableOptions o = cot_only_options();
  const nlohmann::json config = {{"test", 1}};
  EvalRunOptions run;
  run.jsonl = root + "/pairs.jsonl";
  int computed = 0;
  run.progress = [&](int done, int total, const std::string&) { computed += done < total; };
  const auto first = eval_table_run(ds, &small_model(), o, config, run);
  EXPECT_EQ(computed, 2);
  // Interrupted during the second pair: header, first record, a torn line.
  const std::string text = io_read_file(run.jsonl);
  const auto lines = io_split_lines(text);
  ASSERT_EQ(lines.size(), 3u);
  io_write_file_atomic(run.jsonl, std::string(lines[0]) + "\n" + std::string(lines[1]) + "\n" +
                                      std::string(lines[2].substr(0, 40)));
  computed = 0;
  const auto second = eval_table_run(ds, &small_model(), o, config, run);
  EXPECT_EQ(computed, 1);
  ASSERT_EQ(second.size(), 2u);
  for (size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(second[k].index, static_cast<int>(k));
    EXPECT_EQ(second[k].methods[0].digest, first[k].methods[0].digest);
    EXPECT_TRUE(second[k].methods[0].cells[0].estimates[0].T ==
                first[k].methods[0].cells[0].estimates[0].T);
  }
  EXPECT_EQ(io_split_lines(io_read_file(run.jsonl)).size(), 3u);
  // A finished run recomputes nothing; another configuration is refused.
  computed = 0;
  eval_table_run(ds, &small_model(), o, config, run);
  EXPECT_EQ(computed, 0);
  EXPECT_THROW(eval_table_run(ds, &small_model(), o, nlohmann::json{{"test", 2}}, run), Error);
  run.fresh = true;
  computed = 0;
  eval_table_run(ds, &small_model(), o, nlohmann::json{{"test", 2}}, run);
  EXPECT_EQ(computed, 2);
}

// A record that cannot be appended (the disk fills: here the file-size limit) stops the run with
// the file and the cause; the next run drops the torn line and computes that pair again. A run
// while another holds the folder is refused.
TEST(EvalTable, ARecordThatCannotBeWrittenStopsTheRunAndIsRedoneOnResume) {
  const test::TempDir dir("eval_full");
  const std::string root = make_folder_with_gt(dir.path);
  const Dataset ds = dataset_open(root);
  const EvalTableOptions o = cot_only_options();
  const nlohmann::json config = {{"test", 1}};
  EvalRunOptions run;
  run.jsonl = root + "/pairs.jsonl";
  const std::size_t header = nlohmann::json({{"config", config}}).dump().size() + 1;
  std::string error;
  {
    const test::FileSizeLimit limit(header + 40);
    ASSERT_TRUE(limit.ok);
    error = test::error_message([&] { eval_table_run(ds, &small_model(), o, config, run); });
  }
  EXPECT_EQ(error, run.jsonl + ": cannot append a record (" + std::strerror(EFBIG) + ")");
  EXPECT_EQ(io_read_file(run.jsonl).size(), header + 40);  // the header and a torn record
  int computed = 0;
  run.progress = [&](int done, int total, const std::string&) { computed += done < total; };
  const auto records = eval_table_run(ds, &small_model(), o, config, run);
  EXPECT_EQ(computed, 1);
  ASSERT_EQ(records.size(), 1u);
  EXPECT_EQ(io_split_lines(io_read_file(run.jsonl)).size(), 2u);
  // The folder is held while the run works (probed from its progress callback), and another run
  // on the same records is refused before it reads them.
  std::string probe;
  run.fresh = true;
  run.progress = [&](int, int, const std::string&) {
    if (probe.empty()) probe = test::error_message([&] { io_lock_folder(root, "a probe"); });
  };
  eval_table_run(ds, &small_model(), o, config, run);
  EXPECT_EQ(probe.rfind(root + ": in use by another cotreg process", 0), 0u) << probe;
  const FolderLock other = io_lock_folder(root, "another eval");
  const std::string busy = test::error_message([&] { eval_table_run(ds, &small_model(), o, config, run); });
  EXPECT_EQ(busy.rfind(root + ": in use by another cotreg process", 0), 0u) << busy;
}

// A pair whose cloud cannot be read is recorded with its error and the others go on; the error
// record is kept by a resume (not recomputed); a pair with ground truth but no gt.info is scored
// by the RMSE rule; a broken line inside pairs.jsonl (not the torn last one) is refused by name.
TEST(EvalTable, AFailingPairIsRecordedTheOthersGoOnAndAResumeTriesItAgain) {
  const test::TempDir dir("eval_error");
  const std::string list = make_list_without_gt(dir.path);
  const std::string T = " 9.5587095700e-01 -1.5354692800e-01 2.5032178900e-01 4.3146530400e-01 1.7460698200e-01"
                        " 9.8251640700e-01 -6.4087785400e-02 9.4134617600e-03 -2.3611899400e-01 1.0497365400e-01"
                        " 9.6600421200e-01 2.9711347500e-01 0 0 0 1";  // pairs.txt's 6 -> 0
  io_write_file_atomic(list, "missing.ply cloud_bin_0.ply" + T + "\ncloud_bin_6.ply cloud_bin_0.ply" + T + "\n");
  const Dataset ds = dataset_open(list);
  EvalTableOptions o = small_options();
  o.matchers = {};
  o.fpfh_options.voxel = 0.05;
  EvalRunOptions run;
  run.jsonl = dir.file("pairs.jsonl");
  int computed = 0;
  run.progress = [&](int done, int total, const std::string&) { computed += done < total; };
  const auto first = eval_table_run(ds, nullptr, o, {{"test", 3}}, run);
  ASSERT_EQ(first.size(), 2u);
  EXPECT_NE(first[0].error.find("missing.ply"), std::string::npos) << first[0].error;
  EXPECT_TRUE(first[0].methods.empty());
  ASSERT_TRUE(first[1].error.empty()) << first[1].error;
  ASSERT_EQ(first[1].methods.size(), 1u);  // fpfh
  const EvalEstimate& est = first[1].methods[0].cells[0].estimates[0];
  EXPECT_FALSE(first[1].has_info);
  EXPECT_EQ(est.success, est.rmse_m < o.rmse_threshold);
  EXPECT_TRUE(est.success) << "FPFH + RANSAC registers 6 -> 0 (RMSE " << est.rmse_m << " m)";

  computed = 0;
  const auto again = eval_table_run(ds, nullptr, o, {{"test", 3}}, run);
  EXPECT_EQ(computed, 1);  // the failed pair is tried again, the finished one resumed
  ASSERT_EQ(again.size(), 2u);
  EXPECT_EQ(again[0].error, first[0].error);
  EXPECT_EQ(eval_record_to_json(again[1]), eval_record_to_json(first[1]));
  // Its input restored, the resume computes it (the last record of an index is the one read).
  copy_file(dir.file("cloud_bin_6.ply"), dir.file("missing.ply"));
  computed = 0;
  const auto fixed = eval_table_run(ds, nullptr, o, {{"test", 3}}, run);
  EXPECT_EQ(computed, 1);
  ASSERT_TRUE(fixed[0].error.empty()) << fixed[0].error;
  EXPECT_TRUE(fixed[0].methods[0].cells[0].estimates[0].success);
  computed = 0;
  EXPECT_TRUE(eval_table_run(ds, nullptr, o, {{"test", 3}}, run)[0].error.empty());
  EXPECT_EQ(computed, 0);

  const std::string text = io_read_file(run.jsonl);
  const auto lines = io_split_lines(text);
  ASSERT_EQ(lines.size(), 5u);  // config, error, pair 1, error again, pair 0
  io_write_file_atomic(run.jsonl, std::string(lines[0]) + "\n{broken\n" + std::string(lines[2]) + "\n");
  const std::string msg = test::error_message([&] {
    eval_table_run(ds, nullptr, o, {{"test", 3}}, run);
  });
  EXPECT_NE(msg.find("pairs.jsonl:2: not JSON"), std::string::npos) << msg;
}

TEST(EvalTable, RecordsRoundTripThroughJson) {
  EvalPairRecord r;
  r.index = 3;
  r.source = "a.ply";
  r.target = "b.ply";
  r.scene = "s";
  r.group = "3DLoMatch";
  r.source_id = 9;
  r.target_id = 2;
  r.has_gt = r.has_info = r.official = true;
  r.n_src_points = 10;
  r.n_tgt_points = 12;
  r.forward_s = 0.25;
  EvalMethodRecord m;
  m.method = "cotreg-cot";
  m.n_corr = 7;
  m.digest = "00ff";
  EvalCell c;
  c.samples = 250;
  c.n = 7;
  c.inlier_ratio = 1.0 / 3.0;
  EvalEstimate e;
  e.estimator = Estimator::kSvd;
  e.ok = true;
  e.status = "ok";
  e.T(0, 3) = 0.1 + 1e-17;
  e.T(1, 2) = 1.0 / 7.0;
  e.error2 = 0.0123456789012345;
  e.success = true;
  c.estimates.push_back(e);
  m.cells.push_back(c);
  r.methods.push_back(m);
  const EvalPairRecord back =
      eval_record_from_json(nlohmann::json::parse(eval_record_to_json(r).dump()));
  EXPECT_EQ(back.group, "3DLoMatch");
  EXPECT_EQ(back.source_id, 9);
  ASSERT_EQ(back.methods.size(), 1u);
  const EvalEstimate& be = back.methods[0].cells[0].estimates[0];
  EXPECT_EQ(be.estimator, Estimator::kSvd);
  EXPECT_TRUE(be.T == e.T);
  EXPECT_EQ(be.error2, e.error2);
  EXPECT_EQ(back.methods[0].cells[0].inlier_ratio, c.inlier_ratio);
  EXPECT_THROW(eval_record_from_json(nlohmann::json{{"index", 1}}), Error);
}

// The official 3DMatch recall counts a pair only with a gt.info record and non-consecutive
// fragments (source id - target id > 1); every other pair still gets its record.
TEST(EvalTable, OnlyNonConsecutivePairsWithAnInfoRecordAreOfficial) {
  const EvalPairInference inf;  // no methods: the flags do not depend on them
  const LocalCloud source;
  const Eigen::Matrix<double, 6, 6> info = Eigen::Matrix<double, 6, 6>::Identity();
  PairEntry e;
  e.has_gt = true;
  e.target_id = 6;
  e.source_id = 8;
  EXPECT_TRUE(eval_table_score(e, 0, &info, source, kNoOrigin, inf, small_options()).official);
  e.source_id = 7;  // consecutive
  const EvalPairRecord consecutive =
      eval_table_score(e, 0, &info, source, kNoOrigin, inf, small_options());
  EXPECT_TRUE(consecutive.has_info);
  EXPECT_FALSE(consecutive.official);
  e.source_id = 8;
  EXPECT_FALSE(eval_table_score(e, 0, nullptr, source, kNoOrigin, inf, small_options())
                   .official);  // no info record
  e.has_gt = false;
  EXPECT_FALSE(eval_table_score(e, 0, &info, source, kNoOrigin, inf, small_options()).official);
}

// 100 coarse matches, best first: 40 correct ones (the target superpoint is the source one moved
// by T, 5 cm off) spread over the first 80, the others 1 m off. Precision = 40 / 100 over all of
// them and (the correct ones among the first 64) / 64 over the top.
TEST(EvalTable, CoarsePrecisionCountsSuperpointsWithinTheRadiusUnderTheGroundTruth) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(0, 0, 1)).toRotationMatrix();
  T.topRightCorner<3, 1>() = Eigen::Vector3d(0.5, -0.2, 0.1);
  EvalPairInference inf;
  EvalMethodInference m;
  m.record.method = "cotreg-cot";
  m.coarse_radius = 0.4;
  m.coarse_src.resize(100, 3);
  m.coarse_tgt.resize(100, 3);
  int correct_top = 0;
  for (int k = 0; k < 100; ++k) {
    const Eigen::Vector3d p(0.1 * k, 0.05 * (k % 7), 1.0 - 0.02 * k);
    const bool correct = k < 80 && k % 2 == 0;
    correct_top += correct && k < kCoarseTop;
    const Eigen::Vector3d q = T.topLeftCorner<3, 3>() * p + T.topRightCorner<3, 1>() +
                              Eigen::Vector3d(correct ? 0.05 : 1.0, 0, 0);
    m.coarse_src.row(k) = p.transpose().cast<float>();
    m.coarse_tgt.row(k) = q.transpose().cast<float>();
  }
  inf.methods.push_back(m);
  EvalMethodInference fpfh;
  fpfh.record.method = kEvalMethodFpfh;
  inf.methods.push_back(fpfh);
  PairEntry e;
  e.has_gt = true;
  e.T = T;
  LocalCloud source;
  source.cloud.points = m.coarse_src;
  const EvalPairRecord r = eval_table_score(e, 0, nullptr, source, kNoOrigin, inf, small_options());
  EXPECT_NEAR(r.methods[0].coarse_precision, 0.40, 1e-12);
  EXPECT_NEAR(r.methods[0].coarse_precision_top, correct_top / double(kCoarseTop), 1e-12);
  EXPECT_EQ(r.methods[1].coarse_precision, -1);  // FPFH has no coarse level
  // Without ground truth nothing is computed.
  e.has_gt = false;
  EXPECT_EQ(eval_table_score(e, 0, nullptr, source, kNoOrigin, inf, small_options())
                .methods[0]
                .coarse_precision,
            -1);
  // It survives the record's JSON, and a record written before the field existed reads as -1.
  e.has_gt = true;
  nlohmann::json j =
      eval_record_to_json(eval_table_score(e, 0, nullptr, source, kNoOrigin, inf, small_options()));
  EXPECT_NEAR(eval_record_from_json(j).methods[0].coarse_precision_top, correct_top / double(kCoarseTop), 1e-15);
  j["methods"][0].erase("coarse_precision");
  j["methods"][0].erase("coarse_precision_top");
  EXPECT_EQ(eval_record_from_json(j).methods[0].coarse_precision, -1);
}

// eval_table_score on hand-made cells: each cell's IR is over its own top n (4 exact matches
// first, then 6 one metre off: IR 1 over the top 4, 0.4 over all 10), and a pose 15 cm off
// along y succeeds under the RMSE rule (0.15 < 0.2 m) but not under the official one when the
// pair has an information matrix weighting y by 4 (e^2 = 4 x 0.15^2 = 0.09 >= 0.04).
TEST(EvalTable, CellsScoreTheirTopNAndAnInfoRecordMeansTheOfficialRule) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 0, 1).normalized()).toRotationMatrix();
  T.topRightCorner<3, 1>() = Eigen::Vector3d(0.2, 0.4, -0.3);
  EvalMethodInference m;
  m.record.method = "cotreg-cot";
  m.src = test::random_points(10, 4);
  m.tgt = transform_points(T, m.src);
  for (int k = 4; k < 10; ++k) m.tgt(k, 2) += 1.0f;
  Eigen::Matrix4d shift = Eigen::Matrix4d::Identity();
  shift(1, 3) = 0.15;
  for (const int n : {4, 10}) {
    EvalCell c;
    c.samples = c.n = n;
    EvalEstimate est;
    est.ok = true;
    est.T = T * shift;
    c.estimates.push_back(est);
    m.record.cells.push_back(c);
  }
  EvalPairInference inf;
  inf.methods.push_back(m);
  PairEntry e;
  e.has_gt = true;
  e.T = T;
  e.target_id = 0;
  e.source_id = 5;
  LocalCloud source;
  source.cloud.points = m.src;
  const EvalPairRecord plain =
      eval_table_score(e, 0, nullptr, source, kNoOrigin, inf, small_options());
  ASSERT_EQ(plain.methods[0].cells.size(), 2u);
  EXPECT_NEAR(plain.methods[0].cells[0].inlier_ratio, 1.0, 1e-12);
  EXPECT_NEAR(plain.methods[0].cells[1].inlier_ratio, 0.4, 1e-12);
  const EvalEstimate& by_rmse = plain.methods[0].cells[0].estimates[0];
  EXPECT_NEAR(by_rmse.rmse_m, 0.15, 1e-6);
  EXPECT_TRUE(by_rmse.success);
  Eigen::Matrix<double, 6, 6> info = Eigen::Matrix<double, 6, 6>::Identity();
  info(1, 1) = 4;
  const EvalPairRecord official =
      eval_table_score(e, 0, &info, source, kNoOrigin, inf, small_options());
  const EvalEstimate& by_info = official.methods[0].cells[0].estimates[0];
  EXPECT_NEAR(by_info.error2, 0.09, 1e-9);
  EXPECT_FALSE(by_info.success);
}

// A pair held about origins (far clouds, cloud_read_local) scores as the same pair in its local
// frames: the ground truth and gt.info of the files' frame are converted in, every figure (IR,
// RMSE, e^2, success) is that of the local pair, and the recorded poses (the cells' and the
// rotation search's) are the files'.
TEST(EvalTable, ScoringAboutOriginsEqualsScoringTheLocalPairAndRecordsTheFilesPoses) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();  // between the local clouds
  T.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(0.4, Eigen::Vector3d(0, 1, 1).normalized()).toRotationMatrix();
  T.topRightCorner<3, 1>() = Eigen::Vector3d(0.3, -0.1, 0.2);
  const Eigen::Vector3d o_src(512345.5, 5401234.25, 321), o_tgt(512300.75, 5401200.5, 318);
  EvalMethodInference m;
  m.record.method = "cotreg-cot";
  m.src = test::random_points(50, 11);
  m.tgt = transform_points(T, m.src);
  for (int k = 30; k < 50; ++k) m.tgt(k, 0) += 0.5f;
  Eigen::Matrix4d shift = Eigen::Matrix4d::Identity();  // 0.3 deg and 5 cm off: in the files'
  shift.topLeftCorner<3, 3>() =                         // frame the turn is a 27 km lever
      Eigen::AngleAxisd(0.3 * M_PI / 180, Eigen::Vector3d(1, 0, 0)).toRotationMatrix();
  shift(0, 3) = 0.05;
  EvalCell c;
  c.samples = c.n = 50;
  EvalEstimate est;
  est.ok = true;
  est.T = T * shift;
  c.estimates.push_back(est);
  m.record.cells.push_back(c);
  m.record.hypothesis_T = {T, T * shift};
  EvalPairInference inf;
  inf.methods.push_back(m);
  LocalCloud local, far;
  local.cloud.points = far.cloud.points = m.src;
  far.origin = o_src;
  PairEntry e_local, e_far;
  e_local.has_gt = e_far.has_gt = true;
  e_local.target_id = e_far.target_id = 0;
  e_local.source_id = e_far.source_id = 5;
  e_local.T = T;
  e_far.T = transform_from_local(T, o_src, o_tgt);
  const Eigen::MatrixX3d p_local = m.src.cast<double>();
  const Eigen::MatrixX3d p_far = p_local.rowwise() + o_src.transpose();
  const Eigen::Matrix<double, 6, 6> info_local = test::threedmatch_info(p_local),
                                    info_far = test::threedmatch_info(p_far);
  for (const bool with_info : {false, true}) {
    SCOPED_TRACE(with_info ? "gt.info" : "RMSE rule");
    const EvalPairRecord a = eval_table_score(e_local, 0, with_info ? &info_local : nullptr, local,
                                              kNoOrigin, inf, small_options());
    const EvalPairRecord b = eval_table_score(e_far, 0, with_info ? &info_far : nullptr, far, o_tgt,
                                              inf, small_options());
    const EvalCell& ca = a.methods[0].cells[0];
    const EvalCell& cb = b.methods[0].cells[0];
    EXPECT_NEAR(ca.inlier_ratio, 0.6, 1e-12);
    EXPECT_NEAR(cb.inlier_ratio, 0.6, 1e-12);
    const EvalEstimate &ea = ca.estimates[0], &eb = cb.estimates[0];
    EXPECT_GT(ea.rmse_m, 0.05);
    EXPECT_LT(ea.rmse_m, 0.06);
    EXPECT_NEAR(eb.rmse_m, ea.rmse_m, 1e-9);
    EXPECT_NEAR(eb.rre_deg, ea.rre_deg, 1e-9);
    EXPECT_NEAR(eb.rte_m, ea.rte_m, 1e-9);
    EXPECT_EQ(eb.success, ea.success);
    if (with_info) {
      // e^2 is the mean squared point error to first order; the files' matrix taken with the
      // files' poses would give the second-order term of the lever instead (~1e3 m^2).
      EXPECT_NEAR(ea.error2, ea.rmse_m * ea.rmse_m, 0.01 * ea.error2);
      // The files' matrix holds entries ~ n |o|^2 = 1.5e15 whose conversion cancels ~11 digits.
      EXPECT_NEAR(eb.error2, ea.error2, 1e-3 * ea.error2);
    }
    EXPECT_TRUE(ea.T.isApprox(T * shift, 1e-15));
    EXPECT_TRUE(eb.T.isApprox(transform_from_local(T * shift, o_src, o_tgt), 1e-15));
    ASSERT_EQ(b.methods[0].hypothesis_T.size(), 2u);
    EXPECT_TRUE(b.methods[0].hypothesis_T[1].isApprox(transform_from_local(T * shift, o_src, o_tgt),
                                                      1e-15));
  }
}

// The real LiDAR pair moved to UTM-like coordinates and written in double: the table run reads
// it about its origins (it was an error record before: float32 would round the file's frame) and
// registers it as the unmoved pair, with the pose recorded in the files' frame.
TEST(EvalTable, AFarPairIsEvaluatedAboutItsOrigins) {
  const test::TempDir dir("eval_table_far");
  const std::string data = test::data_dir() + "/lidar_hdl32_smallgicp";
  const Eigen::Vector3d offset(512345.678, 5401234.567, 321.0);
  make_dirs(dir.file("near"));
  make_dirs(dir.file("far"));
  for (const char* name : {"source.ply", "target.ply"}) {
    copy_file(data + "/" + name, dir.file(std::string("near/") + name));
    test::write_moved_double_ply(data + "/" + name, dir.file(std::string("far/") + name), offset);
  }
  const Eigen::Matrix4d T = transform_text_read(data + "/T_target_source.txt");
  transform_text_write(dir.file("near/T_target_source.txt"), T);
  const Eigen::Matrix4d T_far = transform_from_local(T, offset, offset);
  transform_text_write(dir.file("far/T_target_source.txt"), T_far);
  EvalTableOptions o = small_options();
  o.samples = {1000};
  o.fpfh_options.voxel = 0.3;
  o.ransac.max_iterations = 20000;
  const auto near = eval_table_run(dataset_open(dir.file("near")), nullptr, o, {}, {});
  const auto far = eval_table_run(dataset_open(dir.file("far")), nullptr, o, {}, {});
  ASSERT_EQ(far.size(), 1u);
  ASSERT_TRUE(far[0].error.empty()) << far[0].error;
  ASSERT_TRUE(near[0].error.empty()) << near[0].error;
  for (const auto* r : {&near[0], &far[0]}) {
    ASSERT_EQ(r->methods.size(), 1u);  // FPFH
    const EvalEstimate& est = r->methods[0].cells[0].estimates[0];
    ASSERT_TRUE(est.ok) << est.status;
    EXPECT_TRUE(metrics_kitti_success(est.rre_deg, est.rte_m))
        << est.rre_deg << " deg, " << est.rte_m << " m";
    EXPECT_TRUE(est.success);  // RMSE < 0.2 m
  }
  // The recorded pose takes the source's points where the moved ground truth does.
  const Eigen::Matrix4d& T_est = far[0].methods[0].cells[0].estimates[0].T;
  const PointCloud src = cloud_read(data + "/source.ply");
  const Eigen::Vector3d c = src.points.cast<double>().colwise().mean().transpose() + offset;
  EXPECT_LT((T_est.topLeftCorner<3, 3>() * c + T_est.topRightCorner<3, 1>() -
             T_far.topLeftCorner<3, 3>() * c - T_far.topRightCorner<3, 1>())
                .norm(),
            0.5);
}

// Runs a block with another working directory, restored also when an assertion ends the test.
struct InDirectory {
  std::filesystem::path old = std::filesystem::current_path();
  explicit InDirectory(const std::string& dir) { std::filesystem::current_path(dir); }
  ~InDirectory() { std::filesystem::current_path(old); }
};

TEST(EvalTable, ShippedModelIsTheLastCotregBinByNameHereThenInTheSourceTree) {
  const test::TempDir here("shipped_here"), empty("shipped_empty");
  std::filesystem::create_directories(here.file("models"));
  for (const char* n : {"cotreg-cpu-small-v10.bin", "cotreg-cpu-small-v9.bin", "cotreg-a.bin", "other-z.bin", "cotreg-zz.txt"})
    io_write_file_atomic(here.file("models/") + n, "x");
  {
    const InDirectory cd(here.path);
    EXPECT_EQ(eval_find_shipped_model(), "models/cotreg-cpu-small-v9.bin");  // name order: v9 after v10
  }
  const InDirectory cd(empty.path);  // no ./models: the source tree's, the documented default
  EXPECT_EQ(eval_find_shipped_model(), std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-wide-v2ts.bin");
}

TEST(EvalTable, OptionsAreValidated) {
  EvalTableOptions o;
  o.samples = {};
  EXPECT_THROW(o.validate(), Error);
  o = {};
  o.samples = {100, 0};
  EXPECT_THROW(o.validate(), Error);
  o = {};
  o.matchers.clear();
  o.fpfh = false;
  EXPECT_THROW(o.validate(), Error);
  o = {};
  o.estimators.clear();
  EXPECT_THROW(o.validate(), Error);
  o = {};
  o.coarse_radius = -0.1;
  EXPECT_THROW(o.validate(), Error);
  o = {};
  o.max_coarse = -1;
  EXPECT_THROW(o.validate(), Error);
  o = {};
  o.rotation_selection_samples = -1;
  EXPECT_THROW(o.validate(), Error);
}

// With a rotation search, every learned record names its chosen hypothesis (a valid index of the
// group), the FPFH row has none, the record's JSON keeps it, and the resume identity carries the
// search, which is absent when it is off so older runs still resume.
TEST(EvalTable, RotationSearchRecordsTheChosenHypothesisAndEntersTheResumeIdentity) {
  const test::TempDir dir("eval_table_rotation");
  const std::string list = make_list_without_gt(dir.path);
  const Dataset ds = dataset_open(list);
  const LocalCloud src = cloud_read_local(ds.pairs[0].source),
                   tgt = cloud_read_local(ds.pairs[0].target);
  EvalTableOptions o = small_options();
  o.rotation_group = RotationGroup::kTetrahedral;
  const EvalPairInference inf = eval_table_infer(&small_model(), src.cloud, tgt.cloud, o);
  ASSERT_EQ(inf.methods.size(), 3u);
  const EvalPairRecord r = eval_table_score(ds.pairs[0], 0, nullptr, src, tgt.origin, inf, o);
  for (int k = 0; k < 2; ++k) {
    EXPECT_GE(r.methods[k].hypothesis, 0);
    EXPECT_LT(r.methods[k].hypothesis, 12);
    ASSERT_EQ(r.methods[k].hypothesis_inliers.size(), 12u);
    ASSERT_EQ(r.methods[k].hypothesis_T.size(), 12u);
    EXPECT_EQ(*std::max_element(r.methods[k].hypothesis_inliers.begin(), r.methods[k].hypothesis_inliers.end()),
              r.methods[k].hypothesis_inliers[r.methods[k].hypothesis]);  // the chosen one has the most
    const EvalPairRecord back = eval_record_from_json(eval_record_to_json(r));
    EXPECT_EQ(back.methods[k].hypothesis, r.methods[k].hypothesis);
    EXPECT_EQ(back.methods[k].hypothesis_inliers, r.methods[k].hypothesis_inliers);
    EXPECT_TRUE(back.methods[k].hypothesis_T.back() == r.methods[k].hypothesis_T.back());
  }
  EXPECT_EQ(r.methods[2].hypothesis, -1);
  EXPECT_EQ(eval_table_config("d", "", o).at("rotation_search").at("group"), "t12");
  EXPECT_FALSE(eval_table_config("d", "", small_options()).contains("rotation_search"));
}

}  // namespace
}  // namespace cotreg
