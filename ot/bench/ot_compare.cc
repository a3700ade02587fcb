// Peer-comparison driver (scripts/bench_ot.sh): loads a bundle saved by
// ../shared/peers/pot_coupled_ot.py --save DIR/ and times, on exactly those inputs,
//   * coupled_ot with the bundle's resolved options (the numpy reference's work), per thread
//     count: median total and per-outer-step time, and the plan's distance to the reference's;
//   * sinkhorn_log (unbalanced, plain entropy as POT 0.8.2's sinkhorn_unbalanced) on Cpq for a
//     fixed number of iterations (POT's work with stopThr 0);
//   * with --float 1 (default): the same solve in float32 on the bundle cast to float, per thread
//     count: time, and how far its plan is from the reference's and from our double plan;
//   * with --study: what convergence-based stopping (inner_tol) and eps-scaling change against
//     the paper's fixed 100 half-steps (time, inner steps, E, mass, marginal errors, plan
//     distance and row-argmax agreement with the default plan).
// Prints one JSON object.
//   ot_compare DIR [--threads 1,2] [--repeats 3] [--sinkhorn-eps 0.01] [--sinkhorn-iters 1000]
//              [--sinkhorn-repeats R (default: --repeats)] [--study 1] [--float 0|1]
#include <nlohmann/json.hpp>

#include "common/check.h"
#include "common/malloc_tuning.h"
#include "common/process_init.h"
#include "ot/coupled.h"
#include "ot/gemm.h"
#include "ot/npy.h"
#include "ot/reference_params.h"
#include "ot/sinkhorn.h"

#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include <algorithm>
#include <cstdlib>
#include <chrono>
#include <fstream>
#include <iostream>
#include <sstream>

using namespace cotreg;
using namespace cotreg::ot;

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Fraction of rows whose argmax is the same in a and b, both (N, M).
double row_argmax_agreement(const Mat<double>& a, const Mat<double>& b) {
  long agree = 0;
  for (long i = 0; i < a.rows(); ++i) {
    long ja = 0, jb = 0;
    a.row(i).maxCoeff(&ja);
    b.row(i).maxCoeff(&jb);
    agree += ja == jb;
  }
  return double(agree) / double(a.rows());
}


}  // namespace

