#include "kpconv/pyramid.h"

#include <gtest/gtest.h>
#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>

#include "common/check.h"
#include "pipeline/geometry/neighbors.h"
#include "pipeline/geometry/subsample.h"
#include "pipeline/io/cloud_io.h"
#include "tests/kpconv/test_util.h"

namespace cotreg {
namespace {

PointsF to_points(const std::vector<float>& v) {
  return Eigen::Map<const PointsF>(v.data(), Eigen::Index(v.size() / 3), 3);
}

// Two overlapping surface patches of side 1 m at ~2.5 cm spacing (like a voxelised scan pair).
std::vector<PointsF> test_pair() {
  return {to_points(test::surface_cloud<float>(1600, 1.0, 1)),
          to_points(test::surface_cloud<float>(1200, 1.0, 2))};
}

PyramidOptions small_options() {
  PyramidOptions o;
  o.first_voxel = 0.025;
  return o;
}

std::vector<float> rows_of(const ag::Tensor& pts, int64_t r0, int64_t n) {
  return std::vector<float>(pts.data() + r0 * 3, pts.data() + (r0 + n) * 3);
}

TEST(Pyramid, StagesDoubleVoxelRadiusAndSigma) {
  const Pyramid pyr = kpconv_pyramid_build(test_pair(), small_options());
  ASSERT_EQ(pyr.stages.size(), 4u);
  EXPECT_EQ(pyr.num_clouds(), 2);
  for (int s = 0; s < 4; ++s) {
    const auto& st = pyr.stages[s];
    EXPECT_DOUBLE_EQ(st.voxel, 0.025 * (1 << s));
    EXPECT_DOUBLE_EQ(st.radius, 2.5 * st.voxel);
    EXPECT_DOUBLE_EQ(st.sigma, 2.0 * st.voxel);
    EXPECT_EQ(st.points.dim(0), st.lengths[0] + st.lengths[1]);
    if (s > 0) {
      EXPECT_LT(st.points.dim(0), pyr.stages[s - 1].points.dim(0));
    }
    EXPECT_EQ(st.neighbors.rows(), st.points.dim(0));
    EXPECT_EQ(st.neighbors.num_supports, st.points.dim(0));
  }
  EXPECT_EQ(pyr.stages[0].lengths, (std::vector<int64_t>{1600, 1200}));
  // KITTI preset: 0.30 m voxels, 4.25 voxel radius.
  EXPECT_DOUBLE_EQ(PyramidOptions::kitti().radius(0), 1.275);
}

TEST(Pyramid, CoarserStagesAreBarycentreSubsamplesPerCloud) {
  const auto clouds = test_pair();
  const Pyramid pyr = kpconv_pyramid_build(clouds, small_options());
  VoxelOptions vo;
  vo.voxel_size = 0.05;
  PointCloud pc;
  pc.points = clouds[1];
  const PointsF expected = voxel_subsample(pc, vo).cloud.points;
  const auto& st = pyr.stages[1];
  ASSERT_EQ(st.lengths[1], expected.rows());
  const auto got = rows_of(st.points, st.lengths[0], st.lengths[1]);
  EXPECT_EQ(got, std::vector<float>(expected.data(), expected.data() + expected.size()));
}

// Conv and pool tables equal pipeline's brute-force search run inside each cloud (float
// distances, ties by index), truncated to the limit, shadow-padded, with global indices.
void expect_tables_match_brute_force(const PyramidOptions& options) {
  const Pyramid pyr = kpconv_pyramid_build(test_pair(), options);
  for (int s = 0; s + 1 < 4; ++s) {
    const auto& st = pyr.stages[s];
    const auto& next = pyr.stages[s + 1];
    const int limit = options.neighbor_limits[s];
    const float r2 = float(st.radius * st.radius);
    int64_t s0 = 0, n0 = 0;
    for (int c = 0; c < 2; ++c) {
      const PointsF sup = to_points(rows_of(st.points, s0, st.lengths[c]));
      const PointsF nq = to_points(rows_of(next.points, n0, next.lengths[c]));
      struct Case { const NeighborTable* t; const PointsF* q; int64_t row0; };
      for (const Case& k : {Case{&st.neighbors, &sup, s0}, Case{&st.pools, &nq, n0}}) {
        const RadiusNeighbors ref = radius_search_brute(sup, *k.q, r2, limit);
        ASSERT_LE(ref.max_count(), k.t->cols());
        ASSERT_LE(k.t->cols(), limit);
        EXPECT_EQ(k.t->num_supports, st.points.dim(0));
        for (int64_t q = 0; q < k.q->rows(); ++q)
          for (int64_t h = 0; h < k.t->cols(); ++h) {
            const int64_t e = ref.offsets[q] + h;
            const int32_t want = e < ref.offsets[q + 1] ? int32_t(s0 + ref.indices[e]) : int32_t(st.points.dim(0));
            ASSERT_EQ((*k.t->index)(k.row0 + q, h), want) << "stage " << s << " cloud " << c << " row " << q;
          }
      }
      s0 += st.lengths[c], n0 += next.lengths[c];
    }
  }
}

TEST(Pyramid, TablesMatchBruteForceWithinEachCloud) { expect_tables_match_brute_force(small_options()); }

// Limits below the ~20 neighbours of these clouds: every conv and pool row is cut to the limit,
// keeping the nearest (by (dist2, index)).
TEST(Pyramid, TablesAreCutToTheNeighbourLimitsKeepingTheNearest) {
  PyramidOptions o = small_options();
  o.neighbor_limits = {6, 7, 8, 9};
  expect_tables_match_brute_force(o);
  const Pyramid pyr = kpconv_pyramid_build(test_pair(), o);
  for (int s = 0; s + 1 < 4; ++s) EXPECT_EQ(pyr.stages[s].neighbors.cols(), o.neighbor_limits[s]) << s;
}

TEST(Pyramid, UpsamplingPicksNearestCoarsePointOfTheSameCloud) {
  const Pyramid pyr = kpconv_pyramid_build(test_pair(), small_options());
  const auto& st = pyr.stages[0];
  const auto& next = pyr.stages[1];
  ASSERT_EQ(st.upsamples.cols(), 1);
  ASSERT_EQ(st.upsamples.num_supports, next.points.dim(0));
  for (int64_t q = 0; q < st.points.dim(0); ++q) {
    const int c = q < st.lengths[0] ? 0 : 1;
    const int64_t b0 = c == 0 ? 0 : next.lengths[0], b1 = b0 + next.lengths[c];
    double best = 1e30;
    int64_t arg = -1;
    for (int64_t j = b0; j < b1; ++j) {
      double d2 = 0;
      for (int k = 0; k < 3; ++k) {
        const double r = double(next.points.data()[j * 3 + k]) - double(st.points.data()[q * 3 + k]);
        d2 += r * r;
      }
      if (d2 < best) best = d2, arg = j;
    }
    ASSERT_LT(best, 4 * st.radius * st.radius);
    ASSERT_EQ((*st.upsamples.index)(q, 0), arg) << q;
  }
}

// The upsampling table (the nearest coarse point within 2r, ties to the lower index) equals the
// old way of finding it: the whole 2r radius collected, cut to its nearest (radius_search with
// limit 1). The cloud has exact ties: along each axis, voxels [2i, 2i + 2) hold the values
// {2i + 0.5, 2i + 1.5} (barycentre 2i + 1) for even i and {2i} for odd i, so the points at
// 2i + 1.5 lie exactly halfway between two barycentres; the row order is shuffled.
TEST(Pyramid, UpsamplingEqualsTheWholeRadiusWayOnAGridWithTies) {
  std::vector<float> axis;
  for (int i = 0; i < 6; ++i) {
    if (i % 2 == 0) {
      axis.push_back(2.0f * i + 0.5f);
      axis.push_back(2.0f * i + 1.5f);
    } else {
      axis.push_back(2.0f * i);
    }
  }
  const int n = int(axis.size());
  std::vector<int> order(n * n * n);
  for (int i = 0; i < n * n * n; ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), std::mt19937(3));
  PointsF cloud(n * n * n, 3);
  for (int i = 0; i < n * n * n; ++i) {
    const int g = order[i];
    cloud.row(i) << axis[g % n], axis[g / n % n], axis[g / (n * n)];
  }
  PyramidOptions o;
  o.first_voxel = 1.0;
  const PyramidCloud pc = kpconv_pyramid_cloud(cloud, o);
  ASSERT_EQ(int(pc.upsamples.size()), o.num_stages - 1);
  int tied = 0;
  for (int s = 0; s + 1 < o.num_stages; ++s) {
    const KdTree coarse(pc.points[s + 1]);
    const float up2 = float(2 * o.radius(s) * (2 * o.radius(s)));
    const RadiusNeighbors old = radius_search(coarse, pc.points[s], up2, 1);
    EXPECT_EQ(pc.upsamples[s].offsets, old.offsets) << s;
    EXPECT_EQ(pc.upsamples[s].indices, old.indices) << s;
    EXPECT_EQ(pc.upsamples[s].dist2, old.dist2) << s;
    const RadiusNeighbors all = radius_search(coarse, pc.points[s], up2);
    for (size_t q = 0; q + 1 < all.offsets.size(); ++q)
      tied += all.offsets[q + 1] - all.offsets[q] >= 2 &&
              all.dist2[all.offsets[q]] == all.dist2[all.offsets[q] + 1];
  }
  EXPECT_GT(tied, 200);  // the ties are there
}

// A fine point can lie beyond the conv radius r = 2.5 voxels from every coarse point: one point at
// a corner of its stage-1 voxel [0, 2)^3 and nine near the opposite corner put its barycentre
// ~2.96 voxels away. The upsampling row still finds it: the search reaches 2r.
TEST(Pyramid, UpsamplingReachesTwiceTheConvRadius) {
  PointsF cloud(10, 3);
  cloud.row(0) << 0.0f, 0.0f, 0.0f;
  for (int i = 1; i < 10; ++i) cloud.row(i) << 1.9f, 1.9f - 0.01f * i, 1.9f;
  PyramidOptions o;
  o.first_voxel = 1.0;
  const PyramidCloud pc = kpconv_pyramid_cloud(cloud, o);
  ASSERT_EQ(pc.points[1].rows(), 1);
  const float b0 = pc.points[1](0, 0), b1 = pc.points[1](0, 1), b2 = pc.points[1](0, 2);
  const float d2 = b0 * b0 + b1 * b1 + b2 * b2;  // the search's order (x, y, z)
  ASSERT_GT(d2, float(o.radius(0) * o.radius(0)));
  ASSERT_LT(d2, float(4 * o.radius(0) * o.radius(0)));
  EXPECT_EQ(pc.upsamples[0].offsets, (std::vector<int64_t>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10}));
  EXPECT_EQ(pc.upsamples[0].indices, std::vector<int32_t>(10, 0));
  EXPECT_EQ(pc.upsamples[0].dist2[0], d2);
}

