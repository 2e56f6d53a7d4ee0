// Deterministic random numbers for the synthetic recorder. Everything a recording contains is a function of the
// seed alone: no std:: distributions (their algorithms are implementation-defined), no clock, no thread timing.
#pragma once

#include <cstdint>

namespace uni_nav {
namespace synth {

/// splitmix64's finalizer: a bijective 64-bit mix, the basis of every stateless hash here.
inline uint64_t mix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
inline uint64_t hashCombine(uint64_t a, uint64_t b) { return mix64(a ^ mix64(b + 0x632BE59BD9B4E019ull)); }
inline uint64_t hashCombine(uint64_t a, uint64_t b, uint64_t c) { return hashCombine(hashCombine(a, b), c); }
/// [0, 1) from the top 53 bits.
inline double unitFromBits(uint64_t x) { return static_cast<double>(x >> 11) * 0x1.0p-53; }

/// The independent random streams of a recording. Each consumer draws from its own stream, so an option that adds
/// one (audio, pedestrians) or a change in how much one consumer draws leaves every other stream unchanged.
enum class Stream : uint64_t {
  kScene = 1,
  kRoute,
  kCamera,
  kVio,
  kImu,
  kGps,
  kDepth,
  kAudio,
  kPedestrians,
};

/// xoshiro256** (Blackman & Vigna) seeded through splitmix64; normal deviates by the Box-Muller transform.
class Rng {
 public:
  explicit Rng(uint64_t seed);
  Rng(uint64_t seed, Stream stream) : Rng(hashCombine(seed, static_cast<uint64_t>(stream))) {}
  /// A sub-stream (e.g. one per street block), independent of how much the parent has drawn.
  Rng(uint64_t seed, Stream stream, uint64_t index)
      : Rng(hashCombine(seed, static_cast<uint64_t>(stream), index)) {}

  uint64_t next();
  double uniform() { return unitFromBits(next()); }  ///< [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  int uniformInt(int lo, int hi);  ///< [lo, hi], inclusive
  bool bernoulli(double p) { return uniform() < p; }
  double normal();  ///< N(0, 1)
  double normal(double mean, double stddev) { return mean + stddev * normal(); }

 private:
  uint64_t s_[4];
  bool has_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace synth
}  // namespace uni_nav
