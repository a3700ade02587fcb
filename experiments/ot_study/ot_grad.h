// Gradient runs of the OT-gradient study: one forward of coupled_ot (ot/coupled.h) with its
// trace, then coupled_ot_backward (ot/coupled_grad.h) in one mode, for a fixed upstream dL/dGamma,
// with time and peak-memory measurements; and the comparisons of two gradients.
#pragma once

#include <cstddef>
#include <string>

#include "experiments/ot_study/ot_problem.h"
#include "ot/coupled_grad.h"

namespace cotreg {

// The gradient of L w.r.t. the solver inputs, grouped as the study reports them.
struct GradBlocks {
  ot::Vec<double> cost;       // dL/dCpq, flattened (N M)       (the feature cost, Eq. 10)
  ot::Vec<double> marginals;  // [dL/dmu; dL/dnu]  (N + M)        (the overlap scores)
  ot::Vec<double> structure;  // [dL/dCp; dL/dCq]  (N^2 + M^2)    (Eq. 11)
};

struct GradRun {
  ot::GradMode mode = ot::GradMode::Unrolled;
  int checkpoint_every = 1;
  GradBlocks grad;
  double loss = 0;               // <dplan, Gamma> (the fixed linear loss)
  double forward_s = 0, backward_s = 0;
  double peak_mb = -1;           // peak resident growth during forward + backward (-1: not measured)
  double trace_mb = 0;           // matrices kept by the trace (log G^k checkpoints)
  double inner_residual = 0;     // max(res_u, res_v) of the last outer step (log units)
  int inner_steps_total = 0;
};

// One traced forward, reusable for several backward passes (upstream gradients, modes).
struct TracedForward {
  ot::CoupledOtOptions options;
  ot::CoupledOtResult<double> result;
  ot::CoupledOtTrace<double> trace;
  double seconds = 0;
};
TracedForward ot_study_forward(const OtProblem& p, const ot::CoupledOtOptions& opt, int checkpoint_every = 1);
// The backward of L = <dplan, Gamma> in `mode` (forward_s copied from fwd).
GradRun ot_study_backward(const OtProblem& p, const TracedForward& fwd, const ot::Mat<double>& dplan, ot::GradMode mode);

// Forward with a trace, then the backward of L = <dplan, Gamma> in `mode`.
// measure_memory: resets the kernel's peak-RSS counter first (/proc/self/clear_refs) and reports
// VmHWM growth; peak_mb stays -1 if the kernel does not allow it.
GradRun ot_study_gradient(const OtProblem& p, const ot::CoupledOtOptions& opt, const ot::Mat<double>& dplan,
                          ot::GradMode mode, int checkpoint_every = 1, bool measure_memory = false);

// Forward only (no trace): time and peak memory, the baseline of part (c).
GradRun ot_study_forward_only(const OtProblem& p, const ot::CoupledOtOptions& opt, bool measure_memory);

// cos = <a, b> / (|a| |b|) (0 if either is 0); ratio = |b| / |a| (0 if |a| = 0).
struct VecComparison {
  double cos = 0, ratio = 0;
};
VecComparison ot_study_compare(const ot::Vec<double>& a, const ot::Vec<double>& b);

struct GradComparison {
  VecComparison cost, marginals, structure;
};
GradComparison ot_study_compare(const GradBlocks& a, const GradBlocks& b);

// Peak-memory probe (Linux): reset the high-water mark, read it back in MB.
bool ot_study_mem_reset();
double ot_study_mem_rss_mb();
double ot_study_mem_hwm_mb();

}  // namespace cotreg
