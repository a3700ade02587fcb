// KPConv forward and forward+backward through the autograd op (kpconv/kpconv.h), on the inputs
// recipe of ../shared/peers/torch_blocks_bench.py::bench_kpconv: N points on a wavy surface patch
// at constant density, H nearest neighbours (pipeline's kd-tree), sigma = median H-th neighbour
// distance / 2.5, 15 kernel points on a 0.66 radius shell, Cin = Cout = C, no normalisation
// (the torch op has none), loss = sum(out), gradients to features and weights.
//   BM_Kpconv_FwdBwd/N/H/C/threads, BM_Kpconv_Fwd/N/H/C/threads
// Run through scripts/bench_kpconv.sh (OMP_WAIT_POLICY=PASSIVE like the torch children).
#include <benchmark/benchmark.h>
#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <random>
#include <tuple>

#include "autograd/gemm.h"
#include "autograd/ops/reduce.h"
#include "kpconv/kernel_points.h"
#include "kpconv/kpconv.h"
#include "pipeline/geometry/neighbors.h"

namespace cotreg {
namespace {

struct Input {
  ag::Tensor points, kernel_points;
  NeighborTable nb;
  double sigma = 0, mean_nonzero = 0;
};

const Input& input(int64_t n, int64_t H) {
  static std::map<std::pair<int64_t, int64_t>, std::unique_ptr<Input>> cache;
  auto& slot = cache[{n, H}];
  if (slot) return *slot;
  slot = std::make_unique<Input>();
  std::mt19937_64 rng(0);
  std::uniform_real_distribution<double> u(0, 1);
  const double side = std::sqrt(n / 4096.0) * 2.0;
  PointsF p(n, 3);
  for (int64_t i = 0; i < n; ++i) {
    const double x = u(rng) * side, y = u(rng) * side;
    p.row(i) << float(x), float(y), float(0.2 * std::sin(3 * x) * std::cos(2 * y));
  }
  const KdTree tree(p);
  const KnnResult knn = knn_search(tree, p, int(H));
  std::vector<float> kth(n);
  for (int64_t i = 0; i < n; ++i) kth[i] = std::sqrt(knn.dist2(i, H - 1));
  std::nth_element(kth.begin(), kth.begin() + n / 2, kth.end());
  const double radius = kth[n / 2];
  slot->sigma = radius / 2.5;
  slot->nb = NeighborTable{std::make_shared<NeighborIndex>(knn.indices), n};
  slot->points = ag::Tensor::from_vector({n, 3}, std::vector<float>(p.data(), p.data() + p.size()));
  static const KernelPoints unit = kpconv_kernel_disposition().points;
  std::vector<float> kp(45);
  for (int k = 0; k < 15; ++k)
    for (int c = 0; c < 3; ++c) kp[k * 3 + c] = float(unit(k, c) * radius);
  slot->kernel_points = ag::Tensor::from_vector({15, 3}, kp);
  int64_t nz = 0;
  for (int64_t i = 0; i < n; ++i)
    for (int64_t h = 0; h < H; ++h)
      for (int k = 0; k < 15; ++k) {
        double d2 = 0;
        for (int c = 0; c < 3; ++c) {
          const double r = double(p(knn.indices(i, h), c)) - p(i, c) - kp[k * 3 + c];
          d2 += r * r;
        }
        nz += d2 < slot->sigma * slot->sigma;
      }
  slot->mean_nonzero = double(nz) / double(n * H * 15);
  return *slot;
}

void run(benchmark::State& state, bool backward) {
  const int64_t n = state.range(0), H = state.range(1), C = state.range(2);
  const int threads = int(state.range(3));
#ifdef COTREG_HAVE_OPENMP
  omp_set_num_threads(threads);
#endif
  ag::gemm_set_num_threads(threads);
  const Input& in = input(n, H);
  ag::Tensor x = ag::Tensor::randn({n, C}, 1).set_requires_grad(backward);
  ag::Tensor W = ag::Tensor::randn({15, C, C}, 2, 1.f / std::sqrt(15.f * C)).set_requires_grad(backward);
  KpconvOptions opt;
  opt.sigma = in.sigma;
  opt.normalize = false;
  for (auto _ : state) {
    ag::Tape tape;
    ag::Tensor out = kpconv(tape, x, W, in.points, in.points, in.nb, in.kernel_points, opt);
    if (backward) {
      x.zero_grad();
      W.zero_grad();
      ag::Tensor loss = ag::sum_all(tape, out);
      ag::backward(tape, loss);
    }
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["mean_nonzero_influence"] = in.mean_nonzero;
  state.counters["threads"] = threads;
}

void BM_Kpconv_FwdBwd(benchmark::State& state) { run(state, true); }
void BM_Kpconv_Fwd(benchmark::State& state) { run(state, false); }

void shapes(benchmark::internal::Benchmark* b) {
  for (int64_t n : {4096, 16384})
    for (int64_t H : {16, 38})
      for (int64_t C : {64, 128})
        for (int64_t t : {1, 2}) b->Args({n, H, C, t});
}

BENCHMARK(BM_Kpconv_FwdBwd)->Apply(shapes)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(0.5);
BENCHMARK(BM_Kpconv_Fwd)->Apply(shapes)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(0.5);

}  // namespace
}  // namespace cotreg

BENCHMARK_MAIN();
