#include "tripose/pipeline/triangulate.h"

#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <limits>

#include <gtest/gtest.h>

#include "tripose/calib/synthetic_scene.h"
#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/core/npy.h"
#include "tripose/geometry/metrics.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"
#include "tripose/pipeline/calibrate.h"
#include "tripose/pipeline/synthetic_capture_testing.h"

namespace tripose {
namespace {

// The calibration layer's synthetic scene as a capture, without ground truth.
std::string WriteCapture(const std::string& name, const SyntheticSceneOptions& so, SyntheticScene* out) {
  const std::string dir = testing::FreshTempDir("tri", name);
  testing::WriteSyntheticSceneCapture(dir, so, /*ground_truth=*/false, out);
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
    if (std::isfinite(world.data[i])) {
      EXPECT_NEAR(cam0.data[i], world.data[i], 1e-5);
    }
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

  // The per-frame solutions of `calibrate --method paper`, written beside
  // its cameras file, are reused by `triangulate --method paper --cameras`
  // with the same result; a damaged file is ignored and every frame solved.
  {
    CalibrateOptions co;
    co.capture_dir = cap;
    co.out_path = JoinPath(cap, "paper.json");
    co.calib.method = CalibrationMethod::kPaper;
    co.sync = "none";
    co.progress = false;
    RunCalibrateImpl(co);
    const std::string cache = JoinPath(cap, "paper.paper-frames.bin");
    ASSERT_TRUE(PathExists(cache));
    TriangulateOptions po = o;
    po.cameras_path = co.out_path;
    po.sync = "none";
    po.out_dir = JoinPath(cap, "tri_paper_cached");
    const TriangulateResult cached = RunTriangulateImpl(po);
    const Json cj = ReadJsonFile(JoinPath(po.out_dir, "triangulation.json"));
    EXPECT_EQ(cj["paper_frames"]["sequences_reused"], 1);
    EXPECT_EQ(cj["paper_frames"]["sequences_solved"], 0);
    const std::string bytes = ReadFile(cache);
    WriteFileAtomic(cache, bytes.substr(0, bytes.size() / 2));
    po.out_dir = JoinPath(cap, "tri_paper_fresh");
    const TriangulateResult fresh = RunTriangulateImpl(po);
    const Json fj = ReadJsonFile(JoinPath(po.out_dir, "triangulation.json"));
    EXPECT_EQ(fj["paper_frames"]["sequences_reused"], 0);
    EXPECT_EQ(fj["paper_frames"]["sequences_solved"], 1);
    const auto& a = cached.sequences[0].pose3d_world.data;
    const auto& b = fresh.sequences[0].pose3d_world.data;
    ASSERT_EQ(a.size(), b.size());
    for (size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(a[i] == b[i] || (std::isnan(a[i]) && std::isnan(b[i]))) << i;
    // The one-command path (no --cameras) reuses its own calibration's.
    po.cameras_path.clear();
    po.out_dir = JoinPath(cap, "tri_paper_self");
    RunTriangulateImpl(po);
    const Json sj = ReadJsonFile(JoinPath(po.out_dir, "triangulation.json"));
    EXPECT_EQ(sj["paper_frames"]["sequences_reused"], 1);
    EXPECT_EQ(sj["paper_frames"]["from"], "this run's calibration");
  }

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

// ---- Numerical robustness (issue 6): defined behaviour and a clear message.

// A capture plus the true rig as cameras.json; returns the options to triangulate it.
TriangulateOptions WithTrueRig(const std::string& name, int64_t frames, SyntheticScene* scene, std::string* cap) {
  SyntheticSceneOptions so;
  so.frames = frames;
  *cap = WriteCapture(name, so, scene);
  RigFile rig;
  rig.cameras = scene->cameras;
  WriteCamerasFile(JoinPath(*cap, "truth.json"), rig);
  TriangulateOptions o;
  o.capture_dir = *cap;
  o.cameras_path = JoinPath(*cap, "truth.json");
  o.out_dir = JoinPath(*cap, "tri");
  o.progress = false;
  return o;
}

void EditKeypoints(const std::string& cap, const std::string& camera, const std::function<void(JointArray*)>& edit) {
  const std::string path = JoinPath(cap, "walk/" + camera + ".npy");
  JointArray a = ReadJointArray(path, 3);
  edit(&a);
  WriteJointArray(path, a);
}

// Every joint of the written pose3d_world is either finite in all three
// coordinates or NaN in all three (missing), never inf; returns the missing count.
int64_t CheckFiniteOrMissing(const std::string& out_dir) {
  const JointArray p = ReadJointArray(JoinPath(out_dir, "walk/pose3d_world.npy"), 3);
  int64_t missing = 0;
  for (int64_t f = 0; f < p.frames; ++f)
    for (int j = 0; j < kNumJoints; ++j) {
      const float* q = p.at(f, j);
      const bool fin = std::isfinite(q[0]) && std::isfinite(q[1]) && std::isfinite(q[2]);
      const bool nan = std::isnan(q[0]) && std::isnan(q[1]) && std::isnan(q[2]);
      EXPECT_TRUE(fin || nan) << "frame " << f << " joint " << j;
      missing += nan;
    }
  return missing;
}

// Cameras late by whole and fractional frames: calibrate measures the
// offsets (--sync auto, the default) and writes them in cameras.json;
// triangulate --cameras applies them, and the 3D is as good as from the
// synchronised keypoints; with --sync none it is not. A --sync FILE gives
// the offsets by hand.
TEST(TriangulateSync, OffsetsAreMeasuredWrittenAndApplied) {
  SyntheticSceneOptions so;
  so.frames = 500;
  so.noise_px = 2.0;
  so.k1 = so.k2 = 0;
  SyntheticScene scene;
  const std::string sync_cap = testing::FreshTempDir("tri", "sync_ref");
  testing::WriteSyntheticSceneCapture(sync_cap, so, /*ground_truth=*/false, &scene);
  const std::string cap = testing::FreshTempDir("tri", "sync_late");
  testing::WriteSyntheticSceneCapture(cap, so, /*ground_truth=*/false, &scene);
  const std::vector<double> truth = {0, 6, -9.5, 14.3};
  {
    std::vector<double> neg;
    for (double v : truth) neg.push_back(-v);
    const MultiViewSequence late = ShiftSequences(std::vector<MultiViewSequence>{scene.sequence}, neg)[0];
    for (int c = 0; c < 4; ++c)
      WriteJointArray(JoinPath(cap, "walk/" + scene.cameras[c].name + ".npy"), late.kp2d_px[c]);
  }
  CalibrateOptions co;
  co.capture_dir = cap;
  co.out_path = JoinPath(cap, "cameras.json");
  co.progress = false;
  const CalibrateResult cr = RunCalibrateImpl(co);
  const RigFile rig = ReadCamerasFile(co.out_path);
  for (int c = 0; c < 4; ++c) EXPECT_NEAR(rig.cameras[c].time_offset_frames, truth[c], 0.1) << "camera " << c;
  EXPECT_TRUE(rig.summary.contains("sync"));

  // cameras "": --per-frame (moving cameras, no rig).
  auto triangulate = [&](const std::string& capture, const std::string& cameras, const std::string& sync,
                         const std::string& out) {
    TriangulateOptions to;
    to.capture_dir = capture;
    to.cameras_path = cameras;
    to.per_frame = cameras.empty();
    to.out_dir = out;
    to.sync = sync;
    to.progress = false;
    return RunTriangulateImpl(to);
  };
  // The synchronised reference with its own calibration.
  CalibrateOptions cs = co;
  cs.capture_dir = sync_cap;
  cs.out_path = JoinPath(sync_cap, "cameras.json");
  RunCalibrateImpl(cs);
  const TriangulateResult ref = triangulate(sync_cap, cs.out_path, "auto", JoinPath(sync_cap, "tri"));
  const TriangulateResult applied = triangulate(cap, co.out_path, "auto", JoinPath(cap, "tri"));
  const TriangulateResult ignored = triangulate(cap, co.out_path, "none", JoinPath(cap, "tri_none"));
  const double e_ref = MeanPMpjpeMm(ref.sequences[0].pose3d_world, scene.pose3d_world);
  const double e_applied = MeanPMpjpeMm(applied.sequences[0].pose3d_world, scene.pose3d_world);
  const double e_ignored = MeanPMpjpeMm(ignored.sequences[0].pose3d_world, scene.pose3d_world);
  std::printf("[ P-MPJPE: synchronised %.2f mm, offsets applied %.2f mm, offsets ignored %.2f mm ]\n", e_ref,
              e_applied, e_ignored);
  EXPECT_LT(e_applied, 1.05 * e_ref);
  EXPECT_GT(e_ignored, 2 * e_applied);
  const Json rep = ReadJsonFile(JoinPath(cap, "tri/triangulation.json"));
  EXPECT_NEAR(rep["time_offset_frames"]["cam2"].get<double>(), truth[2], 0.1);
  EXPECT_NEAR(rep["per_camera"]["cam2"]["time_offset_frames"].get<double>(), truth[2], 0.1);
  EXPECT_GT(rep["per_camera"]["cam2"]["offered"].get<int64_t>(), 1000);
  EXPECT_LT(rep["per_camera"]["cam2"]["rejected_share"].get<double>(), 0.05);
  // Ignoring the offsets, the late cameras' keypoints are rejected far more.
  EXPECT_GT(ReadJsonFile(JoinPath(cap, "tri_none/triangulation.json"))["per_camera"]["cam2"]["rejected_share"]
                .get<double>(),
            rep["per_camera"]["cam2"]["rejected_share"].get<double>());
  EXPECT_EQ(ReadJsonFile(JoinPath(cap, "tri_none/triangulation.json"))["time_offset_frames"]["cam2"].get<double>(),
            0.0);

  // --sync FILE: the offsets by hand (relative to camera 0 after reading).
  const std::string file = JoinPath(cap, "offsets.json");
  WriteFileAtomic(file, "{\"cam0\": 1, \"cam1\": 7, \"cam2\": -8.5, \"cam3\": 15.3}");
  CalibrateOptions cf = co;
  cf.out_path = JoinPath(cap, "cameras_file.json");
  cf.sync = file;
  RunCalibrateImpl(cf);
  const RigFile given = ReadCamerasFile(cf.out_path);
  for (int c = 0; c < 4; ++c) EXPECT_NEAR(given.cameras[c].time_offset_frames, truth[c], 1e-9) << "camera " << c;
  WriteFileAtomic(file, "{\"cam0\": 0, \"cam1\": 7, \"cam2\": -8.5}");
  try {
    RunCalibrateImpl(cf);
    ADD_FAILURE() << "a file without cam3 was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no time offset for camera 'cam3'"), std::string::npos) << e.what();
  }
  WriteFileAtomic(file, "{\"cam0\": 0, \"cam1\": 7, \"cam2\": -8.5, \"cam3\": 1, \"camX\": 2}");
  EXPECT_THROW(RunCalibrateImpl(cf), Error);
  cf.sync = "sometimes";
  EXPECT_THROW(RunCalibrateImpl(cf), Error);

  // --per-frame (moving cameras) estimates no offsets; --sync FILE applies
  // them there too, and triangulation.json says what was applied.
  auto per_frame = [&](const std::string& capture, const std::string& sync, const std::string& out) {
    return triangulate(capture, "", sync, out);
  };
  WriteFileAtomic(file, "{\"cam0\": 0, \"cam1\": 6, \"cam2\": -9.5, \"cam3\": 14.3}");
  const double pf_ref =
      MeanPMpjpeMm(per_frame(sync_cap, "none", JoinPath(sync_cap, "pf")).sequences[0].pose3d_world, scene.pose3d_world);
  const double pf_given =
      MeanPMpjpeMm(per_frame(cap, file, JoinPath(cap, "pf_given")).sequences[0].pose3d_world, scene.pose3d_world);
  const double pf_none =
      MeanPMpjpeMm(per_frame(cap, "none", JoinPath(cap, "pf_none")).sequences[0].pose3d_world, scene.pose3d_world);
  std::printf("[ per frame P-MPJPE: synchronised %.2f mm, offsets given %.2f mm, none %.2f mm ]\n", pf_ref, pf_given,
              pf_none);
  EXPECT_LT(pf_given, 1.2 * pf_ref);
  EXPECT_GT(pf_none, 2 * pf_given);
  EXPECT_NEAR(ReadJsonFile(JoinPath(cap, "pf_given/triangulation.json"))["time_offset_frames"]["cam3"].get<double>(),
              14.3, 1e-9);
  EXPECT_EQ(ReadJsonFile(JoinPath(cap, "pf_none/triangulation.json"))["time_offset_frames"]["cam3"].get<double>(), 0.0);
  std::filesystem::remove_all(cap);
  std::filesystem::remove_all(sync_cap);
}

TEST(TriangulateRobustness, NanAndInfKeypoints) {
  SyntheticScene scene;
  std::string cap;
  TriangulateOptions o = WithTrueRig("naninf", 30, &scene, &cap);
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  // Joint 4 of frame 0 is non-finite in 3 of 4 cameras (one view left: missing);
  // frame 1 has every kind of non-finite value in camera 0 only (3 views left).
  EditKeypoints(cap, "cam0", [&](JointArray* a) {
    (*a)(0, 4, 0) = nan;
    (*a)(1, 0, 0) = nan;
    (*a)(1, 1, 1) = inf;
    (*a)(1, 2, 0) = -inf;
    (*a)(1, 3, 2) = inf;
    (*a)(1, 4, 2) = nan;
  });
  EditKeypoints(cap, "cam1", [&](JointArray* a) { (*a)(0, 4, 1) = -inf; });
  EditKeypoints(cap, "cam2", [&](JointArray* a) { (*a)(0, 4, 2) = inf; });
  const TriangulateResult r = RunTriangulateImpl(o);
  EXPECT_EQ(CheckFiniteOrMissing(o.out_dir), 1);  // only joint 4 of frame 0
  EXPECT_TRUE(std::isnan(r.sequences[0].pose3d_world(0, 4, 0)));
  EXPECT_EQ(r.sequences[0].views_used(0, 4, 0), 0.f);
  for (int j = 0; j < 5; ++j) {
    EXPECT_EQ(r.sequences[0].views_used(1, j, 0), 3.f) << j;
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(r.sequences[0].pose3d_world(1, j, k), scene.pose3d_world(1, j, k), 1e-3) << j;
  }
  EXPECT_EQ(r.sequences[0].stats.frames_complete, 29);
  std::filesystem::remove_all(cap);
}

TEST(TriangulateRobustness, ZeroConfidencesGiveMissingJoints) {
  SyntheticScene scene;
  std::string cap;
  TriangulateOptions o = WithTrueRig("zeroconf", 10, &scene, &cap);
  for (const Camera& c : scene.cameras)
    EditKeypoints(cap, c.name, [](JointArray* a) {
      for (int64_t f = 0; f < a->frames; ++f)
        for (int j = 0; j < kNumJoints; ++j) (*a)(f, j, 2) = 0.f;
    });
  const TriangulateResult r = RunTriangulateImpl(o);
  EXPECT_EQ(CheckFiniteOrMissing(o.out_dir), 10 * kNumJoints);
  EXPECT_EQ(r.sequences[0].stats.coverage, 0.0);
  EXPECT_EQ(r.sequences[0].stats.joints_triangulated, 0);
  EXPECT_EQ(ReadJsonFile(JoinPath(o.out_dir, "triangulation.json"))["sequences"][0]["coverage"], 0.0);
  // Without --cameras there is nothing to calibrate from: the calibration's message.
  o.cameras_path.clear();
  try {
    RunTriangulateImpl(o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("never sees the person: 0 keypoints"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(cap);
}

TEST(TriangulateRobustness, CameraWithoutDetectionsForTheWholeSequence) {
  SyntheticScene scene;
  std::string cap;
  TriangulateOptions o = WithTrueRig("nodet", 20, &scene, &cap);
  Json j = ReadJsonFile(JoinPath(cap, "capture.json"));
  j["sequences"][0]["keypoints"].erase("cam2");  // no file for cam2: every joint missing
  WriteJsonFile(JoinPath(cap, "capture.json"), j);
  const TriangulateResult r = RunTriangulateImpl(o);
  EXPECT_EQ(r.sequences[0].stats.coverage, 1.0);  // the other three cameras see everything
  EXPECT_EQ(r.sequences[0].stats.views_used_histogram.at(3), 20 * kNumJoints);
  double err = 0;
  for (size_t i = 0; i < r.sequences[0].pose3d_world.data.size(); ++i)
    err = std::max<double>(err, std::abs(r.sequences[0].pose3d_world.data[i] - scene.pose3d_world.data[i]));
  EXPECT_LT(err, 1e-3);
  // Its camera-frame poses are still written (the rig knows where it is).
  EXPECT_TRUE(PathExists(JoinPath(o.out_dir, "walk/cam2.pose3d_cam.npy")));
  std::filesystem::remove_all(cap);
}

TEST(TriangulateRobustness, DuplicatedCameras) {
  SyntheticScene scene;
  std::string cap;
  TriangulateOptions o = WithTrueRig("dup", 10, &scene, &cap);
  // (a) The same name twice in the cameras file.
  RigFile rig;
  rig.cameras = scene.cameras;
  rig.cameras[3].name = "cam1";
  WriteCamerasFile(JoinPath(cap, "dupname.json"), rig);
  o.cameras_path = JoinPath(cap, "dupname.json");
  try {
    RunTriangulateImpl(o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("duplicated camera name 'cam1'"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(cap);
}

// Identical data under two names: cam1 and cam3 are the same camera (same rig
// entry, same keypoints) and cam0, cam2 see nothing: the two rays coincide,
// so no joint can be triangulated (missing, not a point at an arbitrary depth).
// (Before the ray-angle check of TriangulateMultiView, 1 of 170 joints passed
// the DLT's conditioning test and came out at an arbitrary depth.)
TEST(TriangulateRobustness, IdenticalCamerasUnderTwoNames) {
  SyntheticScene scene;
  std::string cap;
  TriangulateOptions o = WithTrueRig("dupdata", 10, &scene, &cap);
  RigFile rig;
  Json j = ReadJsonFile(JoinPath(cap, "capture.json"));
  Json copy = j["cameras"][1];
  copy["name"] = "cam3";
  j["cameras"][3] = copy;
  j["sequences"][0]["keypoints"].erase("cam0");
  j["sequences"][0]["keypoints"].erase("cam2");
  WriteJsonFile(JoinPath(cap, "capture.json"), j);
  const JointArray cam1 = ReadJointArray(JoinPath(cap, "walk/cam1.npy"), 3);
  EditKeypoints(cap, "cam3", [&](JointArray* a) { *a = cam1; });
  rig.cameras = scene.cameras;
  rig.cameras[3] = scene.cameras[1];
  rig.cameras[3].name = "cam3";
  WriteCamerasFile(JoinPath(cap, "dupdata.json"), rig);
  o.cameras_path = JoinPath(cap, "dupdata.json");
  const TriangulateResult r = RunTriangulateImpl(o);
  EXPECT_EQ(CheckFiniteOrMissing(o.out_dir), 10 * kNumJoints);
  EXPECT_EQ(r.sequences[0].stats.joints_triangulated, 0);
  std::filesystem::remove_all(cap);
}

TEST(TriangulateRobustness, OneFrameSequence) {
  SyntheticScene scene;
  std::string cap;
  TriangulateOptions o = WithTrueRig("oneframe", 1, &scene, &cap);
  const TriangulateResult r = RunTriangulateImpl(o);
  ASSERT_EQ(r.sequences[0].pose3d_world.frames, 1);
  EXPECT_EQ(r.sequences[0].stats.coverage, 1.0);
  for (size_t i = 0; i < r.sequences[0].pose3d_world.data.size(); ++i)
    EXPECT_NEAR(r.sequences[0].pose3d_world.data[i], scene.pose3d_world.data[i], 1e-3);
  EXPECT_EQ(ReadNpy(JoinPath(o.out_dir, "walk/quality.npy")).shape, (std::vector<int64_t>{1, kNumJoints}));
  // Self-calibrating from one frame: 17 keypoints per camera are too few.
  o.cameras_path.clear();
  try {
    RunTriangulateImpl(o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("has too few keypoints to calibrate: 17 keypoints"), std::string::npos)
        << e.what();
  }
  std::filesystem::remove_all(cap);
}

// Issue 11: a re-run that stops half-way (here: the file-size limit stops it
// while it writes the second sequence) leaves the old complete result; it
// used to leave the new first sequence under the old triangulation.json,
// which eval scored with exit 0.
TEST(TriangulateIntegrity, AStoppedReRunLeavesTheOldCompleteResult) {
  const std::string tripose = std::string(TRIPOSE_BINARY_DIR) + "/tripose";
  if (!PathExists(tripose)) GTEST_SKIP() << "tripose binary not built";
  SyntheticSceneOptions so;
  so.frames = 2000;
  const SyntheticScene scene = MakeSyntheticScene(so);
  const std::string cap = testing::FreshTempDir("tri", "stopped");
  Capture c;
  c.fps = so.fps;
  std::vector<JointArray> short_kp, long_kp = scene.sequence.kp2d_px;
  for (const Camera& k : scene.cameras) {
    Camera i = k;
    i.cam_from_world_R.setIdentity();
    i.cam_from_world_t.setZero();
    c.cameras.push_back(i);
  }
  for (const JointArray& a : long_kp) {
    JointArray b(10, kNumJoints, 3);
    std::copy(a.data.begin(), a.data.begin() + b.data.size(), b.data.begin());
    short_kp.push_back(b);
  }
  c.sequences = {CaptureSequence{"a_short", 10, {}, {}, {}, {}}, CaptureSequence{"b_long", 2000, {}, {}, {}, {}}};
  tripose::WriteCapture(cap, c, {short_kp, long_kp});
  RigFile rig;
  rig.cameras = scene.cameras;
  WriteCamerasFile(JoinPath(cap, "truth.json"), rig);
  for (Camera& k : rig.cameras) k.cam_from_world_t *= 2;  // another rig: every output differs
  WriteCamerasFile(JoinPath(cap, "other.json"), rig);
  const std::string out = JoinPath(cap, "tri");
  const std::string base = tripose + " triangulate " + cap + " --out " + out + " --quiet --cameras ";
  ASSERT_EQ(std::system((base + JoinPath(cap, "truth.json")).c_str()), 0);
  const std::string old_report = ReadFile(JoinPath(out, "triangulation.json"));
  const std::string old_a = ReadFile(JoinPath(out, "a_short/pose3d_world.npy"));
  const std::string old_b = ReadFile(JoinPath(out, "b_long/pose3d_world.npy"));
  // 64 KiB: a_short's files (2 KB) fit, b_long's pose3d_world.npy (408 KB) does not.
  const std::string log = JoinPath(cap, "stopped.log");
  const int rc =
      std::system(("bash -c 'ulimit -f 64; exec " + base + JoinPath(cap, "other.json") + "' 2>" + log).c_str());
  ASSERT_TRUE(WIFEXITED(rc));
  EXPECT_EQ(WEXITSTATUS(rc), 1);  // a clean error, not SIGXFSZ
  const std::string msg = ReadFile(log);
  EXPECT_NE(msg.find("pose3d_world.npy: write failed (File too large; the file-size limit (ulimit -f)"),
            std::string::npos)
      << msg;
  EXPECT_EQ(ReadFile(JoinPath(out, "triangulation.json")), old_report);
  EXPECT_EQ(ReadFile(JoinPath(out, "a_short/pose3d_world.npy")), old_a);
  EXPECT_EQ(ReadFile(JoinPath(out, "b_long/pose3d_world.npy")), old_b);
  // Nothing of the stopped run is left beside or inside it.
  for (const auto& e : std::filesystem::recursive_directory_iterator(cap)) {
    const std::string n = e.path().filename().string();
    EXPECT_EQ(n.find("staging"), std::string::npos) << e.path();
    EXPECT_EQ(n.find(".tmp."), std::string::npos) << e.path();
  }
  // The leftovers of a killed run go at the next start; a complete re-run
  // replaces every file.
  std::filesystem::create_directories(JoinPath(cap, ".tri.staging.999999907/b_long"));
  WriteFileAtomic(JoinPath(out, "b_long/quality.npy.tmp.999999908"), "x");
  TriangulateOptions o;
  o.capture_dir = cap;
  o.cameras_path = JoinPath(cap, "other.json");
  o.out_dir = out;
  o.progress = false;
  const TriangulateResult r = RunTriangulateImpl(o);
  EXPECT_EQ(r.report["stale_removed"], 2);
  EXPECT_FALSE(PathExists(JoinPath(cap, ".tri.staging.999999907")));
  EXPECT_FALSE(PathExists(JoinPath(out, "b_long/quality.npy.tmp.999999908")));
  EXPECT_NE(ReadFile(JoinPath(out, "a_short/pose3d_world.npy")), old_a);
  std::filesystem::remove_all(cap);
}

// Issue 11: a camera name from capture.json never leaves --out.
TEST(TriangulateIntegrity, HostileCameraNamesWriteNothing) {
  SyntheticSceneOptions so;
  so.frames = 20;
  SyntheticScene scene;
  const std::string cap = WriteCapture("hostile_names", so, &scene);
  Json j = ReadJsonFile(JoinPath(cap, "capture.json"));
  j["cameras"][1]["name"] = "../../../escaped";
  j["sequences"][0]["keypoints"]["../../../escaped"] = j["sequences"][0]["keypoints"]["cam1"];
  j["sequences"][0]["keypoints"].erase("cam1");
  WriteJsonFile(JoinPath(cap, "capture.json"), j);
  TriangulateOptions o;
  o.capture_dir = cap;
  o.out_dir = JoinPath(cap, "a/b/tri");
  o.progress = false;
  std::string error;
  try {
    RunTriangulateImpl(o);
  } catch (const Error& e) {
    error = e.what();
  }
  EXPECT_NE(error.find("camera name '../../../escaped' is not a safe name"), std::string::npos) << error;
  EXPECT_FALSE(PathExists(JoinPath(cap, "a/b/tri")));
  EXPECT_FALSE(PathExists(JoinPath(cap, "escaped.pose3d_cam.npy")));
  std::filesystem::remove_all(cap);
}

// Issue 11: with given cameras, keypoints far outside the image are missing,
// counted in triangulation.json and warned about, and the joints come from
// the other views within 1 mm of the truth.
TEST(TriangulateIntegrity, KeypointsFarOutsideTheImageAreMissingAndReported) {
  SyntheticSceneOptions so;
  so.frames = 30;
  SyntheticScene scene;
  const std::string cap = WriteCapture("outside", so, &scene);
  RigFile rig;
  rig.cameras = scene.cameras;
  WriteCamerasFile(JoinPath(cap, "truth.json"), rig);
  const std::string kp = JoinPath(cap, "walk/cam1.npy");
  JointArray a = ReadJointArray(kp, 3);
  for (int64_t f = 0; f < a.frames; ++f) {
    a(f, 3, 0) = 5000.f;
    a(f, 3, 1) = 5000.f;
  }
  WriteJointArray(kp, a);
  TriangulateOptions o;
  o.capture_dir = cap;
  o.cameras_path = JoinPath(cap, "truth.json");
  o.out_dir = JoinPath(cap, "tri");
  o.progress = false;
  const TriangulateResult r = RunTriangulateImpl(o);
  EXPECT_EQ(r.report["input"]["outside_image"], 30);
  ASSERT_TRUE(r.report.contains("warnings"));
  EXPECT_NE(r.report["warnings"][0].get<std::string>().find("30 keypoints more than 25%"), std::string::npos);
  EXPECT_EQ(ReadJsonFile(JoinPath(o.out_dir, "triangulation.json"))["input"]["outside_image"], 30);
  double worst = 0;
  for (int64_t f = 0; f < 30; ++f)
    for (int k = 0; k < 3; ++k)
      worst = std::max<double>(worst, std::abs(r.sequences[0].pose3d_world(f, 3, k) - scene.pose3d_world(f, 3, k)));
  EXPECT_LT(worst, 1e-3);  // joint 3 from the three other views, not pulled to (5000, 5000)
  EXPECT_EQ(r.warnings.size(), r.report["warnings"].size());
  // --strict: the same run is an error, after the outputs are written.
  o.out_dir = JoinPath(cap, "tri_strict");
  o.strict = true;
  EXPECT_THROW(RunTriangulateImpl(o), Error);
  EXPECT_TRUE(PathExists(JoinPath(o.out_dir, "triangulation.json")));
  std::filesystem::remove_all(cap);
}

}  // namespace
}  // namespace tripose
