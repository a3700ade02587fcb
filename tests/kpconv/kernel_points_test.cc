#include "kpconv/kernel_points.h"

#include <gtest/gtest.h>

#include "common/check.h"

namespace cotreg {
namespace {

// Optimising 100 candidates to convergence takes about a second; share one result.
const KernelDispositionResult& default_disposition() {
  static const KernelDispositionResult res = kpconv_kernel_disposition();
  return res;
}

TEST(KernelDisposition, CentreFixedAndShellAtRatio) {
  const auto& res = default_disposition();
  ASSERT_EQ(res.points.rows(), 15);
  EXPECT_EQ(res.points.row(0).norm(), 0.0);
  double mean = 0;
  for (int k = 1; k < 15; ++k) {
    const double r = res.points.row(k).norm();
    // KPC's k_015_center_3D.ply: 14 points on a shell of radius 0.654-0.661.
    EXPECT_NEAR(r, 0.66, 0.03) << "point " << k;
    mean += r / 14;
  }
  EXPECT_NEAR(mean, 0.66, 0.01);
}

TEST(KernelDisposition, ConvergesAndSpreadsPoints) {
  const auto& res = default_disposition();
  EXPECT_TRUE(res.converged) << res.iterations << " iterations";
  EXPECT_LT(res.iterations, 10000);
  // 14 points on a 0.66 shell: an even spread has neighbours ~0.6 apart; a clumped one does not.
  EXPECT_GT(res.min_pair_distance, 0.45);
}

TEST(KernelDisposition, DeterministicInSeed) {
  KernelDispositionOptions opt;
  opt.num_candidates = 4;
  const auto a = kpconv_kernel_disposition(opt);
  const auto b = kpconv_kernel_disposition(opt);
  EXPECT_EQ(a.points, b.points);
  opt.seed = 7;
  const auto c = kpconv_kernel_disposition(opt);
  EXPECT_GT((a.points - c.points).norm(), 1e-3);
}

TEST(KernelDisposition, RejectsBadOptions) {
  KernelDispositionOptions opt;
  opt.num_points = 1;
  EXPECT_THROW(kpconv_kernel_disposition(opt), Error);
  opt = {};
  opt.ratio = 0;
  EXPECT_THROW(kpconv_kernel_disposition(opt), Error);
}

TEST(LayerKernelPoints, RotatesAboutZScalesByRadiusAndJitters) {
  const auto& unit = default_disposition().points;
  const double radius = 0.0625;  // 3DMatch stage-0 conv radius
  const KernelPoints kp = kpconv_layer_kernel_points(unit, radius, 3);
  ASSERT_EQ(kp.rows(), 15);
  for (int k = 0; k < 15; ++k) {
    // z is kept by a rotation about z; radius and z move only by the 0.01 jitter (x radius).
    EXPECT_NEAR(kp(k, 2), radius * unit(k, 2), radius * 0.05) << k;
    EXPECT_NEAR(kp.row(k).norm(), radius * unit.row(k).norm(), radius * 0.06) << k;
  }
  const KernelPoints no_jitter = kpconv_layer_kernel_points(unit, radius, 3, 0.0);
  for (int k = 0; k < 15; ++k) {
    EXPECT_NEAR(no_jitter.row(k).norm(), radius * unit.row(k).norm(), 1e-12);
    EXPECT_NEAR(no_jitter(k, 2), radius * unit(k, 2), 1e-12);
  }
  EXPECT_EQ(kp, kpconv_layer_kernel_points(unit, radius, 3));
  EXPECT_GT((kp - kpconv_layer_kernel_points(unit, radius, 4)).norm(), 1e-4);
  EXPECT_THROW(kpconv_layer_kernel_points(unit, -1.0, 3), Error);
}

}  // namespace
}  // namespace cotreg
