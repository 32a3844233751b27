#include "tripose/pipeline/import.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/io/calibration_toml.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"

namespace tripose {
namespace {

namespace fs = std::filesystem;

const std::string kFixtures = std::string(TRIPOSE_SOURCE_DIR) + "/tests/fixtures/import";
const std::string kSession = std::string(TRIPOSE_SHARED_DIR) + "/data/pose2sim/S00_Demo_Session";
const std::string kTrial = kSession + "/S00_P00_SingleParticipant/S00_P00_T01_BalancingTrial";
const std::string kCalib = kSession + "/S00_Calibration/Calib_qualisys.toml";

std::string TempDir(const std::string& name) {
  const std::string d =
      (fs::temp_directory_path() / ("tripose_import_" + std::to_string(::getpid()) + "_" + name)).string();
  fs::remove_all(d);
  return d;
}

// Linear (DLT) triangulation from undistorted normalised points: a small
// private reference, independent of the geometry layer.
Eigen::Vector3d Triangulate(const std::vector<const Camera*>& cams, const std::vector<Eigen::Vector2d>& xn) {
  Eigen::MatrixXd A(2 * cams.size(), 4);
  for (size_t i = 0; i < cams.size(); ++i) {
    Eigen::Matrix<double, 3, 4> P;
    P << cams[i]->cam_from_world_R, cams[i]->cam_from_world_t;
    A.row(2 * i) = xn[i].x() * P.row(2) - P.row(0);
    A.row(2 * i + 1) = xn[i].y() * P.row(2) - P.row(1);
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d X = svd.matrixV().col(3);
  return X.head<3>() / X(3);
}

TEST(Import, Pose2SimBalancingTrialToCapture) {
  if (!fs::is_directory(kTrial + "/pose-associated") || !fs::exists(kCalib))
    GTEST_SKIP() << "shared data absent: " << kTrial;
  ImportOptions o;
  o.detector = "openpose";
  for (int c = 1; c <= 4; ++c) o.inputs.push_back(kTrial + "/pose-associated/cam0" + std::to_string(c) + "_json");
  o.calib = kCalib;
  o.out = TempDir("demo");
  const ImportSummary s = RunImportImpl(o);
  std::printf("%s", s.BriefReport().c_str());
  EXPECT_EQ(s.frames, 100);
  EXPECT_EQ(s.sequence, "S00_P00_T01_BalancingTrial");
  EXPECT_EQ(s.fps, 60.0);  // the session's Config.toml: [project] frame_rate = 60
  EXPECT_NE(s.fps_source.find("Config.toml"), std::string::npos);
  EXPECT_TRUE(s.warnings.empty()) << s.warnings.front();

  const Capture cap = ReadCapture(o.out);
  EXPECT_FALSE(cap.has_ground_truth);
  EXPECT_EQ(cap.fps, 60.0);
  ASSERT_EQ(cap.cameras.size(), 4u);
  ASSERT_EQ(cap.sequences.size(), 1u);
  EXPECT_EQ(cap.sequences[0].frames, 100);
  const TomlCalibration toml = ReadCalibrationToml(kCalib);
  for (size_t c = 0; c < 4; ++c) {
    EXPECT_EQ(cap.cameras[c].name, toml.cameras[c].name);
    EXPECT_EQ(cap.cameras[c].K, toml.cameras[c].K);  // exactly the TOML's intrinsics
    EXPECT_EQ(cap.cameras[c].width, 1088);
    EXPECT_EQ(cap.cameras[c].height, 1920);
    for (int k = 0; k < 5; ++k) EXPECT_EQ(cap.cameras[c].dist[k], toml.cameras[c].dist[k]);
  }
  EXPECT_EQ(cap.cameras[0].K(0, 0), 1681.244873046875);
  EXPECT_EQ(cap.cameras[2].K(0, 2), 513.20837403125);

  // Keypoints: most joints confident, nearly all inside the image.
  std::vector<JointArray> kp;
  for (size_t c = 0; c < 4; ++c) {
    kp.push_back(cap.LoadKeypoints(0, static_cast<int>(c)));
    ASSERT_EQ(kp[c].frames, 100);
    int64_t present = 0, confident = 0, inside = 0;
    for (int64_t f = 0; f < 100; ++f)
      for (int j = 0; j < kNumJoints; ++j) {
        const float* p = kp[c].at(f, j);
        if (p[2] <= 0) continue;
        ++present;
        confident += p[2] > 0.3f;
        inside += p[0] >= 0 && p[0] < 1088 && p[1] >= 0 && p[1] < 1920;
      }
    EXPECT_GT(present, 0.9 * 100 * kNumJoints) << c;
    EXPECT_GT(confident, 0.8 * 100 * kNumJoints) << c;
    EXPECT_GT(inside, 0.99 * present) << c;
    EXPECT_GT(s.cameras[c].inside_image, 0.99);
  }

  // The reference cameras are the TOML's extrinsics ...
  const RigFile rig = ReadCamerasFile(o.out + "/reference_cameras.json");
  ASSERT_EQ(rig.cameras.size(), 4u);
  for (size_t c = 0; c < 4; ++c) {
    EXPECT_LT((rig.cameras[c].cam_from_world_R - toml.cameras[c].cam_from_world_R).norm(), 1e-12);
    EXPECT_EQ(rig.cameras[c].cam_from_world_t, toml.cameras[c].cam_from_world_t);
    EXPECT_EQ(rig.cameras[c].K, toml.cameras[c].K);
  }
  // ... and they fit the imported 2D: triangulate every joint seen
  // confidently by all four cameras and reproject it. The same with the
  // rotations transposed (camera-to-world misread as world-to-camera) shows
  // what a wrong convention would look like.
  auto reprojection = [&](const std::vector<Camera>& rig_cams, std::vector<std::vector<double>>* per_cam) {
    std::vector<double> err;
    for (int64_t f = 0; f < 100; ++f)
      for (int j = 0; j < kNumJoints; ++j) {
        std::vector<const Camera*> cams;
        std::vector<Eigen::Vector2d> xn, px;
        std::vector<int> ids;
        for (size_t c = 0; c < 4; ++c) {
          const float* p = kp[c].at(f, j);
          if (p[2] < 0.5f) continue;
          ids.push_back(static_cast<int>(c));
          cams.push_back(&rig_cams[c]);
          px.emplace_back(p[0], p[1]);
          xn.push_back(rig_cams[c].PixelToNormalized(px.back()));
        }
        if (cams.size() < 4) continue;
        const Eigen::Vector3d X = Triangulate(cams, xn);
        for (size_t i = 0; i < cams.size(); ++i) {
          const double e = (cams[i]->Project(X) - px[i]).norm();
          err.push_back(e);
          if (per_cam) (*per_cam)[ids[i]].push_back(e);
        }
      }
    std::sort(err.begin(), err.end());
    return err;
  };
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? -1.0 : v[v.size() / 2];
  };
  std::vector<std::vector<double>> per_cam(4);
  const std::vector<double> err = reprojection(rig.cameras, &per_cam);
  ASSERT_GT(err.size(), 2000u);
  const double med = err[err.size() / 2], p90 = err[err.size() * 9 / 10];
  std::vector<Camera> wrong = rig.cameras;
  for (Camera& c : wrong) c.cam_from_world_R.transposeInPlace();
  const std::vector<double> err_wrong = reprojection(wrong, nullptr);
  const double med_wrong = err_wrong[err_wrong.size() / 2];
  std::printf(
      "reprojection with the TOML cameras: %zu residuals, median %.2f px, p90 %.2f px (per camera %.1f %.1f "
      "%.1f %.1f); with R transposed: median %.1f px\n",
      err.size(), med, p90, median(per_cam[0]), median(per_cam[1]), median(per_cam[2]), median(per_cam[3]), med_wrong);
  // Pose2Sim's own triangulation (pose-3d/*_0-100.trc) reprojects onto these
  // 2D keypoints with per-camera medians of about 12, 7, 20 and 8 px: the demo
  // calibration is not tighter than that, and an unweighted 4-view DLT spreads
  // the residuals over the views.
  EXPECT_LT(med, 25.0);
  EXPECT_LT(p90, 40.0);
  EXPECT_GT(med_wrong, 4 * med);
  for (const Camera& c : rig.cameras) EXPECT_NEAR(c.cam_from_world_R.determinant(), 1.0, 1e-12);

  const Json record = ReadJsonFile(o.out + "/import.json");
  EXPECT_EQ(record["format"], "tripose-import");
  EXPECT_EQ(record["cameras"].size(), 4u);
  fs::remove_all(o.out);
}

TEST(Import, NoCalibrationFovIntrinsicsAndFolderNames) {
  ImportOptions o;
  o.detector = "openpose";
  o.inputs = {kFixtures + "/openpose_body25", kFixtures + "/openpose_body25b"};
  o.out = TempDir("fov");
  o.image_width = 1000;
  o.image_height = 800;
  o.fov_deg = 60;
  o.fps = 25;
  o.progress = true;
  ::testing::internal::CaptureStderr();
  const ImportSummary s = RunImportImpl(o);
  const std::string progress = ::testing::internal::GetCapturedStderr();
  // One progress bar per camera while its files are read.
  EXPECT_NE(progress.find("import openpose_body25 "), std::string::npos) << progress;
  EXPECT_NE(progress.find("import openpose_body25b"), std::string::npos) << progress;
  const Capture cap = ReadCapture(o.out);
  ASSERT_EQ(cap.cameras.size(), 2u);
  EXPECT_EQ(cap.cameras[0].name, "openpose_body25");
  EXPECT_EQ(cap.cameras[1].name, "openpose_body25b");
  const double f = 500.0 / std::tan(M_PI / 6);  // half width / tan(half FoV)
  EXPECT_NEAR(cap.cameras[0].K(0, 0), f, 1e-9);
  EXPECT_NEAR(cap.cameras[0].K(1, 1), f, 1e-9);
  EXPECT_EQ(cap.cameras[0].K(0, 2), 500.0);
  EXPECT_EQ(cap.cameras[0].K(1, 2), 400.0);
  EXPECT_EQ(cap.cameras[1].width, 1000);
  EXPECT_TRUE(cap.cameras[0].focal_is_guess);  // from a field of view: refined by calibrate
  EXPECT_EQ(cap.fps, 25.0);
  EXPECT_EQ(cap.sequences[0].name, "import");  // the folder holding the inputs
  // Frames keep their numbers: files 0..3 and 8..10 give 11 rows from frame 0.
  EXPECT_EQ(s.first_frame, 0);
  EXPECT_EQ(cap.sequences[0].frames, 11);
  const JointArray a = cap.LoadKeypoints(0, 0), b = cap.LoadKeypoints(0, 1);
  EXPECT_GT(a(0, kRKnee, 2), 0.f);
  EXPECT_EQ(a(2, kRKnee, 2), 0.f);  // the empty frame
  EXPECT_EQ(a(5, kRKnee, 2), 0.f);  // padding
  EXPECT_EQ(b(7, kRKnee, 2), 0.f);  // before its first file
  EXPECT_GT(b(8, kRKnee, 2), 0.f);  // cam01.8.json
  EXPECT_GT(b(9, kRKnee, 2), 0.f);
  EXPECT_EQ(b(10, kRKnee, 2), 0.f);  // Pose2Sim's {} person
  EXPECT_EQ(s.cameras[0].format, "body25");
  EXPECT_EQ(s.cameras[1].format, "body25b");
  bool padded_warning = false;
  for (const std::string& w : s.warnings) padded_warning |= w.find("padded") != std::string::npos;
  EXPECT_TRUE(padded_warning);
  EXPECT_FALSE(fs::exists(o.out + "/reference_cameras.json"));

  // A second import into the same capture is refused, naming what is there.
  o.fov_deg = 0;
  o.focal_px = 1234.5;
  try {
    RunImportImpl(o);
    ADD_FAILURE() << "a second import replaced the capture without a word";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("already holds a capture (sequences: import)"), std::string::npos)
        << e.what();
  }
  // --focal instead (--replace); the default 60 degree guess warns.
  o.replace = true;
  RunImportImpl(o);
  EXPECT_EQ(ReadCapture(o.out).cameras[0].K(0, 0), 1234.5);
  EXPECT_FALSE(ReadCapture(o.out).cameras[0].focal_is_guess);  // a given focal
  o.focal_px = 0;
  const ImportSummary guessed = RunImportImpl(o);
  EXPECT_NEAR(ReadCapture(o.out).cameras[0].K(0, 0), f, 1e-9);
  bool fov_warning = false;
  for (const std::string& w : guessed.warnings) fov_warning |= w.find("60 degrees") != std::string::npos;
  EXPECT_TRUE(fov_warning);
  fs::remove_all(o.out);
}

TEST(Import, AlphaPoseAndCocoAlignByFrameNumber) {
  ImportOptions o;
  o.detector = "alphapose";
  o.inputs = {kFixtures + "/alphapose_coco17.json", kFixtures + "/alphapose_halpe26.json"};
  o.out = TempDir("alphapose");
  o.image_width = 1000;
  o.image_height = 1000;
  o.focal_px = 1000;
  o.sequence = "walk";
  o.camera_names = {"left", "right"};
  const ImportSummary s = RunImportImpl(o);
  EXPECT_EQ(s.frames, 12);  // frames 0..11
  const Capture cap = ReadCapture(o.out);
  EXPECT_EQ(cap.cameras[0].name, "left");
  EXPECT_EQ(cap.sequences[0].name, "walk");
  const JointArray a = cap.LoadKeypoints(0, 0), b = cap.LoadKeypoints(0, 1);
  EXPECT_GT(a(3, kHip, 2), 0.f);
  EXPECT_EQ(a(2, kHip, 2), 0.f);
  EXPECT_EQ(b(9, kHip, 2), 0.f);
  EXPECT_GT(b(10, kHip, 2), 0.f);
  EXPECT_EQ(s.cameras[1].format, "halpe26");

  o.detector = "coco";
  o.inputs = {kFixtures + "/coco_results.json"};
  o.camera_names.clear();
  o.replace = true;
  const ImportSummary c = RunImportImpl(o);
  EXPECT_EQ(c.first_frame, 5);
  EXPECT_EQ(c.frames, 4);  // 5..8
  EXPECT_EQ(ReadCapture(o.out).cameras[0].name, "coco_results");

  // DeepLabCut: a multi-animal CSV keeps both individuals (capture v2).
  o.detector = "deeplabcut";
  o.inputs = {kFixtures + "/deeplabcut_multi.csv"};
  const ImportSummary d = RunImportImpl(o);
  EXPECT_EQ(d.first_frame, 10);
  EXPECT_EQ(d.frames, 6);
  EXPECT_EQ(d.cameras[0].format, "coco17");
  EXPECT_EQ(d.cameras[0].tracking.tracks, 2) << d.cameras[0].tracking.BriefReport();
  EXPECT_EQ(d.cameras[0].tracking.source_ids_used, 9);  // 11 detections, the first of each track starts it
  fs::remove_all(o.out);
}

// A session of several trials: --append adds the static trial beside the
// balancing one; the cameras and the fps must be the capture's.
TEST(Import, AppendASecondTrialAsASequence) {
  const std::string root = std::string(TRIPOSE_SHARED_DIR) + "/data/pose2sim/S00_Demo_Session";
  if (!PathExists(root)) GTEST_SKIP() << "shared data absent: " << root;
  const std::string part = root + "/S00_P00_SingleParticipant";
  ImportOptions o;
  o.detector = "openpose";
  o.calib = root + "/S00_Calibration/Calib_qualisys.toml";
  o.out = TempDir("append");
  for (const char* c : {"cam01_json", "cam02_json", "cam03_json", "cam04_json"})
    o.inputs.push_back(part + "/S00_P00_T01_BalancingTrial/pose-associated/" + c);
  RunImportImpl(o);
  ImportOptions b = o;
  b.inputs.clear();
  for (const char* c : {"cam01_json", "cam02_json", "cam03_json", "cam04_json"})
    b.inputs.push_back(part + "/S00_P00_T00_StaticTrial/pose-associated/" + c);
  b.append = true;
  const ImportSummary s = RunImportImpl(b);
  EXPECT_EQ(s.appended_to, 1);
  const Capture cap = ReadCapture(o.out);
  ASSERT_EQ(cap.sequences.size(), 2u);
  EXPECT_EQ(cap.sequences[0].name, "S00_P00_T01_BalancingTrial");
  EXPECT_EQ(cap.sequences[1].name, "S00_P00_T00_StaticTrial");
  EXPECT_EQ(cap.sequences[0].frames, 100);  // the first trial is kept as it was
  EXPECT_GT(cap.LoadKeypoints(1, 0).frames, 0);
  EXPECT_TRUE(PathExists(JoinPath(o.out, "reference_cameras.json")));
  const Json rec = ReadJsonFile(JoinPath(o.out, "import.json"));
  ASSERT_TRUE(rec.contains("earlier"));
  EXPECT_EQ(rec["earlier"].size(), 1u);
  // The same trial again, other cameras, another frame rate: refused.
  try {
    RunImportImpl(b);
    ADD_FAILURE() << "the same sequence was appended twice";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("already has a sequence 'S00_P00_T00_StaticTrial'"), std::string::npos)
        << e.what();
  }
  ImportOptions c = b;
  c.sequence = "other";
  c.fps = 25;
  EXPECT_THROW(RunImportImpl(c), Error);
  c.fps = 0;
  c.camera_names = {"a", "b", "c", "d"};
  EXPECT_THROW(RunImportImpl(c), Error);
  c.camera_names.clear();
  c.calib.clear();
  c.image_width = 1088;
  c.image_height = 1920;  // a guessed focal: other intrinsics
  EXPECT_THROW(RunImportImpl(c), Error);
  EXPECT_EQ(ReadCapture(o.out).sequences.size(), 2u);  // nothing changed by the refusals
  ImportOptions both = b;
  both.replace = true;
  EXPECT_THROW(RunImportImpl(both), Error);  // --append and --replace
  fs::remove_all(o.out);
}

