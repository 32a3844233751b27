#include "tripose/geometry/rotation.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/SVD>

namespace tripose {

namespace {
constexpr double kRadToDeg = 180.0 / M_PI;

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}
}  // namespace

Eigen::Matrix3d AngleAxisToRotation(const Eigen::Vector3d& w) {
  const double theta2 = w.squaredNorm();
  const Eigen::Matrix3d W = Skew(w);
  double a, b;  // R = I + a W + b W^2
  if (theta2 < 1e-16) {
    // Taylor: sin(t)/t = 1 - t^2/6, (1 - cos t)/t^2 = 1/2 - t^2/24.
    a = 1.0 - theta2 / 6.0;
    b = 0.5 - theta2 / 24.0;
  } else {
    const double theta = std::sqrt(theta2);
    a = std::sin(theta) / theta;
    b = (1.0 - std::cos(theta)) / theta2;
  }
  return Eigen::Matrix3d::Identity() + a * W + b * W * W;
}

Eigen::Vector3d RotationToAngleAxis(const Eigen::Matrix3d& R) {
  // Through the unit quaternion (Eigen uses Shepperd's method, stable near
  // 0 and pi): theta = 2 atan2(|v|, w) with w >= 0.
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const Eigen::Vector3d v = q.vec();
  const double s = v.norm();
  if (s < 1e-12) return 2.0 * v / q.w();  // small angle: theta ~ 2 |v|
  const double theta = 2.0 * std::atan2(s, q.w());
  return v * (theta / s);
}

double RotationErrorDeg(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  if (!A.allFinite() || !B.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  const Eigen::Matrix3d D = A.transpose() * B;
  // cos from the trace (clamped: precise near 180 degrees), sin from the
  // skew part (precise near 0 degrees); atan2 combines both.
  const double c = std::clamp(0.5 * (D.trace() - 1.0), -1.0, 1.0);
  const Eigen::Vector3d axis(D(2, 1) - D(1, 2), D(0, 2) - D(2, 0), D(1, 0) - D(0, 1));
  const double s = std::min(1.0, 0.5 * axis.norm());
  return std::atan2(s, c) * kRadToDeg;
}

Eigen::Matrix3d ProjectToRotation(const Eigen::Matrix3d& M) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double na = a.norm(), nb = b.norm();
  if (!(na > 0) || !(nb > 0) || !std::isfinite(na) || !std::isfinite(nb))
    return std::numeric_limits<double>::quiet_NaN();
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToDeg;
}

}  // namespace tripose
