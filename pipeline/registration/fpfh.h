// FPFH descriptors (Rusu, Blodow, Beetz, ICRA 2009) with Open3D 0.16's exact conventions
// (pipelines/registration/Feature.cpp): hybrid neighbourhood (max_nn nearest within radius,
// the nearest — the point itself — skipped), SPFH = 3 x 11-bin histograms of the pair angles
// (alpha, phi, theta) scaled to sum 100 each, FPFH_i = SPFH_i + normalised sum_k SPFH_k / d_ik^2.
#pragma once

#include "pipeline/geometry/neighbors.h"
#include "pipeline/geometry/point_cloud.h"

namespace cotreg {

constexpr int kFpfhDim = 33;

struct FpfhOptions {
  double radius = 0.125;  // metres (Open3D peer: 5 x voxel)
  int max_nn = 100;
  void validate() const;
};

struct FpfhResult {
  FloatMatrix features;    // (N, 33); a point without neighbours has an all-zero row
  int num_empty = 0;       // points with no neighbour in the radius
};

// atan2(y, x) to within 1e-8 rad (octant reduction + a series), several times faster than libm's.
double fpfh_atan2_approx(double y, double x);
// The alpha-histogram bin of FPFH, floor(11 (atan2(y, x) + pi) / (2 pi)) clamped to 0..10,
// always equal to the bin from std::atan2 (near a bin edge it calls std::atan2).
int fpfh_alpha_bin(double y, double x);

// points and normals: (N, 3); normals unit. Computed in double, stored as float.
FpfhResult fpfh_compute(PointsCRef points, PointsCRef normals, const FpfhOptions& opts);

}  // namespace cotreg
