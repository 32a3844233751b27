#include "tripose/synth/rig.h"

#include <cmath>
#include <cstdio>
#include <random>
#include <set>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"

namespace tripose {
namespace {

const std::string kCamerasJson = std::string(TRIPOSE_SHARED_DIR) + "/data/h36m/cameras.json";

TEST(Rig, H36mSubjectsAreEmbedded) {
  const std::vector<std::string> s = H36mSubjects();
  for (const char* want : {"S1", "S2", "S3", "S4", "S5", "S6", "S7", "S8", "S9", "S10", "S11"})
    EXPECT_NE(std::find(s.begin(), s.end(), want), s.end()) << want;
}

// Every H36M camera: a rotation, 3-6 m from the origin, about 1.5 m high,
// looking inward: the subject at the origin (pelvis 0.9 m, head 1.7 m, feet
// 0 m) is in front and projects inside the image.
TEST(Rig, H36mGeometryIsSane) {
  for (const std::string& subject : H36mSubjects()) {
    const std::vector<Camera> rig = MakeH36mRig(subject);
    ASSERT_EQ(rig.size(), 4u) << subject;
    EXPECT_EQ(rig[0].name, "54138969");
    EXPECT_EQ(rig[3].name, "60457274");
    for (const Camera& c : rig) {
      const Eigen::Matrix3d& r = c.cam_from_world_R;
      EXPECT_NEAR((r * r.transpose() - Eigen::Matrix3d::Identity()).norm(), 0, 1e-6) << subject;
      EXPECT_NEAR(r.determinant(), 1.0, 1e-6) << subject;
      const Eigen::Vector3d center = c.CenterInWorld();
      EXPECT_GT(center.norm(), 3.0) << subject << " " << c.name;
      EXPECT_LT(center.norm(), 6.0) << subject << " " << c.name;
      EXPECT_GT(center.z(), 1.0);
      EXPECT_LT(center.z(), 2.2);
      for (double z : {0.0, 0.9, 1.7}) {
        const Eigen::Vector3d p(0, 0, z);
        EXPECT_GT(c.WorldToCam(p).z(), 2.0);
        const Eigen::Vector2d uv = c.Project(p);
        EXPECT_GT(uv.x(), 0) << subject << " " << c.name << " z=" << z;
        EXPECT_LT(uv.x(), c.width);
        EXPECT_GT(uv.y(), 0);
        EXPECT_LT(uv.y(), c.height);
      }
      // Image y points down: the head projects above the feet.
      EXPECT_LT(c.Project({0, 0, 1.7}).y(), c.Project({0, 0, 0}).y());
    }
    const Eigen::Vector3d focus = RigFocusPoint(rig);
    if (subject == "S1") std::printf("H36M S1 focus point (%.3f, %.3f, %.3f) m\n", focus.x(), focus.y(), focus.z());
    EXPECT_LT(focus.head<2>().norm(), 1.0) << subject;
  }
}

// VideoPose3D's H36M projection (conventions block of cameras.json), from
// the raw JSON numbers: an independent reference for MakeH36mRig.
struct H36mRaw {
  Eigen::Quaterniond q;  // camera -> world
  Eigen::Vector3d t_mm;  // centre
  double f[2], c[2], k[3], p[2];
};

Eigen::Vector2d H36mProject(const H36mRaw& cam, const Eigen::Vector3d& xw_m, double* depth) {
  const Eigen::Vector3d x = cam.q.conjugate() * (xw_m * 1000.0 - cam.t_mm);
  *depth = x.z();
  const Eigen::Vector2d xx = x.head<2>() / x.z();
  const double r2 = xx.squaredNorm();
  const double radial = 1 + cam.k[0] * r2 + cam.k[1] * r2 * r2 + cam.k[2] * r2 * r2 * r2;
  const double tan = cam.p[0] * xx.x() + cam.p[1] * xx.y();
  const Eigen::Vector2d xd = xx * (radial + tan) + Eigen::Vector2d(cam.p[0], cam.p[1]) * r2;
  return {cam.f[0] * xd.x() + cam.c[0], cam.f[1] * xd.y() + cam.c[1]};
}

std::vector<H36mRaw> ReadRaw(const Json& j, const std::string& subject) {
  std::vector<H36mRaw> out;
  const Json& ex = j["extrinsics"][subject];
  for (size_t i = 0; i < 4; ++i) {
    const Json& in = j["intrinsics"][i];
    H36mRaw r;
    const Json& o = ex[i]["orientation"];
    r.q = Eigen::Quaterniond(o[0].get<double>(), o[1].get<double>(), o[2].get<double>(), o[3].get<double>());
    const Json& t = ex[i]["translation"];
    r.t_mm = {t[0].get<double>(), t[1].get<double>(), t[2].get<double>()};
    for (int k = 0; k < 2; ++k) {
      r.f[k] = in["focal_length"][k].get<double>();
      r.c[k] = in["center"][k].get<double>();
      r.p[k] = in["tangential_distortion"][k].get<double>();
    }
    for (int k = 0; k < 3; ++k) r.k[k] = in["radial_distortion"][k].get<double>();
    out.push_back(r);
  }
  return out;
}

// The embedded rig reproduces the H36M projection of points spread over the
// images with distortion mapped as p1 = t1, p2 = t0 (rig.h): mean below
// 0.3 px, below 0.3 px within 300 px of the image centre, below 1.5 px in the
// far corners; identical (1e-3 px) without the tangential terms; the other
// order is clearly worse. Also checks every embedded number against the JSON.
TEST(Rig, H36mProjectionMatchesTheH36mFormula) {
  if (!PathExists(kCamerasJson)) GTEST_SKIP() << "shared data absent: " << kCamerasJson;
  const Json j = ReadJsonFile(kCamerasJson);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  double worst = 0, worst_central = 0, worst_swapped = 0, worst_no_tangential = 0, sum = 0;
  int n = 0;
  for (const char* subject : {"S1", "S5", "S6", "S7", "S8", "S9", "S11"}) {
    const std::vector<Camera> rig = MakeH36mRig(subject);
    const std::vector<H36mRaw> raw = ReadRaw(j, subject);
    for (size_t c = 0; c < 4; ++c) {
      // Extrinsics: centre and rotation as in the JSON.
      EXPECT_NEAR((rig[c].CenterInWorld() - raw[c].t_mm / 1000.0).norm(), 0, 1e-9);
      EXPECT_NEAR((rig[c].cam_from_world_R - raw[c].q.normalized().toRotationMatrix().transpose()).norm(), 0, 1e-12);
      EXPECT_DOUBLE_EQ(rig[c].dist[2], raw[c].p[1]);
      EXPECT_DOUBLE_EQ(rig[c].dist[3], raw[c].p[0]);
      Camera swapped = rig[c];
      std::swap(swapped.dist[2], swapped.dist[3]);
      Camera no_tan = rig[c];
      no_tan.dist[2] = no_tan.dist[3] = 0;
      H36mRaw raw_no_tan = raw[c];
      raw_no_tan.p[0] = raw_no_tan.p[1] = 0;
      int kept = 0;
      for (int i = 0; i < 4000 && kept < 300; ++i) {
        // Points 2-7 m in front of the camera, anywhere in its field of view.
        const Eigen::Vector3d in_cam(u(rng) * 0.45, u(rng) * 0.45, 1.0);
        const Eigen::Vector3d xw =
            rig[c].cam_from_world_R.transpose() * (in_cam * (4.5 + 2.5 * u(rng)) - rig[c].cam_from_world_t);
        double depth = 0;
        const Eigen::Vector2d ref = H36mProject(raw[c], xw, &depth);
        if (depth <= 0 || ref.x() < 0 || ref.y() < 0 || ref.x() > rig[c].width || ref.y() > rig[c].height) continue;
        ++kept;
        const double e = (rig[c].Project(xw) - ref).norm();
        worst = std::max(worst, e);
        const Eigen::Vector2d pp(rig[c].K(0, 2), rig[c].K(1, 2));
        if ((ref - pp).norm() < 300) worst_central = std::max(worst_central, e);
        sum += e;
        ++n;
        worst_swapped = std::max(worst_swapped, (swapped.Project(xw) - ref).norm());
        worst_no_tangential =
            std::max(worst_no_tangential, (no_tan.Project(xw) - H36mProject(raw_no_tan, xw, &depth)).norm());
      }
      EXPECT_GE(kept, 300);
    }
  }
  std::printf(
      "H36M formula vs rig (OpenCV model): max %.4f px (%.4f px within 300 px of the principal point), "
      "mean %.4f px over %d points; swapped tangential order max %.4f px; radial only max %.2e px\n",
      worst, worst_central, sum / n, n, worst_swapped, worst_no_tangential);
  EXPECT_LT(sum / n, 0.3);
  EXPECT_LT(worst_central, 0.3);
  EXPECT_LT(worst, 1.5);
  EXPECT_GT(worst_swapped, 2 * worst);
  // Radial terms are the same model: equal up to the JSON quaternion's
  // deviation from unit norm (~1e-7, which the rig normalises away).
  EXPECT_LT(worst_no_tangential, 1e-3);
}

TEST(Rig, RingGeometry) {
  RingRigOptions o;
  o.num_cameras = 6;
  o.radius_m = 5;
  o.height_m = 2.0;
  o.target_height_m = 1.0;
  o.focal_px = 800;
  o.width = 1280;
  o.height = 720;
  const std::vector<Camera> rig = MakeRingRig(o);
  ASSERT_EQ(rig.size(), 6u);
  for (size_t k = 0; k < rig.size(); ++k) {
    const Camera& c = rig[k];
    EXPECT_EQ(c.name, "cam" + std::to_string(k));
    const Eigen::Vector3d center = c.CenterInWorld();
    EXPECT_NEAR(center.head<2>().norm(), 5.0, 1e-12);
    EXPECT_NEAR(center.z(), 2.0, 1e-12);
    EXPECT_NEAR(std::atan2(center.y(), center.x()), std::remainder(k * M_PI / 3, 2 * M_PI), 1e-12);
    // The target projects to the principal point (the optical axis goes through it).
    const Eigen::Vector2d uv = c.Project({0, 0, 1.0});
    EXPECT_NEAR(uv.x(), 640, 1e-9);
    EXPECT_NEAR(uv.y(), 360, 1e-9);
    EXPECT_LT(c.Project({0, 0, 1.8}).y(), 360);            // higher in the world, higher in the image
    EXPECT_NEAR(c.cam_from_world_R.row(0).z(), 0, 1e-12);  // no roll
    EXPECT_NEAR(c.cam_from_world_R.determinant(), 1, 1e-12);
  }
  EXPECT_NEAR((RigFocusPoint(rig) - Eigen::Vector3d(0, 0, 1.0)).norm(), 0, 1e-9);
}

TEST(Rig, RandomRigsAreVariedAndSeeTheSubject) {
  double max_roll = 0, min_pitch = 90, max_pitch = -90, min_f = 1e9, max_f = 0;
  std::set<std::pair<int, int>> sizes;
  for (uint64_t seed = 1; seed <= 40; ++seed) {
    RandomRigOptions o;
    o.num_cameras = 2 + static_cast<int>(seed % 7);  // 2..8
    o.seed = seed;
    const std::vector<Camera> rig = MakeRandomRig(o);
    ASSERT_EQ(static_cast<int>(rig.size()), o.num_cameras);
    // Deterministic: the same options give the same rig.
    const std::vector<Camera> again = MakeRandomRig(o);
    for (size_t k = 0; k < rig.size(); ++k) {
      EXPECT_EQ(rig[k].cam_from_world_R, again[k].cam_from_world_R);
      EXPECT_EQ(rig[k].K, again[k].K);
    }
    std::vector<double> az;
    for (size_t k = 0; k < rig.size(); ++k) {
      const Camera& c = rig[k];
      EXPECT_EQ(c.name, "cam" + std::to_string(k));
      EXPECT_NEAR(c.cam_from_world_R.determinant(), 1, 1e-12);
      EXPECT_NEAR((c.cam_from_world_R * c.cam_from_world_R.transpose() - Eigen::Matrix3d::Identity()).norm(), 0,
                  1e-12);
      const Eigen::Vector3d centre = c.CenterInWorld();
      const double dist = centre.head<2>().norm();
      EXPECT_GE(dist, 2.5 - 1e-9);
      EXPECT_LE(dist, 7.0 + 1e-9);
      EXPECT_GE(centre.z(), 0.4 - 1e-9);
      EXPECT_LE(centre.z(), 3.2 + 1e-9);
      az.push_back(std::atan2(centre.y(), centre.x()) * 180 / M_PI);
      // A person standing at the origin is in front of the camera and inside
      // the image, and spans 30-70% of its height (with the look-at jitter).
      const Eigen::Vector3d feet(0, 0, 0.0), head(0, 0, 1.8);
      ASSERT_GT(c.WorldToCam(feet).z(), 0);
      ASSERT_GT(c.WorldToCam(head).z(), 0);
      for (const Eigen::Vector3d& p : {feet, head}) {
        const Eigen::Vector2d uv = c.Project(p);
        EXPECT_GT(uv.x(), -0.05 * c.width) << "seed " << seed << " cam " << k;
        EXPECT_LT(uv.x(), 1.05 * c.width) << "seed " << seed << " cam " << k;
        EXPECT_GT(uv.y(), -0.05 * c.height) << "seed " << seed << " cam " << k;
        EXPECT_LT(uv.y(), 1.05 * c.height) << "seed " << seed << " cam " << k;
      }
      const double span = (c.Project(head) - c.Project(feet)).norm() / c.height;
      EXPECT_GT(span, 0.2) << "seed " << seed << " cam " << k;
      EXPECT_LT(span, 1.0) << "seed " << seed << " cam " << k;
      // Roll: the image x axis against the horizontal plane.
      const double roll = std::asin(std::abs(c.cam_from_world_R(0, 2))) * 180 / M_PI;
      EXPECT_LE(roll, 30.0 + 1e-6);
      max_roll = std::max(max_roll, roll);
      const double pitch = std::asin(-c.cam_from_world_R(2, 2)) * 180 / M_PI;  // > 0: looking down
      min_pitch = std::min(min_pitch, pitch);
      max_pitch = std::max(max_pitch, pitch);
      min_f = std::min(min_f, c.K(0, 0));
      max_f = std::max(max_f, c.K(0, 0));
      sizes.insert({c.width, c.height});
    }
    for (size_t a = 0; a < az.size(); ++a)
      for (size_t b = a + 1; b < az.size(); ++b) {
        const double d = std::fmod(std::abs(az[a] - az[b]), 360.0);
        EXPECT_GE(std::min(d, 360.0 - d), 30.0 - 1e-6) << "seed " << seed;
      }
  }
  // Varied: rolls near the bound, cameras looking up and steeply down, focal
  // lengths over an order of magnitude, every image size.
  EXPECT_GT(max_roll, 25.0);
  EXPECT_LT(min_pitch, 0.0);
  EXPECT_GT(max_pitch, 20.0);
  EXPECT_GT(max_f / min_f, 10.0);
  EXPECT_EQ(sizes.size(), 5u);
  // Another seed, another rig; no roll when the bound is 0.
  RandomRigOptions a, b;
  b.seed = 2;
  EXPECT_GT((MakeRandomRig(a)[0].CenterInWorld() - MakeRandomRig(b)[0].CenterInWorld()).norm(), 1e-3);
  a.max_roll_deg = 0;
  for (const Camera& c : MakeRandomRig(a)) EXPECT_NEAR(c.cam_from_world_R(0, 2), 0, 1e-12);
  // More cameras than the separation allows: an even spacing instead.
  a.num_cameras = 16;
  EXPECT_EQ(MakeRandomRig(a).size(), 16u);
}

TEST(Rig, RigStrings) {
  EXPECT_EQ(MakeRig("h36m:S1").size(), 4u);
  EXPECT_EQ(MakeRig("h36m:s9").size(), 4u);
  EXPECT_EQ(MakeRig("ring:7").size(), 7u);
  RingRigOptions o;
  o.focal_px = 1500;
  EXPECT_DOUBLE_EQ(MakeRig("ring:3", o)[0].K(0, 0), 1500);
  EXPECT_EQ(MakeRig("random:5").size(), 5u);
  RandomRigOptions r;
  r.seed = 7;
  EXPECT_EQ(MakeRig("random:3", {}, r)[1].cam_from_world_R, MakeRandomRig({3, 7})[1].cam_from_world_R);
  for (const char* bad :
       {"h36m:S12", "ring:0", "ring:x", "ring:", "ring4", "kinect:2", "h36m:", "random:0", "random:65", "random:"}) {
    try {
      MakeRig(bad);
      ADD_FAILURE() << bad;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(std::string(bad).substr(0, 4)), std::string::npos) << e.what();
    }
  }
  o.radius_m = -1;
  EXPECT_THROW(MakeRingRig(o), Error);
}

}  // namespace
}  // namespace tripose
