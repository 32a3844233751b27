#include "tripose/pipeline/session.h"

#include <cmath>
#include <filesystem>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/error_testing.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/core/temp_dir_testing.h"
#include "tripose/core/statistics.h"
#include "tripose/io/c3d.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"

namespace tripose {
namespace {

namespace fs = std::filesystem;

TEST(Session, FindsTrialsByTheirPoseFolderAndRefusesAmbiguity) {
  const std::string d = testing::NewTempDir("session_find");
  MakeDirs(d + "/P1/T02/pose/cam02_json");
  MakeDirs(d + "/P1/T02/pose/cam01_json");
  MakeDirs(d + "/P1/T01/pose/cam01_json");
  MakeDirs(d + "/P1/T01/pose-associated/cam01_json");
  MakeDirs(d + "/P1/T03/pose/notes");  // no <camera>_json: not a trial
  std::vector<SessionTrial> t = FindSessionTrials(d, "pose");
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0].name, "T01");
  EXPECT_EQ(t[1].name, "T02");
  ASSERT_EQ(t[1].camera_folders.size(), 2u);
  EXPECT_EQ(fs::path(t[1].camera_folders[0]).filename(), "cam01_json");
  EXPECT_EQ(FindSessionTrials(d, "pose-associated").size(), 1u);
  EXPECT_NE(testing::ErrorOf([&] { (void)FindSessionTrials(d, "no-such-folder"); }).find("no trial under"),
            std::string::npos);
  MakeDirs(d + "/P2/T01/pose/cam01_json");
  EXPECT_NE(testing::ErrorOf([&] { (void)FindSessionTrials(d, "pose"); }).find("two trials are named 'T01'"),
            std::string::npos);
}

TEST(Session, FindsVideoOnlyTrialsAndPrefersDetections) {
  const std::string d = testing::NewTempDir("session_find_videos");
  MakeDirs(d + "/P1/T01/videos");
  WriteFileAtomic(d + "/P1/T01/videos/cam02.mp4", "x");
  WriteFileAtomic(d + "/P1/T01/videos/cam01.MP4", "x");
  WriteFileAtomic(d + "/P1/T01/videos/notes.txt", "x");
  MakeDirs(d + "/P1/T02/videos");  // videos and detections: the detections are used
  WriteFileAtomic(d + "/P1/T02/videos/cam01.mp4", "x");
  MakeDirs(d + "/P1/T02/pose/cam01_json");
  MakeDirs(d + "/P1/T03/videos");  // no video in it: not a trial
  const std::vector<SessionTrial> t = FindSessionTrials(d, "pose");
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0].name, "T01");
  ASSERT_EQ(t[0].videos.size(), 2u);
  EXPECT_EQ(fs::path(t[0].videos[0]).filename(), "cam01.MP4");
  EXPECT_TRUE(t[0].camera_folders.empty());
  EXPECT_EQ(t[1].name, "T02");
  EXPECT_TRUE(t[1].videos.empty());
  EXPECT_EQ(t[1].camera_folders.size(), 1u);
}

