// Google Benchmark timings of the classical pipeline's stages on the real 3DMatch pair
// cloud_bin_6 -> cloud_bin_0 (built by `make bench`; run build/pipeline_bench).
#include <benchmark/benchmark.h>

#include "pipeline/io/ply.h"
#include "pipeline/registration/register.h"

namespace cotreg {
namespace {

const std::string kDir = std::string(COTREG_DATA_DIR) + "/3dmatch/fragments/7-scenes-redkitchen/";

struct Inputs {
  PointCloud src, tgt;
  PreparedCloud ps, pt;
  PointsF cs, ct;
  Inputs() {
    src = ply_read(kDir + "cloud_bin_6.ds025.ply");
    tgt = ply_read(kDir + "cloud_bin_0.ds025.ply");
    RegisterOptions o;
    ps = register_prepare(src, o);
    pt = register_prepare(tgt, o);
    const MatchResult m = features_match(ps.features, pt.features, MatchOptions{});
    correspondences_points(ps.down.points, pt.down.points, m.corr, &cs, &ct);
  }
};

const Inputs& inputs() {
  static const Inputs in;
  return in;
}

void BM_Pipeline_VoxelSubsample(benchmark::State& st) {
  const auto& in = inputs();
  for (auto _ : st) benchmark::DoNotOptimize(voxel_subsample(in.src, {0.025, VoxelMode::kBarycentre}));
}
BENCHMARK(BM_Pipeline_VoxelSubsample)->Unit(benchmark::kMillisecond);

void BM_Pipeline_Normals(benchmark::State& st) {
  const auto& in = inputs();
  NormalOptions o;
  o.radius = 0.05;
  for (auto _ : st) benchmark::DoNotOptimize(normals_estimate(in.ps.down.points, o));
}
BENCHMARK(BM_Pipeline_Normals)->Unit(benchmark::kMillisecond);

void BM_Pipeline_Fpfh(benchmark::State& st) {
  const auto& in = inputs();
  for (auto _ : st) benchmark::DoNotOptimize(fpfh_compute(in.ps.down.points, in.ps.down.normals, {0.125, 100}));
}
BENCHMARK(BM_Pipeline_Fpfh)->Unit(benchmark::kMillisecond);

// The bunny scans at the 5 mm voxel of the Open3D comparison (~1 300 points): the case where
// normals + FPFH dominate the whole pipeline (docs/benchmarks.md, A2).
const PreparedCloud& bunny_prepared() {
  static const PreparedCloud p = [] {
    RegisterOptions o;
    o.voxel = 0.005;
    return register_prepare(ply_read(std::string(COTREG_DATA_DIR) + "/bunny/bun045.ply"), o);
  }();
  return p;
}

void BM_Pipeline_Normals_Bunny(benchmark::State& st) {
  const auto& p = bunny_prepared();
  NormalOptions o;
  o.radius = 0.01;
  for (auto _ : st) benchmark::DoNotOptimize(normals_estimate(p.down.points, o));
}
BENCHMARK(BM_Pipeline_Normals_Bunny)->Unit(benchmark::kMillisecond);

void BM_Pipeline_Fpfh_Bunny(benchmark::State& st) {
  const auto& p = bunny_prepared();
  for (auto _ : st) benchmark::DoNotOptimize(fpfh_compute(p.down.points, p.down.normals, {0.025, 100}));
}
BENCHMARK(BM_Pipeline_Fpfh_Bunny)->Unit(benchmark::kMillisecond);

void BM_Pipeline_Prepare_Bunny(benchmark::State& st) {
  static const PointCloud cloud = ply_read(std::string(COTREG_DATA_DIR) + "/bunny/bun045.ply");
  RegisterOptions o;
  o.voxel = 0.005;
  for (auto _ : st) benchmark::DoNotOptimize(register_prepare(cloud, o));
}
BENCHMARK(BM_Pipeline_Prepare_Bunny)->Unit(benchmark::kMillisecond);

void BM_Pipeline_FeatureMatch(benchmark::State& st) {
  const auto& in = inputs();
  for (auto _ : st) benchmark::DoNotOptimize(features_match(in.ps.features, in.pt.features, MatchOptions{}));
}
BENCHMARK(BM_Pipeline_FeatureMatch)->Unit(benchmark::kMillisecond);

void BM_Pipeline_Ransac50k(benchmark::State& st) {
  const auto& in = inputs();
  RansacOptions o;
  o.confidence = 1.0;
  for (auto _ : st) benchmark::DoNotOptimize(ransac_register(in.cs, in.ct, o));
  st.counters["K"] = static_cast<double>(in.cs.rows());
}
BENCHMARK(BM_Pipeline_Ransac50k)->Unit(benchmark::kMillisecond);

void BM_Pipeline_RegisterPair(benchmark::State& st) {
  const auto& in = inputs();
  for (auto _ : st) benchmark::DoNotOptimize(register_pair(in.src, in.tgt, RegisterOptions{}));
}
BENCHMARK(BM_Pipeline_RegisterPair)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace cotreg

BENCHMARK_MAIN();
