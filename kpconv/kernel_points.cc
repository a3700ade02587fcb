#include "kpconv/kernel_points.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "common/check.h"
#include "kpconv/random.h"

namespace cotreg {

void KernelDispositionOptions::validate() const {
  COTREG_CHECK(num_points >= 2 && num_points <= 1000,
               "kernel disposition: num_points must be in [2, 1000], got " << num_points);
  COTREG_CHECK(num_candidates >= 1, "kernel disposition: num_candidates must be >= 1, got "
                                        << num_candidates);
  COTREG_CHECK(max_iterations >= 1, "kernel disposition: max_iterations must be >= 1, got "
                                        << max_iterations);
  COTREG_CHECK(ratio > 0 && ratio <= 1, "kernel disposition: ratio must be in (0, 1], got " << ratio);
  COTREG_CHECK(stop_tolerance > 0, "kernel disposition: stop_tolerance must be > 0");
}

KernelDispositionResult kpconv_kernel_disposition(const KernelDispositionOptions& options) {
  options.validate();
  const int K = options.num_points, C = options.num_candidates;
  // Constants of KPC kernel_point_optimization_debug (unit radius).
  const double clip = 0.05, decay = 0.9995, eps = 1e-6;
  double moving_factor = 1e-2;

  // Random start: uniform in the ball of radius sqrt(0.5) (KPC's rejection rule), centre fixed.
  SplitMix64 rng(options.seed);
  std::vector<double> x(size_t(C) * K * 3);  // (C, K, 3)
  for (int c = 0; c < C; ++c) {
    for (int k = 1; k < K; ++k) {
      double* p = &x[(size_t(c) * K + k) * 3];
      do {
        for (int d = 0; d < 3; ++d) p[d] = 2.0 * rng.uniform() - 1.0;
      } while (p[0] * p[0] + p[1] * p[1] + p[2] * p[2] >= 0.5);
    }
  }

  std::vector<double> grad(x.size()), norm(size_t(C) * K), old_norm(size_t(C) * K, 0.0);
  std::vector<double> last_max(C, 0.0);
  KernelDispositionResult res;
  int step = 0;
  for (; step < options.max_iterations; ++step) {
    // Gradient of the energy for point a: sum_b (x_b - x_a) / |x_b - x_a|^3 + 10 x_a.
    for (int c = 0; c < C; ++c) {
      const double* xc = &x[size_t(c) * K * 3];
      double* gc = &grad[size_t(c) * K * 3];
      double max_norm = 0;
      for (int a = 0; a < K; ++a) {
        double g[3] = {10 * xc[a * 3], 10 * xc[a * 3 + 1], 10 * xc[a * 3 + 2]};
        for (int b = 0; b < K; ++b) {
          if (b == a) continue;
          const double d0 = xc[b * 3] - xc[a * 3], d1 = xc[b * 3 + 1] - xc[a * 3 + 1],
                       d2 = xc[b * 3 + 2] - xc[a * 3 + 2];
          const double r2 = d0 * d0 + d1 * d1 + d2 * d2;
          const double inv = 1.0 / (r2 * std::sqrt(r2) + eps);
          g[0] += d0 * inv, g[1] += d1 * inv, g[2] += d2 * inv;
        }
        gc[a * 3] = g[0], gc[a * 3 + 1] = g[1], gc[a * 3 + 2] = g[2];
        norm[size_t(c) * K + a] = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
        max_norm = std::max(max_norm, norm[size_t(c) * K + a]);
      }
      last_max[c] = max_norm;
    }
    // Stop once no free point's gradient norm changes any more (all candidates together, as KPC).
    double change = 0;
    for (int c = 0; c < C; ++c)
      for (int a = 1; a < K; ++a)
        change = std::max(change, std::abs(old_norm[size_t(c) * K + a] - norm[size_t(c) * K + a]));
    if (change < options.stop_tolerance) {
      res.converged = true;
      break;
    }
    old_norm = norm;
    // Move the free points along their normalised gradients (the centre stays at the origin).
    for (int c = 0; c < C; ++c) {
      for (int a = 1; a < K; ++a) {
        const double n = norm[size_t(c) * K + a];
        const double move = std::min(moving_factor * n, clip) / (n + eps);
        double* p = &x[(size_t(c) * K + a) * 3];
        const double* g = &grad[(size_t(c) * K + a) * 3];
        for (int d = 0; d < 3; ++d) p[d] -= move * g[d];
      }
    }
    moving_factor *= decay;
  }
  res.iterations = step;

  // Rescale all candidates by one factor so the mean radius of the free points is `ratio`.
  double sum_r = 0;
  for (int c = 0; c < C; ++c)
    for (int a = 1; a < K; ++a) {
      const double* p = &x[(size_t(c) * K + a) * 3];
      sum_r += std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    }
  const double scale = options.ratio / (sum_r / (double(C) * (K - 1)));

  // Best candidate = smallest max-gradient-norm at the last computed step. (KPC reads row -1 of
  // its saved norms, which is all zeros when the loop stopped early: KPC issue #65.)
  res.best_candidate = int(std::min_element(last_max.begin(), last_max.end()) - last_max.begin());
  res.max_gradient_norm = last_max[res.best_candidate];
  res.points.resize(K, 3);
  for (int a = 0; a < K; ++a)
    for (int d = 0; d < 3; ++d)
      res.points(a, d) = scale * x[(size_t(res.best_candidate) * K + a) * 3 + d];
  res.min_pair_distance = std::numeric_limits<double>::infinity();
  for (int a = 0; a < K; ++a)
    for (int b = a + 1; b < K; ++b)
      res.min_pair_distance =
          std::min(res.min_pair_distance, (res.points.row(a) - res.points.row(b)).norm());
  return res;
}

KernelPoints kpconv_layer_kernel_points(const KernelPoints& unit, double radius, uint64_t seed,
                                        double jitter) {
  COTREG_CHECK(unit.rows() >= 1 && unit.allFinite(), "layer kernel: empty or non-finite disposition");
  COTREG_CHECK(radius > 0 && std::isfinite(radius), "layer kernel: radius must be > 0, got " << radius);
  COTREG_CHECK(jitter >= 0, "layer kernel: jitter must be >= 0, got " << jitter);
  SplitMix64 rng(seed);
  const double theta = 2.0 * M_PI * rng.uniform();
  Eigen::Matrix3d R;  // KPC multiplies row vectors on the right: p' = p R
  R << std::cos(theta), -std::sin(theta), 0, std::sin(theta), std::cos(theta), 0, 0, 0, 1;
  KernelPoints out(unit.rows(), 3);
  for (Eigen::Index a = 0; a < unit.rows(); ++a)
    for (int d = 0; d < 3; ++d) out(a, d) = unit(a, d) + jitter * rng.normal();
  out = (radius * out) * R;
  return out;
}

}  // namespace cotreg
