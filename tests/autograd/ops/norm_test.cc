#include "autograd/ops/norm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "tests/autograd/test_util.h"
#include "tests/omp_threads.h"

namespace cotreg::ag {
namespace {

using testing::expect_gradcheck;
using In = std::vector<TensorD>;

// The n values p[0], p[stride], ... have mean 0 and (biased) variance 1.
void expect_standardised(const double* p, int n, int stride) {
  double m = 0, v = 0;
  for (int k = 0; k < n; ++k) m += p[k * stride] / n;
  for (int k = 0; k < n; ++k) v += std::pow(p[k * stride] - m, 2) / n;
  EXPECT_NEAR(m, 0.0, 1e-12);
  EXPECT_NEAR(v, 1.0, 1e-9);
}

TEST(Norm, LayerNormRowsHaveZeroMeanUnitVariance) {
  Tape t;
  TensorD y = layer_norm(t, TensorD::randn({4, 16}, 1, 3.0), TensorD{}, TensorD{}, 1e-12);
  for (int r = 0; r < 4; ++r) expect_standardised(y.data() + 16 * r, 16, 1);
}

TEST(Norm, InstanceNormNormalisesEachChannelOverPoints) {
  Tape t;
  TensorD y = instance_norm(t, TensorD::randn({50, 3}, 2, 2.0), TensorD{}, TensorD{}, 1e-12);
  for (int c = 0; c < 3; ++c) expect_standardised(y.data() + c, 50, 3);
}

TEST(Norm, BadShapesAreClearErrors) {
  Tape t;
  EXPECT_THROW(group_norm(t, TensorD::zeros({4, 6}), 4, TensorD{}, TensorD{}), Error);  // 6 % 4
  EXPECT_THROW(layer_norm(t, TensorD::zeros({4, 6}), TensorD::zeros({5}), TensorD::zeros({5})), Error);
  EXPECT_THROW(layer_norm(t, TensorD::zeros({4, 6}), TensorD::zeros({6}), TensorD{}), Error);
  EXPECT_THROW(instance_norm(t, TensorD::zeros({6}), TensorD{}, TensorD{}), Error);
}

TEST(Norm, BackwardMatchesFiniteDiff) {
  TensorD w = TensorD::randn({6}, 10), b = TensorD::randn({6}, 11);
  expect_gradcheck([](Tape& t, const In& in) { return layer_norm(t, in[0], in[1], in[2]); },
                   {TensorD::randn({5, 6}, 1), w.clone(), b.clone()});
  expect_gradcheck([](Tape& t, const In& in) { return layer_norm(t, in[0], TensorD{}, TensorD{}); },
                   {TensorD::randn({2, 3, 6}, 2)});
  expect_gradcheck([](Tape& t, const In& in) { return instance_norm(t, in[0], in[1], in[2]); },
                   {TensorD::randn({7, 6}, 3), w.clone(), b.clone()});
  expect_gradcheck([](Tape& t, const In& in) { return instance_norm(t, in[0], TensorD{}, TensorD{}); },
                   {TensorD::randn({2, 7, 6}, 4)});
  expect_gradcheck([](Tape& t, const In& in) { return group_norm(t, in[0], 3, in[1], in[2]); },
                   {TensorD::randn({2, 5, 6}, 5), w.clone(), b.clone()});
}

// The group-by-group loops group_norm runs for wider groups (and ran for instance norm before
// session 15's row sweeps), as the reference: out, and with upstream gradient g the gradients of
// x, w, b.
struct GroupNormRef {
  std::vector<float> y, dx, dw, db;
};
GroupNormRef group_norm_naive(const std::vector<float>& x, const std::vector<float>& w, const std::vector<float>& b,
                              const std::vector<float>& g, int64_t B, int64_t N, int64_t C, int64_t groups, float eps) {
  const int64_t cg = C / groups, cnt = N * cg;
  GroupNormRef r{std::vector<float>(x.size()), std::vector<float>(x.size(), 0.f), std::vector<float>(C, 0.f),
                 std::vector<float>(C, 0.f)};
  std::vector<float> mean(B * groups), rstd(B * groups);
  for (int64_t bi = 0; bi < B; ++bi)
    for (int64_t gi = 0; gi < groups; ++gi) {
      const float* base = x.data() + bi * N * C + gi * cg;
      float m = 0, v = 0;
      for (int64_t n = 0; n < N; ++n)
        for (int64_t j = 0; j < cg; ++j) m += base[n * C + j];
      m /= cnt;
      for (int64_t n = 0; n < N; ++n)
        for (int64_t j = 0; j < cg; ++j) v += (base[n * C + j] - m) * (base[n * C + j] - m);
      const float s = 1.f / std::sqrt(v / cnt + eps);
      mean[bi * groups + gi] = m;
      rstd[bi * groups + gi] = s;
      float* ob = r.y.data() + bi * N * C + gi * cg;
      for (int64_t n = 0; n < N; ++n)
        for (int64_t j = 0; j < cg; ++j) {
          const float xh = (base[n * C + j] - m) * s;
          ob[n * C + j] = xh * w[gi * cg + j] + b[gi * cg + j];
        }
      const int64_t off = bi * N * C + gi * cg;
      float mg = 0, mgx = 0;
      for (int64_t n = 0; n < N; ++n)
        for (int64_t j = 0; j < cg; ++j) {
          const int64_t e = off + n * C + j;
          const float dxh = g[e] * w[gi * cg + j];
          mg += dxh;
          mgx += dxh * (x[e] - m) * s;
        }
      mg /= cnt;
      mgx /= cnt;
      for (int64_t n = 0; n < N; ++n)
        for (int64_t j = 0; j < cg; ++j) {
          const int64_t e = off + n * C + j;
          const float dxh = g[e] * w[gi * cg + j];
          r.dx[e] += s * (dxh - mg - (x[e] - m) * s * mgx);
        }
    }
  for (int64_t bi = 0; bi < B; ++bi)
    for (int64_t n = 0; n < N; ++n)
      for (int64_t c = 0; c < C; ++c) {
        const int64_t e = (bi * N + n) * C + c, gi = c / cg;
        r.dw[c] += g[e] * (x[e] - mean[bi * groups + gi]) * rstd[bi * groups + gi];
        r.db[c] += g[e];
      }
  return r;
}

// Largest |a - b| / (1 + |b|) over two equally long vectors.
double max_rel_diff(const std::vector<float>& a, const std::vector<float>& b) {
  double worst = 0;
  for (size_t i = 0; i < a.size(); ++i)
    worst = std::max(worst, std::abs(double(a[i]) - double(b[i])) / (1.0 + std::abs(double(b[i]))));
  return worst;
}

TEST(Norm, GroupNormRowSweepsMatchTheGroupByGroupLoopsAndIgnoreThreads) {
  // Instance norm in 16-channel chunks (64 and 128 channels; 20 channels: a chunk of 16 and a
  // partial one of 4) and the group-by-group loops of wider groups (2 to 32 channels each), above
  // the threading threshold too (N C > 65536), with and without weights. The sums run in the
  // reference's order, so in the Release build (-O3) the results are equal bit for bit (and so are
  // the shipped model's outputs, docs/benchmarks.md "group_norm"); across translation units GCC may
  // still contract a * b + c into FMAs differently (it does at -O2 under the sanitizers), so against
  // the reference the test allows 2e-6 relative, a few float ulps. 1 and 2 threads: bit for bit.
  struct Case {
    int64_t B, N, C, groups;
  };
  const Case cases[] = {{1, 37, 128, 32}, {2, 29, 64, 64}, {1, 40, 32, 2},   {1, 33, 64, 2},     {2, 31, 20, 5},
                        {2, 31, 20, 20}, {1, 45, 64, 32},  {1, 41, 256, 32}, {1, 700, 128, 32}, {1, 600, 128, 128}};
  for (const Case& k : cases) {
    const Shape shape = k.B == 1 ? Shape{k.N, k.C} : Shape{k.B, k.N, k.C};
    const TensorT<float> x0 = TensorT<float>::randn(shape, 7, 2.f), w0 = TensorT<float>::randn({k.C}, 8),
                         b0 = TensorT<float>::randn({k.C}, 9), g = TensorT<float>::randn(shape, 10);
    const std::string what = "B " + std::to_string(k.B) + " N " + std::to_string(k.N) + " C " + std::to_string(k.C) +
                             " groups " + std::to_string(k.groups);
    for (bool affine : {true, false}) {
      std::vector<float> runs[2][4];  // per thread count: y, dx, dw, db
      for (int threads : {1, 2}) {
        const test::OmpThreads omp(threads);
        TensorT<float> x = x0.detach(), w = affine ? w0.clone() : TensorT<float>{}, b = affine ? b0.clone() : TensorT<float>{};
        x.set_requires_grad();
        if (affine) {
          w.set_requires_grad();
          b.set_requires_grad();
        }
        Tape t;
        TensorT<float> y = group_norm(t, x, k.groups, w, b, 1e-5f);
        backward(t, y, g);
        auto& r = runs[threads - 1];
        r[0] = y.to_vector();
        r[1] = x.grad().to_vector();
        if (affine) {
          r[2] = w.grad().to_vector();
          r[3] = b.grad().to_vector();
        }
      }
      const GroupNormRef ref =
          group_norm_naive(x0.to_vector(), affine ? w0.to_vector() : std::vector<float>(k.C, 1.f),
                           affine ? b0.to_vector() : std::vector<float>(k.C, 0.f), g.to_vector(), k.B, k.N, k.C,
                           k.groups, 1e-5f);
      const std::string tag = what + (affine ? "" : ", no affine");
      EXPECT_LE(max_rel_diff(runs[0][0], ref.y), 2e-6) << tag;
      EXPECT_LE(max_rel_diff(runs[0][1], ref.dx), 2e-6) << tag;
      if (affine) {
        EXPECT_LE(max_rel_diff(runs[0][2], ref.dw), 2e-6) << tag;
        EXPECT_LE(max_rel_diff(runs[0][3], ref.db), 2e-6) << tag;
      }
      for (int q = 0; q < 4; ++q) EXPECT_EQ(runs[0][q], runs[1][q]) << tag << ", output " << q << ": 1 vs 2 threads";
    }
  }
}

// instance_norm runs on group_norm's code; its errors name the op the caller called.
TEST(Norm, InstanceNormErrorsNameInstanceNorm) {
  Tape t;
  std::string msg;
  try {
    instance_norm(t, TensorD::zeros({0, 4}), TensorD{}, TensorD{});
  } catch (const Error& e) {
    msg = e.what();
  }
  EXPECT_NE(msg.find("instance_norm: no points"), std::string::npos) << msg;
  EXPECT_EQ(msg.find("group_norm"), std::string::npos) << msg;
}

}  // namespace
}  // namespace cotreg::ag
