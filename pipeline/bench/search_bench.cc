// Google Benchmark timings of session 36's search changes, each next to the way it replaced (in
// the same run, same inputs; the setup checks that both give the same result and aborts if not):
//  - BM_Crop/<scan>/<measure>: crop_pair_try_make on a real scan with the measured overlap on
//    (1, the default, as crop sets) or off (0, the trainer's setting);
//  - BM_Upsample*/<stage>: KPConv's upsampling table of a voxelised 3DMatch fragment, the whole
//    2r radius cut to its nearest (radius_search, limit 1; before) or radius_nearest_search;
//  - BM_WithinRadius*: a crop pair's overlap labels (one side), kNN's nearest dist2 < r2
//    (before) or radius_any_search;
//  - BM_PyramidCloud, BM_OverlapLabels: the whole functions, next to copies of them as they were
//    (BM_PyramidCloudOld, BM_OverlapLabelsOld).
// Inputs: models/cotreg-cpu-wide-v2ts.bin's voxel and overlap radius, 3DMatch redkitchen
// cloud_bin_0 and three single_scans_unposed scans. Built by `make bench`; docs/benchmarks.md
// ("Session 36") has the command and the numbers.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "kpconv/pyramid.h"
#include "pipeline/geometry/neighbors.h"
#include "pipeline/geometry/subsample.h"
#include "pipeline/io/cloud_io.h"
#include "pipeline/model/model_io.h"
#include "pipeline/model/register_learned.h"
#include "pipeline/train/crop_pairs.h"
#include "pipeline/train/supervision.h"

namespace cotreg {
namespace {

const std::string kData = std::string(COTREG_DATA_DIR) + "/";
const char* const kScans[] = {"single_scans_unposed/scannet_scene0000_00_recon.ply",
                              "single_scans_unposed/sunrgbd_000017_view.ply",
                              "single_scans_unposed/vigohome_bathroom_upstairs.ply"};

void require(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "search_bench: %s differs between the old and the new way\n", what);
    std::abort();
  }
}

struct Inputs {
  CotregModel model;
  PyramidOptions pyramid;
  PointsF fragment;  // voxelised as register --model does
  std::vector<PointCloud> scans;
  CropPairOptions crop;
  PointsF moved, target;  // a crop pair of scans[0]: T_gt source, target
  float overlap_r2 = 0;
  Inputs() {
    model = cotreg_model_load(std::string(COTREG_SOURCE_DIR) + "/models/cotreg-cpu-wide-v2ts.bin");
    pyramid = model.config.backbone.pyramid;
    fragment =
        register_learned_voxelise(
            model, cloud_read(kData + "3dmatch/fragments/7-scenes-redkitchen/cloud_bin_0.ply"))
            .points;
    for (const char* s : kScans) scans.push_back(cloud_read(kData + s));
    crop.overlap_min = 0.2;
    crop.overlap_max = 0.8;
    crop.max_rotation_deg = 30;
    crop.voxel = pyramid.first_voxel;
    crop.overlap_radius = model.config.overlap_radius;
    const CropPair p = crop_pair_make(scans[0], crop, 12345);
    moved = transform_points(p.T_gt, p.source.points);
    target = p.target.points;
    overlap_r2 = float(crop.overlap_radius * crop.overlap_radius);
  }
};

const Inputs& inputs() {
  static const Inputs in;
  return in;
}

void BM_Crop(benchmark::State& st) {
  const Inputs& in = inputs();
  CropPairOptions o = in.crop;
  o.measure_overlap = st.range(1) != 0;
  CropPair a, b;
  CropPairOptions other = o;
  other.measure_overlap = !o.measure_overlap;
  crop_pair_try_make(in.scans[st.range(0)], o, 12345, "scan", &a);
  crop_pair_try_make(in.scans[st.range(0)], other, 12345, "scan", &b);
  require(
      a.source.points == b.source.points && a.target.points == b.target.points && a.T_gt == b.T_gt,
      "the crop pair");
  for (auto _ : st) {
    CropPair p;
    benchmark::DoNotOptimize(crop_pair_try_make(in.scans[st.range(0)], o, 12345, "scan", &p));
  }
  st.counters["points"] = double(in.scans[st.range(0)].size());
}
BENCHMARK(BM_Crop)->ArgsProduct({{0, 1, 2}, {1, 0}})->Unit(benchmark::kMillisecond);

