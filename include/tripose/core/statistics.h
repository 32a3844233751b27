// Order statistics, one rule for the whole project: numpy's default
// ("linear") quantile. For the n finite values sorted x_0 <= ... <= x_{n-1},
// the q-quantile is x_i + (h - i) (x_{i+1} - x_i) with h = q (n - 1) and
// i = floor(h); the median is the 0.5-quantile (the mean of the two middle
// values when n is even). Non-finite values (NaN marks "missing" across the
// project) are left out; when none is left the result is NaN, and callers
// that report something else for "no data" say so where they call.
// O(n) (selection, no full sort); the input is taken by value.
#pragma once

#include <vector>

namespace tripose {

// q in [0, 1] (checked).
double Quantile(std::vector<double> values, double q);
double Quantile(const std::vector<float>& values, double q);
double Median(std::vector<double> values);
// 1.4826 * median: the standard deviation of a zero-mean normal whose
// absolute values have this median (for absolute residuals).
double RobustSigmaOfAbs(std::vector<double> abs_values);

}  // namespace tripose
