#include "kpconv/pyramid.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include "common/check.h"
#include "pipeline/geometry/neighbors.h"
#include "pipeline/geometry/subsample.h"

namespace cotreg {

void PyramidOptions::validate() const {
  COTREG_CHECK(num_stages >= 1 && num_stages <= 16, "pyramid: num_stages must be in [1, 16], got " << num_stages);
  COTREG_CHECK(first_voxel > 0 && std::isfinite(first_voxel), "pyramid: first_voxel must be > 0, got " << first_voxel);
  COTREG_CHECK(conv_radius > 0 && std::isfinite(conv_radius), "pyramid: conv_radius must be > 0, got " << conv_radius);
  COTREG_CHECK(kp_extent > 0 && std::isfinite(kp_extent), "pyramid: kp_extent must be > 0, got " << kp_extent);
  COTREG_CHECK(int(neighbor_limits.size()) == num_stages,
               "pyramid: " << neighbor_limits.size() << " neighbour limits for " << num_stages << " stages");
  for (int l : neighbor_limits) COTREG_CHECK(l >= 0, "pyramid: neighbour limits must be >= 0, got " << l);
}

PyramidOptions PyramidOptions::threedmatch() { return PyramidOptions{}; }

PyramidOptions PyramidOptions::kitti() {
  PyramidOptions o;
  o.first_voxel = 0.30;
  o.conv_radius = 4.25;
  o.neighbor_limits = {0, 0, 0, 0};
  return o;
}

void NeighborCalibrationOptions::validate() const {
  COTREG_CHECK(keep_ratio > 0 && keep_ratio <= 1, "calibration: keep_ratio must be in (0, 1], got " << keep_ratio);
  COTREG_CHECK(samples_threshold >= 1, "calibration: samples_threshold must be >= 1");
  COTREG_CHECK(hist_size >= 0, "calibration: hist_size must be >= 0");
}

namespace {

using PointsMap = Eigen::Map<const PointsF>;

// Radius neighbours of every query cloud c among support cloud c (same number of clouds),
// stacked into one table: global support indices, width = min(limit, longest row) (limit 0: the
// longest row), padding = total number of supports.
NeighborTable stacked_radius_table(const std::vector<PointsMap>& queries,
                                   const std::vector<PointsMap>& supports, double radius, int limit) {
  std::vector<RadiusNeighbors> rows(queries.size());
  int64_t nq = 0, ns = 0;
  int width = 0;
  for (size_t c = 0; c < queries.size(); ++c) {
    const KdTree tree(supports[c]);
    rows[c] = radius_search(tree, queries[c], float(radius * radius), limit);
    width = std::max(width, rows[c].max_count());
    nq += queries[c].rows();
    ns += supports[c].rows();
  }
  auto index = std::make_shared<NeighborIndex>(nq, width);
  index->setConstant(int32_t(ns));
  int64_t q0 = 0, s0 = 0;
  for (size_t c = 0; c < queries.size(); ++c) {
    const RadiusNeighbors& nb = rows[c];
    for (int64_t q = 0; q < queries[c].rows(); ++q)
      for (int64_t e = nb.offsets[q], h = 0; e < nb.offsets[q + 1]; ++e, ++h)
        (*index)(q0 + q, h) = int32_t(s0 + nb.indices[e]);
    q0 += queries[c].rows();
    s0 += supports[c].rows();
  }
  return NeighborTable{index, ns};
}

ag::Tensor stack_points(const std::vector<PointsF>& clouds, std::vector<int64_t>* lengths) {
  int64_t n = 0;
  for (const auto& c : clouds) n += c.rows();
  ag::Tensor t = ag::Tensor::empty({n, 3});
  lengths->clear();
  int64_t r = 0;
  for (const auto& c : clouds) {
    std::copy(c.data(), c.data() + c.size(), t.data() + r * 3);
    r += c.rows();
    lengths->push_back(c.rows());
  }
  return t;
}

std::vector<PointsMap> cloud_views(const ag::Tensor& points, const std::vector<int64_t>& lengths) {
  std::vector<PointsMap> v;
  int64_t r = 0;
  for (int64_t len : lengths) {
    v.emplace_back(points.data() + r * 3, len, 3);
    r += len;
  }
  return v;
}

}  // namespace

Pyramid kpconv_pyramid_build(const std::vector<PointsF>& clouds, const PyramidOptions& options) {
  options.validate();
  COTREG_CHECK(!clouds.empty(), "pyramid: no clouds");
  for (size_t c = 0; c < clouds.size(); ++c) {
    COTREG_CHECK(clouds[c].rows() > 0, "pyramid: cloud " << c << " is empty");
    COTREG_CHECK(clouds[c].allFinite(), "pyramid: cloud " << c << " has NaN/Inf coordinates");
  }
  Pyramid pyr;
  pyr.stages.resize(options.num_stages);
  std::vector<PointsF> level = clouds;
  for (int s = 0; s < options.num_stages; ++s) {
    PyramidStage& st = pyr.stages[s];
    st.voxel = options.voxel(s), st.radius = options.radius(s), st.sigma = options.sigma(s);
    st.points = stack_points(level, &st.lengths);
    const auto views = cloud_views(st.points, st.lengths);
    st.neighbors = stacked_radius_table(views, views, st.radius, options.neighbor_limits[s]);
    if (s + 1 == options.num_stages) break;
    VoxelOptions vo;
    vo.voxel_size = options.voxel(s + 1);
    vo.mode = VoxelMode::kBarycentre;
    for (size_t c = 0; c < level.size(); ++c) {
      PointCloud pc;
      pc.points = views[c];
      level[c] = voxel_subsample(pc, vo).cloud.points;
    }
    std::vector<int64_t> next_lengths;
    const ag::Tensor next = stack_points(level, &next_lengths);
    const auto next_views = cloud_views(next, next_lengths);
    st.pools = stacked_radius_table(next_views, views, st.radius, options.neighbor_limits[s]);
    st.upsamples = stacked_radius_table(views, next_views, 2 * st.radius, 1);
  }
  return pyr;
}

NeighborCalibrationResult kpconv_calibrate_neighbor_limits(
    const std::function<bool(std::vector<PointsF>&)>& next_batch, const PyramidOptions& options,
    const NeighborCalibrationOptions& calibration) {
  calibration.validate();
  PyramidOptions unlimited = options;
  unlimited.neighbor_limits.assign(options.num_stages, 0);
  unlimited.validate();
  const int S = options.num_stages;
  // Peers: hist_n = ceil(4/3 pi (deform_radius + 1)^3) with deform_radius = 5.
  const int hist = calibration.hist_size > 0 ? calibration.hist_size
                                             : int(std::ceil(4.0 / 3.0 * M_PI * 216.0));
  NeighborCalibrationResult res;
  res.histograms.assign(S, std::vector<int64_t>(hist, 0));
  res.samples.assign(S, 0);
  std::vector<PointsF> batch;
  while (next_batch(batch)) {
    const Pyramid pyr = kpconv_pyramid_build(batch, unlimited);
    ++res.batches_used;
    for (int s = 0; s < S; ++s) {
      const NeighborTable& nb = pyr.stages[s].neighbors;
      for (int64_t q = 0; q < nb.rows(); ++q) {
        const int64_t n = nb.row_count(q);
        if (n < hist) ++res.histograms[s][n];  // as np.bincount(...)[:hist_n]: larger counts drop
      }
    }
    for (int s = 0; s < S; ++s) {
      res.samples[s] = 0;
      for (int64_t v : res.histograms[s]) res.samples[s] += v;
    }
    if (*std::min_element(res.samples.begin(), res.samples.end()) > calibration.samples_threshold) {
      res.threshold_reached = true;
      break;
    }
  }
  COTREG_CHECK(res.batches_used > 0, "calibration: no batches");
  res.limits.assign(S, 0);
  for (int s = 0; s < S; ++s) {
    // limit = #{n : cumsum(hist)[n] < keep_ratio * total}
    int64_t cum = 0;
    const double bound = calibration.keep_ratio * double(res.samples[s]);
    for (int n = 0; n < hist; ++n) {
      cum += res.histograms[s][n];
      res.limits[s] += double(cum) < bound;
    }
  }
  return res;
}

}  // namespace cotreg
