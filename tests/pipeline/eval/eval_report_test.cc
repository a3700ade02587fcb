#include "pipeline/eval/eval_report.h"

#include <gtest/gtest.h>

#include <string>

namespace cotreg {
namespace {

EvalTableOptions two_samples() {
  EvalTableOptions o;
  o.samples = {5000, 250};
  o.estimators = {Estimator::kRansac, Estimator::kSvd};
  return o;
}

// A scored record with one method; ir / ok / success / e2 per (samples, estimator) cell.
struct CellSpec {
  double ir;
  bool ok[2];
  bool success[2];
  double error2[2];
};
EvalPairRecord record(int index, const std::string& group, const std::string& scene, int tgt,
                      int src, bool info, const std::vector<CellSpec>& cells,
                      const std::string& method = "cotreg-cot") {
  EvalPairRecord r;
  r.index = index;
  r.source = "s" + std::to_string(index);
  r.target = "t" + std::to_string(index);
  r.group = group;
  r.scene = scene;
  r.target_id = tgt;
  r.source_id = src;
  r.has_gt = true;
  r.has_info = info;
  r.official = info && src - tgt > 1;
  EvalMethodRecord m;
  m.method = method;
  m.model_s = 1.0 + index;
  const int samples[2] = {5000, 250};
  for (size_t s = 0; s < cells.size(); ++s) {
    EvalCell c;
    c.samples = samples[s];
    c.n = samples[s];
    c.inlier_ratio = cells[s].ir;
    for (int k = 0; k < 2; ++k) {
      EvalEstimate e;
      e.estimator = k == 0 ? Estimator::kRansac : Estimator::kSvd;
      e.ok = cells[s].ok[k];
      e.success = cells[s].success[k];
      e.error2 = cells[s].error2[k];
      e.rre_deg = 2.0 * (index + 1);
      e.rte_m = 0.01 * (index + 1);
      e.pose_s = k == 0 ? 0.5 : 0.001;
      c.estimates.push_back(e);
    }
    m.cells.push_back(c);
  }
  r.methods.push_back(m);
  return r;
}

TEST(EvalReport, OfficialRecallCountsOnlyNonConsecutivePairsWithInfoAndFailedPosesFail) {
  const CellSpec good = {0.30, {true, true}, {true, false}, {0.01, 0.5}};
  // A failed estimate carries error2 = 0: it must not count as registered.
  const CellSpec failed = {0.02, {false, false}, {false, false}, {0.0, 0.0}};
  std::vector<EvalPairRecord> recs = {
      record(0, "3DMatch", "a", 0, 6, true, {good, good}),
      record(1, "3DMatch", "a", 0, 1, true, {good, good}),  // consecutive: not counted for RR
      record(2, "3DMatch", "b", 0, 5, true, {failed, failed}),
      record(3, "3DLoMatch", "a", 0, 9, true, {good, failed}),
  };
  const auto groups = eval_table_summarise(recs, two_samples());
  ASSERT_EQ(groups.size(), 2u);
  const EvalGroupSummary& g = groups[0];
  EXPECT_EQ(g.group, "3DMatch");
  EXPECT_EQ(g.rr_rule, "3dmatch-official");
  EXPECT_EQ(g.pairs, 3);
  EXPECT_EQ(g.official, 2);
  const EvalSamplesSummary& s5000 = g.methods[0].by_samples[0];
  // Scene a: 1 of 1 counted pair registered, scene b: 0 of 1 -> mean over scenes 0.5.
  EXPECT_EQ(s5000.estimates[0].counted, 2);
  EXPECT_EQ(s5000.estimates[0].succeeded, 1);
  EXPECT_NEAR(s5000.estimates[0].rr, 0.5, 1e-12);
  EXPECT_NEAR(s5000.estimates[1].rr, 0.0, 1e-12);  // SVD: e^2 = 0.5 everywhere
  // IR: scene a mean (0.3 + 0.3) / 2, scene b 0.02 -> (0.3 + 0.02) / 2; FMR (IR > 5 %): (1 + 0)
  // / 2.
  EXPECT_NEAR(s5000.inlier_ratio, 0.16, 1e-12);
  EXPECT_NEAR(s5000.fmr, 0.5, 1e-12);
  // RRE / RTE over the registered counted pair only (index 0).
  EXPECT_NEAR(s5000.estimates[0].rre_deg, 2.0, 1e-12);
  EXPECT_NEAR(s5000.estimates[0].rte_m, 0.01, 1e-12);
  EXPECT_NEAR(s5000.estimates[0].pose_s, 0.5, 1e-12);
  EXPECT_NEAR(g.methods[0].model_s, 2.0, 1e-12);  // (1 + 2 + 3) / 3
  EXPECT_NEAR(groups[1].methods[0].by_samples[1].estimates[0].rr, 0.0, 1e-12);
  EXPECT_NEAR(groups[1].methods[0].by_samples[0].estimates[0].rr, 1.0, 1e-12);
}

// A pair with ground truth that raised an error stays in its group's denominators as a failure
// of every method (IR 0, no pose); it used to leave them, which raised the recall. Its times and
// counts do not enter the means. An error record from before (no identity) is its own group.
TEST(EvalReport, APairThatRaisedAnErrorCountsAsAFailureInItsGroup) {
  const CellSpec good = {0.30, {true, true}, {true, true}, {0.01, 0.01}};
  std::vector<EvalPairRecord> recs = {record(0, "3DMatch", "a", 0, 6, true, {good, good}),
                                      record(1, "3DMatch", "a", 0, 7, true, {good, good})};
  EvalPairRecord errored = record(2, "3DMatch", "b", 0, 5, true, {});
  errored.methods.clear();
  errored.error = "t2: truncated";
  recs.push_back(errored);
  EvalPairRecord old_style;
  old_style.index = 3;
  old_style.error = "t3: truncated";
  recs.push_back(old_style);
  const auto groups = eval_table_summarise(recs, two_samples());
  ASSERT_EQ(groups.size(), 2u);
  const EvalGroupSummary& g = groups[0];
  EXPECT_EQ(g.group, "3DMatch");
  EXPECT_EQ(g.pairs, 3);
  EXPECT_EQ(g.errors, 1);
  EXPECT_EQ(g.with_gt, 3);
  EXPECT_EQ(g.official, 3);
  ASSERT_EQ(g.methods.size(), 1u);
  const EvalMethodSummary& m = g.methods[0];
  EXPECT_EQ(m.pairs, 3);
  EXPECT_NEAR(m.model_s, 1.5, 1e-12);  // (1 + 2) / 2: the errored pair has no time
  const EvalSamplesSummary& s = m.by_samples[0];
  EXPECT_NEAR(s.n_mean, 5000, 1e-12);
  // Scenes a (2 of 2) and b (0 of 1): RR (1 + 0) / 2, IR (0.3 + 0) / 2, FMR (1 + 0) / 2.
  EXPECT_EQ(s.estimates[0].counted, 3);
  EXPECT_EQ(s.estimates[0].succeeded, 2);
  EXPECT_NEAR(s.estimates[0].rr, 0.5, 1e-12);
  EXPECT_NEAR(s.inlier_ratio, 0.15, 1e-12);
  EXPECT_NEAR(s.fmr, 0.5, 1e-12);
  EXPECT_NEAR(s.estimates[0].pose_s, 0.5, 1e-12);
  EXPECT_EQ(groups[1].group, "errors");
  EXPECT_EQ(groups[1].pairs, 1);
  // The record keeps its identity through JSON (resume), the old form reads back as before.
  const EvalPairRecord back = eval_record_from_json(eval_record_to_json(errored));
  EXPECT_EQ(back.error, errored.error);
  EXPECT_EQ(back.group, "3DMatch");
  EXPECT_EQ(back.scene, "b");
  EXPECT_TRUE(back.official);
  const EvalPairRecord old_back = eval_record_from_json(
      nlohmann::json{{"index", 3}, {"source", "s"}, {"target", "t"}, {"error", "x"}});
  EXPECT_EQ(old_back.group, "");
  EXPECT_EQ(old_back.error, "x");
  EXPECT_NE(eval_table_markdown(groups, {}, two_samples())
                .find("1 failed with an error, counted as failures"),
            std::string::npos);
  // Without gt.info (the RMSE rule) the errored pair is counted too: 1 of 2.
  const CellSpec ok = {0.5, {true, true}, {true, true}, {0, 0}};
  EvalPairRecord plain_error = record(1, "all", "", -1, -1, false, {});
  plain_error.methods.clear();
  plain_error.error = "t1: truncated";
  const auto plain = eval_table_summarise(
      {record(0, "all", "", -1, -1, false, {ok, ok}), plain_error}, two_samples());
  ASSERT_EQ(plain.size(), 1u);
  EXPECT_EQ(plain[0].methods[0].by_samples[0].estimates[0].counted, 2);
  EXPECT_NEAR(plain[0].methods[0].by_samples[0].estimates[0].rr, 0.5, 1e-12);
}

TEST(EvalReport, WithoutInfoTheRecallIsTheRmseRule) {
  const CellSpec ok = {0.5, {true, true}, {true, true}, {0, 0}};
  const CellSpec bad = {0.07, {true, true}, {false, false}, {0, 0}};  // a pose, but not a success
  // Cells as named vectors, records pushed one by one: the braced list of record() calls with
  // inner {ok, ok} lists crashed under `make sanitize` (the GCC 12 fake-stack SEGV of the
  // coarse-precision test below, session 34 this time).
  const std::vector<std::vector<CellSpec>> cells = {{ok, ok}, {bad, ok}, {bad, bad}};
  std::vector<EvalPairRecord> recs;
  for (int i = 0; i < 3; ++i) recs.push_back(record(i, "all", "", -1, -1, false, cells[i]));
  EvalPairRecord no_gt = record(3, "all", "", -1, -1, false, {ok, ok});
  no_gt.has_gt = false;
  recs.push_back(no_gt);
  const auto groups = eval_table_summarise(recs, two_samples());
  ASSERT_EQ(groups.size(), 1u);
  EXPECT_EQ(groups[0].rr_rule.rfind("rmse<0.2", 0), 0u) << groups[0].rr_rule;
  EXPECT_EQ(groups[0].with_gt, 3);
  const EvalMethodSummary& m = groups[0].methods[0];
  EXPECT_EQ(m.pairs, 3);
  EXPECT_NEAR(m.by_samples[0].estimates[0].rr, 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(m.by_samples[1].estimates[0].rr, 2.0 / 3.0, 1e-12);
  EXPECT_EQ(m.by_samples[1].estimates[0].counted, 3);
  // RRE / RTE over the successes only (pair 0's 2 deg / 1 cm; pairs 1 and 2 have poses too).
  EXPECT_NEAR(m.by_samples[0].estimates[0].rre_deg, 2.0, 1e-12);
  EXPECT_NEAR(m.by_samples[0].estimates[0].rte_m, 0.01, 1e-12);
  // FMR counts IR above 5 % (0.07 passes), not the 10 % of the IR's own residual threshold.
  EXPECT_NEAR(m.by_samples[0].inlier_ratio, (0.5 + 0.07 + 0.07) / 3, 1e-12);
  EXPECT_NEAR(m.by_samples[0].fmr, 1.0, 1e-12);
}

// The coarse precision is averaged over the pairs that have one (-1 = not computed is skipped)
// and printed; a method where no pair has one keeps -1 and prints nothing.
TEST(EvalReport, CoarsePrecisionIsTheMeanOverPairsThatHaveIt) {
  const CellSpec ok = {0.5, {true, true}, {true, true}, {0, 0}};
  // Built in a loop: the same three records as one braced list of record() calls crashed under
  // `make sanitize` (GCC 12, detect_stack_use_after_return=1: a SEGV copying the inner {ok, ok}
  // list, no ASan report; fine without that option and in every other build).
  const std::vector<CellSpec> cells = {ok, ok};
  std::vector<EvalPairRecord> recs;
  for (int i = 0; i < 3; ++i) recs.push_back(record(i, "all", "", -1, -1, false, cells));
  recs[0].methods[0].coarse_precision = 0.2;
  recs[0].methods[0].coarse_precision_top = 0.5;
  recs[0].methods[0].n_coarse = 10;
  recs[1].methods[0].coarse_precision = 0.4;
  recs[1].methods[0].coarse_precision_top = 0.7;
  recs[1].methods[0].n_coarse = 30;
  for (int k = 0; k < 3; ++k) recs[k].methods[0].n_corr = 100 * (1 << k);  // 100, 200, 400
  // recs[2]: not computed (-1) but still a pair of the method
  const auto groups = eval_table_summarise(recs, two_samples());
  const EvalMethodSummary& m = groups[0].methods[0];
  EXPECT_NEAR(m.coarse_precision, 0.3, 1e-12);
  EXPECT_NEAR(m.coarse_precision_top, 0.6, 1e-12);
  EXPECT_NEAR(m.n_coarse, 40.0 / 3.0, 1e-12);
  EXPECT_NEAR(m.n_corr, 700.0 / 3.0, 1e-12);
  EvalTableMeta meta;
  const std::string md = eval_table_markdown(groups, meta, two_samples());
  EXPECT_NE(md.find("all 13, 30.0 / 60.0 %"), std::string::npos) << md;
  for (auto& r : recs) r.methods[0].coarse_precision = r.methods[0].coarse_precision_top = -1;
  const auto none = eval_table_summarise(recs, two_samples());
  EXPECT_EQ(none[0].methods[0].coarse_precision, -1);
  EXPECT_EQ(eval_table_markdown(none, meta, two_samples()).find("Coarse matches"), std::string::npos);
}

TEST(EvalReport, TablesCarryThePaperNumbersBesideOurs) {
  const CellSpec good = {0.4321, {true, true}, {true, false}, {0.01, 0.5}};
  std::vector<EvalPairRecord> recs = {record(0, "3DMatch", "a", 0, 6, true, {good, good}),
                                      record(1, "3DLoMatch", "a", 0, 34, true, {good, good}),
                                      record(0, "3DMatch", "a", 0, 6, true, {good, good}, "fpfh")};
  recs[0].methods.push_back(recs[2].methods[0]);
  recs.pop_back();
  const EvalTableOptions o = two_samples();
  const auto groups = eval_table_summarise(recs, o);
  EvalTableMeta meta;
  meta.model_name = "cotreg-test";
  meta.dataset = "d";
  const std::string md = eval_table_markdown(groups, meta, o);
  EXPECT_NE(md.find("| COTReg (paper) | 85.4 | 86.9 | 54.2 | 59.3 |"), std::string::npos)
      << md;  // IR, Table 1
  EXPECT_NE(md.find("| COTReg (paper) | 93.1 | 92.4 | 80.9 | 74.6 |"), std::string::npos)
      << md;  // RR, Table 1
  EXPECT_NE(md.find("| COTReg (paper) | RANSAC-50k | 5000 | 93.1 | 80.9 | 0.652 | 1.463 | 2.115 |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| COTReg cotreg-test (ours, COT) | 43.2 | 43.2 | 43.2 | 43.2 |"),
            std::string::npos)
      << md;
  // FPFH ran on the 3DMatch pair only: no 3DLoMatch figure.
  EXPECT_NE(md.find("| FPFH (ours) | 43.2 | 43.2 | - | - |"), std::string::npos) << md;
  const nlohmann::json j = eval_table_json(groups, meta, o);
  EXPECT_EQ(j["groups"][0]["group"], "3DMatch");
  EXPECT_NEAR(j["groups"][0]["paper_cotreg_table1"]["rr"]["5000"].get<double>(), 0.931, 1e-12);
  EXPECT_NEAR(
      j["groups"][0]["methods"][0]["by_samples"][0]["estimators"]["ransac"]["rr"].get<double>(),
      1.0, 1e-12);
  double v = 0;
  EXPECT_FALSE(eval_paper_table1("rr", "KITTI", 5000, &v));
  EXPECT_FALSE(eval_paper_table1("ir", "3DMatch", 123, &v));
}

// Occurrences of `needle` in `text`.
int count_of(const std::string& text, const std::string& needle) {
  int n = 0;
  for (size_t at = text.find(needle); at != std::string::npos; at = text.find(needle, at + 1)) ++n;
  return n;
}

// Table 2's times are means over every pair of every group (2 3DMatch pairs taking 1 and 2 s, one
// 3DLoMatch pair 3 s: 2 s, not the mean of the groups' 1.5 and 3), the total is model + pose, the
// SVD row is at 250 samples (the paper's), and the JSON's total is model + pose too.
TEST(EvalReport, TableTwoPoolsTheTimesOverPairsAndTotalsModelAndPose) {
  // SVD succeeds at 250 samples only: its row's RR tells which #samples it shows.
  const CellSpec at5000 = {0.3, {true, true}, {true, false}, {0.01, 0.5}};
  const CellSpec at250 = {0.3, {true, true}, {true, true}, {0.01, 0.01}};
  std::vector<EvalPairRecord> recs;
  for (int i = 0; i < 3; ++i)
    recs.push_back(
        record(i, i < 2 ? "3DMatch" : "3DLoMatch", "a", 0, 6 + i, true, {at5000, at250}));
  const EvalTableOptions o = two_samples();
  const auto groups = eval_table_summarise(recs, o);
  const std::string md = eval_table_markdown(groups, {}, o);
  // Table 2 itself, not its every-#samples companion below it.
  const std::string table2 = md.substr(0, md.find("### Table 2 at every #samples"));
  EXPECT_NE(
      table2.find(
          "| COTReg (ours, COT) | RANSAC-50k | 5000 | 100.0 | 100.0 | 2.000 | 0.500 | 2.500 |"),
      std::string::npos)
      << md;
  EXPECT_NE(
      table2.find(
          "| COTReg (ours, COT) | weighted SVD | 250 | 100.0 | 100.0 | 2.000 | 0.001 | 2.001 |"),
      std::string::npos)
      << md;
  EXPECT_EQ(table2.find("| COTReg (ours, COT) | weighted SVD | 5000 |"), std::string::npos) << md;
  const nlohmann::json j = eval_table_json(groups, {}, o);
  EXPECT_NEAR(j["groups"][0]["methods"][0]["by_samples"][0]["estimators"]["ransac"]["total_s"]
                  .get<double>(),
              1.5 + 0.5, 1e-12);
}

// Table 1's RRE / RTE cells are degrees / centimetres (pair 0: 2 deg, 1 cm), the RANSAC inlier
// distance is printed in centimetres, and the paper's RR row stands beside RANSAC-50k only (the
// paper has no weighted-SVD figure per #samples).
TEST(EvalReport, TableOneUnitsAndThePapersRowOnlyBesideRansac) {
  const CellSpec good = {0.3, {true, true}, {true, true}, {0.01, 0.01}};
  const std::vector<EvalPairRecord> recs = {record(0, "3DMatch", "a", 0, 6, true, {good, good})};
  const EvalTableOptions o = two_samples();
  const std::string md = eval_table_markdown(eval_table_summarise(recs, o), {}, o);
  EXPECT_NE(md.find("| COTReg (ours, COT) | 2.00 / 1.0 | 2.00 / 1.0 |"), std::string::npos) << md;
  EXPECT_NE(md.find("RANSAC-50k: 5 cm inlier distance"), std::string::npos) << md;
  EXPECT_EQ(count_of(md, "| COTReg (paper) | 93.1 | 92.4 |"), 1)
      << md;  // RR at 5000 / 250, 3DMatch
}

// The matcher rows say which level uses which matcher.
TEST(EvalReport, MixedMatcherRowsNameTheCoarseAndTheFineMatcher) {
  const CellSpec good = {0.3, {true, true}, {true, true}, {0.01, 0.01}};
  EvalPairRecord r = record(0, "3DMatch", "a", 0, 6, true, {good, good}, "cotreg-cot-mnn");
  r.methods.push_back(r.methods[0]);
  r.methods[1].method = "cotreg-mnn-cot";
  const EvalTableOptions o = two_samples();
  const std::string md = eval_table_markdown(eval_table_summarise({r}, o), {}, o);
  EXPECT_NE(md.find("| COTReg (ours, coarse COT, fine mutual NN) | 30.0 |"), std::string::npos)
      << md;
  EXPECT_NE(md.find("| COTReg (ours, coarse mutual NN, fine COT) | 30.0 |"), std::string::npos)
      << md;
  EXPECT_EQ(count_of(md, "(ours, coarse COT, fine mutual NN)"),
            count_of(md, "(ours, coarse mutual NN, fine COT)"));
}

}  // namespace
}  // namespace cotreg
