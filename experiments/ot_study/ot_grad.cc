#include "experiments/ot_study/ot_grad.h"

#include <malloc.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <string>

#include "common/check.h"

namespace cotreg {

using MatD = ot::Mat<double>;
using VecD = ot::Vec<double>;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// "VmRSS:   1234 kB" -> 1234 / 1024 MB; -1 when absent.
double status_mb(const char* field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::string key = std::string(field) + ":";
  while (std::getline(in, line))
    if (line.compare(0, key.size(), key) == 0) return std::stod(line.substr(key.size())) / 1024.0;
  return -1;
}

VecD concat(const VecD& a, const VecD& b) {
  VecD v(a.size() + b.size());
  v << a, b;
  return v;
}

VecD flat(const MatD& m) { return Eigen::Map<const VecD>(m.data(), m.size()); }

double last_residual(const ot::CoupledOtResult<double>& r) {
  return r.history.empty() ? 0.0 : std::max(r.history.back().res_u, r.history.back().res_v);
}

int inner_total(const ot::CoupledOtResult<double>& r) {
  int s = 0;
  for (const auto& h : r.history) s += h.inner_steps;
  return s;
}

// Probe around a measured region: the malloc arena is trimmed so the region's allocations show.
struct MemWindow {
  bool on = false;
  double base = 0;
  explicit MemWindow(bool measure) {
    if (!measure) return;
    malloc_trim(0);
    on = ot_study_mem_reset();
    base = ot_study_mem_rss_mb();
  }
  double peak() const { return on ? std::max(0.0, ot_study_mem_hwm_mb() - base) : -1.0; }
};

}  // namespace

bool ot_study_mem_reset() {
  // Large blocks from mmap, returned on free: the high-water mark then tracks live matrices.
  static const bool fixed = mallopt(M_MMAP_THRESHOLD, 128 * 1024) == 1;
  (void)fixed;
  std::ofstream out("/proc/self/clear_refs");
  if (!out) return false;
  out << "5";  // resets VmHWM to the current RSS (Linux >= 4.0)
  out.close();
  return static_cast<bool>(out);
}

double ot_study_mem_rss_mb() { return status_mb("VmRSS"); }
double ot_study_mem_hwm_mb() { return status_mb("VmHWM"); }

TracedForward ot_study_forward(const OtProblem& p, const ot::CoupledOtOptions& opt, int checkpoint_every) {
  TracedForward f;
  f.options = opt;
  f.trace.checkpoint_every = checkpoint_every;
  const auto t0 = std::chrono::steady_clock::now();
  f.result = ot::coupled_ot<double>(p.Cpq, p.Cp, p.Cq, p.mu, p.nu, opt, &f.trace);
  f.seconds = seconds_since(t0);
  if (f.result.status != ot::CoupledStatus::Ok) throw Error(std::string("ot_study: forward failed: ") + f.result.message);
  return f;
}

GradRun ot_study_backward(const OtProblem& p, const TracedForward& f, const MatD& dplan, ot::GradMode mode) {
  COTREG_CHECK(dplan.rows() == p.rows() && dplan.cols() == p.cols(), "ot_study_backward: dplan shape mismatch");
  GradRun run;
  run.mode = mode;
  run.checkpoint_every = f.trace.checkpoint_every;
  run.forward_s = f.seconds;
  const auto t0 = std::chrono::steady_clock::now();
  const ot::CoupledOtGrads<double> g =
      ot::coupled_ot_backward<double>(p.Cpq, p.Cp, p.Cq, p.mu, p.nu, f.options, f.result, f.trace, dplan, MatD(), mode);
  run.backward_s = seconds_since(t0);
  for (const MatD& m : f.trace.log_plan_in) run.trace_mb += double(m.size()) * sizeof(double) / (1024.0 * 1024.0);
  run.grad.cost = flat(g.dCpq);
  run.grad.marginals = concat(g.dmu, g.dnu);
  run.grad.structure = concat(flat(g.dCp), flat(g.dCq));
  run.loss = (dplan.array() * f.result.plan.array()).sum();
  run.inner_residual = last_residual(f.result);
  run.inner_steps_total = inner_total(f.result);
  return run;
}

GradRun ot_study_gradient(const OtProblem& p, const ot::CoupledOtOptions& opt, const MatD& dplan, ot::GradMode mode,
                          int checkpoint_every, bool measure_memory) {
  const MemWindow mem(measure_memory);
  GradRun run = ot_study_backward(p, ot_study_forward(p, opt, checkpoint_every), dplan, mode);
  run.peak_mb = mem.peak();
  return run;
}

GradRun ot_study_forward_only(const OtProblem& p, const ot::CoupledOtOptions& opt, bool measure_memory) {
  GradRun run;
  const MemWindow mem(measure_memory);
  const auto t0 = std::chrono::steady_clock::now();
  const ot::CoupledOtResult<double> fwd = ot::coupled_ot<double>(p.Cpq, p.Cp, p.Cq, p.mu, p.nu, opt);
  run.forward_s = seconds_since(t0);
  run.peak_mb = mem.peak();
  if (fwd.status != ot::CoupledStatus::Ok) throw Error(std::string("ot_study: forward failed: ") + fwd.message);
  run.inner_residual = last_residual(fwd);
  run.inner_steps_total = inner_total(fwd);
  return run;
}

VecComparison ot_study_compare(const VecD& a, const VecD& b) {
  COTREG_CHECK(a.size() == b.size(), "ot_study_compare: sizes " << a.size() << " vs " << b.size());
  VecComparison c;
  const double na = a.norm(), nb = b.norm();
  c.cos = na > 0 && nb > 0 ? a.dot(b) / (na * nb) : 0.0;
  c.ratio = na > 0 ? nb / na : 0.0;
  return c;
}

GradComparison ot_study_compare(const GradBlocks& a, const GradBlocks& b) {
  return {ot_study_compare(a.cost, b.cost), ot_study_compare(a.marginals, b.marginals),
          ot_study_compare(a.structure, b.structure)};
}

}  // namespace cotreg