// Stage s's points and stage s + 1's tree, as kpconv_pyramid_cloud builds them.
struct Stage {
  PyramidCloud pc;
  std::unique_ptr<KdTree> coarse;
  float up2 = 0;
};
const Stage& stage(int s) {
  static std::vector<std::unique_ptr<Stage>> all;
  if (all.empty()) {
    const Inputs& in = inputs();
    for (int k = 0; k + 1 < in.pyramid.num_stages; ++k) {
      auto st = std::make_unique<Stage>();
      st->pc = kpconv_pyramid_cloud(in.fragment, in.pyramid);
      st->coarse = std::make_unique<KdTree>(st->pc.points[k + 1]);
      st->up2 = float(2 * in.pyramid.radius(k) * (2 * in.pyramid.radius(k)));
      const RadiusNeighbors a = radius_search(*st->coarse, st->pc.points[k], st->up2, 1);
      const RadiusNeighbors b = radius_nearest_search(*st->coarse, st->pc.points[k], st->up2);
      require(a.offsets == b.offsets && a.indices == b.indices && a.dist2 == b.dist2,
              "the upsampling table");
      require(a.indices == st->pc.upsamples[k].indices, "the pyramid's upsampling table");
      all.push_back(std::move(st));
    }
  }
  return *all[s];
}

void BM_UpsampleWholeRadius(benchmark::State& st) {
  const Stage& s = stage(int(st.range(0)));
  for (auto _ : st)
    benchmark::DoNotOptimize(radius_search(*s.coarse, s.pc.points[st.range(0)], s.up2, 1));
  st.counters["rows"] = double(s.pc.points[st.range(0)].rows());
}
BENCHMARK(BM_UpsampleWholeRadius)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);

void BM_UpsampleNearest(benchmark::State& st) {
  const Stage& s = stage(int(st.range(0)));
  for (auto _ : st)
    benchmark::DoNotOptimize(radius_nearest_search(*s.coarse, s.pc.points[st.range(0)], s.up2));
  st.counters["rows"] = double(s.pc.points[st.range(0)].rows());
}
BENCHMARK(BM_UpsampleNearest)->DenseRange(0, 2)->Unit(benchmark::kMillisecond);

// kpconv_pyramid_cloud as it was before session 36 (the upsampling rows by the whole 2r radius).
PyramidCloud pyramid_cloud_old(const PointsF& cloud, const PyramidOptions& options) {
  const int S = options.num_stages;
  PyramidCloud pc;
  pc.points.reserve(S);
  pc.points.push_back(cloud);
  auto tree = std::make_unique<KdTree>(pc.points[0]);
  for (int s = 0; s < S; ++s) {
    const PointsF& here = pc.points[s];
    const float r2 = float(options.radius(s) * options.radius(s));
    pc.neighbors.push_back(radius_search(*tree, here, r2, options.neighbor_limits[s]));
    if (s + 1 == S) break;
    VoxelOptions vo;
    vo.voxel_size = options.voxel(s + 1);
    vo.mode = VoxelMode::kBarycentre;
    PointCloud in;
    in.points = here;
    pc.points.push_back(voxel_subsample(in, vo).cloud.points);
    const PointsF& next = pc.points[s + 1];
    pc.pools.push_back(radius_search(*tree, next, r2, options.neighbor_limits[s]));
    tree = std::make_unique<KdTree>(next);
    const float up2 = float(2 * options.radius(s) * (2 * options.radius(s)));
    pc.upsamples.push_back(radius_search(*tree, here, up2, 1));
  }
  return pc;
}

