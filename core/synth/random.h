#pragma once

// Deterministic randomness for scene synthesis. The standard distributions are
// implementation-defined (a seed gives different scenes with another standard library), so
// synthesis draws from SplitMix64 and its own transforms: a seed means the same scene anywhere.

#include <cmath>
#include <cstdint>
#include <numbers>

namespace citypose::synth {

class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed * 0x9E3779B97F4A7C15ull + 0x632BE59BD9B4E019ull) {}
  uint64_t Next() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  // [0, 1)
  double Uniform() { return static_cast<double>(Next() >> 11) * (1.0 / 9007199254740992.0); }
  double Uniform(double a, double b) { return a + (b - a) * Uniform(); }
  bool Chance(double p) { return Uniform() < p; }
  // [0, n)
  uint64_t Below(uint64_t n) { return n == 0 ? 0 : Next() % n; }
  // Standard normal (Box-Muller).
  double Normal() {
    const double u = 1.0 - Uniform();  // (0, 1]
    const double v = Uniform();
    return std::sqrt(-2.0 * std::log(u)) * std::cos(2.0 * std::numbers::pi * v);
  }

 private:
  uint64_t state_;
};

// Independent stream for item `index` of a run seeded with `seed` (scene i of N does not depend
// on how many scenes came before it).
inline uint64_t SubSeed(uint64_t seed, uint64_t index) {
  Rng r(seed ^ (index * 0xD1B54A32D192ED03ull));
  r.Next();
  return r.Next();
}

}  // namespace citypose::synth
