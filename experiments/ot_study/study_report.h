// Markdown tables (and PNG plots) of the OT-gradient study from its result JSON (ot_study.cc).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace cotreg {

// Writes <out>/convergence.md, gradients.md, cost.md (whichever parts `result` holds).
void study_report_write(const nlohmann::json& result, const std::string& out);

}  // namespace cotreg
