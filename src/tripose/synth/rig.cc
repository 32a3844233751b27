#include "tripose/synth/rig.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <set>

#include <Eigen/Dense>

#include "tripose/core/error.h"
#include "tripose/core/random.h"
#include "tripose/synth/h36m_cameras_data.h"

namespace tripose {

std::vector<std::string> H36mSubjects() {
  std::vector<std::string> out;
  for (const H36mExtrinsicsData& e : H36mExtrinsicsTable())
    if (out.empty() || out.back() != e.subject) out.push_back(e.subject);
  return out;
}

std::vector<Camera> MakeH36mRig(const std::string& subject) {
  std::vector<Camera> rig;
  for (const H36mExtrinsicsData& e : H36mExtrinsicsTable()) {
    if (subject != e.subject) continue;
    const H36mIntrinsicsData* in = nullptr;
    for (const H36mIntrinsicsData& i : H36mIntrinsicsTable())
      if (std::string(i.id) == e.camera_id) in = &i;
    TRIPOSE_CHECK(in, "H36M table: no intrinsics for camera " << e.camera_id);
    Camera c;
    c.name = e.camera_id;
    c.width = in->width;
    c.height = in->height;
    c.K << in->focal[0], 0, in->center[0], 0, in->focal[1], in->center[1], 0, 0, 1;
    // OpenCV order k1 k2 p1 p2 k3 with p1 = t1, p2 = t0 (see rig.h).
    c.dist = {in->radial[0], in->radial[1], in->tangential[1], in->tangential[0], in->radial[2]};
    Eigen::Matrix3d world_from_cam;
    Eigen::Vector3d center_m;
    if (e.quaternion_form) {
      const auto& q = e.orientation_wxyz;
      world_from_cam = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
      center_m = Eigen::Vector3d(e.center_mm[0], e.center_mm[1], e.center_mm[2]) / 1000.0;
    } else {
      for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 3; ++k) world_from_cam(r, k) = e.r_world_from_cam[3 * r + k];
      center_m = Eigen::Vector3d(e.center_m[0], e.center_m[1], e.center_m[2]);
    }
    c.cam_from_world_R = world_from_cam.transpose();
    c.cam_from_world_t = -c.cam_from_world_R * center_m;
    rig.push_back(c);
  }
  if (rig.empty()) {
    std::string known;
    for (const std::string& s : H36mSubjects()) known += (known.empty() ? "" : ", ") + s;
    TRIPOSE_FAIL("unknown Human3.6M subject '" << subject << "' (known: " << known << ")");
  }
  return rig;
}

void RingRigOptions::Check() const {
  TRIPOSE_CHECK(num_cameras >= 1 && num_cameras <= 1000, "ring rig: num_cameras must be 1..1000, got " << num_cameras);
  TRIPOSE_CHECK(radius_m > 0 && std::isfinite(radius_m), "ring rig: radius must be positive (m), got " << radius_m);
  TRIPOSE_CHECK(std::isfinite(height_m) && std::isfinite(target_height_m), "ring rig: heights must be finite");
  TRIPOSE_CHECK(focal_px > 0 && std::isfinite(focal_px), "ring rig: focal must be positive (px), got " << focal_px);
  TRIPOSE_CHECK(focals_px.empty() || static_cast<int>(focals_px.size()) == num_cameras,
                "ring rig: " << focals_px.size() << " focal lengths for " << num_cameras << " cameras");
  for (double f : focals_px)
    TRIPOSE_CHECK(f > 0 && std::isfinite(f), "ring rig: focal lengths must be positive (px), got " << f);
  TRIPOSE_CHECK(width > 0 && height > 0, "ring rig: image size must be positive, got " << width << "x" << height);
}

