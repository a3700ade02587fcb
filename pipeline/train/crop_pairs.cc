#include "pipeline/train/crop_pairs.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "common/check.h"
#include "pipeline/geometry/subsample.h"
#include "pipeline/train/supervision.h"

namespace cotreg {
namespace {

Eigen::Vector3d random_unit_vector(Rng& rng) {
  const double z = rng.uniform(-1.0, 1.0);
  const double phi = rng.uniform(0.0, 2.0 * M_PI);
  const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
  return {r * std::cos(phi), r * std::sin(phi), z};
}

PointCloud gather(const PointCloud& cloud, const std::vector<int32_t>& rows) {
  PointCloud out;
  out.points.resize(static_cast<Eigen::Index>(rows.size()), 3);
  for (size_t k = 0; k < rows.size(); ++k) out.points.row(k) = cloud.points.row(rows[k]);
  if (cloud.has_normals()) {
    out.normals.resize(static_cast<Eigen::Index>(rows.size()), 3);
    for (size_t k = 0; k < rows.size(); ++k) out.normals.row(k) = cloud.normals.row(rows[k]);
  }
  return out;
}

// Barycentre voxel subsampling on a grid shifted by a random offset in [0, voxel)^3.
PointCloud resample(const PointCloud& cloud, double voxel, Rng& rng) {
  const Eigen::RowVector3f offset(static_cast<float>(rng.uniform(0.0, voxel)),
                                  static_cast<float>(rng.uniform(0.0, voxel)),
                                  static_cast<float>(rng.uniform(0.0, voxel)));
  PointCloud shifted = cloud;
  shifted.points.rowwise() += offset;
  VoxelOptions vo;
  vo.voxel_size = voxel;
  vo.mode = VoxelMode::kBarycentre;
  PointCloud out = voxel_subsample(shifted, vo).cloud;
  out.points.rowwise() -= offset;
  return out;
}

void add_noise(PointsF* points, double sigma, Rng& rng) {
  for (Eigen::Index i = 0; i < points->rows(); ++i) {
    for (int c = 0; c < 3; ++c) {
      const double n = std::clamp(rng.normal(), -3.0, 3.0) * sigma;
      (*points)(i, c) += static_cast<float>(n);
    }
  }
}

}  // namespace

void CropPairOptions::validate() const {
  COTREG_CHECK(overlap_min > 0 && overlap_min <= overlap_max && overlap_max < 1,
               "CropPairOptions: need 0 < overlap_min <= overlap_max < 1, got [" << overlap_min << ", "
                                                                                 << overlap_max << "]");
  COTREG_CHECK(voxel >= 0 && std::isfinite(voxel), "CropPairOptions: voxel must be >= 0, got " << voxel);
  COTREG_CHECK(noise_sigma >= 0 && std::isfinite(noise_sigma),
               "CropPairOptions: noise_sigma must be >= 0, got " << noise_sigma);
  COTREG_CHECK(max_rotation_deg >= 0 && max_rotation_deg <= 180,
               "CropPairOptions: max_rotation_deg must be in [0, 180], got " << max_rotation_deg);
  COTREG_CHECK(max_translation >= 0 && std::isfinite(max_translation),
               "CropPairOptions: max_translation must be >= 0, got " << max_translation);
  COTREG_CHECK(overlap_radius > 0 && std::isfinite(overlap_radius),
               "CropPairOptions: overlap_radius must be > 0, got " << overlap_radius);
  COTREG_CHECK(min_points >= 3, "CropPairOptions: min_points must be >= 3, got " << min_points);
}

Transform random_rigid_transform(Rng& rng, double max_rotation_deg, double max_translation) {
  const Eigen::Vector3d axis = random_unit_vector(rng);
  const double angle = rng.uniform(0.0, max_rotation_deg) * M_PI / 180.0;
  Eigen::Vector3d t;
  for (int c = 0; c < 3; ++c) t[c] = rng.uniform(-max_translation, max_translation);
  return transform_from_rt(Eigen::AngleAxisd(angle, axis).toRotationMatrix(), t);
}

CropPair crop_pair_make(const PointCloud& scan, const CropPairOptions& o, uint64_t seed,
                        const std::string& what) {
  CropPair pair;
  if (!crop_pair_try_make(scan, o, seed, what, &pair)) {
    throw Error(what + ": crop pair too small (" + std::to_string(pair.source.size()) + " and " +
                std::to_string(pair.target.size()) + " points, need " +
                std::to_string(o.min_points) + "); lower the voxel or use a denser scan");
  }
  return pair;
}

bool crop_pair_try_make(const PointCloud& scan, const CropPairOptions& o, uint64_t seed,
                        const std::string& what, CropPair* out) {
  o.validate();
  if (scan.size() == 0) throw Error(what + ": empty scan, cannot make a crop pair");
  point_cloud_validate(scan, what);
  Rng rng(seed);

  // 1. Split direction and overlap. Two slabs of equal size a*N along d share the middle band
  //    [1 - a, a] of the ranks: the shared fraction of each crop is (2a - 1) / a = overlap,
  //    so a = 1 / (2 - overlap).
  Eigen::Vector3d d;
  if (o.split == CropSplit::kHorizontal) {
    const double phi = rng.uniform(0.0, 2.0 * M_PI);
    d = {std::cos(phi), std::sin(phi), 0.0};
  } else {
    d = random_unit_vector(rng);
  }
  CropPair pair;
  pair.overlap_drawn = rng.uniform(o.overlap_min, o.overlap_max);
  const double a = 1.0 / (2.0 - pair.overlap_drawn);

  const Eigen::Index n = scan.size();
  std::vector<double> proj(n);
  for (Eigen::Index i = 0; i < n; ++i) proj[i] = scan.points.row(i).cast<double>().dot(d);
  std::vector<int32_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int32_t x, int32_t y) { return proj[x] < proj[y]; });
  const Eigen::Index n_crop = std::max<Eigen::Index>(1, std::llround(a * static_cast<double>(n)));
  std::vector<int32_t> src_rows(order.begin(), order.begin() + n_crop);
  std::vector<int32_t> tgt_rows(order.end() - n_crop, order.end());
  std::sort(src_rows.begin(), src_rows.end());  // keep the scan's own order inside each crop
  std::sort(tgt_rows.begin(), tgt_rows.end());
  PointCloud src = gather(scan, src_rows);
  PointCloud tgt = gather(scan, tgt_rows);

  // 2. Independent resampling, then the overlap actually achieved (common frame, no noise).
  if (o.voxel > 0) {
    src = with_context(what, [&] { return resample(src, o.voxel, rng); });
    tgt = with_context(what, [&] { return resample(tgt, o.voxel, rng); });
  }
  if (src.size() < o.min_points || tgt.size() < o.min_points) {
    pair.source = std::move(src);  // the crops as drawn, for the caller's message
    pair.target = std::move(tgt);
    *out = std::move(pair);
    return false;
  }
  if (o.measure_overlap) {  // no random draw: off or on, the rest of the pair is the same
    const OverlapLabels l =
        overlap_labels(src.points, tgt.points, Transform::Identity(), o.overlap_radius);
    pair.overlap_measured = l.source_ratio;
  }

  // 3. Noise and independent rigid motions: src' = Ts src, tgt' = Tt tgt, so
  //    tgt' = Tt Ts^-1 src' and T_gt = Tt Ts^-1.
  if (o.noise_sigma > 0) {
    add_noise(&src.points, o.noise_sigma, rng);
    add_noise(&tgt.points, o.noise_sigma, rng);
  }
  const Transform Ts = random_rigid_transform(rng, o.max_rotation_deg, o.max_translation);
  const Transform Tt = random_rigid_transform(rng, o.max_rotation_deg, o.max_translation);
  pair.source = transform_cloud(Ts, src);
  pair.target = transform_cloud(Tt, tgt);
  pair.T_gt = transform_compose(Tt, transform_inverse(Ts));
  *out = std::move(pair);
  return true;
}

}  // namespace cotreg
