#include "experiments/ot_study/study_report.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "tests/temp_dir.h"

namespace cotreg {
namespace {

using json = nlohmann::json;

// The cells of the first table row of `md` after `after` that starts with "| label |".
std::vector<std::string> row_cells(const std::string& md, const std::string& after, const std::string& label) {
  const size_t from = md.find(after);
  if (from == std::string::npos) return {};
  const size_t at = md.find("\n| " + label + " |", from);
  if (at == std::string::npos) return {};
  const std::string line = md.substr(at + 1, md.find('\n', at + 1) - at - 1);
  std::vector<std::string> cells;
  std::stringstream ss(line);
  std::string c;
  std::getline(ss, c, '|');  // before the first bar
  while (std::getline(ss, c, '|')) {
    const size_t b = c.find_first_not_of(' '), e = c.find_last_not_of(' ');
    cells.push_back(b == std::string::npos ? "" : c.substr(b, e - b + 1));
  }
  return cells;
}

json grad_record(const std::string& label, const std::string& loss, const std::string& pair, double cos_cost) {
  return {{"label", label}, {"loss", loss}, {"pair", pair}, {"inner_residual", 1e-3},
          {"unrolled_vs_implicit", {{"cost", {{"cos", cos_cost}, {"ratio", 2.0}}}}}};
}

// The tables are means over the pairs of each label (values that are missing skipped, not
// counted as 0), the gradient tables one per loss, and their last column the worst pair.
TEST(StudyReport, TablesAreMeansOverThePairsOfEachLabel) {
  json r = {{"model", "m.bin"}, {"data", "/d"}, {"seed", 3}, {"full", false},
            {"converged", {{"inner_tol", 1e-9}, {"inner_cap", 1000}}}, {"pos_overlap", 0.1}, {"dist_radius", 0.0375},
            {"problems", json::array({{{"pair", "p0"}, {"benchmark", "3DMatch"}, {"N", 10}, {"M", 12}, {"mu_mean", 0.5},
                                       {"nu_mean", 0.6}, {"gt_positive_pairs", 7}}})}};
  r["a"] = json::array({{{"label", "paper"}, {"pair", "p0"}, {"marginal_dev", 0.25}, {"ir_overlap", 0.2}, {"matches", 4}},
                        {{"label", "paper"}, {"pair", "p1"}, {"marginal_dev", 0.75}, {"ir_overlap", nullptr}, {"matches", 7}},
                        {{"label", "inner=converged"}, {"pair", "p0"}, {"marginal_dev", 0.1}, {"ir_overlap", 0.6}, {"matches", 9}}});
  r["b"] = {{"iters", json::array({grad_record("inner=10", "random", "p0", 0.9), grad_record("inner=10", "random", "p1", 0.5),
                                   grad_record("inner=100", "random", "p0", 0.95), grad_record("inner=100", "random", "p1", 0.85),
                                   grad_record("inner=10", "overlap", "p0", 0.1)})},
            {"eps_tau", json::array()}, {"fd", json::array()}};
  const test::TempDir dir("study_report");
  const std::string md = study_report_write(r, dir.path);

  // convergence: | run | residual | marg. dev | objective | prox KL | inner steps | matches | IR | ...
  const auto paper = row_cells(md, "## (a)", "paper");
  ASSERT_GE(paper.size(), 8u) << md;
  EXPECT_EQ(paper[2], "0.5000");  // (0.25 + 0.75) / 2
  EXPECT_EQ(paper[6], "5.5");     // matches
  EXPECT_EQ(paper[7], "0.200");   // IR: p1 has none, so the mean of p0 alone
  EXPECT_EQ(row_cells(md, "## (a)", "inner=converged")[7], "0.600");

  // gradients: | run | residual | cos(U,I) Cpq | abs(I)/abs(U) Cpq | ... | min cos(U,I) Cpq |
  const auto rnd = row_cells(md, "### Loss `random`: as the iteration count grows", "inner=10");
  ASSERT_GE(rnd.size(), 4u) << md;
  EXPECT_EQ(rnd[2], "0.7000");       // (0.9 + 0.5) / 2, the overlap loss's record not mixed in
  EXPECT_EQ(rnd[3], "2.0000");
  EXPECT_EQ(rnd.back(), "0.5000");   // the worst pair
  EXPECT_EQ(row_cells(md, "### Loss `random`: as the iteration count grows", "inner=100")[2], "0.9000");
  const auto ovl = row_cells(md, "### Loss `overlap`: as the iteration count grows", "inner=10");
  ASSERT_GE(ovl.size(), 3u) << md;
  EXPECT_EQ(ovl[2], "0.1000");
  EXPECT_TRUE(std::filesystem::exists(dir.file("b_cos_vs_inner.png")));
}

// Every column shows its own field: each field of one record gets a distinct value, and each
// cell is checked against it (the per-pair table lists the paper runs and the converged ones).
TEST(StudyReport, EveryColumnShowsItsOwnField) {
  json r = {{"model", "m.bin"},
            {"data", "/d"},
            {"seed", 0},
            {"full", false},
            {"converged", {{"inner_tol", 1e-9}, {"inner_cap", 1000}}},
            {"pos_overlap", 0.1},
            {"dist_radius", 0.4},
            {"problems", json::array({{{"pair", "p0"},
                                       {"benchmark", "3DMatch"},
                                       {"N", 10},
                                       {"M", 12},
                                       {"mu_mean", 0.5},
                                       {"nu_mean", 0.6},
                                       {"gt_positive_pairs", 7}}})}};
  const json a = {{"pair", "p0"},           {"inner_residual_last", 1.5e-3},
                  {"marginal_dev", 0.25},   {"objective", 3.5},
                  {"prox_kl_last", 2.5e-4}, {"inner_steps_total", 400},
                  {"matches", 6},           {"ir_overlap", 0.111},
                  {"pir", 0.222},           {"ir_dist", 0.333},
                  {"agreement", 0.444},     {"seconds", 0.555}};
  json paper = a, conv = a;
  paper["label"] = "paper";
  conv["label"] = "inner=converged";
  conv["agreement"] = 0.777;
  r["a"] = json::array({paper, conv});
  auto cmp = [](double cos, double ratio) { return json{{"cos", cos}, {"ratio", ratio}}; };
  json g = {
      {"label", "inner=10"},
      {"loss", "random"},
      {"pair", "p0"},
      {"inner_residual", 1e-3},
      {"unrolled_vs_implicit",
       {{"cost", cmp(0.11, 1.1)}, {"marginals", cmp(0.12, 1.2)}, {"structure", cmp(0.13, 1.3)}}},
      {"unrolled_vs_ref", {{"cost", cmp(0.21, 2.1)}, {"marginals", cmp(0.22, 2.2)}}},
      {"implicit_vs_ref", {{"cost", cmp(0.31, 3.1)}, {"marginals", cmp(0.32, 3.2)}}},
      {"envelope_vs_ref", {{"cost", cmp(0.41, 4.1)}, {"marginals", cmp(0.42, 4.2)}}}};
  r["b"] = {{"iters", json::array({g})}, {"eps_tau", json::array()}, {"fd", json::array()}};
  r["c"] = json::array({{{"n", 64},
                         {"N", 64},
                         {"M", 60},
                         {"mode", "implicit"},
                         {"forward_s", 0.1},
                         {"backward_s", 0.2},
                         {"total_s", 0.3},
                         {"peak_mb", 4.5},
                         {"trace_mb", 1.5}}});
  const test::TempDir dir("study_report_columns");
  const std::string md = study_report_write(r, dir.path);

  EXPECT_EQ(row_cells(md, "| pair | benchmark |", "p0"),
            (std::vector<std::string>{"p0", "3DMatch", "10", "12", "0.500", "0.600", "7"}));
  // | run | residual | marg. dev | objective | prox KL | inner steps | matches | IR | PIR | IR dist
  // | agreement | time (s) |
  EXPECT_EQ(row_cells(md, "## (a)", "paper"),
            (std::vector<std::string>{"paper", "1.50e-03", "0.2500", "3.5000", "2.50e-04", "400",
                                      "6.0", "0.111", "0.222", "0.333", "0.444", "0.555"}));
  // Per pair: | pair | run | residual | objective | matches | IR | PIR | IR dist | agreement |
  const std::string per_pair = "Per pair, the paper's iteration counts";
  EXPECT_EQ(row_cells(md, per_pair, "p0"),
            (std::vector<std::string>{"p0", "paper", "1.50e-03", "3.5000", "6", "0.111", "0.222",
                                      "0.333", "0.444"}));
  const size_t conv_row = md.find("| p0 | inner=converged |", md.find(per_pair));
  ASSERT_NE(conv_row, std::string::npos) << md;
  EXPECT_NE(md.find("| 0.777 |", conv_row), std::string::npos);
  // | run | residual | cos(U,I) Cpq | abs(I)/abs(U) Cpq | cos(U,I) mu | abs(I)/abs(U) mu | cos(U,I)
  // Cp,Cq | cos(U,R) Cpq | cos(I,R) Cpq | cos(E,R) Cpq | cos(U,R) mu | cos(I,R) mu | cos(E,R) mu |
  // min cos(U,I) Cpq |
  EXPECT_EQ(row_cells(md, "### Loss `random`: as the iteration count grows", "inner=10"),
            (std::vector<std::string>{"inner=10", "1.00e-03", "0.1100", "1.1000", "0.1200",
                                      "1.2000", "0.1300", "0.2100", "0.3100", "0.4100", "0.2200",
                                      "0.3200", "0.4200", "0.1100"}));
  // | n | N x M | mode | forward (s) | backward (s) | total (s) | peak (MB) | trace (MB) |
  EXPECT_EQ(row_cells(md, "## (c)", "64"),
            (std::vector<std::string>{"64", "64 x 60", "implicit", "0.100", "0.200", "0.300", "4.5",
                                      "1.5"}));
}

}  // namespace
}  // namespace cotreg
