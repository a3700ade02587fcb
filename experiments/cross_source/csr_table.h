// The table rows and the RR figure of experiment_cross_source (cross_source.cc, the paper's
// Table 4 layout) from its recall rows.
#pragma once

#include <string>
#include <vector>

#include "experiments/common/experiment.h"
#include "pipeline/io/plot.h"

namespace cotreg {

// Our rows of the Table 4 layout, one per recall row: method, "RANSAC-50k", mean RRE (deg, 2
// decimals), mean RTE (m, 3 decimals), RR (%, 1 decimal), "<group> (<n> pairs)".
std::vector<std::vector<std::string>> csr_table_rows(const std::vector<RecallRow>& recall);

// Grouped bars of RR (%) with values: one category per group in order of first appearance, one
// series per method (a method absent from a group: 0), the labels shortened to fit their slots
// ("all pairs" -> "all", a group naming "inside" -> "frame in fragment", "proxy: X" -> "X").
PlotSpec csr_rr_plot(const std::vector<RecallRow>& recall);

}  // namespace cotreg
