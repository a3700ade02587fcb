#include "experiments/ot_study/convergence.h"

#include <algorithm>

namespace cotreg {

using json = nlohmann::json;

json ot_study_options_json(const ot::CoupledOtOptions& o) {
  return {{"eps", o.eps},
          {"tau", o.tau},
          {"xi1", o.xi1},
          {"xi2", o.xi2},
          {"n_outer", o.n_outer},
          {"n_inner", o.n_inner},
          {"outer_count", o.resolved_outer_count()},
          {"inner_tol", o.inner_tol}};
}

std::set<std::pair<int, int>> ot_study_match_set(const json& list) {
  std::set<std::pair<int, int>> s;
  for (const json& m : list) s.insert({m[0].get<int>(), m[1].get<int>()});
  return s;
}

double ot_study_agreement(const std::set<std::pair<int, int>>& a,
                          const std::set<std::pair<int, int>>& b) {
  int inter = 0;
  for (const auto& m : a) inter += b.count(m);
  const size_t uni = a.size() + b.size() - inter;
  return uni ? double(inter) / double(uni) : 1.0;
}

json ot_study_convergence_run(const CoarseTruth& truth, const TracedForward& f,
                              const std::set<std::pair<int, int>>* ref, bool with_history) {
  const ot::CoupledOtOptions& opt = f.options;
  const ot::CoupledOtResult<double>& r = f.result;
  const auto matches = ot::extract_mutual(r.log_plan, ot::PlanScale::Log);
  const MatchQuality q = ot_study_match_quality(matches, truth);
  const ot::CoupledOuterDiag& last = r.history.back();
  double res_max = 0;
  int inner_total = 0, capped = 0;
  for (const auto& h : r.history) {
    res_max = std::max({res_max, h.res_u, h.res_v});
    inner_total += h.inner_steps;
    capped += h.inner_steps >= opt.n_inner;
  }
  json list = json::array();
  for (const auto& m : matches) list.push_back({m.i, m.j});
  json j = {{"options", ot_study_options_json(opt)},
            {"inner_residual_last", std::max(last.res_u, last.res_v)},
            {"inner_residual_max", res_max},
            {"marginal_dev", (last.row_l1 + last.col_l1) / (r.mu.sum() + r.nu.sum())},
            {"objective", last.E_xi2_end},
            {"objective_entropic", last.E_entropic},
            {"prox_kl_last", last.prox_kl},
            {"mass", last.mass},
            {"inner_steps_total", inner_total},
            {"outer_steps_at_cap", capped},
            {"matches", q.matches},
            {"match_list", list},
            {"ir_overlap", q.ir_overlap},
            {"pir", q.pir},
            {"ir_dist", q.ir_dist},
            {"seconds", f.seconds}};
  const auto mine = ot_study_match_set(list);
  j["agreement"] = ot_study_agreement(mine, ref ? *ref : mine);
  if (with_history) {
    json h = json::array();
    for (const auto& d : r.history)
      h.push_back({{"k", d.k},
                   {"xi2", d.xi2},
                   {"res", std::max(d.res_u, d.res_v)},
                   {"objective", d.E_xi2_end},
                   {"E", d.E},
                   {"prox_kl", d.prox_kl},
                   {"row_l1", d.row_l1},
                   {"col_l1", d.col_l1},
                   {"inner_steps", d.inner_steps}});
    j["history"] = h;
  }
  return j;
}

}  // namespace cotreg
