// The table, summary and figure of the ablation experiment (the paper's Table 5; ablation.cc runs
// the registrations). Kept out of the main so tests/experiments/ablation can check them.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pipeline/io/plot.h"

namespace cotreg {

// One row of the paper's Table 5: the switches (PM is always on), then 3DMatch RR / FMR / IR and
// 3DLoMatch RR / FMR / IR in percent.
struct AblationPaperRow {
  bool pe, os, sm;
  double m_rr, m_fmr, m_ir, lo_rr, lo_fmr, lo_ir;
};

// The paper's six rows, in its order.
const std::vector<AblationPaperRow>& ablation_paper_table5();
// The paper's row with these switches, or nullptr (PE on with OS off is not in the table).
const AblationPaperRow* ablation_paper_row(bool pe, bool os, bool sm);

// "PE/OS/PM/SM" with "-" for a switch that is off, e.g. "-/OS/PM/-".
std::string ablation_switches(bool pe, bool os, bool sm);

// One evaluated row: which weights, which switches.
struct AblationRowSpec {
  std::string model_set;   // "shipped" or "retrained"
  std::string model_path;  // empty: the row needs the retrained pair (not given)
  bool pe = true, os = true, sm = true;
};

// The rows ablation.cc evaluates: the four OS x SM rows on the shipped weights (PE on), then the
// paper's six rows with the matched retrained pair (model_pe_on / model_pe_off, empty when absent).
std::vector<AblationRowSpec> ablation_row_specs(const std::string& model, const std::string& model_pe_on,
                                                const std::string& model_pe_off);

// "SOURCE->TARGET" of a pair by the clouds' file names (stable across absolute / relative paths).
std::string ablation_pair_name(const std::string& source, const std::string& target);
// The items.jsonl key of one (row, pair): the model's identity (model_id: its tag and a hash of
// its bytes), the row's switches, #samples and the pair's file names, so that a resume never
// credits an item to another row, sample count or model.
std::string ablation_item_key(const std::string& model_id, bool pe, bool os, bool sm, int samples,
                              const std::string& source, const std::string& target);

// RR / FMR / mean IR (fractions) of one benchmark's per-pair records, each holding scene,
// target_id, source_id, has_info, error2 and inlier_ratio (the items ablation.cc writes):
// {"pairs": n, "rr", "rr_counted", "rr_succeeded", "fmr", "ir"}; {"pairs": 0} for no records.
// RR and FMR are the official per-scene means (metrics_3dmatch_recall / _feature_matching_recall).
nlohmann::json ablation_summarise(const std::vector<nlohmann::json>& records);
// A row's two summaries: {"3DMatch": ablation_summarise of the records whose "benchmark" is not
// "3DLoMatch", "3DLoMatch": of those whose benchmark is}.
nlohmann::json ablation_summarise_benchmarks(const nlohmann::json& records);

// results.md's table: one line per row of result["rows"] (each with model_set, pe, os, sm and
// either needs_retraining or the "3DMatch" / "3DLoMatch" summaries), ours / paper in percent with
// one decimal ("-" where ours is missing, "n/a" where the paper has no such row, which is then
// marked "(extra)"). result["model"] names the shipped weights.
std::string ablation_markdown(const nlohmann::json& result, int samples, const std::string& retrain_note);

// Grouped bars of the mean IR per evaluated row (rows needing retraining are left out), ours and
// the paper's for both benchmarks. No categories when no row was evaluated (nothing to draw).
PlotSpec ablation_ir_plot(const nlohmann::json& result);

}  // namespace cotreg
