#include "kpconv/max_pool.h"

#include <gtest/gtest.h>

#include "autograd/gradcheck.h"

namespace cotreg {
namespace {

NeighborTable table(std::vector<int32_t> v, int64_t rows, int64_t cols, int64_t shadow) {
  return NeighborTable{std::make_shared<NeighborIndex>(Eigen::Map<NeighborIndex>(v.data(), rows, cols)), shadow};
}

TEST(KpconvMaxPool, ShadowIsAZeroRowInTheMax) {
  // 3 supports, C = 2; row 0 = {0, 1}, row 1 = {2, shadow}, row 2 = {shadow, shadow}.
  ag::Tensor f = ag::Tensor::from_vector({3, 2}, {1, -2, 3, -4, -5, -6});
  ag::Tape tape;
  const auto out = kpconv_max_pool(tape, f, table({0, 1, 2, 3, 3, 3}, 3, 2, 3));
  EXPECT_EQ(out.to_vector(), (std::vector<float>{3, -2, 0, 0, 0, 0}));
}

TEST(KpconvMaxPool, GradientGoesToTheArgmax) {
  ag::TensorD f = ag::TensorD::from_vector({3, 2}, {1, -2, 3, -4, -5, -6});
  f.set_requires_grad();
  ag::Tape tape;
  auto out = kpconv_max_pool(tape, f, table({0, 1, 2, 3, 1, 0}, 3, 2, 3));
  ag::backward(tape, out);
  // row 0 -> (1, 0), row 1: c0 shadow 0 > -5 (no grad), c1 shadow; row 2 -> (1, 0) again.
  EXPECT_EQ(f.grad().to_vector(), (std::vector<double>{0, 2, 2, 0, 0, 0}));
}

TEST(KpconvMaxPool, GradcheckAwayFromTies) {
  ag::TensorD f = ag::TensorD::randn({6, 3}, 4).set_requires_grad();
  const NeighborTable t = table({0, 1, 2, 3, 4, 5, 5, 6, 2, 1, 0, 6}, 4, 3, 6);
  const auto r = ag::gradcheck([&](ag::Tape& tp, const std::vector<ag::TensorD>& in) {
    return kpconv_max_pool(tp, in[0], t);
  }, {f});
  EXPECT_TRUE(r.ok) << r.report;
}

TEST(KpconvMaxPool, RejectsMismatchedTable) {
  ag::Tensor f = ag::Tensor::zeros({3, 2});
  ag::Tape tape;
  EXPECT_THROW(kpconv_max_pool(tape, f, table({0, 1}, 1, 2, 4)), Error);
  EXPECT_THROW(kpconv_max_pool(tape, f, table({0, 5}, 1, 2, 3)), Error);
}

}  // namespace
}  // namespace cotreg
