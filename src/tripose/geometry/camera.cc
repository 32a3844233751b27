#include "tripose/geometry/camera.h"

#include "tripose/geometry/rotation.h"

#include <cmath>
#include <limits>

#include "tripose/core/error.h"

namespace tripose {

bool Camera::HasDistortion() const {
  for (double d : dist)
    if (d != 0.0) return true;
  return false;
}

Eigen::Vector2d Camera::Distort(const Eigen::Vector2d& n) const {
  const double x = n.x(), y = n.y();
  const double r2 = x * x + y * y;
  const double radial = 1 + dist[0] * r2 + dist[1] * r2 * r2 + dist[4] * r2 * r2 * r2;
  const double xd = x * radial + 2 * dist[2] * x * y + dist[3] * (r2 + 2 * x * x);
  const double yd = y * radial + dist[2] * (r2 + 2 * y * y) + 2 * dist[3] * x * y;
  return {xd, yd};
}

Eigen::Vector2d Camera::Undistort(const Eigen::Vector2d& d) const {
  if (!HasDistortion()) return d;
  const double k1 = dist[0], k2 = dist[1], p1 = dist[2], p2 = dist[3], k3 = dist[4];
  // Newton's method on Distort(n) = d: a few steps where the
  // fixed-point iteration below needs 10-20 (each a division) at the usual
  // distortions. Kept when it converges inside the lens' monotone range
  // (positive Jacobian determinant all the way); else the fixed-point
  // iteration from d, as before.
  {
    // Start from one fixed-point step (the radial term at d).
    const double rd2 = d.squaredNorm();
    Eigen::Vector2d n = d / (1 + rd2 * (k1 + rd2 * (k2 + rd2 * k3)));
    if (!n.allFinite()) n = d;
    bool converged = false;
    for (int it = 0; it < 10; ++it) {
      const double x = n.x(), y = n.y();
      const double r2 = x * x + y * y;
      const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
      const double dr = k1 + r2 * (2 * k2 + 3 * k3 * r2);  // d radial / d r2
      const double ex = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) - d.x();
      const double ey = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y - d.y();
      const double a = radial + 2 * x * x * dr + 2 * p1 * y + 6 * p2 * x;
      const double b = 2 * x * y * dr + 2 * p1 * x + 2 * p2 * y;
      const double c = radial + 2 * y * y * dr + 6 * p1 * y + 2 * p2 * x;
      const double det = a * c - b * b;
      // det <= 0: past the lens' monotone range, where Distort folds back.
      if (!(det > 1e-12) || !std::isfinite(det)) break;
      const double inv = 1.0 / det;
      const double sx = (c * ex - b * ey) * inv, sy = (a * ey - b * ex) * inv;
      n.x() -= sx;
      n.y() -= sy;
      // Quadratic convergence: after a step below 1e-10 (with the Jacobian
      // well away from singular) the error is at rounding level.
      if (sx * sx + sy * sy < 1e-20) {
        converged = true;
        break;
      }
    }
    if (converged) return n;
  }
  Eigen::Vector2d n = d;
  for (int it = 0; it < 20; ++it) {
    const double x = n.x(), y = n.y();
    const double r2 = x * x + y * y;
    const double radial = 1 + dist[0] * r2 + dist[1] * r2 * r2 + dist[4] * r2 * r2 * r2;
    const double dx = 2 * dist[2] * x * y + dist[3] * (r2 + 2 * x * x);
    const double dy = dist[2] * (r2 + 2 * y * y) + 2 * dist[3] * x * y;
    Eigen::Vector2d next((d.x() - dx) / radial, (d.y() - dy) / radial);
    if ((next - n).squaredNorm() < 1e-24) {
      n = next;
      break;
    }
    n = next;
  }
  return n;
}

Eigen::Vector2d Camera::PixelToNormalized(const Eigen::Vector2d& px) const {
  const double fx = K(0, 0), fy = K(1, 1), s = K(0, 1), cx = K(0, 2), cy = K(1, 2);
  const double yd = (px.y() - cy) / fy;
  const double xd = (px.x() - cx - s * yd) / fx;
  return Undistort({xd, yd});
}

Eigen::Vector2d Camera::NormalizedToPixel(const Eigen::Vector2d& n) const {
  const Eigen::Vector2d d = HasDistortion() ? Distort(n) : n;
  return {K(0, 0) * d.x() + K(0, 1) * d.y() + K(0, 2), K(1, 1) * d.y() + K(1, 2)};
}

Eigen::Vector2d Camera::Project(const Eigen::Vector3d& point_in_world) const {
  const Eigen::Vector3d pc = WorldToCam(point_in_world);
  return NormalizedToPixel({pc.x() / pc.z(), pc.y() / pc.z()});
}

JointArray WorldToCamPoses(const JointArray& world, const Camera& cam) {
  TRIPOSE_CHECK(world.channels == 3,
                "WorldToCamPoses: expected 3-D joints, got " << world.channels << " values per joint");
  JointArray out = world;
  const float nanf = std::numeric_limits<float>::quiet_NaN();
  for (int64_t f = 0; f < world.frames; ++f)
    for (int j = 0; j < world.joints; ++j) {
      const float* p = world.at(f, j);
      float* o = out.at(f, j);
      if (!(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]))) {
        o[0] = o[1] = o[2] = nanf;
        continue;
      }
      const Eigen::Vector3d q = cam.WorldToCam(Eigen::Vector3d(p[0], p[1], p[2]));
      for (int k = 0; k < 3; ++k) o[k] = static_cast<float>(q[k]);
    }
  return out;
}

std::vector<double> RelativeRotationErrorsDeg(const std::vector<Camera>& estimated,
                                              const std::vector<Camera>& reference) {
  auto find = [&](const std::string& name) -> const Camera* {
    for (const Camera& c : reference)
      if (c.name == name) return &c;
    return nullptr;
  };
  std::vector<double> out;
  for (size_t i = 0; i < estimated.size(); ++i)
    for (size_t j = i + 1; j < estimated.size(); ++j) {
      const Camera *ri = find(estimated[i].name), *rj = find(estimated[j].name);
      if (!ri || !rj) continue;
      out.push_back(RotationErrorDeg(estimated[j].cam_from_world_R * estimated[i].cam_from_world_R.transpose(),
                                     rj->cam_from_world_R * ri->cam_from_world_R.transpose()));
    }
  return out;
}

}  // namespace tripose
