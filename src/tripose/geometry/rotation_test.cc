#include "tripose/geometry/rotation.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "tripose/geometry/test_scene.h"

namespace tripose {
namespace {

TEST(Rotation, AngleAxisRoundTrip) {
  std::mt19937_64 rng(3);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Matrix3d R = testing_scene::RandomRotation(&rng, 3.1);
    const Eigen::Vector3d w = RotationToAngleAxis(R);
    EXPECT_LT((AngleAxisToRotation(w) - R).norm(), 1e-12);
    const Eigen::AngleAxisd ref(R);
    EXPECT_NEAR(w.norm(), ref.angle(), 1e-12);
  }
}

TEST(Rotation, AngleAxisMatchesEigen) {
  const Eigen::Vector3d w(0.3, -1.2, 0.7);
  const Eigen::Matrix3d ref = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  EXPECT_LT((AngleAxisToRotation(w) - ref).norm(), 1e-14);
  // Tiny angle: Taylor branch, still orthonormal and first-order exact.
  const Eigen::Vector3d small(1e-10, -2e-10, 3e-10);
  const Eigen::Matrix3d Rs = AngleAxisToRotation(small);
  EXPECT_LT((Rs.transpose() * Rs - Eigen::Matrix3d::Identity()).norm(), 1e-15);
  EXPECT_LT((RotationToAngleAxis(Rs) - small).norm(), 1e-20);
}

TEST(Rotation, NearPiRoundTrip) {
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, -0.5).normalized();
  for (double eps : {0.0, 1e-9, 1e-6, 1e-3}) {
    const Eigen::Vector3d w = (M_PI - eps) * axis;
    const Eigen::Vector3d back = RotationToAngleAxis(AngleAxisToRotation(w));
    // At exactly pi the axis sign is ambiguous: compare the rotations.
    EXPECT_LT((AngleAxisToRotation(back) - AngleAxisToRotation(w)).norm(), 1e-12) << eps;
    EXPECT_NEAR(back.norm(), M_PI - eps, 1e-9) << eps;
  }
}

TEST(Rotation, GeodesicErrorIsPreciseNearZeroAndPi) {
  std::mt19937_64 rng(5);
  const Eigen::Matrix3d A = testing_scene::RandomRotation(&rng);
  const Eigen::Vector3d axis = Eigen::Vector3d(0.2, -0.4, 0.9).normalized();
  for (double deg : {1e-7, 1e-5, 1e-3, 0.05, 1.0, 45.0, 90.0, 135.0, 179.0, 179.999, 180.0}) {
    const Eigen::Matrix3d B = A * AngleAxisToRotation(deg * M_PI / 180.0 * axis);
    EXPECT_NEAR(RotationErrorDeg(A, B), deg, 1e-9 * std::max(1.0, deg)) << deg;
    EXPECT_NEAR(RotationErrorDeg(B, A), deg, 1e-9 * std::max(1.0, deg)) << deg;
  }
  EXPECT_EQ(RotationErrorDeg(A, A), 0.0);
  // A slightly non-orthonormal input must not give NaN (clamping).
  EXPECT_TRUE(std::isfinite(RotationErrorDeg(A, A * 1.0000001)));
  EXPECT_LT(RotationErrorDeg(A, A * 1.0000001), 1e-3);
  Eigen::Matrix3d bad = A;
  bad(0, 0) = std::nan("");
  EXPECT_TRUE(std::isnan(RotationErrorDeg(A, bad)));
}

TEST(Rotation, ProjectToRotationIsNearestProperRotation) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(0.0, 0.01);
  const Eigen::Matrix3d R = testing_scene::RandomRotation(&rng);
  Eigen::Matrix3d M = R;
  for (int i = 0; i < 9; ++i) M(i) += n(rng);
  const Eigen::Matrix3d P = ProjectToRotation(M);
  EXPECT_LT((P.transpose() * P - Eigen::Matrix3d::Identity()).norm(), 1e-14);
  EXPECT_NEAR(P.determinant(), 1.0, 1e-14);
  EXPECT_LT(RotationErrorDeg(P, R), 2.0);
  // Nearest: no small perturbation of P is closer to M.
  for (int k = 0; k < 50; ++k) {
    const Eigen::Vector3d w(n(rng), n(rng), n(rng));
    EXPECT_LE((P - M).norm(), (P * AngleAxisToRotation(w) - M).norm() + 1e-15);
  }
  // A reflection is mapped to a proper rotation.
  Eigen::Matrix3d refl = R;
  refl.col(2) = -refl.col(2);
  EXPECT_NEAR(ProjectToRotation(refl).determinant(), 1.0, 1e-12);
}

TEST(Rotation, AngleBetween) {
  EXPECT_NEAR(AngleBetweenDeg({1, 0, 0}, {0, 2, 0}), 90.0, 1e-12);
  EXPECT_NEAR(AngleBetweenDeg({1, 0, 0}, {-3, 0, 0}), 180.0, 1e-12);
  EXPECT_NEAR(AngleBetweenDeg({1, 0, 0}, {1, 1e-9, 0}), 1e-9 * 180 / M_PI, 1e-18);
  EXPECT_TRUE(std::isnan(AngleBetweenDeg({0, 0, 0}, {1, 0, 0})));
}

}  // namespace
}  // namespace tripose
