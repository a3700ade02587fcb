// Google Benchmark targets for the blocks of torch_blocks_bench.py (same shapes and losses):
//   BM_MLP_*      3 x [Linear(256 -> 256) + LeakyReLU(0.1)] on 4096 rows, loss = sum(out)
//   BM_MHA_*      MultiHeadAttention(E = 256, 4 heads), N = M in {512, 1024}, self / cross
//   BM_Gemm       the blocks' GEMM shapes on Eigen vs OpenBLAS
// Threads come from OMP_NUM_THREADS (scripts/bench_nn_vs_torch.sh runs 1 and 2). Each benchmark
// reports peak_MB: the peak of tensor buffers (values + gradients) during one iteration.
// Parameter gradients are kept (not freed) between iterations, as torch's p.grad = None is
// not: ours accumulate into existing buffers, which zero_grad() clears each iteration.
#include <benchmark/benchmark.h>

#include "autograd/gemm.h"
#include "common/malloc_tuning.h"
#include "autograd/ops.h"
#include "nn/attention.h"
#include "nn/layers.h"

#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

namespace cotreg::nn {
namespace {

using ag::Tape;
using ag::Tensor;

int threads() {
#ifdef COTREG_HAVE_OPENMP
  return omp_get_max_threads();
#else
  return 1;
#endif
}

double peak_mb_of(const std::function<void()>& f) {
  ag::memory_reset_peak();
  const int64_t base = ag::memory_stats().live_bytes;
  f();
  return (ag::memory_stats().peak_bytes - base) / 1048576.0;
}

void BM_MLP_FwdBwd(benchmark::State& state) {
  MLP m = mlp_init<float>({256, 256, 256, 256}, 1, 0.1f, /*final_activation=*/true);
  NamedParams p;
  mlp_params(m, "", p);
  Tensor x = Tensor::randn({4096, 256}, 2);
  auto step = [&] {
    p.zero_grad();
    Tape t;
    Tensor loss = ag::sum_all(t, mlp_forward(t, m, x));
    ag::backward(t, loss);
  };
  step();
  for (auto _ : state) step();
  state.counters["threads"] = threads();
  state.counters["peak_MB"] = peak_mb_of(step);
}

void BM_MLP_Fwd(benchmark::State& state) {
  MLP m = mlp_init<float>({256, 256, 256, 256}, 1, 0.1f, true);
  Tensor x = Tensor::randn({4096, 256}, 2);
  for (auto _ : state) {
    Tape t;
    ag::NoGradGuard ng(t);
    benchmark::DoNotOptimize(mlp_forward(t, m, x).data());
  }
  state.counters["threads"] = threads();
}

// range(0) = N = M, range(1) = 0 self / 1 cross
void BM_MHA_FwdBwd(benchmark::State& state) {
  const int64_t n = state.range(0);
  const bool cross = state.range(1) == 1;
  MultiHeadAttention m = mha_init<float>(256, 4, 1);
  NamedParams p;
  mha_params(m, "", p);
  Tensor x = Tensor::randn({n, 256}, 2), y = Tensor::randn({n, 256}, 3);
  auto step = [&] {
    p.zero_grad();
    Tape t;
    Tensor loss = ag::sum_all(t, mha_forward(t, m, x, cross ? y : x));
    ag::backward(t, loss);
  };
  step();
  for (auto _ : state) step();
  state.SetLabel(cross ? "cross" : "self");
  state.counters["threads"] = threads();
  state.counters["peak_MB"] = peak_mb_of(step);
}

void BM_MHA_Fwd(benchmark::State& state) {
  const int64_t n = state.range(0);
  const bool cross = state.range(1) == 1;
  MultiHeadAttention m = mha_init<float>(256, 4, 1);
  Tensor x = Tensor::randn({n, 256}, 2), y = Tensor::randn({n, 256}, 3);
  for (auto _ : state) {
    Tape t;
    ag::NoGradGuard ng(t);
    benchmark::DoNotOptimize(mha_forward(t, m, x, cross ? y : x).data());
  }
  state.SetLabel(cross ? "cross" : "self");
  state.counters["threads"] = threads();
}

// The GEMM shapes of the blocks through ag::gemm (blocked, thread-count independent), per
// backend. range: M, N, K, trans_a, trans_b, backend (0 Eigen, 1 OpenBLAS).
void BM_Gemm(benchmark::State& state) {
  const int64_t M = state.range(0), N = state.range(1), K = state.range(2);
  const bool ta = state.range(3), tb = state.range(4);
  const auto backend = state.range(5) == 1 ? ag::GemmBackend::kOpenBLAS : ag::GemmBackend::kEigen;
  Tensor a = Tensor::randn({M * K}, 1), b = Tensor::randn({K * N}, 2), c = Tensor::zeros({M * N});
  const ag::GemmBackend prev = ag::gemm_get_backend();
#ifndef COTREG_HAVE_OPENBLAS
  if (backend == ag::GemmBackend::kOpenBLAS) {
    state.SkipWithError("built without OpenBLAS");
    return;
  }
#endif
  ag::gemm_set_backend(backend);
  for (auto _ : state) {
    ag::gemm<float>(ta, tb, M, N, K, 1.f, a.data(), ta ? M : K, b.data(), tb ? K : N, 0.f, c.data(), N);
    benchmark::ClobberMemory();
  }
  state.SetLabel(ag::gemm_backend());
  ag::gemm_set_backend(prev);
  state.counters["GFLOPs"] = benchmark::Counter(2.0 * M * N * K, benchmark::Counter::kIsIterationInvariantRate, benchmark::Counter::kIs1000);
  state.counters["threads"] = threads();
}

// group_norm forward + backward with affine weights. range(0) = N points, range(1) = C channels,
// range(2) = groups (C: instance norm). The KPConv blocks' norm at 5 cm on a 3DMatch fragment is
// about (8000, 128, 32); the attention's instance norm about (600, 256, 256).
void BM_GroupNorm_FwdBwd(benchmark::State& state) {
  const int64_t n = state.range(0), c = state.range(1), groups = state.range(2);
  Tensor x = Tensor::randn({n, c}, 2), w = Tensor::randn({c}, 3), b = Tensor::randn({c}, 4), g = Tensor::randn({n, c}, 5);
  x.set_requires_grad();
  w.set_requires_grad();
  b.set_requires_grad();
  for (auto _ : state) {
    x.zero_grad();
    w.zero_grad();
    b.zero_grad();
    Tape t;
    Tensor y = ag::group_norm(t, x, groups, w, b);
    ag::backward(t, y, g);
  }
  state.counters["threads"] = threads();
}

BENCHMARK(BM_GroupNorm_FwdBwd)
    ->Args({8000, 128, 32})->Args({8000, 64, 32})->Args({2000, 256, 32})->Args({600, 256, 256})->Args({8000, 128, 128})
    ->Unit(benchmark::kMicrosecond)->MinTime(0.5);
BENCHMARK(BM_MLP_FwdBwd)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_MLP_Fwd)->Unit(benchmark::kMillisecond)->MinTime(0.5);
BENCHMARK(BM_MHA_FwdBwd)->ArgsProduct({{512, 1024}, {0, 1}})->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(BM_MHA_Fwd)->ArgsProduct({{512, 1024}, {0, 1}})->Unit(benchmark::kMillisecond)->MinTime(0.5);
// MLP forward (x W^T), dW = G^T X, attention scores (q k^T per head), attention x V.
BENCHMARK(BM_Gemm)
    ->ArgsProduct({{4096}, {256}, {256}, {0}, {1}, {0, 1}})
    ->ArgsProduct({{256}, {256}, {4096}, {1}, {0}, {0, 1}})
    ->ArgsProduct({{1024}, {1024}, {64}, {0}, {1}, {0, 1}})
    ->ArgsProduct({{1024}, {64}, {1024}, {0}, {0}, {0, 1}})
    ->Unit(benchmark::kMicrosecond)
    ->MinTime(0.3);

}  // namespace
}  // namespace cotreg::nn

int main(int argc, char** argv) {
  // Same glibc malloc settings as torch_blocks_bench.py gives its children (keep large buffers
  // in the heap instead of a fresh mmap + page faults per temporary).
  cotreg::tune_malloc_for_tensors();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