TEST(Import, BadOptionsAndInputsGiveOneLineErrors) {
  const std::string out = TempDir("bad");
  auto expect = [&](ImportOptions o, const std::string& needle) {
    o.out = out;
    try {
      RunImportImpl(o);
      ADD_FAILURE() << "no error, expected '" << needle << "'";
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(needle), std::string::npos) << m;
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    }
  };
  ImportOptions base;
  base.detector = "openpose";
  base.inputs = {kFixtures + "/openpose_body25"};
  base.image_width = 640;
  base.image_height = 480;
  ImportOptions o = base;
  o.detector = "mediapipe";
  expect(o, "openpose, alphapose, coco, mmpose or deeplabcut");
  o = base;
  o.image_width = o.image_height = 0;
  expect(o, "--image-size");
  o = base;
  o.focal_px = 800;
  o.fov_deg = 50;
  expect(o, "not both");
  o = base;
  o.calib = kFixtures + "/calib_two_cameras.toml";  // 2 cameras, 1 input
  o.image_width = o.image_height = 0;
  expect(o, "2 cameras but 1 inputs");
  o.focal_px = 500;
  expect(o, "cannot be combined with --calib");
  o = base;
  o.format = "halpe26";
  expect(o, "--format");
  o = base;
  o.inputs = {kFixtures + "/openpose_body25", kFixtures + "/absent_json"};
  expect(o, "absent_json");
  o = base;
  o.camera_names = {"a/b"};
  expect(o, "import --camera-names: camera name 'a/b' is not a safe name (contains '/')");
  o.camera_names = {".."};
  expect(o, "is not a safe name");
  o = base;
  o.sequence = "../x";
  expect(o, "import --sequence: sequence name '../x' is not a safe name");
  o = base;
  o.detector = "coco";
  o.inputs = {kFixtures + "/alphapose_halpe26.json"};
  expect(o, "alphapose_halpe26.json");
  EXPECT_FALSE(fs::exists(out + "/capture.json"));
}

