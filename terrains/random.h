// Small seeded, counter-based random numbers for terrain generation and the curriculum.
//
// Everything here is defined by integer arithmetic only (SplitMix64, Steele et al., OOPSLA 2014),
// so a given seed yields the same bits on every platform and compiler. No standard distribution
// is used: their output is implementation-defined.

#pragma once

#include <cstdint>

namespace springbok::terrains {

/// The SplitMix64 finaliser: a bijective 64-bit mix with full avalanche.
constexpr std::uint64_t Mix64(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

/// A counter-based hash of a seed and up to three integer keys (e.g. seed, env, episode).
/// Different key tuples give statistically independent outputs.
constexpr std::uint64_t HashKeys(std::uint64_t seed, std::uint64_t a, std::uint64_t b = 0,
                                 std::uint64_t c = 0) {
  constexpr std::uint64_t kGolden = 0x9e3779b97f4a7c15ULL;
  std::uint64_t h = Mix64(seed + kGolden);
  h = Mix64(h ^ (a + 1 * kGolden));
  h = Mix64(h ^ (b + 2 * kGolden));
  return Mix64(h ^ (c + 3 * kGolden));
}

/// Maps 64 random bits to a double in [0, 1) using the top 53 bits: k * 2^-53, k < 2^53.
constexpr double ToUnitDouble(std::uint64_t bits) {
  return static_cast<double>(bits >> 11) * 0x1.0p-53;
}

/// A sequential SplitMix64 stream. Cheap to copy; one per generator call, never global.
class SplitMix64 {
 public:
  explicit constexpr SplitMix64(std::uint64_t seed) : state_(seed) {}

  /// Next 64 random bits.
  constexpr std::uint64_t Next() {
    state_ += 0x9e3779b97f4a7c15ULL;
    return Mix64(state_);
  }

  /// Uniform double in [0, 1).
  constexpr double Unit() { return ToUnitDouble(Next()); }

  /// Uniform double in [lo, hi) (lo when lo == hi).
  constexpr double Uniform(double lo, double hi) { return lo + (hi - lo) * Unit(); }

  /// Uniform integer in [0, n) for n >= 1 (modulo reduction; the bias is below n / 2^64).
  constexpr int Below(int n) { return static_cast<int>(Next() % static_cast<std::uint64_t>(n)); }

 private:
  std::uint64_t state_;
};

}  // namespace springbok::terrains

