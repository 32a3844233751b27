// Minimum-cost assignment of rows to columns (the Hungarian method with
// potentials, Kuhn 1955 / Munkres 1957, O(n^2 m) for n <= m).
//
// cost is rows x cols, row-major. A non-finite entry forbids the pair. Every
// row is assigned at most one column and every column at most one row; the
// result maximises the number of assigned pairs first and then minimises
// their total cost. Returns, per row, its column or -1.
#pragma once

#include <vector>

namespace tripose {

std::vector<int> MinCostAssignment(const std::vector<double>& cost, int rows, int cols);

}  // namespace tripose
