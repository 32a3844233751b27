#include "tripose/core/random.h"

#include <gtest/gtest.h>

#include <vector>

namespace tripose {
namespace {

TEST(SplitMix64, ReferenceStreamAndRanges) {
  // The first outputs of SplitMix64 seeded with 0 (Vigna's reference
  // implementation, splitmix64.c).
  SplitMix64 r(0);
  EXPECT_EQ(r.Next(), 0xE220A8397B1DCDAFull);
  EXPECT_EQ(r.Next(), 0x6E789E6AA1B965F4ull);
  EXPECT_EQ(r.Next(), 0x06C45D188009454Full);
  SplitMix64 a(7), b(7);
  std::vector<int> counts(5, 0);
  for (int i = 0; i < 5000; ++i) {
    const double u = a.Uniform01();
    EXPECT_GE(u, 0.0);
    EXPECT_LT(u, 1.0);
    const double v = b.Uniform(-2.0, 3.0);
    EXPECT_NEAR(v, -2.0 + 5.0 * u, 1e-12);  // the same stream
    ++counts[static_cast<size_t>(a.Below(5))];
    b.Next();
  }
  for (int c : counts) EXPECT_NEAR(c, 1000, 150);
}

}  // namespace
}  // namespace tripose
