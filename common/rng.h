// Seeded, portable random numbers. std::*_distribution results differ between standard
// libraries, so every draw here is computed from raw 64-bit words: the same seed gives the
// same numbers on every platform and for every thread count (streams are derived from
// (seed, index), never shared between threads).
#pragma once

#include <cmath>
#include <cstdint>
#include <string_view>

namespace cotreg {

// SplitMix64 finaliser: a bijective mixer of 64-bit words.
inline uint64_t rng_mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// A stable 64-bit hash of a name (a training item, a scan's file name) for seeding streams: an
// FNV-1a loop. Its offset basis is 1469598103934665603, not FNV's 14695981039346656037 (a digit
// short). That does not matter for mixing, and changing it would change every recorded training
// run and crop set, so it stays.
inline uint64_t rng_name_hash(std::string_view name) {
  uint64_t h = 1469598103934665603ULL;
  for (char ch : name) h = (h ^ static_cast<unsigned char>(ch)) * 1099511628211ULL;
  return h;
}

// Seed of the index-th independent stream of `seed` (e.g. RANSAC iteration, training step).
inline uint64_t rng_stream_seed(uint64_t seed, uint64_t index) {
  return rng_mix64(rng_mix64(seed) ^ rng_mix64(index + 0x632be59bd9b4e019ULL));
}

// xoshiro256** (Blackman & Vigna), state filled from SplitMix64.
struct Rng {
  uint64_t s[4];

  explicit Rng(uint64_t seed = 0) {
    uint64_t x = seed;
    for (auto& w : s) {
      x += 0x9e3779b97f4a7c15ULL;
      w = rng_mix64(x - 0x9e3779b97f4a7c15ULL);
    }
  }
  static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t next_u64() {
    const uint64_t result = rotl(s[1] * 5, 7) * 9;
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
  }
  // Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Uniform integer in [0, n), n > 0 (Lemire's multiply-shift; bias < n / 2^64).
  uint64_t below(uint64_t n) {
    return static_cast<uint64_t>((static_cast<unsigned __int128>(next_u64()) * n) >> 64);
  }
  // Standard normal (Box-Muller, one value per call; the second is discarded for simplicity).
  double normal() {
    double u1 = uniform();
    while (u1 <= 0.0) u1 = uniform();
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
};

}  // namespace cotreg
