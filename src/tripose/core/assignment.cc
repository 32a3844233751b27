#include "tripose/core/assignment.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "tripose/core/error.h"

namespace tripose {

std::vector<int> MinCostAssignment(const std::vector<double>& cost, int rows, int cols) {
  TRIPOSE_CHECK(rows >= 0 && cols >= 0 && cost.size() == static_cast<size_t>(rows) * static_cast<size_t>(cols),
                "MinCostAssignment: cost must be rows x cols");
  std::vector<int> out(rows, -1);
  if (rows == 0 || cols == 0) return out;
  // Forbidden pairs become a cost above any sum of allowed ones, so that the
  // number of allowed pairs is maximised first; they are dropped at the end.
  double max_allowed = 0.0;
  for (double c : cost)
    if (std::isfinite(c)) max_allowed = std::max(max_allowed, std::abs(c));
  const double big = (max_allowed + 1.0) * (std::min(rows, cols) + 1) * 2.0;
  // Square problem of size n = max(rows, cols), padded with zero-cost dummies.
  const int n = std::max(rows, cols);
  auto at = [&](int r, int c) -> double {
    if (r >= rows || c >= cols) return 0.0;
    const double v = cost[static_cast<size_t>(r) * cols + c];
    return std::isfinite(v) ? v : big;
  };
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> u(n + 1, 0.0), v(n + 1, 0.0);
  std::vector<int> p(n + 1, 0), way(n + 1, 0);  // p[col] = row (1-based), 0: free
  for (int i = 1; i <= n; ++i) {
    p[0] = i;
    int j0 = 0;
    std::vector<double> minv(n + 1, inf);
    std::vector<char> used(n + 1, 0);
    do {
      used[j0] = 1;
      const int i0 = p[j0];
      double delta = inf;
      int j1 = 0;
      for (int j = 1; j <= n; ++j) {
        if (used[j]) continue;
        const double cur = at(i0 - 1, j - 1) - u[i0] - v[j];
        if (cur < minv[j]) {
          minv[j] = cur;
          way[j] = j0;
        }
        if (minv[j] < delta) {
          delta = minv[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= n; ++j) {
        if (used[j]) {
          u[p[j]] += delta;
          v[j] -= delta;
        } else {
          minv[j] -= delta;
        }
      }
      j0 = j1;
    } while (p[j0] != 0);
    do {
      const int j1 = way[j0];
      p[j0] = p[j1];
      j0 = j1;
    } while (j0 != 0);
  }
  for (int j = 1; j <= n; ++j) {
    const int r = p[j] - 1, c = j - 1;
    if (r < rows && c < cols && std::isfinite(cost[static_cast<size_t>(r) * cols + c])) out[r] = c;
  }
  return out;
}

}  // namespace tripose
