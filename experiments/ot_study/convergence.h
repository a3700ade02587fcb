// Part (a) of the OT-gradient study (ot_study.cc): the record of one traced forward of Algorithm 1
// on a coarse problem, with the agreement of its matches with the reference run's.
#pragma once

#include <nlohmann/json.hpp>
#include <set>
#include <utility>

#include "experiments/ot_study/ot_grad.h"
#include "experiments/ot_study/ot_problem.h"

namespace cotreg {

// The solver options as the study's records store them (also the forward cache's key).
nlohmann::json ot_study_options_json(const ot::CoupledOtOptions& o);

// The (i, j) pairs of a record's "match_list".
std::set<std::pair<int, int>> ot_study_match_set(const nlohmann::json& list);

// |a ∩ b| / |a ∪ b| (1 when both are empty).
double ot_study_agreement(const std::set<std::pair<int, int>>& a,
                          const std::set<std::pair<int, int>>& b);

// One run of part (a): "inner_residual_last" / "inner_residual_max" (max(res_u, res_v) of the last
// outer step / of any), "marginal_dev" (|G 1 - mu|_1 + |G^T 1 - nu|_1) / (sum mu + sum nu) of
// the final plan (mu, nu as the solver used them, CoupledOtResult::mu / nu), "objective" (Eq. rotp
// at the final xi2), "inner_steps_total", "outer_steps_at_cap" (outer steps whose inner loop ran
// its whole n_inner), the mutual-NN matches ("matches", "match_list") and their
// ot_study_match_quality against `truth`, and "agreement" (ot_study_agreement with `ref`; 1 when
// ref is null, the reference run itself). with_history: "history", one entry per outer step.
nlohmann::json ot_study_convergence_run(const CoarseTruth& truth, const TracedForward& f,
                                        const std::set<std::pair<int, int>>* ref,
                                        bool with_history);

}  // namespace cotreg
