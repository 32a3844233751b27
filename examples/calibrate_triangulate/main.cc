// Self-calibrate a synthetic 4-camera scene from its 2D keypoints alone, then
// triangulate it, with the installed TriPose libraries (no files).
// Prints the rotation error of every camera pair against the true rig and
// the triangulation's P-MPJPE; exits 1 when they are not what the
// calibration layer's own tests guarantee.
#include <cmath>
#include <cstdio>

#include "tripose/calib/rig_triangulation.h"
#include "tripose/calib/self_calibration.h"
#include "tripose/calib/synthetic_scene.h"
#include "tripose/geometry/metrics.h"
#include "tripose/geometry/rotation.h"

int main() {
  using namespace tripose;
  SyntheticSceneOptions so;
  so.frames = 200;
  so.noise_px = 1.0;
  const SyntheticScene scene = MakeSyntheticScene(so);

  // What a user has: intrinsics and 2D keypoints per camera.
  std::vector<Camera> intrinsics = scene.cameras;
  for (Camera& c : intrinsics) {
    c.cam_from_world_R.setIdentity();
    c.cam_from_world_t.setZero();
  }
  const SelfCalibrationResult cal = SelfCalibrate(intrinsics, {scene.sequence}, SelfCalibrationOptions());
  std::printf("%s\n", cal.BriefReport().c_str());

  double worst_deg = 0;
  for (size_t a = 0; a < cal.cameras.size(); ++a)
    for (size_t b = a + 1; b < cal.cameras.size(); ++b) {
      const double e =
          RotationErrorDeg(cal.cameras[b].cam_from_world_R * cal.cameras[a].cam_from_world_R.transpose(),
                           scene.cameras[b].cam_from_world_R * scene.cameras[a].cam_from_world_R.transpose());
      worst_deg = std::max(worst_deg, e);
    }

  const RigTriangulation tri = TriangulateSequence(cal.cameras, scene.sequence, RigTriangulationOptions());
  double sum = 0;
  int n = 0;
  for (int64_t f = 0; f < tri.pose3d_world.frames; ++f) {
    Pose17 p, g;
    bool ok = true;
    for (int j = 0; j < kNumJoints; ++j)
      for (int k = 0; k < 3; ++k) {
        p(k, j) = tri.pose3d_world(f, j, k);
        g(k, j) = scene.pose3d_world(f, j, k);
        ok = ok && std::isfinite(p(k, j));
      }
    if (!ok) continue;
    sum += PMpjpe(p, g);
    ++n;
  }
  const double p_mpjpe_mm = n ? 1000 * sum / n : NAN;
  std::printf("worst pair rotation error %.3f deg; triangulation: %s; P-MPJPE %.2f mm over %d frames\n", worst_deg,
              tri.stats.BriefReport().c_str(), p_mpjpe_mm, n);
  const bool ok = worst_deg < 0.3 && n >= 190 && p_mpjpe_mm < 10;
  std::printf("%s\n", ok ? "OK" : "FAILED");
  return ok ? 0 : 1;
}