TEST(Import, CommandLineContract) {
  const std::string out = TempDir("cli");
  const std::string in = kFixtures + "/openpose_body25";
  std::vector<std::string> args = {"import", "openpose", "--out", out, "--image-size", "640x480", "--fov", "70", in};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  EXPECT_EQ(RunImport(static_cast<int>(argv.size()), argv.data()), 0);
  EXPECT_TRUE(fs::exists(out + "/capture.json"));
  EXPECT_TRUE(fs::exists(out + "/import_config.toml"));
  EXPECT_NEAR(ReadCapture(out).cameras[0].K(0, 0), 320.0 / std::tan(35.0 * M_PI / 180.0), 1e-9);
  // A bad size string is an error exit (1), an unknown detector a usage error.
  args[5] = "640by480";
  argv.clear();
  for (std::string& a : args) argv.push_back(a.data());
  EXPECT_EQ(RunImport(static_cast<int>(argv.size()), argv.data()), 1);
  args[1] = "mediapipe";
  argv.clear();
  for (std::string& a : args) argv.push_back(a.data());
  const int rc = RunImport(static_cast<int>(argv.size()), argv.data());
  EXPECT_NE(rc, 0);
  EXPECT_NE(rc, 1);
  fs::remove_all(out);
}

TEST(Import, FindsPose2SimFrameRate) {
  const std::string d = TempDir("config");
  fs::create_directories(d + "/session/trial/pose/cam1_json");
  WriteFileAtomic(d + "/session/Config.toml", "[project]\nframe_rate = 50\n");
  WriteFileAtomic(d + "/session/trial/Config.toml", "[project]\n# frame_rate = 120\nmulti_person = false\n");
  std::string source;
  EXPECT_EQ(FindPose2SimFrameRate(d + "/session/trial/pose/cam1_json", 5, &source), 50.0);
  EXPECT_EQ(source, fs::absolute(d + "/session/Config.toml").lexically_normal().string());
  WriteFileAtomic(d + "/session/trial/Config.toml", "[project]\nframe_rate = 120\n");
  EXPECT_EQ(FindPose2SimFrameRate(d + "/session/trial/pose/cam1_json", 5, &source), 120.0);
  WriteFileAtomic(d + "/session/trial/Config.toml", "[project\nbroken");
  EXPECT_EQ(FindPose2SimFrameRate(d + "/session/trial/pose/cam1_json", 5, &source), 50.0);
  EXPECT_EQ(FindPose2SimFrameRate(d + "/session/trial/pose/cam1_json", 2, &source), 0.0);
  fs::remove_all(d);
}

