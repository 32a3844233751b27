#include "tripose/geometry/polynomial.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace tripose {
namespace {

using Cx = std::complex<double>;

// Coefficients (ascending) of prod (t - r_i), real when the roots come in pairs.
std::vector<double> FromRoots(const std::vector<Cx>& roots, double lead) {
  std::vector<Cx> c = {Cx(lead)};
  for (const Cx& r : roots) {
    std::vector<Cx> next(c.size() + 1, Cx(0));
    for (size_t i = 0; i < c.size(); ++i) {
      next[i + 1] += c[i];
      next[i] -= r * c[i];
    }
    c = next;
  }
  std::vector<double> out;
  for (const Cx& v : c) out.push_back(v.real());
  return out;
}

// Largest distance from each expected root to the nearest computed one.
double MatchError(const std::vector<Cx>& expected, const double* re, const double* im, int n) {
  double worst = 0;
  for (const Cx& e : expected) {
    double best = 1e300;
    for (int i = 0; i < n; ++i) best = std::min(best, std::abs(Cx(re[i], im[i]) - e) / std::max(1.0, std::abs(e)));
    worst = std::max(worst, best);
  }
  return worst;
}

TEST(Polynomial, KnownRoots) {
  const std::vector<Cx> roots = {Cx(1), Cx(-2), Cx(3.5), Cx(0.25, 1.5), Cx(0.25, -1.5), Cx(-7)};
  const std::vector<double> c = FromRoots(roots, 2.0);
  double re[6], im[6];
  ASSERT_EQ(PolynomialRoots(c.data(), 6, re, im), 6);
  EXPECT_LT(MatchError(roots, re, im, 6), 1e-12);
  // Lower degrees, including a linear one.
  const std::vector<double> lin = {3.0, -1.5};  // root 2
  ASSERT_EQ(PolynomialRoots(lin.data(), 1, re, im), 1);
  EXPECT_NEAR(re[0], 2.0, 1e-15);
  EXPECT_EQ(im[0], 0.0);
  const std::vector<Cx> r3 = {Cx(0, 1), Cx(0, -1), Cx(5)};
  ASSERT_EQ(PolynomialRoots(FromRoots(r3, -1).data(), 3, re, im), 3);
  EXPECT_LT(MatchError(r3, re, im, 3), 1e-13);
}

TEST(Polynomial, BadlyScaledRootsAndZeroRoot) {
  // Companion (Eigen) on roots over seven decades, and a root at 0.
  const std::vector<Cx> roots = {Cx(1e-4), Cx(-3e-3), Cx(2e2), Cx(5e3), Cx(-1e1, 2e1), Cx(-1e1, -2e1)};
  double re[6], im[6];
  ASSERT_EQ(PolynomialRoots(FromRoots(roots, 1e-7).data(), 6, re, im), 6);
  // Relative to max(1, |r|) as in MatchError; the small roots are absolute.
  EXPECT_LT(MatchError(roots, re, im, 6), 1e-9);
  const std::vector<Cx> with_zero = {Cx(0), Cx(1), Cx(-1), Cx(2), Cx(3), Cx(4)};
  ASSERT_EQ(PolynomialRoots(FromRoots(with_zero, 1).data(), 6, re, im), 6);
  EXPECT_LT(MatchError(with_zero, re, im, 6), 1e-10);
}

// Random polynomials from random separated roots: real ones in [-5, 5],
// complex pairs with |imaginary part| >= 0.1, a random leading coefficient.
std::vector<Cx> RandomRoots(std::mt19937_64* rng, int* num_real) {
  std::uniform_real_distribution<double> u(-5, 5), ui(0.1, 3);
  std::uniform_int_distribution<int> pairs(0, 3);
  const int np = pairs(*rng);
  std::vector<Cx> roots;
  for (int k = 0; k < np; ++k) {
    const double re = u(*rng), im = ui(*rng);
    roots.emplace_back(re, im);
    roots.emplace_back(re, -im);
  }
  *num_real = 6 - 2 * np;
  std::vector<double> real;
  while (static_cast<int>(real.size()) < *num_real) {
    const double r = u(*rng);
    bool far = true;
    for (double q : real) far = far && std::abs(q - r) > 0.1;
    if (far) real.push_back(r);
  }
  for (double r : real) roots.emplace_back(r);
  return roots;
}

TEST(Polynomial, CompanionAndIsolationOnRandomSeparatedRoots) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> lead(0.1, 10);
  for (int trial = 0; trial < 2000; ++trial) {
    int num_real = 0;
    const std::vector<Cx> roots = RandomRoots(&rng, &num_real);
    const std::vector<double> c = FromRoots(roots, trial % 2 ? lead(rng) : -lead(rng));
    double re[6], im[6], r[6];
    ASSERT_EQ(PolynomialRoots(c.data(), 6, re, im), 6);
    EXPECT_LT(MatchError(roots, re, im, 6), 1e-8) << trial;
    const int nr = RealPolynomialRoots(c.data(), 6, r);
    ASSERT_EQ(nr, num_real) << trial;
    std::vector<Cx> real;
    for (const Cx& z : roots)
      if (z.imag() == 0) real.push_back(z);
    double zeros[6] = {0, 0, 0, 0, 0, 0};
    EXPECT_LT(MatchError(real, r, zeros, nr), 1e-10) << trial;
    for (int k = 1; k < nr; ++k) EXPECT_LT(r[k - 1], r[k]);
  }
}

