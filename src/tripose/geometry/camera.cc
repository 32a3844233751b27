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
