// Google Benchmark targets of ot/ (built by `make bench`; run: build/ot_bench).
//   BM_CoupledOt_Paper/N/threads   Algorithm 1 at the paper's defaults (21 x 100 half-steps),
//                                  N = M, d = 256 synthetic features; counters: per-outer time,
//                                  solver working memory
//   BM_CoupledOt_Patch/K           the fine level: one K x K patch pair, d = 32, tau 0.05, 1 thread
//   BM_GwH/N/threads               the H step (2 GEMMs), GFLOP/s of 2 N^2 M + 2 N M^2 flops
//   BM_FmaPeak                     the core's FMA rate in registers: the ceiling of any GEMM
//   BM_Gemm_{OpenBlas,Eigen,Kernel}/N/t  the GEMM rate of the machine (N x N times N x N): the floor
//   BM_Sinkhorn_Eps{01,001}/N/t    100 unbalanced Sinkhorn iterations on Cpq
//   BM_SinkhornPot/N/t             the equal-work call against POT (scripts/bench_ot.sh): 1000
//                                  iterations, plain entropy, cold
//   BM_SinkhornIterate_Eps01/N/t   the inner loop alone (the fused dense sweep), time per iteration
//   BM_KernelRead/N                one GEMV over an (N, N) double kernel: the sweep's floor
//   BM_SweepProducts_{Double,FloatStored}/N  the fused sweep's two products per 8-row block with
//                                  the kernel stored in double (Eigen, as the solver) or in float
//                                  with double sums (AVX-512): would float storage lower the floor?
//   BM_HalfStep_{U,V}/N/threads    one dense LSE half-step (entries per second)
//   BM_ExpFlush{,Libm}/n           exp_flush (exp_avx512 or pexp, masked) and exp_flush_libm (glibc
//                                  exp per entry) on n doubles in [-750, 5] (entries per second)
//   BM_Log{Fast,Eigen}/n           log_fast (log_avx512 or plog) and Eigen's log on n doubles
#include "common/malloc_tuning.h"
#include "ot/costs.h"
#include "ot/coupled.h"
#include "ot/gemm.h"
#include "ot/gw.h"
#include "ot/lse.h"
#include "ot/sinkhorn.h"

#include <benchmark/benchmark.h>

#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#ifdef __AVX512F__
#include <immintrin.h>
#endif
#include <map>
#include <random>

