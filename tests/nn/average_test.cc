#include "nn/average.h"

#include <gtest/gtest.h>

#include <cmath>

#include "common/check.h"

namespace cotreg::nn {
namespace {

using ag::Tensor;

NamedParams two_params() {
  NamedParams p;
  p.add("w", Tensor::zeros({2, 3}).set_requires_grad());
  p.add("b", Tensor::zeros({3}).set_requires_grad());
  return p;
}

// The recursion a_t = d a_{t-1} + (1 - d) w_t from a_0 = w_0 has the closed form
// a_t = d^t w_0 + (1 - d) sum_{s=1..t} d^(t-s) w_s; float32 accumulation stays within 1e-6 of it
// (values O(1), 50 updates of ~1e-7 rounding each).
TEST(ParamAverage, FollowsTheClosedFormOfTheRecursion) {
  NamedParams p = two_params();
  const double d = 0.9;
  auto value = [](int t, int64_t i) { return std::sin(0.3 * t + 0.7 * static_cast<double>(i)); };
  auto set = [&](int t) {
    int64_t i = 0;
    for (auto& x : p.tensors)
      for (int64_t k = 0; k < x.numel(); ++k) x.data()[k] = static_cast<float>(value(t, i++));
  };
  set(0);
  ParamAverage a = param_average_create(p, d);
  const int steps = 50;
  for (int t = 1; t <= steps; ++t) {
    set(t);
    param_average_update(a);
  }
  EXPECT_EQ(a.updates, steps);
  int64_t i = 0;
  for (size_t k = 0; k < p.size(); ++k)
    for (size_t j = 0; j < a.values[k].size(); ++j, ++i) {
      double want = std::pow(d, steps) * static_cast<float>(value(0, i));
      for (int s = 1; s <= steps; ++s) want += (1 - d) * std::pow(d, steps - s) * static_cast<float>(value(s, i));
      EXPECT_NEAR(a.values[k][j], want, 1e-6) << p.names[k] << "[" << j << "]";
    }
  // The raw weights are untouched: still the last values set.
  EXPECT_EQ(p.tensors[1].data()[2], static_cast<float>(value(steps, 8)));
}

TEST(ParamAverage, SwapExchangesBitForBitAndASecondSwapRestores) {
  NamedParams p = two_params();
  for (auto& x : p.tensors)
    for (int64_t k = 0; k < x.numel(); ++k) x.data()[k] = 0.1f * static_cast<float>(k + 1);
  ParamAverage a = param_average_create(p, 0.5);
  for (auto& x : p.tensors) x.data()[0] = 7.0f;
  param_average_update(a);  // first entries: 0.1 + 0.5 (7 - 0.1) = 3.55
  const std::vector<std::vector<float>> avg = a.values;
  std::vector<std::vector<float>> raw;
  for (auto& x : p.tensors) raw.push_back(x.to_vector());
  param_average_swap(a);
  for (size_t k = 0; k < p.size(); ++k) {
    EXPECT_EQ(p.tensors[k].to_vector(), avg[k]);
    EXPECT_EQ(a.values[k], raw[k]);
  }
  EXPECT_FLOAT_EQ(p.tensors[0].data()[0], 3.55f);
  param_average_swap(a);
  for (size_t k = 0; k < p.size(); ++k) {
    EXPECT_EQ(p.tensors[k].to_vector(), raw[k]);
    EXPECT_EQ(a.values[k], avg[k]);
  }
}

TEST(ParamAverage, RejectsADecayOutsideTheOpenUnitInterval) {
  const NamedParams p = two_params();
  for (double d : {0.0, 1.0, -0.5, 1.5, std::nan("")}) EXPECT_THROW(param_average_create(p, d), Error) << d;
  EXPECT_NO_THROW(param_average_create(p, 0.999));
}

}  // namespace
}  // namespace cotreg::nn