Camera LookAtCamera(const std::string& name, const Eigen::Vector3d& center, const Eigen::Vector3d& target,
                    double focal_px, int width, int height) {
  const Eigen::Vector3d z = (target - center).normalized();
  Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ());
  TRIPOSE_CHECK(x.norm() > 1e-9, "camera '" << name << "' looks straight up or down: no horizontal image axis");
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);  // points towards world -Z
  Camera c;
  c.name = name;
  c.width = width;
  c.height = height;
  c.K << focal_px, 0, 0.5 * width, 0, focal_px, 0.5 * height, 0, 0, 1;
  c.cam_from_world_R.row(0) = x.transpose();
  c.cam_from_world_R.row(1) = y.transpose();
  c.cam_from_world_R.row(2) = z.transpose();
  c.cam_from_world_t = -c.cam_from_world_R * center;
  return c;
}

std::vector<Camera> MakeRingRig(const RingRigOptions& o) {
  o.Check();
  std::vector<Camera> rig;
  const Eigen::Vector3d target(0, 0, o.target_height_m);
  for (int k = 0; k < o.num_cameras; ++k) {
    const double a = (o.azimuth0_deg + 360.0 * k / o.num_cameras) * M_PI / 180.0;
    const Eigen::Vector3d center(o.radius_m * std::cos(a), o.radius_m * std::sin(a), o.height_m);
    const double focal = o.focals_px.empty() ? o.focal_px : o.focals_px[k];
    rig.push_back(LookAtCamera("cam" + std::to_string(k), center, target, focal, o.width, o.height));
  }
  return rig;
}

void RandomRigOptions::Check() const {
  TRIPOSE_CHECK(num_cameras >= 1 && num_cameras <= 64, "random rig: num_cameras must be 1..64, got " << num_cameras);
  TRIPOSE_CHECK(std::isfinite(min_distance_m) && min_distance_m > 0.5 && max_distance_m >= min_distance_m &&
                    std::isfinite(max_distance_m),
                "random rig: distances must satisfy 0.5 < min <= max (m), got " << min_distance_m << ".."
                                                                                 << max_distance_m);
  TRIPOSE_CHECK(std::isfinite(min_height_m) && std::isfinite(max_height_m) && max_height_m >= min_height_m,
                "random rig: heights must satisfy min <= max (m), got " << min_height_m << ".." << max_height_m);
  TRIPOSE_CHECK(std::isfinite(max_roll_deg) && max_roll_deg >= 0 && max_roll_deg <= 180,
                "random rig: the roll bound must be in [0, 180] deg, got " << max_roll_deg);
  TRIPOSE_CHECK(std::isfinite(min_separation_deg) && min_separation_deg >= 0 && min_separation_deg < 180,
                "random rig: the azimuth separation must be in [0, 180) deg, got " << min_separation_deg);
}

namespace {

double AngleGapDeg(double a, double b) {
  const double d = std::fmod(std::abs(a - b), 360.0);
  return std::min(d, 360.0 - d);
}

}  // namespace

