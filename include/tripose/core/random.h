// SplitMix64 (Steele, Lea, Flood 2014): a small, portable, seedable
// generator whose streams are the same on every platform and standard
// library (std::mt19937 is, but the std distributions are not). The data
// order and augmentation of training, the random rigs of synth and the
// subsets of the pair calibration draw from it.
#pragma once

#include <cstdint>

namespace tripose {

struct SplitMix64 {
  uint64_t state;
  explicit SplitMix64(uint64_t seed) : state(seed) {}
  uint64_t Next();
  // Uniform in [0, n) (n > 0), by rejection so that it is unbiased.
  uint64_t Below(uint64_t n);
  double Uniform01();                   // [0, 1), from the top 53 bits
  double Uniform(double lo, double hi);  // [lo, hi)
};

}  // namespace tripose
