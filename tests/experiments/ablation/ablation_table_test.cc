#include "experiments/ablation/ablation_table.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <set>
#include <sstream>
#include <string>

namespace cotreg {
namespace {

using json = nlohmann::json;

json record(const std::string& scene, int i, int j, bool has_info, double e2, double ir) {
  return {{"scene", scene}, {"target_id", i}, {"source_id", j}, {"has_info", has_info}, {"error2", e2}, {"inlier_ratio", ir}};
}

// The table lines of `md` that start with "| " + first_cell + " |".
std::vector<std::string> lines_starting(const std::string& md, const std::string& first_cell) {
  std::vector<std::string> out;
  std::istringstream in(md);
  for (std::string line; std::getline(in, line);)
    if (line.rfind("| " + first_cell + " |", 0) == 0) out.push_back(line);
  return out;
}

TEST(AblationTable, PaperRowsAreTheSixOfTable5FoundByTheirOwnSwitches) {
  const auto& rows = ablation_paper_table5();
  ASSERT_EQ(rows.size(), 6u);
  std::set<std::string> seen;
  for (const AblationPaperRow& r : rows) {
    EXPECT_EQ(ablation_paper_row(r.pe, r.os, r.sm), &r);
    seen.insert(ablation_switches(r.pe, r.os, r.sm));
  }
  EXPECT_EQ(seen.size(), 6u);
  // Two rows checked against the paper's Table 5 by value.
  const AblationPaperRow* full = ablation_paper_row(true, true, true);
  ASSERT_NE(full, nullptr);
  EXPECT_DOUBLE_EQ(full->m_rr, 92.9);
  EXPECT_DOUBLE_EQ(full->m_fmr, 98.5);
  EXPECT_DOUBLE_EQ(full->m_ir, 86.1);
  EXPECT_DOUBLE_EQ(full->lo_rr, 79.7);
  EXPECT_DOUBLE_EQ(full->lo_fmr, 89.7);
  EXPECT_DOUBLE_EQ(full->lo_ir, 55.1);
  const AblationPaperRow* none = ablation_paper_row(false, false, false);
  ASSERT_NE(none, nullptr);
  EXPECT_DOUBLE_EQ(none->m_rr, 88.9);
  EXPECT_DOUBLE_EQ(none->lo_ir, 30.8);
  const AblationPaperRow* pe_os = ablation_paper_row(true, true, false);
  ASSERT_NE(pe_os, nullptr);
  EXPECT_DOUBLE_EQ(pe_os->m_ir, 75.9);
  // PE on with OS off is not in the paper's table.
  EXPECT_EQ(ablation_paper_row(true, false, true), nullptr);
  EXPECT_EQ(ablation_paper_row(true, false, false), nullptr);
}

TEST(AblationTable, SwitchesNameTheOnesThatAreOnAndDashTheOthers) {
  EXPECT_EQ(ablation_switches(true, true, true), "PE/OS/PM/SM");
  EXPECT_EQ(ablation_switches(false, true, false), "-/OS/PM/-");
  EXPECT_EQ(ablation_switches(true, false, true), "PE/-/PM/SM");
  EXPECT_EQ(ablation_switches(false, false, false), "-/-/PM/-");
}

TEST(AblationTable, RowSpecsAreTheFourShippedRowsThenThePaperRowsOnTheMatchingRetrainedModel) {
  const std::vector<AblationRowSpec> s = ablation_row_specs("m.bin", "on.bin", "off.bin");
  ASSERT_EQ(s.size(), 10u);
  const bool os[] = {true, true, false, false}, sm[] = {true, false, true, false};
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(s[k].model_set, "shipped");
    EXPECT_EQ(s[k].model_path, "m.bin");
    EXPECT_TRUE(s[k].pe);
    EXPECT_EQ(s[k].os, os[k]) << k;
    EXPECT_EQ(s[k].sm, sm[k]) << k;
  }
  const auto& paper = ablation_paper_table5();
  for (int k = 0; k < 6; ++k) {
    const AblationRowSpec& r = s[4 + k];
    EXPECT_EQ(r.model_set, "retrained");
    EXPECT_EQ(r.pe, paper[k].pe);
    EXPECT_EQ(r.os, paper[k].os);
    EXPECT_EQ(r.sm, paper[k].sm);
    EXPECT_EQ(r.model_path, paper[k].pe ? "on.bin" : "off.bin") << k;
  }
  // Without the retrained pair the paper rows have no model (they print "needs retraining").
  for (const AblationRowSpec& r : ablation_row_specs("m.bin", "", ""))
    EXPECT_EQ(r.model_path.empty(), r.model_set == "retrained");
}

TEST(AblationTable, SummaryIsTheOfficialPerSceneRecallWithTheMeanIrOverPairs) {
  // Scene a: (0, 2) registered, (0, 3) not, (0, 1) consecutive (not counted for RR), (0, 4) no
  // gt.info (not counted); scene b: (1, 5) registered. RR = mean(1/2, 1/1) = 0.75 (3 counted,
  // 2 succeeded; a pooled 2/3 would differ). FMR (IR > 5 %, every pair): a 2/4, b 0/1 (IR exactly 5 %).
  const std::vector<json> recs = {record("a", 0, 2, true, 0.01, 0.20), record("a", 0, 3, true, 0.10, 0.01),
                                  record("a", 0, 1, true, 0.001, 0.06), record("a", 0, 4, false, 0.0, 0.02),
                                  record("b", 1, 5, true, 0.039, 0.05)};
  const json s = ablation_summarise(recs);
  EXPECT_EQ(s["pairs"].get<int>(), 5);
  EXPECT_NEAR(s["rr"].get<double>(), 0.75, 1e-12);
  EXPECT_EQ(s["rr_counted"].get<int>(), 3);
  EXPECT_EQ(s["rr_succeeded"].get<int>(), 2);
  EXPECT_NEAR(s["fmr"].get<double>(), 0.25, 1e-12);
  EXPECT_NEAR(s["ir"].get<double>(), (0.20 + 0.01 + 0.06 + 0.02 + 0.05) / 5, 1e-12);
  EXPECT_EQ(ablation_summarise({}), json({{"pairs", 0}}));
  // A registration with no pose fails whatever e^2 the identity left in T scored.
  std::vector<json> no_pose = recs;
  no_pose[0]["ok"] = false;
  EXPECT_NEAR(ablation_summarise(no_pose)["rr"].get<double>(), 0.5, 1e-12);  // mean(0/2, 1/1)
  EXPECT_EQ(ablation_summarise(no_pose)["rr_succeeded"].get<int>(), 1);
}

// Each row's records are summarised per benchmark: a 3DMatch pair never enters the 3DLoMatch
// figures, nor the other way round.
TEST(AblationTable, BenchmarkSummariesSplitTheRowsPairsByTheirBenchmark) {
  json recs = json::array();
  for (const auto& [bench, ir] : std::vector<std::pair<std::string, double>>{
           {"3DMatch", 0.2}, {"3DLoMatch", 0.03}, {"3DMatch", 0.4}}) {
    json r = record("a", 0, 2 + int(recs.size()), true, 0.01, ir);
    r["benchmark"] = bench;
    recs.push_back(r);
  }
  const json s = ablation_summarise_benchmarks(recs);
  EXPECT_EQ(s["3DMatch"]["pairs"].get<int>(), 2);
  EXPECT_NEAR(s["3DMatch"]["ir"].get<double>(), 0.3, 1e-12);
  EXPECT_EQ(s["3DLoMatch"]["pairs"].get<int>(), 1);
  EXPECT_NEAR(s["3DLoMatch"]["ir"].get<double>(), 0.03, 1e-12);
  EXPECT_NEAR(s["3DLoMatch"]["fmr"].get<double>(), 0.0, 1e-12);  // IR 3 % < 5 %
}

// A resume finds an item by its key: two items that differ in the model, a switch, #samples or
// the pair must have different keys (else one row's registrations are credited to another), and
// the key must not depend on how the pair's folder is spelled.
TEST(AblationTable, ItemKeysDifferInEverythingThatChangesTheItem) {
  const std::string s = "/d/3dmatch/fragments/k/cloud_bin_6.ds025.ply",
                    t = "/d/3dmatch/fragments/k/cloud_bin_0.ds025.ply";
  const std::vector<std::string> keys = {
      ablation_item_key("m/a.bin|1f", true, true, true, 1000, s, t),
      ablation_item_key("m/b.bin|1f", true, true, true, 1000, s, t),
      ablation_item_key("m/a.bin|2e", true, true, true, 1000, s, t),
      ablation_item_key("m/a.bin|1f", false, true, true, 1000, s, t),
      ablation_item_key("m/a.bin|1f", true, false, true, 1000, s, t),
      ablation_item_key("m/a.bin|1f", true, true, false, 1000, s, t),
      ablation_item_key("m/a.bin|1f", true, true, true, 250, s, t),
      ablation_item_key("m/a.bin|1f", true, true, true, 1000, t, s),
      ablation_item_key("m/a.bin|1f", true, true, true, 1000, s, s)};
  EXPECT_EQ(std::set<std::string>(keys.begin(), keys.end()).size(), keys.size());
  EXPECT_EQ(keys[0], ablation_item_key("m/a.bin|1f", true, true, true, 1000,
                                       "../x/cloud_bin_6.ds025.ply", "cloud_bin_0.ds025.ply"));
}

json summary(double rr, double fmr, double ir, int pairs) { return {{"pairs", pairs}, {"rr", rr}, {"fmr", fmr}, {"ir", ir}}; }

json example_result() {
  json rows = json::array();
  rows.push_back({{"model_set", "shipped"}, {"pe", true}, {"os", true}, {"sm", true},
                  {"3DMatch", summary(0.5, 1.0, 0.1234, 2)}, {"3DLoMatch", summary(0.0, 1.0 / 3, 0.0456, 3)}});
  rows.push_back({{"model_set", "shipped"}, {"pe", true}, {"os", false}, {"sm", true},  // not in the paper
                  {"3DMatch", summary(1.0, 1.0, 0.2, 2)}, {"3DLoMatch", json{{"pairs", 0}}}});
  rows.push_back({{"model_set", "retrained"}, {"pe", false}, {"os", true}, {"sm", false}, {"needs_retraining", "run it.sh"}});
  return {{"model", "models/x.bin"}, {"rows", rows}};
}

TEST(AblationTable, MarkdownPutsOursBesideThePaperAndMarksExtraAndUnevaluatedRows) {
  const std::string md = ablation_markdown(example_result(), 1000, "");
  EXPECT_NE(md.find("#Samples = 1000"), std::string::npos);
  EXPECT_NE(md.find("`models/x.bin`"), std::string::npos);
  EXPECT_NE(md.find("short trainings (see below)"), std::string::npos);
  EXPECT_NE(ablation_markdown(example_result(), 250, "PE on: 10 steps").find("short trainings (PE on: 10 steps)"),
            std::string::npos);

  const auto shipped = lines_starting(md, "shipped");
  ASSERT_EQ(shipped.size(), 1u);
  EXPECT_EQ(shipped[0], "| shipped | x | x | x | x | 50.0 / 92.9 | 100.0 / 98.5 | 12.3 / 86.1 | 0.0 / 79.7 | 33.3 / 89.7 | "
                        "4.6 / 55.1 | 2 / 3 |");
  const auto extra = lines_starting(md, "shipped (extra)");
  ASSERT_EQ(extra.size(), 1u);
  EXPECT_EQ(extra[0], "| shipped (extra) | x |   | x | x | 100.0 / n/a | 100.0 / n/a | 20.0 / n/a | - / n/a | - / n/a | "
                      "- / n/a | 2 / 0 |");
  const auto retrained = lines_starting(md, "retrained");
  ASSERT_EQ(retrained.size(), 1u);
  EXPECT_EQ(retrained[0], "| retrained |   | x | x |   | needs retraining | | | | | | `run it.sh` |");
  // Every line of the table has the header's 12 cells.
  std::istringstream in(md);
  int table_lines = 0;
  for (std::string line; std::getline(in, line);)
    if (line.rfind("|", 0) == 0) {
      ++table_lines;
      EXPECT_EQ(std::count(line.begin(), line.end(), '|'), 13) << line;
    }
  EXPECT_EQ(table_lines, 2 + 3);
}

TEST(AblationTable, IrPlotHasOneSlotPerEvaluatedRowWithThePaperBeside) {
  const PlotSpec p = ablation_ir_plot(example_result());
  ASSERT_EQ(p.categories, (std::vector<std::string>{"ship PE/OS/PM/SM", "ship PE/-/PM/SM"}));
  ASSERT_EQ(p.series.size(), 4u);
  EXPECT_EQ(p.series[0].name, "3DMatch (ours)");
  EXPECT_EQ(p.series[2].name, "3DMatch (paper)");
  const std::vector<std::vector<double>> y = {{12.34, 20.0}, {4.56, 0.0}, {86.1, 0.0}, {55.1, 0.0}};
  for (int k = 0; k < 4; ++k) {
    ASSERT_EQ(p.series[k].y.size(), 2u) << k;
    for (int c = 0; c < 2; ++c) EXPECT_NEAR(p.series[k].y[c], y[k][c], 1e-9) << k << " " << c;
    EXPECT_TRUE(p.series[k].x.empty());
  }
  EXPECT_NO_THROW(p.validate());
  json none = example_result();
  none["rows"].erase(0);
  none["rows"].erase(0);
  EXPECT_TRUE(ablation_ir_plot(none).categories.empty());
}

}  // namespace
}  // namespace cotreg
