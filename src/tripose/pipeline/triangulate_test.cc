#include "tripose/pipeline/triangulate.h"

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "tripose/calib/synthetic_scene.h"
#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/npy.h"
#include "tripose/geometry/metrics.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"

namespace tripose {
namespace {

std::string WriteCapture(const std::string& name, const SyntheticSceneOptions& so, SyntheticScene* out) {
  const std::string dir =
      (std::filesystem::temp_directory_path() / ("tripose_tri_" + name + "_" + std::to_string(::getpid()))).string();
  std::filesystem::remove_all(dir);
  *out = MakeSyntheticScene(so);
  Capture cap;
  for (const Camera& c : out->cameras) {
    Camera k = c;
    k.cam_from_world_R.setIdentity();
    k.cam_from_world_t.setZero();
    cap.cameras.push_back(k);
  }
  CaptureSequence seq;
  seq.name = "walk";
  seq.frames = so.frames;
  cap.sequences.push_back(seq);
  WriteCapture(dir, cap, {out->sequence.kp2d_px});
  return dir;
}

double MeanPMpjpeMm(const JointArray& pred, const JointArray& gt) {
  double sum = 0;
  int n = 0;
  for (int64_t f = 0; f < pred.frames; ++f) {
    Pose17 p, g;
    bool ok = true;
    for (int j = 0; j < kNumJoints; ++j)
      for (int k = 0; k < 3; ++k) {
        p(k, j) = pred(f, j, k);
        g(k, j) = gt(f, j, k);
        ok = ok && std::isfinite(p(k, j));
      }
    if (!ok) continue;
    sum += PMpjpe(p, g);
    ++n;
  }
  return n ? 1000 * sum / n : 1e9;
}

TEST(TriangulateCommand, SelfCalibratesAndWritesEveryOutput) {
  SyntheticSceneOptions so;
  so.frames = 120;
  so.noise_px = 2.0;
  so.outlier_fraction = 0.02;
  SyntheticScene scene;
  const std::string cap = WriteCapture("self", so, &scene);
  TriangulateOptions o;
  o.capture_dir = cap;
  o.out_dir = JoinPath(cap, "tri");
  o.progress = false;
  const TriangulateResult r = RunTriangulateImpl(o);
  EXPECT_TRUE(r.calibrated);
  ASSERT_EQ(r.sequences.size(), 1u);
  EXPECT_GE(r.sequences[0].stats.coverage, 0.99);
  for (const char* f : {"triangulation.json", "cameras.json", "walk/pose3d_world.npy", "walk/quality.npy",
                        "walk/views_used.npy", "walk/cam0.pose3d_cam.npy", "walk/cam3.pose3d_cam.npy"})
    EXPECT_TRUE(PathExists(JoinPath(o.out_dir, f))) << f;
  const NpyArray q = ReadNpy(JoinPath(o.out_dir, "walk/quality.npy"));
  ASSERT_EQ(q.shape, (std::vector<int64_t>{120, 17}));
  const JointArray world = ReadJointArray(JoinPath(o.out_dir, "walk/pose3d_world.npy"));
  EXPECT_EQ(world.frames, 120);
  EXPECT_LT(MeanPMpjpeMm(world, scene.pose3d_world), 15.0);
  // Camera 0 is the world: its camera-frame file equals the world file.
  const JointArray cam0 = ReadJointArray(JoinPath(o.out_dir, "walk/cam0.pose3d_cam.npy"));
  for (size_t i = 0; i < world.data.size(); i += 97)
    if (std::isfinite(world.data[i])) EXPECT_NEAR(cam0.data[i], world.data[i], 1e-5);
  // A camera-frame pose is in front of its camera.
  const JointArray cam2 = ReadJointArray(JoinPath(o.out_dir, "walk/cam2.pose3d_cam.npy"));
  EXPECT_GT(cam2(10, 0, 2), 2.0);
  const Json rep = ReadJsonFile(JoinPath(o.out_dir, "triangulation.json"));
  EXPECT_EQ(rep["method"], "default");
  EXPECT_EQ(rep["sequences"][0]["views_used_histogram"].size(), 5u);
  EXPECT_GT(rep["sequences"][0]["reprojection_px"]["median"].get<double>(), 0.5);
  EXPECT_TRUE(rep.contains("calibration"));
  std::filesystem::remove_all(cap);
}

TEST(TriangulateCommand, WithGivenCamerasPaperAndPerFrame) {
  SyntheticSceneOptions so;
  so.frames = 40;
  SyntheticScene scene;
  const std::string cap = WriteCapture("given", so, &scene);
  RigFile rig;
  rig.world = "truth";
  rig.cameras = scene.cameras;
  WriteCamerasFile(JoinPath(cap, "truth.json"), rig);
  TriangulateOptions o;
  o.capture_dir = cap;
  o.cameras_path = JoinPath(cap, "truth.json");
  o.out_dir = JoinPath(cap, "tri");
  o.progress = false;
  TriangulateResult r = RunTriangulateImpl(o);
  EXPECT_FALSE(r.calibrated);
  EXPECT_FALSE(PathExists(JoinPath(o.out_dir, "cameras.json")));
  EXPECT_EQ(r.sequences[0].stats.coverage, 1.0);
  // With the true rig the world is the truth's: MPJPE itself is tiny.
  double err = 0;
  for (size_t i = 0; i < r.sequences[0].pose3d_world.data.size(); ++i)
    err = std::max<double>(err, std::abs(r.sequences[0].pose3d_world.data[i] - scene.pose3d_world.data[i]));
  EXPECT_LT(err, 1e-3);

  o.calib.method = CalibrationMethod::kPaper;
  o.out_dir = JoinPath(cap, "tri_paper");
  r = RunTriangulateImpl(o);
  EXPECT_EQ(r.sequences[0].stats.coverage, 1.0);
  EXPECT_LT(MeanPMpjpeMm(r.sequences[0].pose3d_world, scene.pose3d_world), 1.0);
  EXPECT_EQ(ReadJsonFile(JoinPath(o.out_dir, "triangulation.json"))["method"], "paper");

  o.calib.method = CalibrationMethod::kDefault;
  o.per_frame = true;
  EXPECT_THROW(RunTriangulateImpl(o), Error);  // --per-frame with --cameras
  o.cameras_path.clear();
  o.out_dir = JoinPath(cap, "tri_per_frame");
  r = RunTriangulateImpl(o);
  EXPECT_GE(r.sequences[0].stats.coverage, 0.9);
  EXPECT_LT(MeanPMpjpeMm(r.sequences[0].pose3d_world, scene.pose3d_world), 1.0);
  EXPECT_TRUE(PathExists(JoinPath(o.out_dir, "walk/cam0.pose3d_cam.npy")));
  EXPECT_FALSE(PathExists(JoinPath(o.out_dir, "walk/cam1.pose3d_cam.npy")));
  std::filesystem::remove_all(cap);
}

TEST(TriangulateCommand, CamerasFileMissingACamera) {
  SyntheticSceneOptions so;
  so.frames = 10;
  SyntheticScene scene;
  const std::string cap = WriteCapture("missing", so, &scene);
  RigFile rig;
  rig.cameras = {scene.cameras[0], scene.cameras[1]};
  WriteCamerasFile(JoinPath(cap, "two.json"), rig);
  TriangulateOptions o;
  o.capture_dir = cap;
  o.cameras_path = JoinPath(cap, "two.json");
  o.progress = false;
  try {
    RunTriangulateImpl(o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("has no camera 'cam2'"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(cap);
}

}  // namespace
}  // namespace tripose
