#include "tripose/core/random.h"

#include <limits>

#include "tripose/core/error.h"

namespace tripose {

uint64_t SplitMix64::Next() {
  uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

uint64_t SplitMix64::Below(uint64_t n) {
  TRIPOSE_CHECK(n > 0, "SplitMix64::Below: n must be positive");
  const uint64_t limit = std::numeric_limits<uint64_t>::max() - std::numeric_limits<uint64_t>::max() % n;
  uint64_t x;
  do {
    x = Next();
  } while (x >= limit);
  return x % n;
}

double SplitMix64::Uniform01() { return static_cast<double>(Next() >> 11) * (1.0 / 9007199254740992.0); }

double SplitMix64::Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform01(); }

}  // namespace tripose