TEST(Pyramid, DeterministicAndThreadCountIndependent) {
  const auto clouds = test_pair();
  const Pyramid a = kpconv_pyramid_build(clouds, small_options());
#ifdef COTREG_HAVE_OPENMP
  const int saved = omp_get_max_threads();
  omp_set_num_threads(1);
#endif
  const Pyramid b = kpconv_pyramid_build(clouds, small_options());
#ifdef COTREG_HAVE_OPENMP
  omp_set_num_threads(saved);
#endif
  for (int s = 0; s < 4; ++s) {
    EXPECT_EQ(a.stages[s].points.to_vector(), b.stages[s].points.to_vector());
    EXPECT_EQ(*a.stages[s].neighbors.index, *b.stages[s].neighbors.index);
    if (s < 3) {
      EXPECT_EQ(*a.stages[s].pools.index, *b.stages[s].pools.index);
      EXPECT_EQ(*a.stages[s].upsamples.index, *b.stages[s].upsamples.index);
    }
  }
}

// A cloud's part built once and stacked with different partners (a rotation search's target
// with turned sources) gives each batch the pyramid a fresh build gives: points, lengths, every
// table and its shadow; and the part's stage counts must match the options.
TEST(Pyramid, AReusedCloudPartStacksToTheBatchPyramid) {
  const auto clouds = test_pair();
  const PyramidOptions o = small_options();
  const PyramidCloud tgt = kpconv_pyramid_cloud(clouds[1], o);
  for (double angle : {0.0, 0.7, 2.1}) {
    const Eigen::Matrix3f R = Eigen::AngleAxisf(float(angle), Eigen::Vector3f(0.3f, -0.5f, 0.8f).normalized()).toRotationMatrix();
    const PointsF src = (clouds[0] * R.transpose()).eval();
    const PyramidCloud part = kpconv_pyramid_cloud(src, o);
    const Pyramid a = kpconv_pyramid_stack({&part, &tgt}, o), b = kpconv_pyramid_build({src, clouds[1]}, o);
    ASSERT_EQ(a.stages.size(), b.stages.size());
    for (size_t s = 0; s < a.stages.size(); ++s) {
      const PyramidStage &x = a.stages[s], &y = b.stages[s];
      EXPECT_EQ(x.points.to_vector(), y.points.to_vector()) << s;
      EXPECT_EQ(x.lengths, y.lengths) << s;
      EXPECT_EQ(*x.neighbors.index, *y.neighbors.index) << s;
      EXPECT_EQ(x.neighbors.num_supports, y.neighbors.num_supports) << s;
      if (s + 1 < a.stages.size()) {
        EXPECT_EQ(*x.pools.index, *y.pools.index) << s;
        EXPECT_EQ(*x.upsamples.index, *y.upsamples.index) << s;
        EXPECT_EQ(x.upsamples.num_supports, y.upsamples.num_supports) << s;
      }
    }
  }
  PyramidOptions three = o;
  three.num_stages = 3;
  three.neighbor_limits = {38, 36, 36};
  EXPECT_THROW(kpconv_pyramid_stack({&tgt}, three), Error);
}

