#include "tripose/calib/fast_triangulation.h"

#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "tripose/geometry/rotation.h"
#include "tripose/geometry/triangulation.h"

namespace tripose {
namespace {

TEST(PolynomialRealRoots, KnownRoots) {
  // (x - 1)(x + 2)(x - 3)(x^2 + 1)(x - 0.5) = two complex, four real roots.
  // Expand by multiplying factors.
  std::vector<double> p = {1.0};
  auto mul = [&](std::vector<double> q) {
    std::vector<double> r(p.size() + q.size() - 1, 0.0);
    for (size_t i = 0; i < p.size(); ++i)
      for (size_t j = 0; j < q.size(); ++j) r[i + j] += p[i] * q[j];
    p.swap(r);
  };
  mul({-1, 1});
  mul({2, 1});
  mul({-3, 1});
  mul({1, 0, 1});
  mul({-0.5, 1});
  double roots[6];
  const int n = PolynomialRealRoots(p.data(), 6, roots);
  ASSERT_EQ(n, 4);
  const double want[4] = {-2, 0.5, 1, 3};
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(roots[i], want[i], 1e-12);
  // No real root.
  const double q[3] = {1, 0, 1};
  EXPECT_EQ(PolynomialRealRoots(q, 2, roots), 0);
}

TEST(FastOptimalTriangulator, MatchesGeometryAndOpenCv) {
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0, 1);
  const Eigen::Matrix3d R = AngleAxisToRotation(Eigen::Vector3d(0.1, 1.2, -0.05));
  const Eigen::Vector3d t(-3.5, 0.2, 2.0);
  FastOptimalTriangulator fast(R, t);
  OptimalTriangulator ref(R, t);
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  const Eigen::Matrix3d E = tx * R;
  cv::Mat Fcv(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) Fcv.at<double>(r, c) = E(r, c);
  int checked = 0;
  // Noise from none to a few px at f = 1000 (the search interval bounded by
  // the t = 0 candidate is short) to 0.05 and 0.3 (long or unbounded).
  for (int i = 0; i < 800; ++i) {
    const Eigen::Vector3d X(0.5 * g(rng), 0.5 * g(rng), 4 + 0.5 * g(rng));
    const Eigen::Vector3d Xb = R * X + t;
    if (Xb.z() <= 0.5) continue;
    const double noise = i < 100 ? 0.0 : i < 500 ? 3e-3 : i < 650 ? 0.05 : 0.3;
    const Eigen::Vector2d xa(X.x() / X.z() + noise * g(rng), X.y() / X.z() + noise * g(rng));
    const Eigen::Vector2d xb(Xb.x() / Xb.z() + noise * g(rng), Xb.y() / Xb.z() + noise * g(rng));
    Eigen::Vector2d ca, cb, ra, rb;
    ASSERT_TRUE(fast.Correct(xa, xb, &ca, &cb));
    Eigen::Vector3d P1, P2;
    ASSERT_TRUE(fast.Triangulate(xa, xb, &P1));
    ASSERT_TRUE(ref.Triangulate(xa, xb, &P2));
    EXPECT_LT((P1 - P2).norm(), 1e-8 * (1 + P2.norm())) << i;
    if (noise == 0) {
      EXPECT_LT((P1 - X).norm(), 1e-9);
    }
    // Epipolar constraint holds after the correction.
    EXPECT_NEAR(Eigen::Vector3d(cb.x(), cb.y(), 1).dot(E * Eigen::Vector3d(ca.x(), ca.y(), 1)), 0.0, 1e-12);
    std::vector<cv::Point2d> pa = {{xa.x(), xa.y()}}, pb = {{xb.x(), xb.y()}}, oa, ob;
    cv::correctMatches(Fcv, pa, pb, oa, ob);
    EXPECT_NEAR(oa[0].x, ca.x(), 1e-9);
    EXPECT_NEAR(oa[0].y, ca.y(), 1e-9);
    EXPECT_NEAR(ob[0].x, cb.x(), 1e-9);
    EXPECT_NEAR(ob[0].y, cb.y(), 1e-9);
    ++checked;
  }
  EXPECT_GT(checked, 650);
}

}  // namespace
}  // namespace tripose
