#pragma once
/// The simulator's own random numbers: a seeded xoshiro256** stream with portable uniform and normal
/// draws, so a seed gives the same run on every machine and library version (std distributions are
/// implementation-defined).

#include <cmath>
#include <cstdint>

namespace rhpos::sim {

class Random {
 public:
  explicit Random(uint64_t seed) {
    // SplitMix64 spreads any seed (0 included) over the 256-bit state (Vigna, prng.di.unimi.it).
    for (auto& s : state_) {
      seed += 0x9E3779B97F4A7C15ull;
      uint64_t z = seed;
      z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
      z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
      s = z ^ (z >> 31);
    }
  }

  /// xoshiro256** (Blackman and Vigna, 2018).
  uint64_t next_u64() {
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

  /// Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

  /// Standard normal by the polar Box-Muller method; the second value is kept for the next call.
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u, v, s;
    do {
      u = 2.0 * uniform() - 1.0;
      v = 2.0 * uniform() - 1.0;
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    const double f = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = v * f;
    has_spare_ = true;
    return u * f;
  }
  double normal(double sigma) { return sigma * normal(); }

  /// A child stream for one component, so adding draws in one part does not shift the others.
  Random fork(uint64_t salt) { return Random(next_u64() ^ (salt * 0xD1B54A32D192ED03ull)); }

 private:
  static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t state_[4] = {0, 0, 0, 0};
  bool has_spare_ = false;
  double spare_ = 0;
};

}  // namespace rhpos::sim
