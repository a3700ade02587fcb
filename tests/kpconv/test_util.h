// Shared helpers for the kpconv tests: random surface-like clouds, brute-force radius
// neighbours with shadow padding, and a reader for the text fixtures in tests/fixtures/kpconv/.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace cotreg::test {

// n points on a wavy surface patch of side `side` plus small normal noise: (n, 3).
template <typename T>
std::vector<T> surface_cloud(int64_t n, double side, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, side);
  std::normal_distribution<double> noise(0.0, 0.01 * side);
  std::vector<T> p(n * 3);
  for (int64_t i = 0; i < n; ++i) {
    const double x = u(rng), y = u(rng);
    p[i * 3] = T(x), p[i * 3 + 1] = T(y);
    p[i * 3 + 2] = T(0.2 * side * std::sin(3 * x / side) * std::cos(2 * y / side) + noise(rng));
  }
  return p;
}

template <typename T>
std::vector<T> random_values(int64_t n, uint32_t seed, double lo = -1, double hi = 1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(lo, hi);
  std::vector<T> v(n);
  for (auto& x : v) x = T(u(rng));
  return v;
}

// Brute-force radius neighbours (strict d < r), ascending distance (ties by index), truncated
// to `limit` columns, padded with the shadow index M: (N, H) with H = min(limit, max count).
template <typename T>
std::vector<int32_t> brute_radius_neighbors(const std::vector<T>& queries,
                                            const std::vector<T>& supports, double radius,
                                            int64_t limit, int64_t* H_out) {
  const int64_t N = int64_t(queries.size() / 3), M = int64_t(supports.size() / 3);
  std::vector<std::vector<std::pair<double, int32_t>>> rows(N);
  int64_t H = 0;
  for (int64_t q = 0; q < N; ++q) {
    for (int64_t j = 0; j < M; ++j) {
      double d2 = 0;
      for (int c = 0; c < 3; ++c) {
        const double r = double(supports[j * 3 + c]) - double(queries[q * 3 + c]);
        d2 += r * r;
      }
      if (d2 < radius * radius) rows[q].push_back({d2, int32_t(j)});
    }
    std::sort(rows[q].begin(), rows[q].end());
    if (int64_t(rows[q].size()) > limit) rows[q].resize(limit);
    H = std::max<int64_t>(H, rows[q].size());
  }
  std::vector<int32_t> nb(N * H, int32_t(M));
  for (int64_t q = 0; q < N; ++q)
    for (size_t h = 0; h < rows[q].size(); ++h) nb[q * H + h] = rows[q][h].second;
  *H_out = H;
  return nb;
}

// Text fixture: blocks of "name rows cols" followed by rows*cols numbers.
struct Fixture {
  std::map<std::string, std::vector<double>> arrays;
  std::map<std::string, std::pair<int64_t, int64_t>> shapes;
  const std::vector<double>& at(const std::string& name) const {
    auto it = arrays.find(name);
    if (it == arrays.end()) throw std::runtime_error("fixture has no array " + name);
    return it->second;
  }
};

inline Fixture read_fixture(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open fixture " + path);
  Fixture f;
  std::string name;
  int64_t r, c;
  while (in >> name >> r >> c) {
    std::vector<double> v(r * c);
    for (auto& x : v)
      if (!(in >> x)) throw std::runtime_error("truncated fixture array " + name + " in " + path);
    f.arrays[name] = std::move(v);
    f.shapes[name] = {r, c};
  }
  return f;
}

template <typename T>
std::vector<T> cast(const std::vector<double>& v) {
  return std::vector<T>(v.begin(), v.end());
}

// max_i |a_i - b_i| / (max_i |b_i| + tiny): relative to the scale of the reference array.
template <typename A, typename B>
double max_rel_diff(const std::vector<A>& a, const std::vector<B>& b) {
  EXPECT_EQ(a.size(), b.size());
  double num = 0, den = 1e-30;
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) {
    num = std::max(num, std::abs(double(a[i]) - double(b[i])));
    den = std::max(den, std::abs(double(b[i])));
  }
  return num / den;
}

}  // namespace cotreg::test

#include "tests/omp_threads.h"  // test::OmpThreads, used by the kpconv tests
