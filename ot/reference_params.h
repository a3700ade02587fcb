// The resolved choices the numpy reference (../shared/peers/pot_coupled_ot.py --save) writes
// to params.json, as CoupledOtOptions. Shared by the parity tests and the peer-comparison bench.
#pragma once

#include <nlohmann/json.hpp>

#include "ot/coupled.h"

namespace cotreg::ot {

inline CoupledOtOptions coupled_options_from_reference(const nlohmann::json& p) {
  CoupledOtOptions o;
  o.eps = p["eps"];
  o.tau = p["tau"];
  o.n_outer = p["n_outer"];
  o.n_inner = p["n_inner"];
  o.xi1 = p["xi1"];
  o.xi2 = p["xi2"];
  o.schedule = p["schedule"] == "linear" ? Schedule::Linear : Schedule::Const;
  o.k_start = p["k_start"];
  o.h_factor = p["h_factor"];
  o.warm_start = p["warm_start"];
  o.marginals = p["marginals"] == "raw" ? Marginals::Raw : Marginals::Normalised;
  o.prox = p["prox"];
  o.inner_update = p["inner_update"] == "alternating" ? InnerUpdate::Alternating : InnerUpdate::Joint;
  o.inner_tol = p["inner_tol"];
  o.outer_count = p["outer_count"];
  return o;
}

}  // namespace cotreg::ot
