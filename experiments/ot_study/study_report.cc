#include "experiments/ot_study/study_report.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <vector>

#include "pipeline/io/file_util.h"
#include "pipeline/io/plot.h"

namespace cotreg {

using json = nlohmann::json;

namespace {

// j at a dotted path ("unrolled_vs_implicit.cost.cos"); NaN when absent or null.
double at(const json& j, const std::string& path) {
  const json* p = &j;
  size_t b = 0;
  while (b <= path.size()) {
    const size_t e = path.find('.', b);
    const std::string k = path.substr(b, e == std::string::npos ? std::string::npos : e - b);
    if (!p->is_object() || !p->contains(k)) return std::numeric_limits<double>::quiet_NaN();
    p = &(*p)[k];
    if (e == std::string::npos) break;
    b = e + 1;
  }
  return p->is_number() ? p->get<double>() : std::numeric_limits<double>::quiet_NaN();
}

// Records grouped by `field` (in order of first appearance), optionally filtered.
std::vector<std::pair<std::string, std::vector<json>>> group_by(const json& list, const std::string& field,
                                                                const std::string& filter_field = "",
                                                                const std::string& filter_value = "") {
  std::vector<std::pair<std::string, std::vector<json>>> g;
  std::map<std::string, size_t> index;
  for (const json& r : list) {
    if (!filter_field.empty() && r.value(filter_field, std::string()) != filter_value) continue;
    const std::string k = r.value(field, std::string());
    auto it = index.find(k);
    if (it == index.end()) {
      index[k] = g.size();
      g.push_back({k, {}});
      it = index.find(k);
    }
    g[it->second].second.push_back(r);
  }
  return g;
}

double mean(const std::vector<json>& rs, const std::string& path) {
  double s = 0;
  int n = 0;
  for (const json& r : rs) {
    const double v = at(r, path);
    if (std::isfinite(v)) {
      s += v;
      ++n;
    }
  }
  return n ? s / n : std::numeric_limits<double>::quiet_NaN();
}

double minimum(const std::vector<json>& rs, const std::string& path) {
  double m = std::numeric_limits<double>::infinity();
  for (const json& r : rs) m = std::min(m, at(r, path));
  return m;
}

std::string num(double v, const char* fmt = "%.4f") {
  if (!std::isfinite(v)) return "-";
  char b[64];
  std::snprintf(b, sizeof b, fmt, v);
  return b;
}
std::string sci(double v) { return num(v, "%.2e"); }

std::string problems_table(const json& r) {
  std::string md = "| pair | benchmark | N | M | mean mu_p | mean mu_q | GT positives (o_ij >= " + num(at(r, "pos_overlap"), "%.2f") +
                   ") |\n|---|---|---|---|---|---|---|\n";
  for (const json& p : r["problems"])
    md += "| " + p["pair"].get<std::string>() + " | " + p["benchmark"].get<std::string>() + " | " + num(at(p, "N"), "%.0f") +
          " | " + num(at(p, "M"), "%.0f") + " | " + num(at(p, "mu_mean"), "%.3f") + " | " + num(at(p, "nu_mean"), "%.3f") +
          " | " + num(at(p, "gt_positive_pairs"), "%.0f") + " |\n";
  return md;
}

std::string header(const json& r, const std::string& title) {
  return "## " + title + "\n\nModel `" + r["model"].get<std::string>() + "`, data `" + r["data"].get<std::string>() +
         "/3dmatch`, seed " + std::to_string(r["seed"].get<uint64_t>()) + (r["full"].get<bool>() ? ", --full" : "") +
         ". Converged runs: inner loops "
         "until both half-steps change the potentials by < " + sci(at(r, "converged.inner_tol")) + " (cap " +
         num(at(r, "converged.inner_cap"), "%.0f") + " half-steps).\n\n" + problems_table(r) + "\n";
}

std::string convergence_md(const json& r) {
  std::string md = "## (a) Convergence of Algorithm 1 on the coarse problems\n\n";
  md += "Means over the pairs. residual: max change of log_u / log_v by one more half-step at the end (log units; 0 at "
        "the inner fixed point). marg. dev: (|Gamma 1 - mu_p|_1 + |Gamma^T 1 - mu_q|_1) / (sum mu_p + sum mu_q) (not 0 "
        "at the optimum: the marginals are KL-relaxed). objective: Eq. rotp at the final xi2. prox KL: KL(Gamma^K+1 | "
        "Gamma^K) of the last outer step (0 at an outer fixed point). IR: mutual-NN superpoint matches with GT patch "
        "overlap o_ij >= " + num(at(r, "pos_overlap"), "%.2f") + " (IR), o_ij > 0 (PIR), node distance under T_gt < " +
        num(at(r, "dist_radius"), "%.2f") + " m (IR dist). agreement: Jaccard index of the match set with the reference "
        "(the longest ramp, converged inner loops).\n\n";
  md += "| run | residual | marg. dev | objective | prox KL | inner steps | matches | IR | PIR | IR dist | agreement | time (s) |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& [label, rs] : group_by(r["a"], "label"))
    md += "| " + label + " | " + sci(mean(rs, "inner_residual_last")) + " | " + num(mean(rs, "marginal_dev")) + " | " +
          num(mean(rs, "objective")) + " | " + sci(mean(rs, "prox_kl_last")) + " | " + num(mean(rs, "inner_steps_total"), "%.0f") +
          " | " + num(mean(rs, "matches"), "%.1f") + " | " + num(mean(rs, "ir_overlap"), "%.3f") + " | " +
          num(mean(rs, "pir"), "%.3f") + " | " + num(mean(rs, "ir_dist"), "%.3f") + " | " + num(mean(rs, "agreement"), "%.3f") +
          " | " + num(mean(rs, "seconds"), "%.3f") + " |\n";
  md += "\nPer pair, the paper's iteration counts against converged inner loops:\n\n"
        "| pair | run | residual | objective | matches | IR | PIR | IR dist | agreement |\n|---|---|---|---|---|---|---|---|---|\n";
  for (const json& j : r["a"]) {
    const std::string l = j["label"];
    if (l != "paper" && l != "inner=converged") continue;
    md += "| " + j["pair"].get<std::string>() + " | " + l + " | " + sci(at(j, "inner_residual_last")) + " | " +
          num(at(j, "objective")) + " | " + num(at(j, "matches"), "%.0f") + " | " + num(at(j, "ir_overlap"), "%.3f") + " | " +
          num(at(j, "pir"), "%.3f") + " | " + num(at(j, "ir_dist"), "%.3f") + " | " + num(at(j, "agreement"), "%.3f") + " |\n";
  }
  md += "\n![residual](a_residual_vs_inner.png) ![IR](a_ir_vs_inner.png) ![objective](a_objective_vs_inner.png) "
        "![history](a_history_residual.png)\n\n";
  return md;
}

std::string gradient_table(const std::vector<std::pair<std::string, std::vector<json>>>& groups) {
  std::string md =
      "| run | residual | cos(U,I) Cpq | abs(I)/abs(U) Cpq | cos(U,I) mu | abs(I)/abs(U) mu | cos(U,I) Cp,Cq | cos(U,R) Cpq | "
      "cos(I,R) Cpq | cos(E,R) Cpq | cos(U,R) mu | cos(I,R) mu | cos(E,R) mu | min cos(U,I) Cpq |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& [label, rs] : groups)
    md += "| " + label + " | " + sci(mean(rs, "inner_residual")) + " | " + num(mean(rs, "unrolled_vs_implicit.cost.cos")) +
          " | " + num(mean(rs, "unrolled_vs_implicit.cost.ratio")) + " | " + num(mean(rs, "unrolled_vs_implicit.marginals.cos")) +
          " | " + num(mean(rs, "unrolled_vs_implicit.marginals.ratio")) + " | " +
          num(mean(rs, "unrolled_vs_implicit.structure.cos")) + " | " + num(mean(rs, "unrolled_vs_ref.cost.cos")) + " | " +
          num(mean(rs, "implicit_vs_ref.cost.cos")) + " | " + num(mean(rs, "envelope_vs_ref.cost.cos")) + " | " +
          num(mean(rs, "unrolled_vs_ref.marginals.cos")) + " | " + num(mean(rs, "implicit_vs_ref.marginals.cos")) + " | " +
          num(mean(rs, "envelope_vs_ref.marginals.cos")) + " | " + num(minimum(rs, "unrolled_vs_implicit.cost.cos")) + " |\n";
  return md;
}

std::string gradients_md(const json& r) {
  std::string md = "## (b) Gradients through the coupled OT layer\n\n";
  md += "U = unrolled (exact reverse mode of the iterations run), I = implicit (each inner solve differentiated at its "
        "fixed point, outer steps chained), E = envelope (last proximal step, centre fixed), R = implicit gradient of the "
        "solver with converged inner loops at the same N_O (the gradient of the converged layer). Losses: `random` L = "
        "<W, Gamma>, W_ij ~ N(0, 1) fixed by the seed; `overlap` L = -<O, Gamma>, O the ground-truth patch overlap. "
        "Gradients w.r.t. the feature cost Cpq, the marginals [mu_p; mu_q] (the overlap scores) and the structure costs "
        "[Cp; Cq]. cos: cosine similarity; abs(I)/abs(U): norm ratio. Means over pairs (last column: the worst pair).\n\n";
  for (const std::string loss : {"random", "overlap"}) {
    md += "### Loss `" + loss + "`: as the iteration count grows (other count at the paper's value)\n\n";
    md += gradient_table(group_by(r["b"]["iters"], "label", "loss", loss)) + "\n";
    md += "### Loss `" + loss + "`: eps x tau at the paper's iteration counts\n\n";
    md += gradient_table(group_by(r["b"]["eps_tau"], "label", "loss", loss)) + "\n";
  }
  md += "### Directional finite differences (first pair)\n\nCentral differences of L along a random direction D of Cpq "
        "(D_ij ~ N(0, 1)) and of the marginals (D_i ~ mu_i N(0, 1)), step " + sci(r["b"]["fd"].empty() ? NAN : at(r["b"]["fd"][0], "h")) +
        ", against <grad, D> of each mode.\n\n| loss | solver | FD Cpq | U | I | E | FD mu | U | I | E |\n|---|---|---|---|---|---|---|---|---|---|\n";
  for (const json& j : r["b"]["fd"])
    md += "| " + j["loss"].get<std::string>() + " | " + j["label"].get<std::string>() + " | " + sci(at(j, "fd_cost")) + " | " +
          sci(at(j, "unrolled.cost")) + " | " + sci(at(j, "implicit.cost")) + " | " + sci(at(j, "envelope.cost")) + " | " +
          sci(at(j, "fd_marginals")) + " | " + sci(at(j, "unrolled.marginals")) + " | " + sci(at(j, "implicit.marginals")) +
          " | " + sci(at(j, "envelope.marginals")) + " |\n";
  md += "\n![cos vs N_I](b_cos_vs_inner.png) ![ratio vs N_I](b_ratio_vs_inner.png) ![cos vs N_O](b_cos_vs_outer.png) "
        "![ratio vs N_O](b_ratio_vs_outer.png) ![eps x tau](b_eps_tau.png)\n\n";
  return md;
}

std::string cost_md(const json& r) {
  std::string md = "## (c) Time and peak memory of each gradient mode\n\n";
  md += "Point-level problems of the first pair: n stage-0 points per cloud (seeded subset) with the model's 32-d "
        "descriptors and per-point overlap scores, the studied solver options (--solver: the paper's, or the model's fine level). One thread. peak: growth of "
        "the process's peak resident memory over forward + backward (VmHWM after a reset via /proc/self/clear_refs). "
        "trace: the log-plan checkpoints the forward keeps for the backward. s: checkpoint interval.\n\n"
        "| n | N x M | mode | forward (s) | backward (s) | total (s) | peak (MB) | trace (MB) |\n|---|---|---|---|---|---|---|---|\n";
  for (const json& j : r["c"])
    md += "| " + num(at(j, "n"), "%.0f") + " | " + num(at(j, "N"), "%.0f") + " x " + num(at(j, "M"), "%.0f") + " | " +
          j["mode"].get<std::string>() + " | " + num(at(j, "forward_s"), "%.3f") + " | " + num(at(j, "backward_s"), "%.3f") +
          " | " + num(at(j, "total_s"), "%.3f") + " | " + num(at(j, "peak_mb"), "%.1f") + " | " + num(at(j, "trace_mb"), "%.1f") + " |\n";
  md += "\n![time](c_time.png) ![memory](c_memory.png)\n";
  return md;
}


// ---------------------------------------------------------------- plots

// The number after `prefix` in a label ("inner=100" -> 100); NaN when the label does not start so.
double label_value(const std::string& label, const std::string& prefix) {
  if (label.compare(0, prefix.size(), prefix) != 0) return std::numeric_limits<double>::quiet_NaN();
  const std::string rest = label.substr(prefix.size());
  if (rest.empty() || !std::isdigit(static_cast<unsigned char>(rest[0]))) return std::numeric_limits<double>::quiet_NaN();
  return std::stod(rest);
}

// y = mean over pairs of `path` against x = the number in the label, over labels "prefix<number>"
// only (labels with a ',' are other sweeps); points with a non-finite or (log) non-positive y dropped.
PlotSeries sweep_series(const std::vector<std::pair<std::string, std::vector<json>>>& groups, const std::string& prefix,
                        const std::string& path, const std::string& name, bool positive = false) {
  PlotSeries s;
  s.name = name;
  for (const auto& [label, rs] : groups) {
    const double x = label_value(label, prefix);
    if (!std::isfinite(x)) continue;
    if (label.find(',') != std::string::npos) continue;
    const double y = mean(rs, path);
    if (!std::isfinite(y) || (positive && y <= 0)) continue;
    s.x.push_back(x);
    s.y.push_back(y);
  }
  return s;
}

// A horizontal reference line at y over [x0, x1].
PlotSeries hline(const std::string& name, double x0, double x1, double y, int color) {
  PlotSeries s;
  s.name = name;
  s.x = {x0, x1};
  s.y = {y, y};
  s.style.dashed = true;
  s.style.marker = PlotMarker::kNone;
  s.style.color = color;
  return s;
}

void write_plot(PlotSpec spec, const std::string& path) {
  std::vector<PlotSeries> kept;
  for (auto& s : spec.series)
    if (!s.y.empty()) kept.push_back(std::move(s));
  if (kept.empty()) return;
  spec.series = std::move(kept);
  plot_write_png(spec, path);
}

void plot_convergence(const json& r, const std::string& out) {
  const auto g = group_by(r["a"], "label");
  double ref_ir = NAN, conv_ir = NAN, conv_obj = NAN;
  for (const auto& [label, rs] : g) {
    if (label.rfind("reference", 0) == 0) ref_ir = mean(rs, "ir_overlap");
    if (label == "inner=converged") {
      conv_ir = mean(rs, "ir_overlap");
      conv_obj = mean(rs, "objective");
    }
  }
  const PlotSeries res = sweep_series(g, "inner=", "inner_residual_last", "inner residual (log units)", true);
  if (res.x.empty()) return;
  const double x0 = res.x.front(), x1 = res.x.back();
  PlotSpec a;
  a.title = "(a) inner fixed-point residual at the end of Algorithm 1";
  a.xlabel = "N_I (inner half-steps per outer step), N_O = paper";
  a.ylabel = "residual, mean over pairs";
  a.log_x = a.log_y = true;
  a.series = {res, sweep_series(g, "inner=", "marginal_dev", "marginal deviation (rel. L1)", true)};
  write_plot(a, out + "/a_residual_vs_inner.png");

  PlotSpec b;
  b.title = "(a) IR of the mutual-NN superpoint matches";
  b.xlabel = "N_I (inner half-steps per outer step), N_O = paper";
  b.ylabel = "inlier ratio, mean over pairs";
  b.log_x = true;
  b.y_min = 0;
  b.series = {sweep_series(g, "inner=", "ir_overlap", "IR (o_ij >= 0.1)"), sweep_series(g, "inner=", "pir", "PIR (o_ij > 0)"),
              sweep_series(g, "inner=", "ir_dist", "IR dist"), hline("IR, converged inner", x0, x1, conv_ir, 0),
              hline("IR, reference", x0, x1, ref_ir, 3)};
  if (!std::isfinite(conv_ir)) b.series.pop_back(), b.series.pop_back();
  double top = 0;  // headroom above the data for the legend
  for (const PlotSeries& s : b.series)
    for (double y : s.y) top = std::max(top, y);
  if (top > 0) b.y_max = 1.6 * top;
  b.legend = PlotLegend::kTopRight;
  write_plot(b, out + "/a_ir_vs_inner.png");

  PlotSpec c;
  c.title = "(a) objective (Eq. rotp at the final xi2)";
  c.xlabel = "N_I (inner half-steps per outer step), N_O = paper";
  c.ylabel = "objective, mean over pairs";
  c.log_x = true;
  c.series = {sweep_series(g, "inner=", "objective", "objective"), hline("converged inner", x0, x1, conv_obj, 1)};
  write_plot(c, out + "/a_objective_vs_inner.png");

  // Outer-step history of the first pair: paper counts vs converged inner loops.
  PlotSpec h;
  h.title = "(a) per outer step, first pair";
  h.xlabel = "outer step k";
  h.ylabel = "inner residual after the step (log units)";
  h.log_y = true;
  h.legend = PlotLegend::kTopRight;
  h.y_max = 1e4;  // room for the legend above the paper run
  for (const json& j : r["a"]) {
    if (j["pair"] != r["a"][0]["pair"] || !j.contains("history")) continue;
    PlotSeries s;
    s.name = j["label"].get<std::string>();
    for (const json& d : j["history"]) {
      const double v = at(d, "res");
      if (v > 0) {
        s.x.push_back(at(d, "k"));
        s.y.push_back(v);
      }
    }
    h.series.push_back(s);
  }
  write_plot(h, out + "/a_history_residual.png");
}

void plot_gradients(const json& r, const std::string& out) {
  const auto g = group_by(r["b"]["iters"], "label", "loss", "random");
  for (const std::string axis : {"inner", "outer"}) {
    const std::string pre = axis + "=";
    PlotSpec c;
    c.title = "(b) gradient agreement vs N_" + std::string(axis == "inner" ? "I" : "O") + " (loss <W, Gamma>)";
    c.xlabel = axis == "inner" ? "N_I (inner half-steps per outer step), N_O = paper" : "N_O (outer steps), N_I = paper";
    c.ylabel = "cosine similarity, mean over pairs";
    c.log_x = true;
    c.y_min = -1;
    c.y_max = 1;
    c.series = {sweep_series(g, pre, "unrolled_vs_implicit.cost.cos", "cos(U, I) dCpq"),
                sweep_series(g, pre, "unrolled_vs_implicit.marginals.cos", "cos(U, I) dmu"),
                sweep_series(g, pre, "unrolled_vs_ref.cost.cos", "cos(U, R) dCpq"),
                sweep_series(g, pre, "implicit_vs_ref.cost.cos", "cos(I, R) dCpq"),
                sweep_series(g, pre, "envelope_vs_ref.cost.cos", "cos(E, R) dCpq")};
    c.legend = PlotLegend::kBottomRight;
    write_plot(c, out + "/b_cos_vs_" + axis + ".png");

    PlotSpec n;
    n.title = "(b) gradient norm ratio vs N_" + std::string(axis == "inner" ? "I" : "O") + " (loss <W, Gamma>)";
    n.xlabel = c.xlabel;
    n.ylabel = "norm ratio, mean over pairs";
    n.log_x = n.log_y = true;
    n.series = {sweep_series(g, pre, "unrolled_vs_implicit.cost.ratio", "|I| / |U| dCpq", true),
                sweep_series(g, pre, "unrolled_vs_implicit.marginals.ratio", "|I| / |U| dmu", true),
                sweep_series(g, pre, "unrolled_vs_ref.cost.ratio", "|U| / |R| dCpq", true),
                sweep_series(g, pre, "envelope_vs_ref.cost.ratio", "|E| / |R| dCpq", true)};
    write_plot(n, out + "/b_ratio_vs_" + axis + ".png");
  }
  // eps x tau: grouped bars.
  const auto et = group_by(r["b"]["eps_tau"], "label", "loss", "random");
  PlotSpec b;
  b.title = "(b) gradient agreement across eps and tau (paper N_O, N_I; loss <W, Gamma>)";
  b.ylabel = "cosine similarity, mean over pairs";
  b.y_min = -1;
  b.y_max = 1;
  PlotSeries sc{"cos(U, I) dCpq", {}, {}, {}}, sm{"cos(U, I) dmu", {}, {}, {}}, sr{"cos(U, R) dCpq", {}, {}, {}};
  for (const auto& [label, rs] : et) {
    b.categories.push_back(label);
    sc.y.push_back(mean(rs, "unrolled_vs_implicit.cost.cos"));
    sm.y.push_back(mean(rs, "unrolled_vs_implicit.marginals.cos"));
    sr.y.push_back(mean(rs, "unrolled_vs_ref.cost.cos"));
  }
  if (!b.categories.empty()) {
    b.series = {sc, sm, sr};
    b.width = 1200;
    plot_write_png(b, out + "/b_eps_tau.png");
  }
}

void plot_cost(const json& r, const std::string& out) {
  const auto g = group_by(r["c"], "mode");
  PlotSpec t, m;
  t.title = "(c) forward + backward time vs problem size (1 thread)";
  m.title = "(c) peak memory growth vs problem size";
  t.xlabel = m.xlabel = "n points per cloud (N = M = n)";
  t.ylabel = "seconds";
  m.ylabel = "MB";
  t.log_x = t.log_y = m.log_x = m.log_y = true;
  for (const auto& [mode, rs] : g) {
    PlotSeries st{mode, {}, {}, {}}, sm{mode, {}, {}, {}};
    for (const json& j : rs) {
      if (at(j, "total_s") > 0) st.x.push_back(at(j, "n")), st.y.push_back(at(j, "total_s"));
      if (at(j, "peak_mb") > 0) sm.x.push_back(at(j, "n")), sm.y.push_back(at(j, "peak_mb"));
    }
    t.series.push_back(st);
    m.series.push_back(sm);
  }
  t.legend = m.legend = PlotLegend::kTopLeft;
  write_plot(t, out + "/c_time.png");
  write_plot(m, out + "/c_memory.png");
}

}  // namespace

std::string study_report_write(const json& result, const std::string& out) {
  std::string md = header(result, "OT study: the coupled OT layer on a trained model's real problems");
  if (result.contains("a")) {
    md += convergence_md(result);
    plot_convergence(result, out);
  }
  if (result.contains("b")) {
    md += gradients_md(result);
    plot_gradients(result, out);
  }
  if (result.contains("c")) {
    md += cost_md(result);
    plot_cost(result, out);
  }
  return md;
}

}  // namespace cotreg
