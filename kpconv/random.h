// Small seeded RNG for kpconv/ (kernel dispositions, layer kernels): the SplitMix64 sequence
// (common/rng.h's mixer) with our own uniform/normal conversions, so the numbers do not depend
// on the standard library's distribution implementations. Kept apart from common/rng.h's
// xoshiro Rng because the committed kpconv fixtures (tests/fixtures/gen_kpconv_*.py) replay
// exactly this sequence.
#pragma once

#include <cmath>
#include <cstdint>

#include "common/rng.h"

namespace cotreg {

struct SplitMix64 {
  uint64_t state;
  explicit SplitMix64(uint64_t seed) : state(seed) {}
  uint64_t next() {
    const uint64_t z = rng_mix64(state);  // mixes state + golden ratio
    state += 0x9E3779B97F4A7C15ull;
    return z;
  }
  // Uniform in [0, 1) with 53 random bits.
  double uniform() { return double(next() >> 11) * (1.0 / 9007199254740992.0); }
  // Standard normal (Box-Muller, one value per call).
  double normal() {
    const double u1 = 1.0 - uniform();  // (0, 1]
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
};

}  // namespace cotreg
