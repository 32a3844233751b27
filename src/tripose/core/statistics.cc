#include "tripose/core/statistics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "tripose/core/error.h"

namespace tripose {

double Quantile(std::vector<double> values, double q) {
  TRIPOSE_CHECK(q >= 0 && q <= 1, "Quantile: q must be in [0, 1], got " << q);
  values.erase(std::remove_if(values.begin(), values.end(), [](double x) { return !std::isfinite(x); }), values.end());
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  const double h = q * static_cast<double>(values.size() - 1);
  const size_t i = std::min(values.size() - 1, static_cast<size_t>(std::floor(h)));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(i), values.end());
  const double lo = values[i];
  const double frac = h - static_cast<double>(i);
  if (frac <= 0 || i + 1 >= values.size()) return lo;
  // The next order statistic is the smallest of the upper part.
  const double hi = *std::min_element(values.begin() + static_cast<std::ptrdiff_t>(i + 1), values.end());
  return lo + frac * (hi - lo);
}

double Quantile(const std::vector<float>& values, double q) {
  return Quantile(std::vector<double>(values.begin(), values.end()), q);
}

double Median(std::vector<double> values) { return Quantile(std::move(values), 0.5); }

double RobustSigmaOfAbs(std::vector<double> abs_values) { return 1.4826 * Median(std::move(abs_values)); }

}  // namespace tripose