void BM_PyramidCloudOld(benchmark::State& st) {
  const Inputs& in = inputs();
  const PyramidCloud a = pyramid_cloud_old(in.fragment, in.pyramid),
                     b = kpconv_pyramid_cloud(in.fragment, in.pyramid);
  for (size_t s = 0; s < a.upsamples.size(); ++s)
    require(a.upsamples[s].indices == b.upsamples[s].indices &&
                a.upsamples[s].dist2 == b.upsamples[s].dist2 &&
                a.upsamples[s].offsets == b.upsamples[s].offsets &&
                a.neighbors[s].indices == b.neighbors[s].indices &&
                a.pools[s].indices == b.pools[s].indices,
            "the pyramid");
  for (auto _ : st) benchmark::DoNotOptimize(pyramid_cloud_old(in.fragment, in.pyramid));
  st.counters["points"] = double(in.fragment.rows());
}
BENCHMARK(BM_PyramidCloudOld)->Unit(benchmark::kMillisecond);

void BM_PyramidCloud(benchmark::State& st) {
  const Inputs& in = inputs();
  for (auto _ : st) benchmark::DoNotOptimize(kpconv_pyramid_cloud(in.fragment, in.pyramid));
  st.counters["points"] = double(in.fragment.rows());
}
BENCHMARK(BM_PyramidCloud)->Unit(benchmark::kMillisecond);

std::vector<uint8_t> within_knn(const KdTree& tree, const PointsF& q, float r2) {
  const KnnResult nn = knn_search(tree, q, 1);
  std::vector<uint8_t> l(q.rows());
  for (Eigen::Index i = 0; i < q.rows(); ++i) l[i] = nn.dist2(i, 0) < r2 ? 1 : 0;
  return l;
}

void BM_WithinRadiusKnn(benchmark::State& st) {
  const Inputs& in = inputs();
  const KdTree tree(in.target);
  require(
      within_knn(tree, in.moved, in.overlap_r2) == radius_any_search(tree, in.moved, in.overlap_r2),
      "the overlap labels");
  for (auto _ : st) benchmark::DoNotOptimize(within_knn(tree, in.moved, in.overlap_r2));
  st.counters["rows"] = double(in.moved.rows());
}
BENCHMARK(BM_WithinRadiusKnn)->Unit(benchmark::kMillisecond);

void BM_WithinRadiusAny(benchmark::State& st) {
  const Inputs& in = inputs();
  const KdTree tree(in.target);
  for (auto _ : st) benchmark::DoNotOptimize(radius_any_search(tree, in.moved, in.overlap_r2));
  st.counters["rows"] = double(in.moved.rows());
}
BENCHMARK(BM_WithinRadiusAny)->Unit(benchmark::kMillisecond);

// overlap_labels as it was before session 36: each side's labels from the kNN nearest.
OverlapLabels overlap_labels_old(const PointsF& source, const PointsF& target, float r2) {
  auto side = [&](const PointsF& supports, const PointsF& queries) {
    const KdTree tree(supports);
    return within_knn(tree, queries, r2);
  };
  OverlapLabels out;
  out.source = side(target, source);
  out.target = side(source, target);
  return out;
}

void BM_OverlapLabelsOld(benchmark::State& st) {
  const Inputs& in = inputs();
  const OverlapLabels a = overlap_labels_old(in.moved, in.target, in.overlap_r2);
  const OverlapLabels b =
      overlap_labels(in.moved, in.target, Transform::Identity(), in.crop.overlap_radius);
  require(a.source == b.source && a.target == b.target, "overlap_labels");
  for (auto _ : st)
    benchmark::DoNotOptimize(overlap_labels_old(in.moved, in.target, in.overlap_r2));
}
BENCHMARK(BM_OverlapLabelsOld)->Unit(benchmark::kMillisecond);

void BM_OverlapLabels(benchmark::State& st) {
  const Inputs& in = inputs();
  for (auto _ : st)
    benchmark::DoNotOptimize(
        overlap_labels(in.moved, in.target, Transform::Identity(), in.crop.overlap_radius));
}
BENCHMARK(BM_OverlapLabels)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace cotreg

BENCHMARK_MAIN();