// The real Pose2Sim demo session: two trials, one calibration pooled, a TRC
// and C3D per trial and person, then a second run that redoes nothing.
TEST(Session, Pose2SimDemoFromDetectionsToATrcPerTrialThenResumes) {
  const std::string root = std::string(TRIPOSE_SHARED_DIR) + "/data/pose2sim/S00_Demo_Session";
  if (!PathExists(root)) GTEST_SKIP() << "shared data absent: " << root;
  SessionOptions o;
  o.dir = root;
  o.out = testing::NewTempDir("session_p2s");
  o.progress = false;
  o.filter.cutoff_hz = 6;
  o.filter.fill_gaps = 10;
  const SessionResult r = RunSessionImpl(o);
  ASSERT_EQ(r.trials.size(), 2u);
  EXPECT_EQ(r.summary["calibration"]["trials_pooled"], 2);
  const double median = r.summary["calibration"]["rotation_vs_toml_deg"]["median"].get<double>();
  EXPECT_LT(median, 2.0);
  // One world for everything: gravity-aligned from the static trial's shanks.
  const Json& world = r.summary["calibration"]["world"];
  EXPECT_EQ(world["method"], "static");
  const RigFile rig = ReadCamerasFile(JoinPath(o.out, "cameras.json"));
  const RigFile board = ReadCamerasFile(JoinPath(JoinPath(o.out, "capture"), "reference_cameras.json"));
  ASSERT_EQ(rig.cameras.size(), board.cameras.size());
  for (size_t c = 0; c < rig.cameras.size(); ++c) {
    // Our +Z seen in the board's world (the same physical camera in both).
    const Eigen::Vector3d z =
        board.cameras[c].cam_from_world_R.transpose() * rig.cameras[c].cam_from_world_R * Eigen::Vector3d::UnitZ();
    EXPECT_LT(std::acos(std::min(1.0, z.z())) * 180 / M_PI, 2.0) << rig.cameras[c].name;
  }
  const double calib_px = rig.summary["reprojection_px"]["median"].get<double>();
  for (const SessionTrial& t : r.trials) {
    const std::string trc = JoinPath(JoinPath(o.out, t.name), t.name + ".trc");
    ASSERT_TRUE(PathExists(trc)) << trc;
    EXPECT_EQ(ReadFile(trc).substr(0, 12), "PathFileType");
    // Every marker of Pose2Sim's own TRC of the trial (its OpenSim IK
    // setup's BODY_25B markers) is in ours.
    const std::string text = ReadFile(trc);
    std::istringstream lines(text);
    std::string header;
    for (int i = 0; i < 4; ++i) std::getline(lines, header);
    const std::string ref_trc = root + "/S00_P00_SingleParticipant/" + t.name + "/pose-3d/" + t.name +
                                (t.name.find("Static") != std::string::npos ? "_0-12.trc" : "_0-100.trc");
    ASSERT_TRUE(PathExists(ref_trc)) << ref_trc;
    std::istringstream ref_lines(ReadFile(ref_trc));
    std::string ref_header;
    for (int i = 0; i < 4; ++i) std::getline(ref_lines, ref_header);
    std::istringstream names(ref_header);
    int markers = 0;
    for (std::string n; std::getline(names, n, '\t');) {
      if (n.empty() || n == "Frame#" || n == "Time") continue;
      ++markers;
      EXPECT_NE(header.find("\t" + n + "\t"), std::string::npos) << n << " missing from " << trc;
    }
    EXPECT_EQ(markers, 21);
    const C3dPoints c = ReadC3d(ReadFile(JoinPath(JoinPath(o.out, t.name), t.name + ".c3d")), "c3d");
    ASSERT_GT(c.frames, 0);
    ASSERT_EQ(c.points(), 25);  // BODY_25B
    EXPECT_TRUE(PathExists(JoinPath(JoinPath(o.out, t.name), t.name + "_h36m.trc")));
    // The export (filtered, in mm, Z up) reprojects through the exported
    // cameras onto the detections as well as the calibration did (+1 px).
    std::vector<double> err;
    const Capture cap = ReadCapture(JoinPath(o.out, "capture"));
    const int seq = cap.SequenceIndex(t.name);
    for (size_t cam = 0; cam < rig.cameras.size(); ++cam) {
      const JointArray kp = cap.LoadFullKeypoints(seq, static_cast<int>(cam));
      ASSERT_EQ(kp.joints, 25);
      for (int64_t f = 0; f < std::min<int64_t>(kp.frames, c.frames); ++f)
        for (int j = 0; j < kp.joints; ++j) {
          const float* x = &c.xyz[(f * c.points() + j) * 3];
          if (kp(f, j, 2) < 0.3f || !std::isfinite(x[0])) continue;
          const Eigen::Vector2d uv = rig.cameras[cam].Project(Eigen::Vector3d(x[0], x[1], x[2]) / 1000.0);
          err.push_back((uv - Eigen::Vector2d(kp(f, j, 0), kp(f, j, 1))).norm());
        }
    }
    ASSERT_GT(err.size(), 100u);
    EXPECT_LT(Median(err), calib_px + 1.0) << t.name;
    // The floor: the feet's lowest points (heels, toes) at 0 +- 2 cm.
    float lowest = 1e9f;
    for (int64_t f = 0; f < c.frames; ++f)
      for (int j = 19; j < 25; ++j) lowest = std::min(lowest, c.xyz[(f * c.points() + j) * 3 + 2]);
    EXPECT_NEAR(lowest, 0.f, 20.f) << t.name;  // mm
  }
  EXPECT_TRUE(PathExists(JoinPath(o.out, "Calib_tripose.toml")));
  EXPECT_TRUE(r.steps_skipped.empty());
  // The floor came from the heels and toes: nothing to warn about.
  EXPECT_EQ(world["floor_from"].get<std::string>().rfind("feet", 0), 0u);
  EXPECT_TRUE(r.summary["warnings"].empty()) << r.summary["warnings"].dump();
  // Again: every step is up to date.
  const SessionResult again = RunSessionImpl(o);
  EXPECT_TRUE(again.steps_run.empty()) << again.steps_run.size() << " steps ran again";
  // A newer calibration redoes the triangulation and the exports, not the import.
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  fs::last_write_time(JoinPath(o.out, "cameras.json"), fs::file_time_type::clock::now());
  const SessionResult third = RunSessionImpl(o);
  EXPECT_EQ(std::count(third.steps_run.begin(), third.steps_run.end(), "triangulate"), 1);
  EXPECT_EQ(std::count(third.steps_run.begin(), third.steps_run.end(), "calibrate"), 0);
  for (const std::string& s : third.steps_run) EXPECT_NE(s.rfind("import", 0), 0u) << s;
  // Another world asked for: the calibration (and all after it) runs again.
  o.world = "motion";
  const SessionResult fourth = RunSessionImpl(o);
  EXPECT_EQ(std::count(fourth.steps_run.begin(), fourth.steps_run.end(), "calibrate"), 1);
  EXPECT_EQ(fourth.summary["calibration"]["world"]["method"], "motion");
  fs::remove_all(o.out);
}

TEST(Session, Camera0WorldSaysTheVerticalIsLevelledFromPosture) {
  const std::string root = std::string(TRIPOSE_SHARED_DIR) + "/data/pose2sim/S00_Demo_Session";
  if (!PathExists(root)) GTEST_SKIP() << "shared data absent: " << root;
  SessionOptions o;
  o.dir = root;
  o.out = testing::NewTempDir("session_p2s_cam0");
  o.progress = false;
  o.world = "camera0";
  const SessionResult r = RunSessionImpl(o);
  EXPECT_FALSE(r.summary["calibration"].contains("world"));
  ASSERT_EQ(r.summary["warnings"].size(), 1u);
  EXPECT_NE(r.summary["warnings"][0].get<std::string>().find("levelled from each person's posture"), std::string::npos);
  EXPECT_NE(r.table.find("warning: --world camera0"), std::string::npos);
  o.world = "sideways";
  EXPECT_NE(testing::ErrorOf([&] { (void)RunSessionImpl(o); }).find("--world"), std::string::npos);
  fs::remove_all(o.out);
}

}  // namespace
}  // namespace tripose
