#include "tripose/core/statistics.h"

#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "tripose/core/error.h"

namespace tripose {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(Statistics, MedianOfOddAndEvenCounts) {
  EXPECT_EQ(Median({3, 1, 2}), 2.0);
  EXPECT_EQ(Median({4, 1, 3, 2}), 2.5);  // the mean of the two middle values
  EXPECT_EQ(Median({7}), 7.0);
  EXPECT_EQ(Median({5, 5, 1, 9}), 5.0);
}

TEST(Statistics, NonFiniteValuesAreLeftOutAndNothingLeftIsNaN) {
  EXPECT_EQ(Median({kNaN, 1, kInf, 3, -kInf}), 2.0);
  EXPECT_TRUE(std::isnan(Median({})));
  EXPECT_TRUE(std::isnan(Median({kNaN, kInf})));
  EXPECT_TRUE(std::isnan(Quantile(std::vector<float>{}, 0.9)));
}

// numpy.quantile(x, q) (method "linear") on the same values.
TEST(Statistics, QuantileInterpolatesAsNumpy) {
  const std::vector<double> x = {10, 0, 30, 20, 40};  // sorted 0 10 20 30 40
  EXPECT_EQ(Quantile(x, 0.0), 0.0);
  EXPECT_EQ(Quantile(x, 1.0), 40.0);
  EXPECT_DOUBLE_EQ(Quantile(x, 0.9), 36.0);    // h = 3.6
  EXPECT_DOUBLE_EQ(Quantile(x, 0.01), 0.4);    // h = 0.04
  EXPECT_DOUBLE_EQ(Quantile(x, 0.625), 25.0);  // h = 2.5
  EXPECT_DOUBLE_EQ(Quantile(std::vector<float>{1.f, 2.f}, 0.5), 1.5);
  EXPECT_THROW(Quantile(x, 1.5), Error);
  EXPECT_THROW(Quantile(x, -0.1), Error);
  EXPECT_THROW(Quantile(x, kNaN), Error);
}

// Against a full sort on random data, every q on a grid.
TEST(Statistics, QuantileMatchesSortedReference) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0, 1);
  for (int n : {1, 2, 3, 10, 101, 1000}) {
    std::vector<double> v(static_cast<size_t>(n));
    for (double& x : v) x = g(rng);
    std::vector<double> s = v;
    std::sort(s.begin(), s.end());
    for (int k = 0; k <= 20; ++k) {
      const double q = k / 20.0;
      const double h = q * (n - 1);
      const size_t i = static_cast<size_t>(std::floor(h));
      const double ref = i + 1 < s.size() ? s[i] + (h - i) * (s[i + 1] - s[i]) : s[i];
      EXPECT_NEAR(Quantile(v, q), ref, 1e-12) << "n " << n << " q " << q;
    }
  }
}

TEST(Statistics, RobustSigmaOfNormalResiduals) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0, 2.5);
  std::vector<double> a(20000);
  for (double& x : a) x = std::abs(g(rng));
  EXPECT_NEAR(RobustSigmaOfAbs(a), 2.5, 0.06);
}

}  // namespace
}  // namespace tripose