// Random coefficients over six decades: every reported real root has a tiny
// residual, and no sign change of p on a fine grid is missed.
TEST(Polynomial, RealRootsOnRandomCoefficients) {
  std::mt19937_64 rng(4);
  std::normal_distribution<double> n(0, 1);
  std::uniform_real_distribution<double> e(-3, 3);
  int total_real = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    double c[7];
    for (double& v : c) v = n(rng) * std::pow(10.0, e(rng));
    double r[6];
    const int nr = RealPolynomialRoots(c, 6, r);
    auto eval = [&](double x, double* mag) {
      double v = 0, xk = 1;
      *mag = 0;
      for (int k = 0; k <= 6; ++k, xk *= x) v += c[k] * xk, *mag += std::abs(c[k] * xk);
      return v;
    };
    for (int k = 0; k < nr; ++k) {
      double mag;
      const double v = eval(r[k], &mag);
      EXPECT_LE(std::abs(v), 1e-12 * mag) << trial;
    }
    double sigma = 0;
    for (int k = 1; k <= 6; ++k) sigma = std::max(sigma, std::pow(std::abs(c[6 - k] / c[6]), 1.0 / k));
    int changes = 0;
    double mag, prev = eval(-2 * sigma, &mag);
    for (int i = 1; i <= 20000; ++i) {
      const double v = eval(-2 * sigma + 4 * sigma * i / 20000.0, &mag);
      if ((v > 0) != (prev > 0)) ++changes;
      prev = v;
    }
    EXPECT_GE(nr, changes) << trial;
    total_real += nr;
  }
  EXPECT_GT(total_real, 3000);  // the random polynomials do have real roots
}

// The interval search finds exactly the roots of the whole-axis search that
// lie inside the interval: random sextics, intervals of every length, some
// around one root only (as the Hartley-Sturm search uses them).
TEST(Polynomial, RootsInAnIntervalAreTheWholeAxisRootsInside) {
  std::mt19937_64 rng(9);
  std::normal_distribution<double> n(0, 1);
  std::uniform_real_distribution<double> e(-3, 3), u(0, 1);
  int inside_total = 0, intervals = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    double c[7];
    for (double& v : c) v = n(rng) * std::pow(10.0, e(rng));
    double all[6];
    const int na = RealPolynomialRoots(c, 6, all);
    for (int k = 0; k < 4; ++k) {
      double lo, hi;
      if (k < 2 && na > 0) {  // a short interval around one root, off centre
        const double r = all[trial % na];
        const double w = std::pow(10.0, -6 + 5 * u(rng)) * (1 + std::abs(r));
        lo = r - w * (0.1 + u(rng));
        hi = r + w * (0.1 + u(rng));
      } else {
        const double a = n(rng) * std::pow(10.0, e(rng)), b = n(rng) * std::pow(10.0, e(rng));
        lo = std::min(a, b);
        hi = std::max(a, b);
      }
      if (!(lo < hi)) continue;
      ++intervals;
      std::vector<double> expected;
      for (int i = 0; i < na; ++i)
        if (all[i] > lo && all[i] < hi) expected.push_back(all[i]);
      double in[6];
      const int ni = RealPolynomialRootsIn(c, 6, lo, hi, in);
      ASSERT_EQ(ni, static_cast<int>(expected.size())) << trial << " [" << lo << ", " << hi << "]";
      for (int i = 0; i < ni; ++i) {
        EXPECT_NEAR(in[i], expected[static_cast<size_t>(i)], 1e-9 * (1 + std::abs(expected[static_cast<size_t>(i)])))
            << trial;
        EXPECT_GT(in[i], lo);
        EXPECT_LT(in[i], hi);
      }
      inside_total += ni;
    }
  }
  EXPECT_GT(intervals, 7000);
  EXPECT_GT(inside_total, 3000);
  double r[6];
  const double quad[3] = {-1, 0, 1};  // +-1
  EXPECT_EQ(RealPolynomialRootsIn(quad, 2, -0.5, 0.5, r), 0);
  ASSERT_EQ(RealPolynomialRootsIn(quad, 2, 0.0, 2.0, r), 1);
  EXPECT_DOUBLE_EQ(r[0], 1.0);
  EXPECT_EQ(RealPolynomialRootsIn(quad, 2, 1.0, 0.0, r), 0);  // empty interval
  EXPECT_EQ(RealPolynomialRootsIn(quad, 2, -INFINITY, 0.0, r), 0);
}

