// ot_study: the OT-gradient study of issue 7 on real superpoint problems of a trained model.
//
//   (a) convergence of Algorithm 1 at the paper's settings (--solver paper, the default; --solver model:
//       the model file's own) vs run to convergence:
//       inner fixed-point residual, marginal deviation, objective, outer movement, IR of the
//       mutual-NN matches;
//   (b) gradients through the layer: unrolled vs implicit vs envelope (ot/coupled_grad.h) as N_I
//       and N_O grow, across eps x tau, against the implicit gradient of the converged solver, plus
//       a directional finite-difference check;
//   (c) time and peak memory of each gradient mode as the problem grows (real point-level
//       problems of n points per cloud).
//
// build/experiment_ot_study (the experiments framework, experiments/common/experiment.h): writes
// experiments/results/ot-study/{results.md, results.json, items.jsonl, run.json, *.png}; finished
// units are not recomputed (--fresh starts over). See experiments/README.md ("ot-study").
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <set>
#include <sys/stat.h>
#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include "common/check.h"
#include "common/rng.h"
#include "experiments/ot_study/convergence.h"
#include "experiments/ot_study/items.h"
#include "experiments/ot_study/ot_grad.h"
#include "experiments/ot_study/ot_problem.h"
#include "experiments/ot_study/study_report.h"
#include "pipeline/geometry/transform.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/io/datasets.h"
#include "pipeline/io/file_util.h"
#include "pipeline/model/model_io.h"
#include "pipeline/model/register_learned.h"

