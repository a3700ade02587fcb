#include "kpconv/kpconv.h"

#include <gtest/gtest.h>

#include "autograd/gradcheck.h"
#include "kpconv/kpconv_op.h"
#include "tests/kpconv/test_util.h"

namespace cotreg {
namespace {

using ag::Tape;
using ag::TensorD;
using ag::Tensor;

// A small conv problem: 40 points on a patch, radius 2.5 voxel, sigma 2 voxel.
struct SmallCloud {
  std::vector<double> pts;
  NeighborTable nb;
  std::vector<double> kp;
  double voxel;
  explicit SmallCloud(int64_t n, uint32_t seed) {
    voxel = 1.0 / std::sqrt(double(n));
    pts = test::surface_cloud<double>(n, 1.0, seed);
    int64_t H = 0;
    const auto idx = test::brute_radius_neighbors(pts, pts, 2.5 * voxel, 38, &H);
    nb.index = std::make_shared<NeighborIndex>(Eigen::Map<const NeighborIndex>(idx.data(), n, H));
    nb.num_supports = n;
    const auto kpv = test::random_values<double>(45, seed + 3, -1.6 * voxel, 1.6 * voxel);
    kp.assign(kpv.begin(), kpv.end());
    kp[0] = kp[1] = kp[2] = 0;
  }
  int64_t n() const { return int64_t(pts.size() / 3); }
};

TEST(KpconvAutograd, ForwardEqualsRawKernel) {
  SmallCloud c(80, 3);
  const int64_t n = c.n();
  TensorD pts = TensorD::from_vector({n, 3}, c.pts), kp = TensorD::from_vector({15, 3}, c.kp);
  TensorD f = TensorD::uniform({n, 4}, 1, -0.5, 1.0), w = TensorD::randn({15, 4, 3}, 2);
  Tape tape;
  KpconvOptions opt;
  opt.sigma = 2 * c.voxel;
  const TensorD out = kpconv(tape, f, w, pts, pts, c.nb, kp, opt);
  ASSERT_EQ(out.shape, (ag::Shape{n, 3}));
  KpconvGeometry<double> g;
  g.queries = g.supports = c.pts.data(), g.neighbors = c.nb.data(), g.kernel_points = c.kp.data();
  g.N = g.M = n, g.H = c.nb.cols(), g.K = 15, g.sigma = opt.sigma, g.normalize = true;
  std::vector<double> ref(n * 3);
  kpconv_forward_naive(ref.data(), g, f.data(), w.data(), 4, 3);
  EXPECT_LT(test::max_rel_diff(out.to_vector(), ref), 1e-13);
  EXPECT_EQ(tape.size(), 0u);  // nothing required grad: nothing recorded
}

TEST(KpconvAutograd, GradcheckFeaturesWeightsAndPositions) {
  const test::OmpThreads one(1);
  SmallCloud c(30, 5);
  const int64_t n = c.n();
  KpconvOptions opt;
  opt.sigma = 2 * c.voxel;
  TensorD kp = TensorD::from_vector({15, 3}, c.kp);
  const NeighborTable nb = c.nb;
  auto fn = [&](Tape& t, const std::vector<TensorD>& in) {
    return kpconv(t, in[0], in[1], in[2], in[3], nb, kp, opt);
  };
  // Separate query and support tensors holding the same points (a conv layer), so both
  // position gradients are checked.
  std::vector<TensorD> inputs = {TensorD::uniform({n, 3}, 7, -0.5, 1.0), TensorD::randn({15, 3, 2}, 8),
                                 TensorD::from_vector({n, 3}, c.pts), TensorD::from_vector({n, 3}, c.pts)};
  for (auto& x : inputs) x.set_requires_grad();
  // Central differences, h = 1e-6, |err| <= 1e-7 + 1e-5 |numeric| on every element (the kinks of
  // the influence at d = sigma have measure zero; none is hit with this seed).
  const auto r = ag::gradcheck(fn, inputs);
  EXPECT_TRUE(r.ok) << r.report;
  EXPECT_EQ(r.checked, n * 3 + 90 + 2 * n * 3);
}

TEST(KpconvAutograd, RejectsMismatchedShapesAndTables) {
  SmallCloud c(30, 9);
  const int64_t n = c.n();
  Tensor pts = Tensor::zeros({n, 3}), kp = Tensor::zeros({15, 3});
  Tensor f = Tensor::zeros({n, 4}), w = Tensor::zeros({15, 4, 2});
  Tape tape;
  KpconvOptions opt;
  EXPECT_NO_THROW(kpconv(tape, f, w, pts, pts, c.nb, kp, opt));
  EXPECT_THROW(kpconv(tape, Tensor::zeros({n, 5}), w, pts, pts, c.nb, kp, opt), Error);
  EXPECT_THROW(kpconv(tape, f, Tensor::zeros({14, 4, 2}), pts, pts, c.nb, kp, opt), Error);
  EXPECT_THROW(kpconv(tape, f, w, Tensor::zeros({n + 1, 3}), pts, c.nb, kp, opt), Error);
  NeighborTable bad = c.nb;
  bad.num_supports = n + 1;
  EXPECT_THROW(kpconv(tape, f, w, pts, pts, bad, kp, opt), Error);
  opt.sigma = -1;
  EXPECT_THROW(kpconv(tape, f, w, pts, pts, c.nb, kp, opt), Error);
}

}  // namespace
}  // namespace cotreg