TEST(Pyramid, RejectsEmptyNonFiniteAndBadOptions) {
  auto clouds = test_pair();
  clouds[1].resize(0, 3);
  EXPECT_THROW(kpconv_pyramid_build(clouds, small_options()), Error);
  clouds = test_pair();
  clouds[0](5, 1) = std::nanf("");
  EXPECT_THROW(kpconv_pyramid_build(clouds, small_options()), Error);
  PyramidOptions o = small_options();
  o.neighbor_limits = {38, 36};
  EXPECT_THROW(kpconv_pyramid_build(test_pair(), o), Error);
}

// The calibrated limit is the 80th percentile of the per-point valid-neighbour counts
// (smallest n with cumulative count >= 0.8 total), computed here from brute-force counts.
TEST(NeighborCalibration, LimitIsEightiethPercentileOfNeighbourCounts) {
  const auto clouds = test_pair();
  int calls = 0;
  auto next = [&](std::vector<PointsF>& b) {
    if (calls++ >= 3) return false;
    b = clouds;
    return true;
  };
  NeighborCalibrationOptions co;
  co.samples_threshold = 100;  // stage 3 holds ~60 points per pair: needs 2 batches
  const auto res = kpconv_calibrate_neighbor_limits(next, small_options(), co);
  EXPECT_TRUE(res.threshold_reached);
  EXPECT_EQ(res.batches_used, 2);
  const Pyramid pyr = kpconv_pyramid_build(clouds, PyramidOptions{small_options().num_stages, 0.025, 2.5, 2.0, {0, 0, 0, 0}});
  for (int s = 0; s < 4; ++s) {
    const auto& st = pyr.stages[s];
    std::vector<int64_t> counts;
    int64_t r0 = 0;
    for (int c = 0; c < 2; ++c) {
      const auto pts = rows_of(st.points, r0, st.lengths[c]);
      int64_t H = 0;
      const auto nb = test::brute_radius_neighbors(pts, pts, st.radius, 100000, &H);
      for (int64_t q = 0; q < st.lengths[c]; ++q)
        counts.push_back(std::count_if(&nb[q * H], &nb[(q + 1) * H], [&](int32_t j) { return j < st.lengths[c]; }));
      r0 += st.lengths[c];
    }
    // Two identical batches: the histogram doubles, the percentile is the same.
    std::sort(counts.begin(), counts.end());
    const int64_t want = counts[size_t(std::ceil(0.8 * counts.size())) - 1];
    EXPECT_EQ(res.limits[s], want) << "stage " << s;
    EXPECT_EQ(res.samples[s], 2 * int64_t(counts.size()));
  }
}

}  // namespace
}  // namespace cotreg

