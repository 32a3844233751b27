#include "tripose/pipeline/calibrate.h"

#include <cstdlib>
#include <filesystem>

#include <cstdio>

#include <gtest/gtest.h>

#include "tripose/calib/synthetic_scene.h"
#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/geometry/rotation.h"
#include "tripose/pipeline/import.h"

namespace tripose {
namespace {

std::string TempDir(const std::string& name) {
  const std::string d = (std::filesystem::temp_directory_path() / ("tripose_calib_" + name + "_" +
                                                                     std::to_string(::getpid())))
                            .string();
  std::filesystem::remove_all(d);
  MakeDirs(d);
  return d;
}

// A capture with the calibration layer's synthetic scene, ground truth included.
std::string WriteSyntheticCapture(const std::string& name, const SyntheticSceneOptions& so, SyntheticScene* out) {
  const std::string dir = TempDir(name);
  *out = MakeSyntheticScene(so);
  Capture cap;
  cap.fps = so.fps;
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
  GroundTruth gt;
  for (const Camera& c : out->cameras) gt.cameras[c.name] = c;
  gt.poses3d_world["walk"] = out->pose3d_world;
  WriteCapture(dir, cap, {out->sequence.kp2d_px}, &gt);
  return dir;
}

double MaxPairError(const std::vector<Camera>& est, const std::vector<Camera>& truth) {
  double m = 0;
  for (size_t a = 0; a < est.size(); ++a)
    for (size_t b = a + 1; b < est.size(); ++b)
      m = std::max(m, RotationErrorDeg(est[b].cam_from_world_R * est[a].cam_from_world_R.transpose(),
                                       truth[b].cam_from_world_R * truth[a].cam_from_world_R.transpose()));
  return m;
}

TEST(CalibrateCommand, WritesACamerasFileWithSummary) {
  SyntheticSceneOptions so;
  so.frames = 150;
  so.noise_px = 1.0;
  SyntheticScene scene;
  const std::string cap = WriteSyntheticCapture("cal", so, &scene);
  CalibrateOptions o;
  o.capture_dir = cap;
  o.out_path = JoinPath(cap, "out/cameras.json");
  o.progress = false;
  const CalibrateResult r = RunCalibrateImpl(o);
  ASSERT_TRUE(PathExists(o.out_path));
  const RigFile rig = ReadCamerasFile(o.out_path);
  ASSERT_EQ(rig.cameras.size(), 4u);
  EXPECT_EQ(rig.world, "camera 0");
  EXPECT_LT((rig.cameras[0].cam_from_world_R - Eigen::Matrix3d::Identity()).norm(), 1e-9);
  EXPECT_LT(MaxPairError(rig.cameras, scene.cameras), 0.2);  // measured 0.096 deg at 1 px
  // Metric: the camera 0 - camera 1 baseline within 3% of the truth.
  const double d_est = (rig.cameras[1].CenterInWorld() - rig.cameras[0].CenterInWorld()).norm();
  const double d_true = (scene.cameras[1].CenterInWorld() - scene.cameras[0].CenterInWorld()).norm();
  EXPECT_NEAR(d_est / d_true, 1.0, 0.03);
  ASSERT_TRUE(rig.summary.contains("reprojection_px"));
  EXPECT_LT(rig.summary["reprojection_px"]["median"].get<double>(), 2.0);
  EXPECT_EQ(rig.summary["pairs"].size(), 6u);
  EXPECT_GT(rig.summary["pairs"][0]["inliers"].get<int64_t>(), 1000);
  EXPECT_TRUE(rig.summary.contains("bundle_adjustment"));
  EXPECT_FALSE(rig.scale_source.empty());

  o.calib.method = CalibrationMethod::kPaper;
  o.out_path = JoinPath(cap, "out/cameras_paper.json");
  RunCalibrateImpl(o);
  const RigFile paper = ReadCamerasFile(o.out_path);
  // The paper's per-frame method at 1 px: each frame is degrees off (see
  // calib/paper_method_test), the mean over 150 frames about 3 degrees on
  // the worst pair; a wrong (R, t) choice would be tens of degrees off.
  const double paper_err = MaxPairError(paper.cameras, scene.cameras);
  std::printf("[ max pair rotation error: default %.4f deg, paper %.3f deg ]\n",
              MaxPairError(rig.cameras, scene.cameras), paper_err);
  EXPECT_LT(paper_err, 6.0);
  EXPECT_EQ(paper.summary["method"], "paper");
  std::filesystem::remove_all(cap);
}

TEST(CalibrateCommand, BadInputGivesAClearError) {
  CalibrateOptions o;
  o.capture_dir = "/nonexistent/capture";
  try {
    RunCalibrateImpl(o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/capture/capture.json"), std::string::npos) << e.what();
  }
}

TEST(CalibrateCommand, CommandLine) {
  SyntheticSceneOptions so;
  so.frames = 80;
  SyntheticScene scene;
  const std::string cap = WriteSyntheticCapture("cli", so, &scene);
  const std::string out = JoinPath(cap, "cams.json");
  const std::string cmd = std::string(TRIPOSE_BINARY_DIR) + "/tripose calibrate " + cap + " --out " + out +
                          " --quiet --threads 1";
  if (!PathExists(std::string(TRIPOSE_BINARY_DIR) + "/tripose")) GTEST_SKIP() << "tripose binary not built";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
  EXPECT_LT(MaxPairError(ReadCamerasFile(out).cameras, scene.cameras), 0.05);
  // A bad method is a command-line error (exit 2), a missing capture exit 1.
  EXPECT_NE(std::system((std::string(TRIPOSE_BINARY_DIR) + "/tripose calibrate " + cap + " --out " + out +
                         " --method magic 2>/dev/null")
                            .c_str()),
            0);
  EXPECT_NE(std::system((std::string(TRIPOSE_BINARY_DIR) + "/tripose calibrate /nonexistent --out " + out +
                         " 2>/dev/null")
                            .c_str()),
            0);
  std::filesystem::remove_all(cap);
}

// Real data: the Pose2Sim balancing trial against its board calibration.
TEST(CalibrateRealData, Pose2SimBalancingTrialAgainstTheBoard) {
  const std::string root = std::string(TRIPOSE_SHARED_DIR) + "/data/pose2sim/S00_Demo_Session";
  if (!PathExists(root)) GTEST_SKIP() << "shared data absent: " << root;
  const std::string trial = root + "/S00_P00_SingleParticipant/S00_P00_T01_BalancingTrial/pose-associated";
  const std::string cap = TempDir("pose2sim");
  ImportOptions io;
  io.detector = "openpose";
  io.calib = root + "/S00_Calibration/Calib_qualisys.toml";
  io.out = cap;
  for (const char* c : {"cam01_json", "cam02_json", "cam03_json", "cam04_json"}) io.inputs.push_back(trial + "/" + c);
  RunImportImpl(io);
  const RigFile board = ReadCamerasFile(JoinPath(cap, "reference_cameras.json"));
  CalibrateOptions o;
  o.capture_dir = cap;
  o.progress = false;
  const CalibrateResult r = RunCalibrateImpl(o);
  std::vector<Camera> ref;
  for (const Camera& c : r.rig.cameras)
    for (const Camera& b : board.cameras)
      if (b.name == c.name) ref.push_back(b);
  ASSERT_EQ(ref.size(), r.rig.cameras.size());
  std::vector<double> err;
  for (size_t a = 0; a < ref.size(); ++a)
    for (size_t b = a + 1; b < ref.size(); ++b)
      err.push_back(RotationErrorDeg(r.rig.cameras[b].cam_from_world_R * r.rig.cameras[a].cam_from_world_R.transpose(),
                                     ref[b].cam_from_world_R * ref[a].cam_from_world_R.transpose()));
  std::sort(err.begin(), err.end());
  const double median = 0.5 * (err[err.size() / 2 - 1] + err[err.size() / 2]);
  EXPECT_LE(median, 1.5) << r.calib.BriefReport();
  EXPECT_LE(err.back(), 3.0) << r.calib.BriefReport();
  std::filesystem::remove_all(cap);
}

}  // namespace
}  // namespace tripose