TEST(Polynomial, RealRootsKnownCases) {
  double r[6];
  // Two real roots among complex ones, badly scaled: the Hartley-Sturm shape.
  const std::vector<Cx> hs = {Cx(-9.34e-4),      Cx(1351.29),       Cx(1e-8, 1.1234),
                              Cx(1e-8, -1.1234), Cx(-1e-8, 1.1234), Cx(-1e-8, -1.1234)};
  ASSERT_EQ(RealPolynomialRoots(FromRoots(hs, 0.3).data(), 6, r), 2);
  EXPECT_NEAR(r[0], -9.34e-4, 1e-15);
  EXPECT_NEAR(r[1], 1351.29, 1e-9);
  // Six real roots.
  const std::vector<Cx> six = {Cx(-3), Cx(-1), Cx(0.5), Cx(2), Cx(2.001), Cx(40)};
  ASSERT_EQ(RealPolynomialRoots(FromRoots(six, -2).data(), 6, r), 6);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(r[i], six[i].real(), 1e-9 * std::max(1.0, std::abs(six[i].real()))) << i;
  // A double root (touching the axis) is still reported.
  const std::vector<Cx> dbl = {Cx(1.5), Cx(1.5), Cx(0, 2), Cx(0, -2)};
  const int nd = RealPolynomialRoots(FromRoots(dbl, 1).data(), 4, r);
  ASSERT_GE(nd, 1);
  EXPECT_NEAR(r[0], 1.5, 1e-6);
  // No real root.
  EXPECT_EQ(RealPolynomialRoots(FromRoots({Cx(1, 1), Cx(1, -1), Cx(-2, 0.5), Cx(-2, -0.5)}, 1).data(), 4, r), 0);
  // Linear and quadratic.
  const double lin[2] = {3.0, -1.5};
  ASSERT_EQ(RealPolynomialRoots(lin, 1, r), 1);
  EXPECT_EQ(r[0], 2.0);
  const double quad[3] = {-2.0, 1.0, 1.0};  // (t + 2)(t - 1)
  ASSERT_EQ(RealPolynomialRoots(quad, 2, r), 2);
  EXPECT_NEAR(r[0], -2.0, 1e-15);
  EXPECT_NEAR(r[1], 1.0, 1e-15);
}

TEST(Polynomial, InvalidInput) {
  double re[6], im[6];
  const double zero_lead[3] = {1, 2, 0};
  EXPECT_EQ(PolynomialRoots(zero_lead, 2, re, im), 0);
  const double nan[3] = {1, std::nan(""), 1};
  EXPECT_EQ(PolynomialRoots(nan, 2, re, im), 0);
  const double seven[8] = {1, 1, 1, 1, 1, 1, 1, 1};
  EXPECT_EQ(PolynomialRoots(seven, 7, re, im), 0);
  EXPECT_EQ(RealPolynomialRoots(seven, 7, re), 0);
  EXPECT_EQ(RealPolynomialRoots(zero_lead, 2, re), 0);
  EXPECT_EQ(RealPolynomialRoots(nan, 2, re), 0);
}

}  // namespace
}  // namespace tripose
