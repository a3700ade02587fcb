#include "experiments/cross_source/csr_table.h"

#include <gtest/gtest.h>

namespace cotreg {
namespace {

RecallRow row(const std::string& group, const std::string& method, int pairs, double rr, double rre,
              double rte) {
  RecallRow r;
  r.group = group;
  r.method = method;
  r.pairs = pairs;
  r.rr_percent = rr;
  r.mean_rre_deg = rre;
  r.mean_rte_m = rte;
  return r;
}

// Table 4's columns: RRE in degrees, RTE in metres (the paper's 0.21-0.27 next to its 0.3 m
// threshold), RR in percent, the set with its pair count.
TEST(CsrTable, RowsGiveRreInDegreesThenRteInMetres) {
  const auto rows = csr_table_rows({row("all pairs", "FPFH", 12, 58.333, 4.5678, 0.04321)});
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"FPFH", "RANSAC-50k", "4.57", "0.043", "58.3",
                                               "all pairs (12 pairs)"}));
}

// Each bar is its (method, set) RR: a method absent from a set has a 0 bar there, and the set
// labels are shortened.
TEST(CsrTable, RrPlotPutsEachMethodsRecallInItsSetsSlot) {
  const std::vector<RecallRow> recall = {
      row("proxy: frame inside its fragment (0)", "FPFH", 3, 100, 1, 0.01),
      row("proxy: overlap >= 30%", "FPFH", 4, 50, 2, 0.02),
      row("proxy: overlap >= 30%", "COTReg", 4, 25, 3, 0.03),
      row("all pairs", "COTReg", 7, 10, 3, 0.03), row("all pairs", "FPFH", 7, 70, 1, 0.01)};
  const PlotSpec ps = csr_rr_plot(recall);
  EXPECT_EQ(ps.categories,
            (std::vector<std::string>{"frame in fragment", "overlap >= 30%", "all"}));
  ASSERT_EQ(ps.series.size(), 2u);
  EXPECT_EQ(ps.series[0].name, "FPFH");
  EXPECT_EQ(ps.series[0].y, (std::vector<double>{100, 50, 70}));
  EXPECT_EQ(ps.series[1].name, "COTReg");
  EXPECT_EQ(ps.series[1].y, (std::vector<double>{0, 25, 10}));
  EXPECT_TRUE(ps.bar_values);
  EXPECT_NO_THROW(ps.validate());
}

}  // namespace
}  // namespace cotreg