namespace cotreg {
namespace {

using json = nlohmann::json;
using MatD = ot::Mat<double>;
using ot::GradMode;

struct StudyArgs {
  std::string data, model, out;
  std::string parts = "abc";
  bool full = false;
  int limit = 0;
  uint64_t seed = 0;
  double tol = 1e-9;       // inner tolerance of "run to convergence" (log units)
  int inner_cap = 100000;  // its half-step cap
  // The solver settings studied on the model's problems: "paper" (default) Algorithm 1 at the
  // paper's eps 1e-3, tau 5, N_O 20, N_I 100; "model" the options the model file stores (v2ts:
  // tau 0.05, chosen on held-out crops). The problems (costs, marginals) are the model's either way.
  std::string solver = "paper";
};

// The paper's solver (ot::CoupledOtOptions::paper()) with the model's SM switch (xi2 = 0 when off).
ot::CoupledOtOptions paper_solver(const CotregConfig& c) {
  ot::CoupledOtOptions o = ot::CoupledOtOptions::paper();
  if (!c.structural_matching) o.xi2 = 0.0;
  return o;
}

// The sweeps; --full widens them.
struct Sweeps {
  std::vector<int> n_inner, n_outer, grad_inner, grad_outer, sizes;
  std::vector<double> eps = {1e-3, 1e-2, 5e-2}, tau = {1, 5, 25};
  bool const_schedule = false;  // (a): also the unramped schedule (Schedule::Const)
  int b_pairs = 2;              // (b) runs on the first b_pairs pairs
};
Sweeps sweeps_for(bool full) {
  Sweeps s;
  s.n_inner = {10, 25, 50, 100, 200, 500, 1000, 2000};
  s.n_outer = {20, 40};  // converged inner loops; the last is the reference
  s.grad_inner = {1, 2, 5, 10, 25, 50, 100, 200, 500, 1000};
  s.grad_outer = {1, 2, 5, 10, 20};
  s.sizes = {64, 128, 256, 512};
  if (full) {
    s.n_inner.push_back(5000);
    s.n_outer = {5, 10, 20, 40, 80};
    s.grad_inner.insert(s.grad_inner.end(), {2000, 5000});
    s.grad_outer.insert(s.grad_outer.end(), {40});
    s.sizes.insert(s.sizes.end(), {1024, 2048});
    s.const_schedule = true;
    s.b_pairs = 1 << 20;
  }
  return s;
}

struct StudyPair {
  std::string name, benchmark;
  OtProblem coarse;
  CoarseTruth truth;
};

std::string short_name(const std::string& p) {
  const auto k = p.find_last_of('/');
  std::string s = k == std::string::npos ? p : p.substr(k + 1);
  const auto d = s.find('.');
  return d == std::string::npos ? s : s.substr(0, d);
}

// opt with the iteration counts replaced; n_outer also sets the ramp length (outer_count -1:
// k = 0 .. N_O inclusive, as the model's options). tol > 0: inner loops to that tolerance.
ot::CoupledOtOptions iterations(ot::CoupledOtOptions opt, int n_outer, int n_inner, double tol) {
  opt.n_outer = n_outer;
  opt.n_inner = n_inner;
  opt.inner_tol = tol;
  return opt;
}

// Traced forwards of one pair, keyed by their options: parts (a) and (b) share them (the
// converged runs cost ~1e5 inner half-steps per outer step at eps = 1e-3).
struct ForwardCache {
  const OtProblem* problem = nullptr;
  std::map<std::string, TracedForward> runs;
  const TracedForward& get(const ot::CoupledOtOptions& opt) {
    const std::string key =
        ot_study_options_json(opt).dump() + (opt.schedule == ot::Schedule::Const ? "const" : "");
    auto it = runs.find(key);
    if (it == runs.end()) it = runs.emplace(key, ot_study_forward(*problem, opt)).first;
    return it->second;
  }
};

// ---------------------------------------------------------------- (a) convergence

void part_a(Experiment& rec, const StudyPair& sp, ForwardCache& cache, const StudyArgs& a, const Sweeps& sw, json& runs) {
  const ot::CoupledOtOptions& base = sp.coarse.options;
  auto add = [&](const std::string& label, const ot::CoupledOtOptions& opt, const std::set<std::pair<int, int>>* ref,
                 bool hist) -> json {
    const std::string key = "a/" + sp.name + "/" + label;
    const json stored = experiment_item_or(
        rec, key, [&] { return ot_study_convergence_run(sp.truth, cache.get(opt), ref, hist); });
    json j = stored;
    j.erase("match_list");
    j["pair"] = sp.name;
    j["benchmark"] = sp.benchmark;
    j["label"] = label;
    runs.push_back(j);
    std::fprintf(stderr, "  (a) %s %-40s IR %.3f residual %.2e\n", sp.name.c_str(), label.c_str(),
                 j["ir_overlap"].get<double>(), j["inner_residual_last"].get<double>());
    return stored;
  };
  // The reference: the longest ramp with every inner loop converged.
  const int ref_outer = sw.n_outer.back();
  const json ref = add("reference: outer=" + std::to_string(ref_outer) + ",inner=converged",
                        iterations(base, ref_outer, a.inner_cap, a.tol), nullptr, false);
  const auto ref_set = ot_study_match_set(ref["match_list"]);
  add("paper", base, &ref_set, true);
  for (int ni : sw.n_inner) add("inner=" + std::to_string(ni), iterations(base, base.n_outer, ni, 0.0), &ref_set, false);
  add("inner=converged", iterations(base, base.n_outer, a.inner_cap, a.tol), &ref_set, true);
  for (int no : sw.n_outer)
    if (no != base.n_outer && no != ref_outer)
      add("outer=" + std::to_string(no) + ",inner=converged", iterations(base, no, a.inner_cap, a.tol), &ref_set, false);
  if (sw.const_schedule) {
    ot::CoupledOtOptions cst = iterations(base, ref_outer, a.inner_cap, a.tol);
    cst.schedule = ot::Schedule::Const;  // no ramp: the proximal point method at xi2 throughout
    add("const-xi2,outer=" + std::to_string(ref_outer) + ",inner=converged", cst, &ref_set, false);
  }
}

// ---------------------------------------------------------------- (b) gradients

// The two fixed upstream gradients dL/dGamma: L_rand = <W, Gamma>, W_ij ~ N(0, 1) seeded;
// L_overlap = -<O, Gamma>, O the ground-truth patch overlap (mass on true superpoint pairs).
MatD upstream(const StudyPair& sp, const std::string& loss, uint64_t seed) {
  if (loss == "overlap") return -sp.truth.overlap;
  Rng rng(seed);
  MatD W(sp.coarse.rows(), sp.coarse.cols());
  for (long j = 0; j < W.cols(); ++j)
    for (long i = 0; i < W.rows(); ++i) W(i, j) = rng.normal();
  return W;
}

json comparison_json(const GradComparison& c) {
  auto one = [](const VecComparison& v) { return json{{"cos", v.cos}, {"ratio", v.ratio}}; };
  return {{"cost", one(c.cost)}, {"marginals", one(c.marginals)}, {"structure", one(c.structure)}};
}

// U, I, E at `opt`; R = implicit at the same N_O with converged inner loops. Ratios: |I|/|U|,
// |X|/|R|.
json gradient_point(const StudyPair& sp, ForwardCache& cache, const ot::CoupledOtOptions& opt, const MatD& dplan,
                    const StudyArgs& a) {
  const TracedForward& f = cache.get(opt);
  const TracedForward& fr = cache.get(iterations(opt, opt.n_outer, a.inner_cap, a.tol));
  const GradRun U = ot_study_backward(sp.coarse, f, dplan, GradMode::Unrolled);
  const GradRun I = ot_study_backward(sp.coarse, f, dplan, GradMode::Implicit);
  const GradRun E = ot_study_backward(sp.coarse, f, dplan, GradMode::Envelope);
  const GradRun R = ot_study_backward(sp.coarse, fr, dplan, GradMode::Implicit);
  int ref_capped = 0;
  for (const auto& h : fr.result.history) ref_capped += h.inner_steps >= a.inner_cap;
  return {{"options", ot_study_options_json(opt)},
          {"inner_residual", U.inner_residual},
          {"ref_inner_residual", R.inner_residual},
          {"ref_outer_steps_at_cap", ref_capped},
          {"loss", U.loss},
          {"unrolled_vs_implicit", comparison_json(ot_study_compare(U.grad, I.grad))},
          {"unrolled_vs_ref", comparison_json(ot_study_compare(R.grad, U.grad))},
          {"implicit_vs_ref", comparison_json(ot_study_compare(R.grad, I.grad))},
          {"envelope_vs_ref", comparison_json(ot_study_compare(R.grad, E.grad))},
          {"envelope_vs_unrolled", comparison_json(ot_study_compare(U.grad, E.grad))},
          {"norms",
           {{"unrolled_cost", U.grad.cost.norm()},
            {"implicit_cost", I.grad.cost.norm()},
            {"unrolled_marginals", U.grad.marginals.norm()},
            {"implicit_marginals", I.grad.marginals.norm()}}},
          {"backward_s",
           {{"unrolled", U.backward_s}, {"implicit", I.backward_s}, {"envelope", E.backward_s}}},
          {"forward_s", f.seconds}};
}

// <grad, D> against central differences of L along D (Cpq direction, then marginal direction).
json finite_difference_check(const StudyPair& sp, ForwardCache& cache, const ot::CoupledOtOptions& opt,
                             const MatD& dplan, uint64_t seed) {
  const OtProblem& p = sp.coarse;
  Rng rng(seed);
  MatD Dc(p.rows(), p.cols());
  for (long j = 0; j < Dc.cols(); ++j)
    for (long i = 0; i < Dc.rows(); ++i) Dc(i, j) = rng.normal();
  ot::Vec<double> Dm(p.rows()), Dn(p.cols());
  for (long i = 0; i < Dm.size(); ++i) Dm[i] = rng.normal() * p.mu[i];  // relative perturbation of mu
  for (long j = 0; j < Dn.size(); ++j) Dn[j] = rng.normal() * p.nu[j];
  auto loss = [&](const MatD& Cpq, const ot::Vec<double>& mu, const ot::Vec<double>& nu) {
    return (dplan.array() * ot::coupled_ot<double>(Cpq, p.Cp, p.Cq, mu, nu, opt).plan.array()).sum();
  };
  const double h = 1e-6;
  const double fd_cost = (loss(p.Cpq + h * Dc, p.mu, p.nu) - loss(p.Cpq - h * Dc, p.mu, p.nu)) / (2 * h);
  const double fd_marg = (loss(p.Cpq, p.mu + h * Dm, p.nu + h * Dn) - loss(p.Cpq, p.mu - h * Dm, p.nu - h * Dn)) / (2 * h);
  const ot::Vec<double> Dc_flat = Eigen::Map<const ot::Vec<double>>(Dc.data(), Dc.size());
  ot::Vec<double> Dmn(Dm.size() + Dn.size());
  Dmn << Dm, Dn;
  json j = {{"options", ot_study_options_json(opt)},
            {"fd_cost", fd_cost},
            {"fd_marginals", fd_marg},
            {"h", h}};
  const TracedForward& f = cache.get(opt);
  for (GradMode m : {GradMode::Unrolled, GradMode::Implicit, GradMode::Envelope}) {
    const GradRun g = ot_study_backward(p, f, dplan, m);
    j[ot::to_string(m)] = {{"cost", g.grad.cost.dot(Dc_flat)}, {"marginals", g.grad.marginals.dot(Dmn)}};
  }
  return j;
}

void part_b(Experiment& rec, const StudyPair& sp, size_t pi, ForwardCache& cache, const StudyArgs& a, const Sweeps& sw,
            json& out) {
  const ot::CoupledOtOptions& base = sp.coarse.options;
  for (const std::string loss : {"random", "overlap"}) {
    const MatD dplan = upstream(sp, loss, a.seed * 1000003ull + pi);
    auto add = [&](const char* list, const std::string& label, const ot::CoupledOtOptions& opt) {
      const std::string key = "b/" + sp.name + "/" + loss + "/" + label;
      json j = experiment_item_or(rec, key, [&] { return gradient_point(sp, cache, opt, dplan, a); });
      j["pair"] = sp.name;
      j["loss"] = loss;
      j["label"] = label;
      out[list].push_back(j);
      std::fprintf(stderr, "  (b) %s %-7s %-22s cos(U,I) Cpq %.4f mu %.4f\n", sp.name.c_str(), loss.c_str(), label.c_str(),
                   j["unrolled_vs_implicit"]["cost"]["cos"].get<double>(),
                   j["unrolled_vs_implicit"]["marginals"]["cos"].get<double>());
    };
    for (int ni : sw.grad_inner) add("iters", "inner=" + std::to_string(ni), iterations(base, base.n_outer, ni, 0.0));
    for (int no : sw.grad_outer) add("iters", "outer=" + std::to_string(no), iterations(base, no, base.n_inner, 0.0));
    for (double eps : sw.eps)
      for (double tau : sw.tau) {
        ot::CoupledOtOptions o = base;
        o.eps = eps;
        o.tau = tau;
        char label[64];
        std::snprintf(label, sizeof label, "eps=%g,tau=%g", eps, tau);
        add("eps_tau", label, o);
      }
    if (pi == 0) {
      for (const bool converged : {false, true}) {
        const ot::CoupledOtOptions o = converged ? iterations(base, base.n_outer, a.inner_cap, a.tol) : base;
        const std::string label = converged ? "inner=converged" : "paper";
        json j = experiment_item_or(rec, "b/fd/" + sp.name + "/" + loss + "/" + label,
                             [&] { return finite_difference_check(sp, cache, o, dplan, a.seed + 7); });
        j["pair"] = sp.name;
        j["loss"] = loss;
        j["label"] = label;
        out["fd"].push_back(j);
      }
    }
  }
}

// ---------------------------------------------------------------- (c) cost

json part_c(Experiment& rec, const CotregModel& model, const CotregForward& fwd, const std::string& pair,
            const StudyArgs& a, const Sweeps& sw) {
  json runs = json::array();
  for (int n : sw.sizes) {
    OtProblem p = ot_study_point_problem(model, fwd, n, a.seed + 17);
    if (a.solver == "paper") p.options = paper_solver(model.config);
    const ot::CoupledOtOptions& opt = p.options;
    const int count = opt.resolved_outer_count();
    const int s_sqrt = std::max(1, static_cast<int>(std::lround(std::sqrt(double(count)))));
    Rng rng(a.seed + 23);
    MatD dplan(p.rows(), p.cols());
    for (long j = 0; j < dplan.cols(); ++j)
      for (long i = 0; i < dplan.rows(); ++i) dplan(i, j) = rng.normal();
    struct Mode {
      std::string label;
      bool backward;
      GradMode mode;
      int s;
    };
    const std::vector<Mode> modes = {{"forward only", false, GradMode::Unrolled, 1},
                                     {"unrolled (s=1)", true, GradMode::Unrolled, 1},
                                     {"unrolled (s=" + std::to_string(s_sqrt) + ")", true, GradMode::Unrolled, s_sqrt},
                                     {"implicit", true, GradMode::Implicit, 1},
                                     {"envelope", true, GradMode::Envelope, 1}};
    for (const Mode& m : modes) {
      const std::string key = "c/" + pair + "/n=" + std::to_string(n) + "/" + m.label;
      json j = experiment_item_or(rec, key, [&] {
        const GradRun g = m.backward ? ot_study_gradient(p, opt, dplan, m.mode, m.s, true) : ot_study_forward_only(p, opt, true);
        return json{{"N", p.rows()},
                    {"M", p.cols()},
                    {"forward_s", g.forward_s},
                    {"backward_s", g.backward_s},
                    {"total_s", g.forward_s + g.backward_s},
                    {"peak_mb", g.peak_mb},
                    {"trace_mb", g.trace_mb},
                    {"options", ot_study_options_json(opt)}};
      });
      j["pair"] = pair;
      j["n"] = n;
      j["mode"] = m.label;
      runs.push_back(j);
      std::fprintf(stderr, "  (c) n=%-5d %-16s %.3f s  peak %.1f MB\n", n, m.label.c_str(), j["total_s"].get<double>(),
                   j["peak_mb"].get<double>());
    }
  }
  return runs;
}

// ---------------------------------------------------------------- main

int run(Experiment& rec, const StudyArgs& a) {
  COTREG_CHECK(a.parts.find_first_not_of("abc") == std::string::npos && !a.parts.empty(),
               "--parts must be letters of 'abc', got '" << a.parts << "'");
  COTREG_CHECK(!a.model.empty(), "--model: no model file (and none in models/)");
  const auto t_start = std::chrono::steady_clock::now();
  const CotregModel model = cotreg_model_load(a.model);
  const Dataset ds = dataset_open(a.data + "/3dmatch");
  size_t n = ds.pairs.size();
  if (a.limit > 0) n = std::min<size_t>(n, a.limit);
  COTREG_CHECK(n > 0, a.data << "/3dmatch: no pairs");
  const Sweeps sw = sweeps_for(a.full);

  std::vector<StudyPair> pairs;
  json problems = json::array();
  CotregForward first_fwd;
  std::string first_name;
  for (size_t i = 0; i < n; ++i) {
    const PairEntry& e = ds.pairs[i];
    StudyPair sp;
    sp.name = short_name(e.source) + "->" + short_name(e.target);
    sp.benchmark = e.benchmark;
    std::fprintf(stderr, "[%zu/%zu] forward %s\n", i + 1, n, sp.name.c_str());
    COTREG_CHECK(e.has_gt, e.source << ": the pair has no ground truth");
    const LocalCloud src_file = cloud_read_local(e.source), tgt_file = cloud_read_local(e.target);
    const PointCloud src = register_learned_voxelise(model, src_file.cloud);
    const PointCloud tgt = register_learned_voxelise(model, tgt_file.cloud);
    ag::Tape tape;
    ag::NoGradGuard no_grad(tape);
    CotregForward f = cotreg_forward(tape, model, src.points, tgt.points, sp.name);
    sp.coarse = ot_study_coarse_problem(model, f);
    if (a.solver == "paper") sp.coarse.options = paper_solver(model.config);
    sp.truth =
        ot_study_coarse_truth(model, f, transform_to_local(e.T, src_file.origin, tgt_file.origin));
    problems.push_back(
        {{"pair", sp.name},
         {"benchmark", sp.benchmark},
         {"N", sp.coarse.rows()},
         {"M", sp.coarse.cols()},
         {"points", {f.n_src, f.n_tgt}},
         {"mu_mean", sp.coarse.mu.mean()},
         {"nu_mean", sp.coarse.nu.mean()},
         {"gt_positive_pairs", (sp.truth.overlap.array() >= sp.truth.pos_overlap).count()},
         {"options", ot_study_options_json(sp.coarse.options)}});
    if (i == 0) {
      first_fwd = std::move(f);
      first_name = sp.name;
    }
    pairs.push_back(std::move(sp));
  }

  json result = {{"model", a.model}, {"data", a.data}, {"full", a.full}, {"seed", a.seed},
                 {"converged", {{"inner_tol", a.tol}, {"inner_cap", a.inner_cap}}},
                 {"dist_radius", pairs.front().truth.dist_radius}, {"pos_overlap", pairs.front().truth.pos_overlap},
                 {"problems", problems}};
  json runs_a = json::array(), runs_b = {{"iters", json::array()}, {"eps_tau", json::array()}, {"fd", json::array()}};
  for (size_t pi = 0; pi < pairs.size(); ++pi) {
    ForwardCache cache;
    cache.problem = &pairs[pi].coarse;
    if (a.parts.find('a') != std::string::npos) part_a(rec, pairs[pi], cache, a, sw, runs_a);
    if (a.parts.find('b') != std::string::npos && static_cast<int>(pi) < sw.b_pairs)
      part_b(rec, pairs[pi], pi, cache, a, sw, runs_b);
  }
  if (a.parts.find('a') != std::string::npos) result["a"] = runs_a;
  if (a.parts.find('b') != std::string::npos) result["b"] = runs_b;
  if (a.parts.find('c') != std::string::npos) result["c"] = part_c(rec, model, first_fwd, first_name, a, sw);
  result["run"] = {{"command", experiment_command_line(rec)}, {"commit", experiment_git_commit()}};
  result["wall_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  const std::string md = study_report_write(result, a.out);
  for (const char* part : {"a", "b", "c"}) result.erase(part);  // the items hold them
  experiment_write_results(rec, md, result);
  std::printf("wrote %s/results.md, results.json and the plots\n", a.out.c_str());
  return 0;
}

}  // namespace
}  // namespace cotreg

int main(int argc, char** argv) {
  cotreg::StudyArgs a;
  cotreg::ExperimentDef def;
  def.name = "ot-study";
  def.description = "OT-gradient study (issue 7): convergence, gradients and cost of the coupled OT layer";
  def.add_options = [&](CLI::App& app) {
    app.add_option("--parts", a.parts, "which parts to run: any of a, b, c")->capture_default_str();
    app.add_option("--tol", a.tol, "inner tolerance of the converged runs")->capture_default_str();
    app.add_option("--inner-cap", a.inner_cap, "half-step cap of the converged runs")->capture_default_str();
    app.add_option("--solver", a.solver, "solver settings studied: paper (eps 1e-3, tau 5, N_O 20, N_I 100) or model (the model file's)")
        ->check(CLI::IsMember({"paper", "model"}))
        ->capture_default_str();
  };
  def.config = [&] {
    return nlohmann::json{{"parts", a.parts}, {"inner_tol", a.tol}, {"inner_cap", a.inner_cap}, {"solver", a.solver}};
  };
  def.run = [&](cotreg::Experiment& e) {
    a.data = e.args.data_dir;
    a.model = e.args.model_path;
    a.out = e.dir;
    a.full = e.args.full;
    a.limit = e.args.limit;
    a.seed = e.args.seed;
    return cotreg::run(e, a);
  };
  return cotreg::experiment_main(argc, argv, def);
}
