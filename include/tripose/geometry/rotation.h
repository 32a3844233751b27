// Rotation utilities. Angles in radians unless the name says degrees.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace tripose {

// R = exp([w]x) (Rodrigues); |w| is the angle.
Eigen::Matrix3d AngleAxisToRotation(const Eigen::Vector3d& w);
Eigen::Vector3d RotationToAngleAxis(const Eigen::Matrix3d& R);
// Geodesic distance on SO(3): acos((trace(A^T B) - 1) / 2), in degrees,
// evaluated as atan2(|skew(A^T B)| / 2, clamp((trace - 1) / 2)) so that it
// stays precise near 0 and 180 degrees. NaN for non-finite input.
double RotationErrorDeg(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B);
// Nearest rotation (SVD projection, det +1).
Eigen::Matrix3d ProjectToRotation(const Eigen::Matrix3d& M);
// Angle in degrees between two directions (0..180); NaN for a zero vector.
double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b);

}  // namespace tripose