namespace cotreg {
namespace {

// On the real 3DMatch fragments (2.5 cm) the calibration lands next to the limits the peers
// published for 3DMatch, [38, 36, 36, 38] (they calibrated on the training set).
TEST(NeighborCalibration, RealThreeDMatchFragmentsGivePublishedLimits) {
  const std::string dir = std::string(COTREG_DATA_DIR) + "/3dmatch/fragments/7-scenes-redkitchen/";
  const std::vector<std::string> files = {"cloud_bin_0.ds025.ply", "cloud_bin_6.ds025.ply",
                                          "cloud_bin_21.ds025.ply", "cloud_bin_34.ds025.ply"};
  size_t next = 0;
  auto batch = [&](std::vector<PointsF>& b) {
    if (next >= files.size()) return false;
    b = {cloud_read(dir + files[next]).points, cloud_read(dir + files[next + 1]).points};
    next += 2;
    return true;
  };
  const auto res = kpconv_calibrate_neighbor_limits(batch, PyramidOptions::threedmatch());
  const std::vector<int> published = {38, 36, 36, 38};
  for (int s = 0; s < 4; ++s) EXPECT_NEAR(res.limits[s], published[s], 3) << "stage " << s;
  EXPECT_GT(res.samples[0], 70000);
}

}  // namespace
}  // namespace cotreg