namespace cotreg::ot {
namespace {

void set_threads(int n) {
#ifdef COTREG_HAVE_OPENMP
  omp_set_num_threads(n);
#endif
  gemm_set_threads(n);
}

struct Inputs {
  Mat<double> Cpq, Cp, Cq;
  Vec<double> mu, nu;
};

// Synthetic COTReg inputs: d = 256 Gaussian features (target = noisy copy of a shuffled
// subset), points on [0, 2]^3, overlap scores in [0.05, 1].
const Inputs& inputs(long n, long d = 256) {
  static std::map<std::pair<long, long>, Inputs> cache;
  auto it = cache.find({n, d});
  if (it != cache.end()) return it->second;
  std::mt19937 rng(n);
  std::normal_distribution<double> Z(0, 1);
  std::uniform_real_distribution<double> U(0, 1);
  Mat<double> f(n, d), g(n, d), p(n, 3), q(n, 3);
  for (long t = 0; t < f.size(); ++t) f.data()[t] = Z(rng);
  for (long i = 0; i < n; ++i) g.row(i) = f.row((i * 7919) % n) + 0.5 * Mat<double>::NullaryExpr(1, d, [&] { return Z(rng); });
  for (long t = 0; t < p.size(); ++t) p.data()[t] = 2 * U(rng), q.data()[t] = 2 * U(rng);
  Inputs in;
  in.Cpq = cost_feature<double>(f, g);
  in.Cp = cost_structure<double>(p, f, 0.1);
  in.Cq = cost_structure<double>(q, g, 0.1);
  in.mu = Vec<double>::NullaryExpr(n, [&] { return 0.05 + 0.95 * U(rng); });
  in.nu = Vec<double>::NullaryExpr(n, [&] { return 0.05 + 0.95 * U(rng); });
  return cache.emplace(std::pair{n, d}, std::move(in)).first->second;
}

void BM_CoupledOt_Paper(benchmark::State& st) {
  const long n = st.range(0);
  set_threads(int(st.range(1)));
  const Inputs& in = inputs(n);
  const CoupledOtOptions o = CoupledOtOptions::paper();
  CoupledOtResult<double> r;
  for (auto _ : st) {
    r = coupled_ot<double>(in.Cpq, in.Cp, in.Cq, in.mu, in.nu, o);
    benchmark::DoNotOptimize(r.plan.data());
  }
  st.counters["per_outer_s"] = benchmark::Counter(double(st.iterations()) * o.resolved_outer_count(),
                                                  benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  st.counters["workspace_MB"] = double(r.workspace_bytes) / 1e6;
}

// The fine level's problem: one patch pair (K = 32 or 64 points, d = 32 descriptors) at the
// paper's defaults with the shipped models' tau 0.05 (docs/models/README.md), one thread (the
// model solves the patch pairs in parallel, one per thread). A plane-search register solves
// ~10^4 of these.
void BM_CoupledOt_Patch(benchmark::State& st) {
  const long n = st.range(0);
  set_threads(1);
  const Inputs& in = inputs(n, 32);
  CoupledOtOptions o = CoupledOtOptions::paper();
  o.tau = 0.05;
  for (auto _ : st) benchmark::DoNotOptimize(coupled_ot<double>(in.Cpq, in.Cp, in.Cq, in.mu, in.nu, o).plan.data());
  st.counters["per_call_s"] = benchmark::Counter(double(st.iterations()), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_CoupledOt_Float(benchmark::State& st) {
  const long n = st.range(0);
  set_threads(int(st.range(1)));
  const Inputs& in = inputs(n);
  const Mat<float> Cpq = in.Cpq.cast<float>(), Cp = in.Cp.cast<float>(), Cq = in.Cq.cast<float>();
  const Vec<float> mu = in.mu.cast<float>(), nu = in.nu.cast<float>();
  const CoupledOtOptions o = CoupledOtOptions::paper();
  for (auto _ : st) benchmark::DoNotOptimize(coupled_ot<float>(Cpq, Cp, Cq, mu, nu, o).plan.data());
  st.counters["per_outer_s"] = benchmark::Counter(double(st.iterations()) * o.resolved_outer_count(),
                                                  benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_GwH(benchmark::State& st) {
  const long n = st.range(0);
  set_threads(int(st.range(1)));
  const Inputs& in = inputs(n);
  const Mat<double> G = in.mu * in.nu.transpose();
  GwWorkspace<double> ws;
  ws.prepare(in.Cp, in.Cq);
  Mat<double> H;
  for (auto _ : st) {
    gw_h(in.Cp, in.Cq, G, ws, H);
    benchmark::DoNotOptimize(H.data());
  }
  st.counters["GFLOPs"] = benchmark::Counter(4.0 * n * n * n * 1e-9 * st.iterations(), benchmark::Counter::kIsRate);
}

void gemm_bench(benchmark::State& st, GemmBackend b) {
  const long n = st.range(0);
  set_threads(int(st.range(1)));
  const GemmBackend prev = gemm_backend();
  gemm_set_backend(b);
  const Inputs& in = inputs(n);
  Mat<double> C;
  for (auto _ : st) {
    gemm<double>(false, false, 1.0, in.Cp, in.Cpq, 0.0, C);
    benchmark::DoNotOptimize(C.data());
  }
  gemm_set_backend(prev);
  st.counters["GFLOPs"] = benchmark::Counter(2.0 * n * n * n * 1e-9 * st.iterations(), benchmark::Counter::kIsRate);
}
void BM_Gemm_OpenBlas(benchmark::State& st) { gemm_bench(st, GemmBackend::OpenBlas); }
void BM_Gemm_Eigen(benchmark::State& st) { gemm_bench(st, GemmBackend::Eigen); }
// The machine's double FMA rate on one core: 16 independent chains of vector FMAs in registers
// (no memory traffic), the ceiling any GEMM here can approach. GFLOPs counts 2 per multiply-add.
void BM_FmaPeak(benchmark::State& st) {
  using P = Eigen::internal::packet_traits<double>::type;
  constexpr long kLanes = long(sizeof(P) / sizeof(double)), kChains = 16, kReps = 1 << 16;
  P acc[kChains];
  for (long c = 0; c < kChains; ++c) acc[c] = Eigen::internal::pset1<P>(1.0 + 1e-9 * double(c));
  const P m = Eigen::internal::pset1<P>(0.9999999), a = Eigen::internal::pset1<P>(1e-7);
  for (auto _ : st) {
    for (long r = 0; r < kReps; ++r)
      for (long c = 0; c < kChains; ++c) acc[c] = Eigen::internal::pmadd(acc[c], m, a);
    benchmark::DoNotOptimize(acc);
  }
  st.counters["GFLOPs"] = benchmark::Counter(2e-9 * double(kLanes * kChains * kReps) * double(st.iterations()),
                                            benchmark::Counter::kIsRate);
}

void BM_Gemm_Kernel(benchmark::State& st) {
  if (!gemm_have_kernel()) {
    st.SkipWithError("the kernel needs AVX-512");
    return;
  }
  gemm_bench(st, GemmBackend::Kernel);
}

// Unbalanced Sinkhorn on Cpq, 100 u+v iterations at eps 0.01 (dense lists: absorbed GEMV
// kernel) and eps 0.001 (screened lists).
void sinkhorn_bench(benchmark::State& st, double eps) {
  const long n = st.range(0);
  set_threads(int(st.range(1)));
  const Inputs& in = inputs(n);
  SinkhornOptions o;
  o.eps = eps;
  o.tau = 5;
  o.tol = 0;
  o.max_iter = 100;
  for (auto _ : st) benchmark::DoNotOptimize(sinkhorn_log<double>(in.Cpq, in.mu, in.nu, o).plan.data());
  st.counters["per_iter_s"] = benchmark::Counter(100.0 * st.iterations(), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
void BM_Sinkhorn_Eps01(benchmark::State& st) { sinkhorn_bench(st, 0.01); }

// The call that scripts/bench_ot.sh times against POT's sinkhorn_unbalanced on equal work (as
// ot_compare: plain entropy, eps 0.01, tau 5, 1000 u+v iterations, no stopping), cold: setup,
// absorptions, the sweeps and the plan with its diagnostics.
void BM_SinkhornPot(benchmark::State& st) {
  const long n = st.range(0);
  set_threads(int(st.range(1)));
  const Inputs& in = inputs(n);
  SinkhornOptions o;
  o.eps = 0.01;
  o.tau = 5;
  o.tol = 0;
  o.max_iter = 1000;
  o.reference = Reference::Uniform;
  for (auto _ : st) benchmark::DoNotOptimize(sinkhorn_log<double>(in.Cpq, in.mu, in.nu, o).plan.data());
  st.counters["per_iter_s"] = benchmark::Counter(1000.0 * st.iterations(), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

// The inner loop alone: sinkhorn_iterate, 1000 u+v iterations at eps 0.01 (the fused dense
// sweep) on a prepared log kernel, warm-started from 1000 earlier iterations. per_iter_s includes
// the per-call setup (transpose, list build, one absorption: about a tenth at N = 256).
void BM_SinkhornIterate_Eps01(benchmark::State& st) {
  const long n = st.range(0);
  set_threads(int(st.range(1)));
  const Inputs& in = inputs(n);
  const double eps = 0.01, tau = 5, rho = tau / (tau + eps);
  const Vec<double> log_a = in.mu.array().log().matrix(), log_b = in.nu.array().log().matrix();
  const Mat<double> log_K = ((-in.Cpq / eps).colwise() + log_a).rowwise() + log_b.transpose();
  Vec<double> u0, v0;
  double change = 0;
  sinkhorn_iterate<double>(log_K, log_a, log_b, rho, 1000, 0.0, u0, v0, &change);
  for (auto _ : st) {
    Vec<double> u = u0, v = v0;
    sinkhorn_iterate<double>(log_K, log_a, log_b, rho, 1000, 0.0, u, v, &change);
    benchmark::DoNotOptimize(u.data());
  }
  st.counters["per_iter_s"] = benchmark::Counter(1000.0 * st.iterations(), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
// The floor of the sweep above: one read of an (N, N) double kernel per iteration, as one
// Eigen GEMV (K^T v, the block sweep's first product), 1 thread. bytes_per_second is the read
// bandwidth at that size (in L2 up to N = 256 here, DRAM from 1024).
void BM_KernelRead(benchmark::State& st) {
  const long n = st.range(0);
  set_threads(1);
  const Mat<double> K = Mat<double>::Random(n, n).cwiseAbs();
  const Vec<double> v = Vec<double>::Random(n).cwiseAbs();
  Vec<double> out(n);
  for (auto _ : st) {
    out.noalias() = K.transpose() * v;
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  st.SetBytesProcessed(int64_t(st.iterations()) * n * n * int64_t(sizeof(double)));
  st.counters["per_read_s"] = benchmark::Counter(double(st.iterations()), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
void BM_Sinkhorn_Eps001(benchmark::State& st) { sinkhorn_bench(st, 0.001); }

// The fused sweep's memory-bound core without its exps and logs (fused_iteration, ot/sinkhorn.cc):
// per block of 8 kernel rows, s = Kr_b^T v~ and then acc += Kr_b w from the same rows, still in
// L1 (w depends on s, so the second product is a second pass). Double: the solver's own Eigen
// calls. FloatStored: the kernel rounded to float (half the bytes) and summed in double, each
// entry converted on load in both passes (AVX-512; skipped without it). A measurement of the
// idea, not a solver path: docs/benchmarks.md, ot/, "Session 25".
template <bool kFloat>
void sweep_products_bench(benchmark::State& st) {
  const long n = st.range(0), B = 8;
  set_threads(1);
  const Mat<double> Kd = Mat<double>::Random(n, n).cwiseAbs();  // (M, N) = Kr: rows of K are its columns
  const Mat<float> Kf = Kd.cast<float>();
  const Vec<double> v = Vec<double>::Random(n).cwiseAbs(), w = Vec<double>::Random(n).cwiseAbs();
  Vec<double> s(n), acc(n);
#ifndef __AVX512F__
  if constexpr (kFloat) {
    st.SkipWithError("needs AVX-512");
    return;
  }
#endif
  for (auto _ : st) {
    acc.setZero();
    for (long ib = 0; ib < n; ib += B) {
      if constexpr (!kFloat) {
        s.segment(ib, B).noalias() = Kd.middleCols(ib, B).transpose() * v;
        acc.noalias() += Kd.middleCols(ib, B) * w.segment(ib, B);
      } else {
#ifdef __AVX512F__
        const float* K = Kf.data() + ib * n;  // column ib + k at K + k n
        __m512d sk[8];
        for (long k = 0; k < B; ++k) sk[k] = _mm512_setzero_pd();
        for (long j = 0; j + 8 <= n; j += 8) {
          const __m512d vj = _mm512_loadu_pd(v.data() + j);
          for (long k = 0; k < B; ++k) sk[k] = _mm512_fmadd_pd(_mm512_cvtps_pd(_mm256_loadu_ps(K + k * n + j)), vj, sk[k]);
        }
        for (long k = 0; k < B; ++k) s[ib + k] = _mm512_reduce_add_pd(sk[k]);
        for (long j = 0; j + 8 <= n; j += 8) {
          __m512d a = _mm512_loadu_pd(acc.data() + j);
          for (long k = 0; k < B; ++k)
            a = _mm512_fmadd_pd(_mm512_cvtps_pd(_mm256_loadu_ps(K + k * n + j)), _mm512_set1_pd(w[ib + k]), a);
          _mm512_storeu_pd(acc.data() + j, a);
        }
#endif
      }
    }
    benchmark::DoNotOptimize(s.data());
    benchmark::DoNotOptimize(acc.data());
    benchmark::ClobberMemory();
  }
  st.counters["per_sweep_s"] = benchmark::Counter(double(st.iterations()), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
void BM_SweepProducts_Double(benchmark::State& st) { sweep_products_bench<false>(st); }
void BM_SweepProducts_FloatStored(benchmark::State& st) { sweep_products_bench<true>(st); }

void half_step_bench(benchmark::State& st, bool u) {
  const long n = st.range(0);
  set_threads(int(st.range(1)));
  const Inputs& in = inputs(n);
  const Mat<double> K = -in.Cpq / 0.001;
  const Vec<double> other = Vec<double>::Zero(n);
  Vec<double> out;
  for (auto _ : st) {
    if (u) lse_rows(K, other, out); else lse_cols(K, other, out);
    benchmark::DoNotOptimize(out.data());
  }
  st.counters["entries_per_s"] = benchmark::Counter(double(n) * n * st.iterations(), benchmark::Counter::kIsRate);
}
void BM_HalfStep_U(benchmark::State& st) { half_step_bench(st, true); }
void BM_HalfStep_V(benchmark::State& st) { half_step_bench(st, false); }

void sizes(benchmark::internal::Benchmark* b) {
  for (long n : {128, 256, 512, 1024, 2048})
    for (long t : {1, 2}) b->Args({n, t});
}

// exp_flush against exp_flush_libm (ot/types.h) on the same n entries, 5 % of them below the
// flush threshold, as a kernel absorption would see them.
template <bool kLibm>
void exp_flush_bench(benchmark::State& st) {
  const long n = st.range(0);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> U(-750, 5);
  Vec<double> x(n), y(n);
  for (long i = 0; i < n; ++i) x[i] = U(rng);
  for (auto _ : st) {
    if constexpr (kLibm) y = exp_flush_libm(x); else y = exp_flush(x);
    benchmark::DoNotOptimize(y.data());
    benchmark::ClobberMemory();
  }
  st.SetItemsProcessed(int64_t(st.iterations()) * n);
}
void BM_ExpFlush(benchmark::State& st) { exp_flush_bench<false>(st); }
void BM_ExpFlushLibm(benchmark::State& st) { exp_flush_bench<true>(st); }

// log_fast (log_avx512 where the build has AVX-512) against Eigen's vectorised log, on n doubles
// e^t with t uniform in [-700, 700].
template <bool kEigen>
void log_bench(benchmark::State& st) {
  const long n = st.range(0);
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> U(-700, 700);
  Eigen::ArrayXd x(n), y(n);
  for (long i = 0; i < n; ++i) x[i] = std::exp(U(rng));
  for (auto _ : st) {
    if constexpr (kEigen)
      y = x.log();
    else
      y = log_fast(x);
    benchmark::DoNotOptimize(y.data());
    benchmark::ClobberMemory();
  }
  st.SetItemsProcessed(int64_t(st.iterations()) * n);
}
void BM_LogFast(benchmark::State& st) { log_bench<false>(st); }
void BM_LogEigen(benchmark::State& st) { log_bench<true>(st); }

BENCHMARK(BM_CoupledOt_Paper)->Apply(sizes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_CoupledOt_Patch)->Arg(32)->Arg(64)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_CoupledOt_Float)->Apply(sizes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_GwH)->Apply(sizes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Gemm_OpenBlas)->Apply(sizes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Gemm_Eigen)->Apply(sizes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_FmaPeak)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Gemm_Kernel)->Apply(sizes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Sinkhorn_Eps01)->Apply(sizes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SinkhornPot)->Apply(sizes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SinkhornIterate_Eps01)->Apply(sizes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_KernelRead)->ArgsProduct({{128, 256, 512, 1024, 2048}})->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_SweepProducts_Double)->ArgsProduct({{256, 512, 1024}})->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_SweepProducts_FloatStored)->ArgsProduct({{256, 512, 1024}})->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_Sinkhorn_Eps001)->Apply(sizes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_HalfStep_U)->Apply(sizes)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_HalfStep_V)->Apply(sizes)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_ExpFlush)->Arg(65536)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ExpFlushLibm)->Arg(65536)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_LogFast)->Arg(65536)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_LogEigen)->Arg(65536)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace cotreg::ot

int main(int argc, char** argv) {
  // ot_compare's (and the peers') glibc malloc settings: the solvers' (N, M) buffers come back
  // from the heap on every call instead of a fresh mmap with its page faults (5-10 us per page
  // here), which made a cold call's time jump between runs (common/malloc_tuning.h).
  cotreg::tune_malloc_for_tensors();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
