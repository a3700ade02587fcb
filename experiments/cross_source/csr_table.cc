#include "experiments/cross_source/csr_table.h"

#include <algorithm>
#include <map>

namespace cotreg {

std::vector<std::vector<std::string>> csr_table_rows(const std::vector<RecallRow>& recall) {
  std::vector<std::vector<std::string>> rows;
  for (const RecallRow& r : recall)
    rows.push_back({r.method, "RANSAC-50k", fmt(r.mean_rre_deg, 2), fmt(r.mean_rte_m, 3),
                    fmt(r.rr_percent, 1), r.group + " (" + std::to_string(r.pairs) + " pairs)"});
  return rows;
}

PlotSpec csr_rr_plot(const std::vector<RecallRow>& recall) {
  PlotSpec ps;
  ps.title = "Cross-source proxy: registration recall by pair set";
  ps.ylabel = "RR (%)";
  ps.y_min = 0, ps.y_max = 135;  // room above 100 % for the value labels and the legend
  ps.bar_values = true;
  std::map<std::string, int> mi;
  for (const RecallRow& r : recall) {
    if (std::find(ps.categories.begin(), ps.categories.end(), r.group) == ps.categories.end())
      ps.categories.push_back(r.group);
    if (!mi.count(r.method))
      mi[r.method] = static_cast<int>(mi.size()), ps.series.push_back({r.method, {}, {}});
  }
  for (auto& s : ps.series) s.y.assign(ps.categories.size(), 0.0);
  for (const RecallRow& r : recall)
    ps.series[mi[r.method]]
        .y[std::find(ps.categories.begin(), ps.categories.end(), r.group) - ps.categories.begin()] =
        r.rr_percent;
  for (std::string& c :
       ps.categories)  // short labels: they must fit a slot at the normal font size
    c = c == "all pairs"                        ? "all"
        : c.find("inside") != std::string::npos ? "frame in fragment"
        : c.rfind("proxy: ", 0) == 0            ? c.substr(7)
                                                : c;
  ps.width = 1000;
  return ps;
}

}  // namespace cotreg