std::vector<Camera> MakeRandomRig(const RandomRigOptions& o) {
  o.Check();
  SplitMix64 rng(o.seed * 0x2545F4914F6CDD1Dull + 0x632BE59BD9B4E019ull);
  const int n = o.num_cameras;
  // Azimuths: rejection sampling when the separation fits, else an even
  // spacing jittered by a third of a step.
  std::vector<double> azimuths;
  if (n * o.min_separation_deg <= 300.0) {
    while (static_cast<int>(azimuths.size()) < n) {
      const double a = rng.Uniform(0.0, 360.0);
      bool ok = true;
      for (double b : azimuths) ok = ok && AngleGapDeg(a, b) >= o.min_separation_deg;
      if (ok) azimuths.push_back(a);
    }
  } else {
    const double step = 360.0 / n, a0 = rng.Uniform(0.0, 360.0);
    for (int k = 0; k < n; ++k) azimuths.push_back(a0 + step * k + rng.Uniform(-step / 6, step / 6));
  }
  static const int kSizes[][2] = {{1920, 1080}, {1280, 720}, {1080, 1920}, {1000, 1000}, {640, 480}};
  std::vector<Camera> rig;
  for (int k = 0; k < n; ++k) {
    const double a = azimuths[static_cast<size_t>(k)] * M_PI / 180.0;
    const double dist = rng.Uniform(o.min_distance_m, o.max_distance_m);
    const double h = rng.Uniform(o.min_height_m, o.max_height_m);
    const Eigen::Vector3d target(rng.Uniform(-0.3, 0.3), rng.Uniform(-0.3, 0.3), rng.Uniform(0.9, 1.1));
    const Eigen::Vector3d center(dist * std::cos(a), dist * std::sin(a), h);
    const int* size = kSizes[rng.Next() % 5];
    const double fraction = rng.Uniform(0.3, 0.7);
    const double focal = fraction * size[1] * (center - target).norm() / 1.8;
    Camera c = LookAtCamera("cam" + std::to_string(k), center, target, focal, size[0], size[1]);
    const double roll = rng.Uniform(-o.max_roll_deg, o.max_roll_deg) * M_PI / 180.0;
    const Eigen::Matrix3d rz = Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Vector3d centre_world = c.CenterInWorld();
    c.cam_from_world_R = rz * c.cam_from_world_R;
    c.cam_from_world_t = -c.cam_from_world_R * centre_world;
    rig.push_back(c);
  }
  return rig;
}

std::vector<Camera> MakeRig(const std::string& spec, const RingRigOptions& ring, const RandomRigOptions& random) {
  const size_t colon = spec.find(':');
  TRIPOSE_CHECK(colon != std::string::npos,
                "rig '" << spec << "': expected h36m:<subject>, ring:<cameras> or random:<cameras>");
  const std::string kind = spec.substr(0, colon), arg = spec.substr(colon + 1);
  if (kind == "h36m") {
    std::string s = arg;
    if (!s.empty() && (s[0] == 's')) s[0] = 'S';
    try {
      return MakeH36mRig(s);
    } catch (const Error& e) {
      TRIPOSE_FAIL("rig '" << spec << "': " << e.what());
    }
  }
  // "<kind>:<count>" with count in [1, max].
  auto count = [&](int max) {
    char* end = nullptr;
    const long n = std::strtol(arg.c_str(), &end, 10);
    TRIPOSE_CHECK(!arg.empty() && end == arg.c_str() + arg.size() && n >= 1 && n <= max,
                  "rig '" << spec << "': " << kind << " needs a camera count 1.." << max << ", e.g. " << kind
                          << ":4");
    return static_cast<int>(n);
  };
  if (kind == "ring") {
    RingRigOptions o = ring;
    o.num_cameras = count(1000);
    return MakeRingRig(o);
  }
  if (kind == "random") {
    RandomRigOptions o = random;
    o.num_cameras = count(64);
    return MakeRandomRig(o);
  }
  TRIPOSE_FAIL("rig '" << spec << "': unknown kind '" << kind << "' (expected h36m, ring or random)");
}

Eigen::Vector3d RigFocusPoint(const std::vector<Camera>& cams) {
  TRIPOSE_CHECK(!cams.empty(), "RigFocusPoint: no cameras");
  // Minimise sum_k |(I - d_k d_k^T)(p - c_k)|^2.
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const Camera& c : cams) {
    const Eigen::Vector3d d = c.cam_from_world_R.row(2).transpose();
    const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - d * d.transpose();
    a += p;
    b += p * c.CenterInWorld();
  }
  if (cams.size() == 1 || std::abs(a.determinant()) < 1e-9) {
    // One camera (or parallel axes): a point 3 m ahead of the first camera.
    return cams[0].CenterInWorld() + 3.0 * cams[0].cam_from_world_R.row(2).transpose();
  }
  return a.ldlt().solve(b);
}

}  // namespace tripose
