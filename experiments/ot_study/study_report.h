// Markdown tables and PNG plots of the OT-gradient study from its result JSON (ot_study.cc).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace cotreg {

// The Markdown of whichever parts `result` holds (tables, with the plots linked) for results.md;
// writes the PNG plots into `out`.
std::string study_report_write(const nlohmann::json& result, const std::string& out);

}  // namespace cotreg
