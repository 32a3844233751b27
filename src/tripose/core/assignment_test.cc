#include "tripose/core/assignment.h"

#include <algorithm>
#include <limits>
#include <numeric>
#include <random>

#include <gtest/gtest.h>

namespace tripose {
namespace {

constexpr double kNo = std::numeric_limits<double>::infinity();

// Exhaustive reference: the most pairs, then the least cost.
std::pair<int, double> BruteForce(const std::vector<double>& cost, int rows, int cols) {
  std::vector<int> perm(std::max(rows, cols));
  std::iota(perm.begin(), perm.end(), 0);
  int best_pairs = -1;
  double best_cost = 0;
  do {
    int pairs = 0;
    double total = 0;
    for (int r = 0; r < rows; ++r) {
      const int c = perm[r];
      if (c >= cols) continue;
      const double v = cost[r * cols + c];
      if (!std::isfinite(v)) continue;
      ++pairs;
      total += v;
    }
    if (pairs > best_pairs || (pairs == best_pairs && total < best_cost - 1e-12)) {
      best_pairs = pairs;
      best_cost = total;
    }
  } while (std::next_permutation(perm.begin(), perm.end()));
  return {best_pairs, best_cost};
}

TEST(Assignment, SmallSquare) {
  // Greedy would take (0,0)=1 then (1,1)=10; the optimum is 2+3.
  const std::vector<double> cost = {1, 2, 3, 10};
  const std::vector<int> a = MinCostAssignment(cost, 2, 2);
  EXPECT_EQ(a[0], 1);
  EXPECT_EQ(a[1], 0);
}

TEST(Assignment, ForbiddenPairsAreNeverAssigned) {
  const std::vector<double> cost = {kNo, 5, kNo, kNo};
  const std::vector<int> a = MinCostAssignment(cost, 2, 2);
  EXPECT_EQ(a[0], 1);
  EXPECT_EQ(a[1], -1);
}

TEST(Assignment, MatchesBruteForceOnRandomRectangles) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  for (int trial = 0; trial < 300; ++trial) {
    const int rows = 1 + trial % 5, cols = 1 + (trial / 5) % 5;
    std::vector<double> cost(rows * cols);
    for (double& c : cost) c = u(rng) < 0.25 ? kNo : u(rng);
    const std::vector<int> a = MinCostAssignment(cost, rows, cols);
    std::vector<int> used(cols, 0);
    int pairs = 0;
    double total = 0;
    for (int r = 0; r < rows; ++r) {
      if (a[r] < 0) continue;
      ASSERT_LT(a[r], cols);
      ASSERT_EQ(used[a[r]]++, 0) << "column used twice";
      ASSERT_TRUE(std::isfinite(cost[r * cols + a[r]]));
      ++pairs;
      total += cost[r * cols + a[r]];
    }
    const auto [bp, bc] = BruteForce(cost, rows, cols);
    EXPECT_EQ(pairs, bp) << "trial " << trial;
    EXPECT_NEAR(total, bc, 1e-9) << "trial " << trial;
  }
}

TEST(Assignment, EmptyAndBadShape) {
  EXPECT_TRUE(MinCostAssignment({}, 0, 3).empty());
  EXPECT_EQ(MinCostAssignment({}, 2, 0), (std::vector<int>{-1, -1}));
  EXPECT_THROW(MinCostAssignment({1, 2}, 2, 2), std::exception);
}

}  // namespace
}  // namespace tripose
