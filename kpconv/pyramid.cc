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

// One table from the clouds' radius rows (rows[c]: queries of cloud c among supports of cloud c,
// cloud-local indices): global support indices, width = the longest row over the clouds (the
// rows are already capped at the stage's limit), padding = the total number of supports.
NeighborTable stacked_table(const std::vector<const RadiusNeighbors*>& rows, const std::vector<int64_t>& supports) {
  int64_t nq = 0, ns = 0;
  int width = 0;
  for (size_t c = 0; c < rows.size(); ++c) {
    width = std::max(width, rows[c]->max_count());
    nq += int64_t(rows[c]->offsets.size()) - 1;
    ns += supports[c];
  }
  auto index = std::make_shared<NeighborIndex>(nq, width);
  index->setConstant(int32_t(ns));
  int64_t q0 = 0, s0 = 0;
  for (size_t c = 0; c < rows.size(); ++c) {
    const RadiusNeighbors& nb = *rows[c];
    const int64_t n = int64_t(nb.offsets.size()) - 1;
    for (int64_t q = 0; q < n; ++q)
      for (int64_t e = nb.offsets[q], h = 0; e < nb.offsets[q + 1]; ++e, ++h)
        (*index)(q0 + q, h) = int32_t(s0 + nb.indices[e]);
    q0 += n;
    s0 += supports[c];
  }
  return NeighborTable{index, ns};
}

ag::Tensor stack_points(const std::vector<const PointsF*>& clouds, std::vector<int64_t>* lengths) {
  int64_t n = 0;
  for (const PointsF* c : clouds) n += c->rows();
  ag::Tensor t = ag::Tensor::empty({n, 3});
  lengths->clear();
  int64_t r = 0;
  for (const PointsF* c : clouds) {
    std::copy(c->data(), c->data() + c->size(), t.data() + r * 3);
    r += c->rows();
    lengths->push_back(c->rows());
  }
  return t;
}

}  // namespace

PyramidCloud kpconv_pyramid_cloud(const PointsF& cloud, const PyramidOptions& options) {
  options.validate();
  COTREG_CHECK(cloud.rows() > 0, "pyramid: the cloud is empty");
  COTREG_CHECK(cloud.allFinite(), "pyramid: the cloud has NaN/Inf coordinates");
  const int S = options.num_stages;
  PyramidCloud pc;
  pc.points.reserve(S);  // the trees below point into these buffers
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
    pc.pools.push_back(radius_search(*tree, next, r2, options.neighbor_limits[s]));  // among stage s
    tree = std::make_unique<KdTree>(next);  // stage s + 1: the upsampling now, its convs next
    const float up2 = float(2 * options.radius(s) * (2 * options.radius(s)));
    pc.upsamples.push_back(radius_nearest_search(*tree, here, up2));  // = radius_search(.., up2, 1)
  }
  return pc;
}

Pyramid kpconv_pyramid_stack(const std::vector<const PyramidCloud*>& clouds, const PyramidOptions& options) {
  options.validate();
  COTREG_CHECK(!clouds.empty(), "pyramid: no clouds");
  const int S = options.num_stages;
  for (size_t c = 0; c < clouds.size(); ++c)
    COTREG_CHECK(int(clouds[c]->points.size()) == S && int(clouds[c]->neighbors.size()) == S,
                 "pyramid: cloud " << c << " has " << clouds[c]->points.size() << " stages, the options " << S);
  Pyramid pyr;
  pyr.stages.resize(S);
  for (int s = 0; s < S; ++s) {
    PyramidStage& st = pyr.stages[s];
    st.voxel = options.voxel(s), st.radius = options.radius(s), st.sigma = options.sigma(s);
    std::vector<const PointsF*> level;
    std::vector<const RadiusNeighbors*> conv, pool, up;
    std::vector<int64_t> here, next;
    for (const PyramidCloud* pc : clouds) {
      level.push_back(&pc->points[s]);
      here.push_back(pc->points[s].rows());
      conv.push_back(&pc->neighbors[s]);
      if (s + 1 < S) {
        next.push_back(pc->points[s + 1].rows());
        pool.push_back(&pc->pools[s]);
        up.push_back(&pc->upsamples[s]);
      }
    }
    st.points = stack_points(level, &st.lengths);
    st.neighbors = stacked_table(conv, here);
    if (s + 1 == S) break;
    st.pools = stacked_table(pool, here);    // stage-(s+1) rows among stage-s supports
    st.upsamples = stacked_table(up, next);  // stage-s rows among stage-(s+1) supports
  }
  return pyr;
}

Pyramid kpconv_pyramid_build(const std::vector<PointsF>& clouds, const PyramidOptions& options) {
  options.validate();
  COTREG_CHECK(!clouds.empty(), "pyramid: no clouds");
  for (size_t c = 0; c < clouds.size(); ++c) {
    COTREG_CHECK(clouds[c].rows() > 0, "pyramid: cloud " << c << " is empty");
    COTREG_CHECK(clouds[c].allFinite(), "pyramid: cloud " << c << " has NaN/Inf coordinates");
  }
  std::vector<PyramidCloud> parts;
  parts.reserve(clouds.size());
  for (const PointsF& c : clouds) parts.push_back(kpconv_pyramid_cloud(c, options));
  std::vector<const PyramidCloud*> ptrs;
  for (const PyramidCloud& p : parts) ptrs.push_back(&p);
  return kpconv_pyramid_stack(ptrs, options);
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