// ---- Numerical robustness (issue 6): defined behaviour and a clear message.

// A copy of the BODY_25 fixture folder where `edit` rewrites every frame's JSON.
std::string EditedOpenPoseFolder(const std::string& out, const std::string& name,
                                 const std::function<void(Json*)>& edit) {
  const std::string dir = JoinPath(out, name);
  MakeDirs(dir);
  for (const auto& e : fs::directory_iterator(kFixtures + "/openpose_body25")) {
    Json j = ReadJsonFile(e.path().string());
    edit(&j);
    WriteJsonFile(JoinPath(dir, e.path().filename().string()), j);
  }
  return dir;
}

TEST(ImportRobustness, CameraWithoutDetectionsAndZeroConfidences) {
  const std::string tmp = TempDir("robust_nodet");
  ImportOptions o;
  o.detector = "openpose";
  o.image_width = 1000;
  o.image_height = 1000;
  o.fps = 25;
  o.format = "body25";  // "auto" cannot tell the skeleton from a folder without a person (an error)
  o.inputs = {kFixtures + "/openpose_body25",
              EditedOpenPoseFolder(tmp, "empty_json", [](Json* j) { (*j)["people"] = Json::array(); }),
              EditedOpenPoseFolder(tmp, "zeroconf_json", [](Json* j) {
                for (Json& p : (*j)["people"])
                  for (size_t i = 2; i < p["pose_keypoints_2d"].size(); i += 3) p["pose_keypoints_2d"][i] = 0.0;
              })};
  o.out = JoinPath(tmp, "cap");
  const ImportSummary s = RunImportImpl(o);
  auto has = [&](const std::string& w) {
    return std::find(s.warnings.begin(), s.warnings.end(), w) != s.warnings.end();
  };
  EXPECT_TRUE(has("camera empty: no person detected in any frame")) << s.BriefReport();
  EXPECT_TRUE(has("camera zeroconf: no person detected in any frame")) << s.BriefReport();
  EXPECT_EQ(s.cameras[1].stats.frames_with_person, 0);
  EXPECT_EQ(s.cameras[2].stats.joints_present, 0.0);
  const Capture cap = ReadCapture(o.out);
  for (int c = 1; c <= 2; ++c) {
    const JointArray a = cap.LoadKeypoints(0, c);
    ASSERT_EQ(a.frames, 4);
    for (int64_t f = 0; f < a.frames; ++f)
      for (int j = 0; j < kNumJoints; ++j) {
        EXPECT_TRUE(std::isnan(a(f, j, 0))) << c;
        EXPECT_EQ(a(f, j, 2), 0.f) << c;
      }
  }
  fs::remove_all(tmp);
}

