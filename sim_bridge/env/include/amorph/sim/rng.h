// Rng: the sim side's one seeded random stream (reset noise, random actions in the CLI).
//
// What it is for: bit-for-bit reproducible episodes. The generator (xoshiro256**, seeded through
// splitmix64) and the conversions below are written out here rather than taken from <random>,
// whose distributions differ between standard libraries, so the same seed gives the same numbers
// on every platform and compiler.
//
// Cost: a few nanoseconds a draw; no allocation; real-time safe. Not thread-safe: one per user.
#pragma once

#include <cmath>
#include <cstdint>

#include "amorph/realtime.h"

namespace amorph::sim {

class Rng {
 public:
  explicit Rng(uint64_t seed = 0) noexcept { reseed(seed); }

  void reseed(uint64_t seed) noexcept {
    for (uint64_t& word : state_) word = splitmix64(seed);
  }

  // 64 uniformly random bits.
  uint64_t next() noexcept AMORPH_NONBLOCKING {
    const uint64_t result = rotl(state_[1] * 5, 7) * 9;
    const uint64_t t = state_[1] << 17;
    state_[2] ^= state_[0];
    state_[3] ^= state_[1];
    state_[1] ^= state_[2];
    state_[0] ^= state_[3];
    state_[2] ^= t;
    state_[3] = rotl(state_[3], 45);
    return result;
  }

  // U[0, 1): the top 53 bits as a double.
  double uniform() noexcept AMORPH_NONBLOCKING {
    return static_cast<double>(next() >> 11) * 0x1.0p-53;
  }
  // U[lo, hi).
  double uniform(double lo, double hi) noexcept AMORPH_NONBLOCKING {
    return lo + (hi - lo) * uniform();
  }
  // N(0, 1) by Box-Muller; two uniforms a draw (no cached second value, so the stream position
  // depends only on the number of draws).
  double normal() noexcept AMORPH_NONBLOCKING {
    const double u1 = 1.0 - uniform();  // (0, 1]: log(u1) is finite
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  static uint64_t rotl(uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }
  static uint64_t splitmix64(uint64_t& s) noexcept {
    uint64_t z = (s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  uint64_t state_[4];
};

}  // namespace amorph::sim
