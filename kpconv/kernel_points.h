// Rigid KPConv kernel point dispositions (Thomas et al. 2019, KPConv; peer-spec §1.2).
//
// A disposition is K points in the unit ball, point 0 fixed at the centre, the others placed by a
// repulsion optimisation (KPConv-PyTorch kernels/kernel_points.py::kernel_point_optimization_debug):
//   E = sum_{a<b} 1/|x_a - x_b| + 5 sum_a |x_a|^2,
// gradient of point a: sum_b (x_b - x_a)/|x_b - x_a|^3 + 10 x_a;
// normalised steps of size min(moving_factor |g|, clip), moving_factor decaying x0.9995, stop
// when no gradient norm of a free point changes by more than 1e-5; then rescaled so the mean
// radius of the non-centre points is `ratio` (0.66). `num_candidates` kernels are optimised from
// independent random starts and the one with the smallest final max-gradient-norm is kept.
//
// Each KPConv layer then draws its own realisation from the unit disposition (load_kernels):
// random rotation about z, N(0, 0.01^2) jitter per coordinate, scaled by the layer's conv radius.
// The realised points are part of the model (saved in checkpoints, never regenerated on load).
#pragma once

#include <Eigen/Core>
#include <cstdint>

namespace cotreg {

// (K, 3), row-major: one kernel point per row.
using KernelPoints = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

struct KernelDispositionOptions {
  int num_points = 15;        // K (CoFiNet/GeoTransformer: 15, `fixed_kernel_points: center`)
  int num_candidates = 100;   // independent optimisations, best one kept (KPC num_kernels = 100)
  int max_iterations = 10000; // KPC cap
  double ratio = 0.66;        // mean radius of the non-centre points in the unit disposition
  double stop_tolerance = 1e-5;  // max |change of a free point's gradient norm| to stop
  uint64_t seed = 0;          // random starts flow from this seed only
  void validate() const;      // throws cotreg::Error
};

struct KernelDispositionResult {
  KernelPoints points;        // (K, 3) unit disposition, row 0 = origin
  int iterations = 0;         // optimisation steps taken (all candidates step together)
  bool converged = false;     // stop criterion met before max_iterations
  int best_candidate = 0;     // index of the kept candidate
  double max_gradient_norm = 0;  // of the kept candidate at the last step
  double min_pair_distance = 0;  // smallest distance between two kernel points (diagnostic)
};

// Deterministic in options.seed (own RNG, independent of the standard library's distributions).
KernelDispositionResult kpconv_kernel_disposition(const KernelDispositionOptions& options = {});

// A layer's kernel: rotate the unit disposition about z by theta ~ U[0, 2 pi), add N(0, jitter^2)
// noise to every coordinate (also the centre, as KPC does), scale by `radius` (the layer's conv
// radius r_i, NOT sigma: peer-spec §1.1). Deterministic in `seed`.
KernelPoints kpconv_layer_kernel_points(const KernelPoints& unit, double radius, uint64_t seed,
                                        double jitter = 0.01);

}  // namespace cotreg