TEST(ImportRobustness, DuplicatedCameras) {
  const std::string tmp = TempDir("robust_dup");
  ImportOptions o;
  o.detector = "openpose";
  o.image_width = 1000;
  o.image_height = 1000;
  o.fps = 25;
  o.out = JoinPath(tmp, "cap");
  // The same folder twice.
  o.inputs = {kFixtures + "/openpose_body25", kFixtures + "/openpose_body25/"};
  try {
    RunImportImpl(o);
    ADD_FAILURE() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("inputs 1 and 2 are the same folder"), std::string::npos) << e.what();
  }
  // The same name twice.
  o.inputs = {kFixtures + "/openpose_body25", kFixtures + "/openpose_body25b"};
  o.camera_names = {"a", "a"};
  try {
    RunImportImpl(o);
    ADD_FAILURE() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("camera name 'a' is given twice"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(o.out + "/capture.json"));
  // Identical data under two names (a copied folder): imported, with a warning.
  o.camera_names.clear();
  o.inputs = {kFixtures + "/openpose_body25", EditedOpenPoseFolder(tmp, "copy_json", [](Json*) {})};
  const ImportSummary s = RunImportImpl(o);
  EXPECT_NE(std::find(s.warnings.begin(), s.warnings.end(),
                      "cameras openpose_body25 and copy have identical detections: the same camera twice? "
                      "(calibration will refuse the pair)"),
            s.warnings.end())
      << s.BriefReport();
  fs::remove_all(tmp);
}

TEST(ImportRobustness, OneFrame) {
  const std::string tmp = TempDir("robust_one");
  const std::string dir = JoinPath(tmp, "one_json");
  MakeDirs(dir);
  fs::copy_file(kFixtures + "/openpose_body25/walk_000000000002_keypoints.json",
                JoinPath(dir, "walk_000000000002_keypoints.json"));
  ImportOptions o;
  o.detector = "openpose";
  o.image_width = 1000;
  o.image_height = 1000;
  o.fps = 25;
  o.format = "body25";  // one person cannot always tell BODY_25 from BODY_25B
  o.inputs = {dir};
  o.out = JoinPath(tmp, "cap");
  const ImportSummary s = RunImportImpl(o);
  EXPECT_EQ(s.frames, 1);
  EXPECT_EQ(s.first_frame, 2);
  const Capture cap = ReadCapture(o.out);
  EXPECT_EQ(cap.sequences[0].frames, 1);
  EXPECT_EQ(cap.LoadKeypoints(0, 0).frames, 1);
  fs::remove_all(tmp);
}

}  // namespace
}  // namespace tripose