int main(int argc, char** argv) try {
  COTREG_CHECK(argc >= 2, "usage: ot_compare DIR [--threads 1,2] [--repeats 3] [--sinkhorn-eps E] [--sinkhorn-iters K] "
                          "[--sinkhorn-repeats R] [--study 0|1] [--float 0|1] [--final-h 0|1]");
  cotreg::ignore_file_size_signal();  // a write past `ulimit -f` fails with a message
  const std::string dir = argv[1];
  std::vector<int> threads = {1, 2};
  int repeats = 3, sk_iters = 1000, study = 0, sk_repeats = -1, run_float = 1, final_h = 0;
  double sk_eps = 0.01;
  for (int a = 2; a + 1 < argc; a += 2) {
    const std::string k = argv[a], v = argv[a + 1];
    if (k == "--threads") {
      threads.clear();
      std::stringstream ss(v);
      std::string t;
      while (std::getline(ss, t, ',')) threads.push_back(std::stoi(t));
    } else if (k == "--repeats") {
      repeats = std::stoi(v);
      COTREG_CHECK(repeats >= 1, "ot_compare: --repeats must be >= 1, got " << repeats);
    } else if (k == "--sinkhorn-eps") {
      sk_eps = std::stod(v);
    } else if (k == "--study") {
      study = std::stoi(v);
    } else if (k == "--sinkhorn-repeats") {
      sk_repeats = std::stoi(v);
    } else if (k == "--float") {
      run_float = std::stoi(v);
    } else if (k == "--final-h") {  // 1: the last step also forms H (res.H), as before session 15
      final_h = std::stoi(v);
    } else if (k == "--sinkhorn-iters") {
      sk_iters = std::stoi(v);
    } else {
      COTREG_CHECK(false, "ot_compare: unknown option " << k);
    }
  }
  // The peer's malloc tuning (pot_coupled_ot.py tune_malloc, applied to the numpy reference in
  // the same script): freed (N, M) buffers stay in the heap, so repeated solves do not fault
  // their pages in again. The first solve of a process still does (huge pages, types.h).
  // malloc_tuned: set here; malloc_env: MALLOC_* variables were given, and glibc applied them instead.
  const bool malloc_tuned = tune_malloc_for_tensors();
  const bool malloc_env = std::getenv("MALLOC_MMAP_THRESHOLD_") || std::getenv("MALLOC_TRIM_THRESHOLD_");
  std::ifstream pin(dir + "/params.json");
  COTREG_CHECK(pin, "ot_compare: cannot open " << dir << "/params.json");
  const auto params = nlohmann::json::parse(pin);
  const Mat<double> Cpq = npy_matrix(dir + "/Cpq.npy"), Cp = npy_matrix(dir + "/Cp.npy"),
                    Cq = npy_matrix(dir + "/Cq.npy"), G_ref = npy_matrix(dir + "/Gamma.npy");
  const Vec<double> mu = npy_vector(dir + "/mu.npy"), nu = npy_vector(dir + "/nu.npy");
  CoupledOtOptions opt = coupled_options_from_reference(params);
  opt.marginals = Marginals::Raw;  // the bundle's mu, nu are already the marginals used
  opt.final_h = final_h != 0;
  using clock = std::chrono::steady_clock;

  nlohmann::json out;
  out["bundle"] = dir;
  out["N"] = Cpq.rows();
  out["M"] = Cpq.cols();
  out["outer_count"] = opt.resolved_outer_count();
  out["final_h"] = opt.final_h;
  out["malloc_tuned"] = malloc_tuned;
  out["malloc_env"] = malloc_env;
  out["gemm_backend"] = gemm_backend() == GemmBackend::Eigen ? "eigen" : "openblas";
  CoupledOtResult<double> base;  // our double plan (identical for every thread count, tested)
  for (int t : threads) {
#ifdef COTREG_HAVE_OPENMP
    omp_set_num_threads(t);
#endif
    gemm_set_threads(t);
    std::vector<double> times, sk_times;
    CoupledOtResult<double> r;
    for (int rep = 0; rep < repeats; ++rep) {
      const auto t0 = clock::now();
      r = coupled_ot<double>(Cpq, Cp, Cq, mu, nu, opt);
      times.push_back(std::chrono::duration<double>(clock::now() - t0).count());
    }
    SinkhornOptions so;
    so.eps = sk_eps;
    so.tau = double(params["tau"]);
    so.reference = Reference::Uniform;  // POT 0.8.2's sinkhorn_unbalanced (entropy form)
    so.max_iter = sk_iters;
    so.tol = 0;
    for (int rep = 0; rep < (sk_repeats > 0 ? sk_repeats : repeats); ++rep) {
      const auto t0 = clock::now();
      const auto s = sinkhorn_log<double>(Cpq, mu, nu, so);
      sk_times.push_back(std::chrono::duration<double>(clock::now() - t0).count());
    }
    nlohmann::json row;
    row["threads"] = t;
    row["coupled_total_s"] = median(times);
    row["coupled_per_outer_s"] = median(times) / opt.resolved_outer_count();
    row["plan_max_abs_diff_rel"] = (r.plan - G_ref).cwiseAbs().maxCoeff() / G_ref.maxCoeff();
    row["E_final"] = r.history.back().E;
    row["solver_s"] = r.seconds;  // the last repeat, timed inside coupled_ot (steps + set-up + checks)
    row["workspace_MB"] = double(r.workspace_bytes) / 1e6;
    row["sinkhorn_eps"] = sk_eps;
    row["sinkhorn_iters"] = sk_iters;
    row["sinkhorn_s"] = median(sk_times);
    row["sinkhorn_repeats"] = long(sk_times.size());
    for (const auto& h : r.history)  // the last repeat's steps: where the time goes
      row["steps"].push_back({{"k", h.k}, {"s", h.seconds}, {"kernel", h.t_kernel}, {"inner", h.t_inner},
                              {"plan", h.t_plan}, {"h", h.t_h}, {"diag", h.t_diag}, {"nnz", h.plan_nnz}, {"h_nnz", h.h_nnz},
                              {"sparse", h.h_sparse}, {"objective_only", h.h_objective_only}});
    out["runs"].push_back(row);
    base = std::move(r);
  }
  if ((run_float || study) && base.history.empty()) base = coupled_ot<double>(Cpq, Cp, Cq, mu, nu, opt);
  if (run_float) {  // float32: the same options on the bundle cast to float
    const Mat<float> Cpq_f = Cpq.cast<float>(), Cp_f = Cp.cast<float>(), Cq_f = Cq.cast<float>();
    const Vec<float> mu_f = mu.cast<float>(), nu_f = nu.cast<float>();
    for (int t : threads) {
#ifdef COTREG_HAVE_OPENMP
      omp_set_num_threads(t);
#endif
      gemm_set_threads(t);
      std::vector<double> times;
      CoupledOtResult<float> r;
      for (int rep = 0; rep < repeats; ++rep) {
        const auto t0 = clock::now();
        r = coupled_ot<float>(Cpq_f, Cp_f, Cq_f, mu_f, nu_f, opt);
        times.push_back(std::chrono::duration<double>(clock::now() - t0).count());
      }
      const Mat<double> G = r.plan.cast<double>();
      out["float_runs"].push_back(
          {{"threads", t}, {"coupled_total_s", median(times)},
           {"coupled_per_outer_s", median(times) / opt.resolved_outer_count()},
           {"plan_max_abs_diff_rel", (G - G_ref).cwiseAbs().maxCoeff() / G_ref.maxCoeff()},
           {"plan_l1_vs_double_rel", (G - base.plan).cwiseAbs().sum() / base.plan.sum()},
           {"row_argmax_agree_vs_double", row_argmax_agreement(G, base.plan)},
           {"E_final", r.history.back().E}, {"E_final_double", base.history.back().E},
           {"workspace_MB", double(r.workspace_bytes) / 1e6}});
    }
  }
  if (study) {
    struct Variant {
      const char* name;
      double tol;
      int n_inner, stages;
    };
    const Variant vs[] = {{"paper (N_I = 100 half-steps)", 0, opt.n_inner, 0},
                          {"inner_tol 1e-8 (cap 3e6)", 1e-8, 3000000, 0},
                          {"eps-scaling 2 stages x 100", 0, opt.n_inner, 2},
                          {"eps-scaling 2 stages + inner_tol 1e-8", 1e-8, 3000000, 2}};
    for (const auto& v : vs) {
      CoupledOtOptions o = opt;
      o.inner_tol = v.tol;
      o.n_inner = v.n_inner;
      o.eps_scaling_stages = v.stages;
      const auto t0 = clock::now();
      const auto r = coupled_ot<double>(Cpq, Cp, Cq, mu, nu, o);
      const double secs = std::chrono::duration<double>(clock::now() - t0).count();
      long steps = 0;
      double worst_res = 0;
      for (const auto& h : r.history) {
        steps += h.inner_steps;
        worst_res = std::max({worst_res, h.res_u, h.res_v});
      }
      const auto& h = r.history.back();
      nlohmann::json row = {{"variant", v.name}, {"seconds", secs}, {"inner_steps_total", steps},
                            {"E_xi2_end", h.E_xi2_end}, {"mass", h.mass}, {"row_l1", h.row_l1},
                            {"col_l1", h.col_l1}, {"max_fixed_point_residual", worst_res},
                            {"plan_l1_vs_paper_rel", (r.plan - base.plan).cwiseAbs().sum() / base.plan.sum()},
                            {"row_argmax_agree_vs_paper", row_argmax_agreement(r.log_plan, base.log_plan)}};
      out["study"].push_back(row);
    }
  }
  std::cout << out.dump() << std::endl;
  return 0;
} catch (const std::exception& e) {
  std::cerr << "ot_compare: " << e.what() << std::endl;
  return 1;
}
