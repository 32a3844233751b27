#include "tripose/pipeline/calibrate.h"

#include <cstdlib>
#include <filesystem>
#include <functional>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include <cstdio>

#include <gtest/gtest.h>

#include "tripose/calib/synthetic_scene.h"
#include "tripose/core/error.h"
#include "tripose/core/error_testing.h"
#include "tripose/core/fs.h"
#include "tripose/geometry/rotation.h"
#include "tripose/pipeline/import.h"
#include "tripose/pipeline/synthetic_capture_testing.h"

namespace tripose {
namespace {

std::string TempDir(const std::string& name) { return testing::FreshTempDir("calib", name); }

// A capture with the calibration layer's synthetic scene, ground truth included.
std::string WriteSyntheticCapture(const std::string& name, const SyntheticSceneOptions& so, SyntheticScene* out) {
  const std::string dir = TempDir(name);
  testing::WriteSyntheticSceneCapture(dir, so, /*ground_truth=*/true, out);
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

// Warnings go into the cameras file; --strict makes them an error exit after
// the file is written (nothing lost).
TEST(CalibrateCommand, WarningsAreWrittenAndStrictFails) {
  SyntheticSceneOptions so;
  so.frames = 120;
  so.noise_px = 1.0;
  SyntheticScene scene;
  const std::string cap = WriteSyntheticCapture("cal_strict", so, &scene);
  CalibrateOptions o;
  o.capture_dir = cap;
  o.out_path = JoinPath(cap, "out/cameras.json");
  o.progress = false;
  const CalibrateResult r = RunCalibrateImpl(o);
  const RigFile rig = ReadCamerasFile(o.out_path);
  ASSERT_TRUE(rig.summary.contains("warnings"));
  EXPECT_EQ(rig.summary["warnings"].size(), r.calib.warnings.size());
  EXPECT_GE(r.calib.warnings.size(), 2u);  // 120 frames; the prior scale
  std::filesystem::remove(o.out_path);
  o.strict = true;
  try {
    RunCalibrateImpl(o);
    ADD_FAILURE() << "--strict did not fail on warnings";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--strict"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(PathExists(o.out_path));  // written before the error
  const std::string bin = std::string(TRIPOSE_BINARY_DIR) + "/tripose";
  if (PathExists(bin)) {
    const std::string base = bin + " calibrate " + cap + " --quiet --threads 1 --out ";
    EXPECT_NE(std::system((base + JoinPath(cap, "out/c2.json") + " --strict 2>/dev/null").c_str()), 0);
    EXPECT_TRUE(PathExists(JoinPath(cap, "out/c2.json")));
    EXPECT_EQ(std::system((base + JoinPath(cap, "out/c3.json") + " 2>/dev/null").c_str()), 0);
  }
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

// The keypoint files are read on the threads: the same arrays as one by
// one, and with two broken files the error names the first in capture order
// whatever the thread count.
TEST(CalibrateCommand, KeypointFilesReadOnThreadsAsInOrder) {
  SyntheticSceneOptions so;
  so.frames = 60;
  so.noise_px = 1.0;
  SyntheticScene scene;
  const std::string cap = WriteSyntheticCapture("load_threads", so, &scene);
  const Capture capture = ReadCapture(cap);
  const std::vector<MultiViewSequence> one = LoadMultiViewSequences(capture, 1);
  ASSERT_EQ(one.size(), 1u);
  ASSERT_EQ(one[0].kp2d_px.size(), 4u);
  for (int threads : {2, 3, 8}) {
    const std::vector<MultiViewSequence> many = LoadMultiViewSequences(capture, threads);
    ASSERT_EQ(many.size(), 1u);
    EXPECT_EQ(many[0].name, one[0].name);
    ASSERT_EQ(many[0].kp2d_px.size(), 4u);
    for (int c = 0; c < 4; ++c) {
      ASSERT_EQ(many[0].kp2d_px[c].data.size(), one[0].kp2d_px[c].data.size());
      EXPECT_EQ(std::memcmp(many[0].kp2d_px[c].data.data(), one[0].kp2d_px[c].data.data(),
                            one[0].kp2d_px[c].data.size() * sizeof(float)),
                0)
          << "camera " << c << ", " << threads << " threads";
    }
  }
  // Cameras 1 and 3 broken (truncated .npy files).
  std::vector<std::string> files;
  for (int c : {1, 3}) {
    files.push_back(capture.sequences[0].keypoint_files.at(capture.cameras[c].name));
    std::filesystem::resize_file(JoinPath(cap, files.back()), 100);
  }
  ASSERT_NE(files[0], files[1]);
  for (int threads : {1, 2, 4}) {
    try {
      LoadMultiViewSequences(capture, threads);
      FAIL() << "expected an error";
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(files[0]), std::string::npos) << threads << " threads: " << what;
      EXPECT_EQ(what.find(files[1]), std::string::npos) << threads << " threads: " << what;
    }
  }
  std::filesystem::remove_all(cap);
}

// --world: the cameras move into the gravity world (here the up given by
// hand: the true one in camera 0's frame) without changing how they see
// each other; a named static trial the capture lacks is refused up front.
TEST(CalibrateCommand, WorldGivenByHandLevelsTheCamerasAndAMissingStaticTrialIsAnError) {
  SyntheticSceneOptions so;
  so.frames = 150;
  so.noise_px = 1.0;
  SyntheticScene scene;
  const std::string cap = WriteSyntheticCapture("world", so, &scene);
  CalibrateOptions o;
  o.capture_dir = cap;
  o.out_path = JoinPath(cap, "out/cameras.json");
  o.progress = false;
  const Eigen::Vector3d up = scene.cameras[0].cam_from_world_R * Eigen::Vector3d::UnitZ();  // in camera 0's frame
  std::ostringstream spec;
  spec.precision(17);
  spec << "up:" << up.x() << "," << up.y() << "," << up.z();
  o.world = spec.str();
  RunCalibrateImpl(o);
  const RigFile rig = ReadCamerasFile(o.out_path);
  EXPECT_EQ(rig.world.rfind("gravity", 0), 0u) << rig.world;
  EXPECT_EQ(rig.summary["world"]["method"], "up");
  EXPECT_EQ(rig.summary["world_spec"], o.world);
  for (size_t c = 0; c < rig.cameras.size(); ++c) {
    const Eigen::Vector3d z =
        scene.cameras[c].cam_from_world_R.transpose() * rig.cameras[c].cam_from_world_R * Eigen::Vector3d::UnitZ();
    EXPECT_LT(std::acos(std::min(1.0, z.z())) * 180 / M_PI, 0.5) << c;  // rotation errors are ~0.1 deg
  }
  EXPECT_LT(MaxPairError(rig.cameras, scene.cameras), 0.2);
  o.world = "static:no_such_trial";
  EXPECT_NE(testing::ErrorOf([&] { RunCalibrateImpl(o); }).find("has no such sequence"), std::string::npos);
  o.world = "sideways";
  EXPECT_NE(testing::ErrorOf([&] { RunCalibrateImpl(o); }).find("--world"), std::string::npos);
}

TEST(CalibrateCommand, CommandLine) {
  SyntheticSceneOptions so;
  so.frames = 80;
  SyntheticScene scene;
  const std::string cap = WriteSyntheticCapture("cli", so, &scene);
  const std::string out = JoinPath(cap, "cams.json");
  const std::string cmd =
      std::string(TRIPOSE_BINARY_DIR) + "/tripose calibrate " + cap + " --out " + out + " --quiet --threads 1";
  if (!PathExists(std::string(TRIPOSE_BINARY_DIR) + "/tripose")) GTEST_SKIP() << "tripose binary not built";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
  EXPECT_LT(MaxPairError(ReadCamerasFile(out).cameras, scene.cameras), 0.05);
  // A bad method is a command-line error (exit 2), a missing capture exit 1.
  EXPECT_NE(std::system((std::string(TRIPOSE_BINARY_DIR) + "/tripose calibrate " + cap + " --out " + out +
                         " --method magic 2>/dev/null")
                            .c_str()),
            0);
  EXPECT_NE(
      std::system(
          (std::string(TRIPOSE_BINARY_DIR) + "/tripose calibrate /nonexistent --out " + out + " 2>/dev/null").c_str()),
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

// The same trial imported with its image size only (no calibration: a 60
// degree field of view is assumed, 942 px against the board's 1674-1682):
// the focal is estimated from the keypoints, the rotations come within the
// board's by the bounds (median <= 2 deg, max <= 3 deg), and the
// 100 frames of a balancing pose cannot pin the focal, which is said.
TEST(CalibrateRealData, Pose2SimBalancingTrialFromImageSizesOnly) {
  const std::string root = std::string(TRIPOSE_SHARED_DIR) + "/data/pose2sim/S00_Demo_Session";
  if (!PathExists(root)) GTEST_SKIP() << "shared data absent: " << root;
  const std::string trial = root + "/S00_P00_SingleParticipant/S00_P00_T01_BalancingTrial/pose-associated";
  const std::string cap = TempDir("pose2sim_size"), board_cap = TempDir("pose2sim_board");
  ImportOptions io;
  io.detector = "openpose";
  for (const char* c : {"cam01_json", "cam02_json", "cam03_json", "cam04_json"}) io.inputs.push_back(trial + "/" + c);
  io.calib = root + "/S00_Calibration/Calib_qualisys.toml";
  io.out = board_cap;
  RunImportImpl(io);
  const RigFile board = ReadCamerasFile(JoinPath(board_cap, "reference_cameras.json"));
  io.calib.clear();
  io.image_width = 1088;
  io.image_height = 1920;
  io.out = cap;
  RunImportImpl(io);
  CalibrateOptions o;
  o.capture_dir = cap;
  o.out_path = JoinPath(cap, "cameras.json");
  o.progress = false;
  const CalibrateResult r = RunCalibrateImpl(o);
  ASSERT_EQ(r.rig.cameras.size(), board.cameras.size());
  std::vector<double> err;
  for (size_t a = 0; a < board.cameras.size(); ++a)
    for (size_t b = a + 1; b < board.cameras.size(); ++b)
      err.push_back(RotationErrorDeg(
          r.rig.cameras[b].cam_from_world_R * r.rig.cameras[a].cam_from_world_R.transpose(),
          board.cameras[b].cam_from_world_R * board.cameras[a].cam_from_world_R.transpose()));
  std::sort(err.begin(), err.end());
  const double median = 0.5 * (err[err.size() / 2 - 1] + err[err.size() / 2]);
  double worst_focal = 0;
  for (size_t c = 0; c < board.cameras.size(); ++c) {
    EXPECT_TRUE(r.rig.cameras[c].focal_estimated);
    worst_focal = std::max(worst_focal,
                           std::abs(r.rig.cameras[c].MeanFocal() / board.cameras[c].MeanFocal() - 1));
  }
  std::printf("[ image size only: rotation vs board median %.2f max %.2f deg; worst focal error %.1f%% ]\n", median,
              err.back(), 100 * worst_focal);
  EXPECT_LE(median, 2.0) << r.calib.BriefReport();
  EXPECT_LE(err.back(), 3.0) << r.calib.BriefReport();
  EXPECT_LT(worst_focal, 0.10);
  bool said = false;
  for (const std::string& w : r.calib.warnings) said = said || w.find("focal lengths estimated") != std::string::npos;
  EXPECT_TRUE(said) << r.calib.Summary()["warnings"].dump();
  // cameras.json says which intrinsics were estimated.
  const RigFile written = ReadCamerasFile(o.out_path);
  EXPECT_TRUE(written.cameras[0].focal_estimated);
  std::filesystem::remove_all(cap);
  std::filesystem::remove_all(board_cap);
}

// ---- Numerical robustness (issue 6): defined behaviour and a clear message.

// Rewrites one camera's keypoint file of sequence "walk" in a capture.
void EditKeypoints(const std::string& cap, const std::string& camera, const std::function<void(JointArray*)>& edit) {
  const std::string path = JoinPath(cap, "walk/" + camera + ".npy");
  JointArray a = ReadJointArray(path, 3);
  edit(&a);
  WriteJointArray(path, a);
}

std::string CalibrateError(const std::string& cap) {
  CalibrateOptions o;
  o.capture_dir = cap;
  o.progress = false;
  try {
    RunCalibrateImpl(o);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(CalibrateRobustness, NanAndInfKeypointsAreMissingObservations) {
  SyntheticSceneOptions so;
  so.frames = 150;
  so.noise_px = 1.0;
  SyntheticScene scene;
  const std::string cap = WriteSyntheticCapture("naninf", so, &scene);
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  for (const Camera& c : scene.cameras)
    EditKeypoints(cap, c.name, [&](JointArray* a) {
      for (int64_t f = 0; f < a->frames; ++f) {
        const int j = static_cast<int>(f % kNumJoints);
        if (f % 3 == 0) (*a)(f, j, 0) = nan;                      // NaN x, confidence kept
        if (f % 4 == 0) (*a)(f, (j + 5) % kNumJoints, 1) = inf;   // +inf y
        if (f % 5 == 0) (*a)(f, (j + 9) % kNumJoints, 0) = -inf;  // -inf x
        if (f % 6 == 0) (*a)(f, (j + 3) % kNumJoints, 2) = inf;   // +inf confidence
        if (f % 7 == 0) (*a)(f, (j + 7) % kNumJoints, 2) = nan;   // NaN confidence
      }
    });
  CalibrateOptions o;
  o.capture_dir = cap;
  o.progress = false;
  const CalibrateResult r = RunCalibrateImpl(o);
  ASSERT_EQ(r.rig.cameras.size(), 4u);
  for (const Camera& c : r.rig.cameras) {
    EXPECT_TRUE(c.cam_from_world_R.allFinite() && c.cam_from_world_t.allFinite()) << c.name;
    EXPECT_TRUE(c.K.allFinite()) << c.name;
  }
  EXPECT_LT(MaxPairError(r.rig.cameras, scene.cameras), 0.3);  // the clean capture gives ~0.1 deg at 1 px
  // Every poisoned slot was dropped, none used: 150 frames x 17 joints x 4 cameras minus the edits.
  EXPECT_LT(r.calib.input.present, 150 * 17 * 4);
  EXPECT_GT(r.calib.input.present, 150 * 17 * 4 * 9 / 10);
  std::filesystem::remove_all(cap);
}

// Issue 11: half of one camera's frames at (5000, 5000) px in a 1000 px
// image used to give a 72 degree rotation error with a normal-looking
// residual. Such keypoints are missing, and counted in the summary.
TEST(CalibrateRobustness, KeypointsFarOutsideTheImageAreMissingAndCounted) {
  SyntheticSceneOptions so;
  so.frames = 150;
  so.noise_px = 1.0;
  SyntheticScene scene;
  const std::string cap = WriteSyntheticCapture("outside", so, &scene);
  ASSERT_EQ(scene.cameras[2].width, 1000);
  int64_t edited = 0;
  EditKeypoints(cap, scene.cameras[2].name, [&](JointArray* a) {
    for (int64_t f = 0; f < a->frames; f += 2)
      for (int j = 0; j < kNumJoints; ++j) {
        (*a)(f, j, 0) = 5000.f;
        (*a)(f, j, 1) = 5000.f;
        (*a)(f, j, 2) = 0.95f;
        ++edited;
      }
  });
  CalibrateOptions o;
  o.capture_dir = cap;
  o.out_path = JoinPath(cap, "cameras.json");
  o.progress = false;
  const CalibrateResult r = RunCalibrateImpl(o);
  EXPECT_EQ(r.calib.input.outside_image, edited);
  EXPECT_LT(MaxPairError(r.rig.cameras, scene.cameras), 0.3);
  EXPECT_NE(r.calib.BriefReport().find(std::to_string(edited) + " keypoints more than 25% of the image size outside"),
            std::string::npos)
      << r.calib.BriefReport();
  EXPECT_EQ(ReadJsonFile(o.out_path)["summary"]["input"]["outside_image"], edited);
  // Just outside the edge (within the margin) is still a keypoint.
  EXPECT_FALSE(FarOutsideImage(1200, -200, 1000, 1000));
  EXPECT_TRUE(FarOutsideImage(1251, 500, 1000, 1000));
  EXPECT_TRUE(FarOutsideImage(500, -251, 1000, 1000));
  std::filesystem::remove_all(cap);
}

TEST(CalibrateRobustness, AllZeroConfidencesNameTheCamera) {
  SyntheticSceneOptions so;
  so.frames = 40;
  SyntheticScene scene;
  const std::string cap = WriteSyntheticCapture("zeroconf", so, &scene);
  for (const Camera& c : scene.cameras)
    EditKeypoints(cap, c.name, [](JointArray* a) {
      for (int64_t f = 0; f < a->frames; ++f)
        for (int j = 0; j < kNumJoints; ++j) (*a)(f, j, 2) = 0.f;  // positions kept, confidence 0
    });
  const std::string msg = CalibrateError(cap);
  EXPECT_NE(msg.find("camera 'cam0' never sees the person: 0 keypoints"), std::string::npos) << msg;
  std::filesystem::remove_all(cap);
}

TEST(CalibrateRobustness, CameraWithoutDetectionsForTheWholeSequence) {
  SyntheticSceneOptions so;
  so.frames = 40;
  SyntheticScene scene;
  const std::string cap = WriteSyntheticCapture("nodet", so, &scene);
  // (a) its keypoint file is all missing; (b) capture.json lists no file for it.
  EditKeypoints(cap, "cam2", [](JointArray* a) {
    for (int64_t f = 0; f < a->frames; ++f)
      for (int j = 0; j < kNumJoints; ++j) a->at(f, j)[0] = a->at(f, j)[1] = std::numeric_limits<float>::quiet_NaN();
  });
  std::string msg = CalibrateError(cap);
  EXPECT_NE(msg.find("camera 'cam2' never sees the person: 0 keypoints"), std::string::npos) << msg;
  Json j = ReadJsonFile(JoinPath(cap, "capture.json"));
  j["sequences"][0]["keypoints"].erase("cam3");
  WriteJsonFile(JoinPath(cap, "capture.json"), j);
  msg = CalibrateError(cap);
  EXPECT_NE(msg.find("never sees the person: 0 keypoints"), std::string::npos) << msg;
  std::filesystem::remove_all(cap);
}

TEST(CalibrateRobustness, DuplicatedCameraName) {
  SyntheticSceneOptions so;
  so.frames = 10;
  SyntheticScene scene;
  const std::string cap = WriteSyntheticCapture("dupname", so, &scene);
  Json j = ReadJsonFile(JoinPath(cap, "capture.json"));
  j["cameras"][3]["name"] = "cam1";
  j["sequences"][0]["keypoints"].erase("cam3");
  WriteJsonFile(JoinPath(cap, "capture.json"), j);
  const std::string msg = CalibrateError(cap);
  EXPECT_NE(msg.find("duplicated camera name 'cam1'"), std::string::npos) << msg;
  std::filesystem::remove_all(cap);
}

TEST(CalibrateRobustness, IdenticalCameraDataUnderTwoNames) {
  SyntheticSceneOptions so;
  so.frames = 150;
  so.noise_px = 1.0;
  SyntheticScene scene;
  const std::string cap = WriteSyntheticCapture("dupdata", so, &scene);
  // cam3 becomes a copy of cam1: same intrinsics, same keypoints (a camera listed twice).
  Json j = ReadJsonFile(JoinPath(cap, "capture.json"));
  Json copy = j["cameras"][1];
  copy["name"] = "cam3";
  j["cameras"][3] = copy;
  WriteJsonFile(JoinPath(cap, "capture.json"), j);
  const JointArray cam1 = ReadJointArray(JoinPath(cap, "walk/cam1.npy"), 3);
  EditKeypoints(cap, "cam3", [&](JointArray* a) { *a = cam1; });
  const std::string msg = CalibrateError(cap);
  EXPECT_NE(msg.find("cameras 'cam1' and 'cam3' have the same keypoints"), std::string::npos) << msg;
  std::filesystem::remove_all(cap);
}

TEST(CalibrateRobustness, OneFrameSequence) {
  SyntheticSceneOptions so;
  so.frames = 1;
  SyntheticScene scene;
  const std::string cap = WriteSyntheticCapture("oneframe", so, &scene);
  const std::string msg = CalibrateError(cap);
  EXPECT_NE(msg.find("camera 'cam0' has too few keypoints to calibrate: 17 keypoints"), std::string::npos) << msg;
  EXPECT_NE(msg.find("in 1 frames (need 50)"), std::string::npos) << msg;
  std::filesystem::remove_all(cap);
}

}  // namespace
}  // namespace tripose
