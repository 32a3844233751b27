// Several people in view, end to end: import keeps everyone, calibrate
// matches them across the cameras, triangulate writes each (issue 14).
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/core/temp_dir_testing.h"
#include "tripose/geometry/metrics.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"
#include "tripose/pipeline/calibrate.h"
#include "tripose/pipeline/import.h"
#include "tripose/pipeline/render.h"
#include "tripose/pipeline/synth.h"
#include "tripose/pipeline/triangulate.h"
#ifdef TRIPOSE_HAVE_TORCH
#include "tripose/learn/dataset.h"
#endif

namespace tripose {
namespace {

namespace fs = std::filesystem;

const std::string kSession = std::string(TRIPOSE_SHARED_DIR) + "/data/pose2sim/S00_Demo_Session";
const std::string kTrial = kSession + "/S00_P00_SingleParticipant/S00_P00_T01_BalancingTrial";
const std::string kCalib = kSession + "/S00_Calibration/Calib_qualisys.toml";

std::string TempDir(const std::string& name) {
  const std::string d = (fs::temp_directory_path() / ("tripose_people_" + std::to_string(::getpid()) + "_" + name)).string();
  fs::remove_all(d);
  testing::KeptTempDirs().push_back(d);  // removed at the end unless a test failed
  return d;
}

// Geodesic angle (deg) between the relative rotations of cameras a, b in two rigs.
double RelativeRotationErrorDeg(const std::vector<Camera>& x, const std::vector<Camera>& y, int a, int b) {
  const Eigen::Matrix3d rx = x[b].cam_from_world_R * x[a].cam_from_world_R.transpose();
  const Eigen::Matrix3d ry = y[b].cam_from_world_R * y[a].cam_from_world_R.transpose();
  const Eigen::Matrix3d d = rx * ry.transpose();
  return std::acos(std::clamp(0.5 * (d.trace() - 1.0), -1.0, 1.0)) * 180.0 / M_PI;
}

// The real Pose2Sim balancing trial's raw OpenPose folders: two cameras see
// a second, still "person" besides the participant.
TEST(People, RawPose2SimTrialEveryoneImportedMatchedAndTriangulated) {
  if (!fs::is_directory(kTrial + "/pose") || !fs::exists(kCalib)) GTEST_SKIP() << "shared data absent: " << kTrial;
  ImportOptions io;
  io.detector = "openpose";
  for (int c = 1; c <= 4; ++c) io.inputs.push_back(kTrial + "/pose/cam0" + std::to_string(c) + "_json");
  io.calib = kCalib;
  io.out = TempDir("p2s");
  const ImportSummary is = RunImportImpl(io);
  std::printf("%s", is.BriefReport().c_str());
  // Every detection is kept and tracked; cam01 has 3 tracks (one of a single
  // frame), cam02 2, the others 1; the main pick's identity changes are said.
  ASSERT_EQ(is.cameras.size(), 4u);
  EXPECT_EQ(is.cameras[0].tracking.detections, 201);
  EXPECT_EQ(is.cameras[0].tracking.tracks, 3);
  EXPECT_EQ(is.cameras[0].tracking.single_frame_tracks, 1);
  EXPECT_EQ(is.cameras[1].tracking.tracks, 2);
  EXPECT_EQ(is.cameras[2].tracking.tracks, 1);
  EXPECT_GT(is.cameras[0].main_track_changes, 0);
  const Json record = ReadJsonFile(io.out + "/import.json");
  EXPECT_EQ(record["cameras"][0]["people"]["tracks"], 3);
  const Capture cap = ReadCapture(io.out);
  ASSERT_TRUE(cap.HasPeople());
  EXPECT_EQ(ReadJsonFile(io.out + "/capture.json")["version"], 2);

  CalibrateOptions co;
  co.capture_dir = io.out;
  co.out_path = io.out + "/cameras.json";
  co.progress = false;
  const CalibrateResult cr = RunCalibrateImpl(co);
  ASSERT_TRUE(cr.people.used);
  ASSERT_EQ(cr.people.matchings.size(), 1u);
  const PeopleMatchingResult& m = cr.people.matchings[0];
  std::printf("calibrate: %s\n", m.BriefReport().c_str());
  // The participant in all 4 cameras, every frame, before calibration.
  ASSERT_FALSE(m.people.empty());
  EXPECT_EQ(m.people[0].cameras, 4);
  for (int c = 0; c < 4; ++c)
    for (int64_t r = 0; r < 100; ++r) ASSERT_GE(m.people[0].track_at[c][r], 0) << "camera " << c << " row " << r;
  // Calibration within 2 deg of the board.
  const RigFile board = ReadCamerasFile(io.out + "/reference_cameras.json");
  std::vector<double> err;
  for (int a = 0; a < 4; ++a)
    for (int b = a + 1; b < 4; ++b) err.push_back(RelativeRotationErrorDeg(cr.rig.cameras, board.cameras, a, b));
  std::sort(err.begin(), err.end());
  std::printf("rotations against the board: median %.2f, max %.2f deg\n", 0.5 * (err[2] + err[3]), err.back());
  EXPECT_LT(err.back(), 2.0);

  TriangulateOptions to;
  to.capture_dir = io.out;
  to.cameras_path = co.out_path;
  to.out_dir = TempDir("p2s_tri");
  to.progress = false;
  const TriangulateResult tr = RunTriangulateImpl(to);
  // Person 0 (the participant) in the old paths and p0/; the still second
  // person, seen by cam01 and cam02, as p1.
  ASSERT_GE(tr.sequences.size(), 2u);
  EXPECT_EQ(tr.sequences[0].person, 0);
  EXPECT_EQ(tr.sequences[1].person, 1);
  const std::string seq = cap.sequences[0].name;
  EXPECT_TRUE(PathExists(to.out_dir + "/" + seq + "/pose3d_world.npy"));
  EXPECT_TRUE(PathExists(to.out_dir + "/" + seq + "/p0/pose3d_world.npy"));
  EXPECT_TRUE(PathExists(to.out_dir + "/" + seq + "/p1/pose3d_world.npy"));
  EXPECT_TRUE(PathExists(to.out_dir + "/" + seq + "/p1/cam_01.pose3d_cam.npy"));
  const Json tj = ReadJsonFile(to.out_dir + "/triangulation.json");
  const Json& people = tj["people"][seq]["people"];
  ASSERT_GE(people.size(), 2u);
  EXPECT_EQ(people[1]["cameras_seen"], 2);
  EXPECT_TRUE(people[1]["tracks"].contains("cam_01"));
  EXPECT_TRUE(people[1]["tracks"].contains("cam_02"));
  std::printf("person 1: %s\n", tr.sequences[1].stats.BriefReport().c_str());
  EXPECT_GT(tr.sequences[1].stats.joint_coverage, 0.5);
  EXPECT_EQ(tr.sequences[0].stats.frames_complete, 100);
  // The second person stands 1-3 m from the participant, not on them.
  const JointArray& a = tr.sequences[0].pose3d_world;
  const JointArray& b = tr.sequences[1].pose3d_world;
  int64_t f = 0;
  while (f < 100 && !std::isfinite(b(f, 0, 0))) ++f;
  ASSERT_LT(f, 100);
  const double d = std::hypot(a(f, 0, 0) - b(f, 0, 0), a(f, 0, 1) - b(f, 0, 1), a(f, 0, 2) - b(f, 0, 2));
  std::printf("distance between the two people's pelvis: %.2f m\n", d);
  EXPECT_GT(d, 0.5);
}

// Hostile detector output: a person id that jumps, a track of one frame, 50
// people in one frame, a frame with nobody. Counted, never a crash.
TEST(People, BadInputIsCountedInTheImportSummary) {
  const std::string root = TempDir("bad");
  std::vector<std::string> inputs;
  for (int cam = 0; cam < 2; ++cam) {
    const std::string dir = root + "/cam" + std::to_string(cam) + "_json";
    fs::create_directories(dir);
    inputs.push_back(dir);
    for (int f = 0; f < 30; ++f) {
      std::ostringstream j;
      j << "{\"version\":1.3,\"people\":[";
      auto person = [&](double x, double y, int id, bool first) {
        if (!first) j << ",";
        j << "{\"person_id\":[" << id << "],\"pose_keypoints_2d\":[";
        for (int k = 0; k < 25; ++k) j << (k ? "," : "") << x + 7 * (k % 5) << "," << y + 20 * (k / 5) << ",0.9";
        j << "]}";
      };
      if (f == 10) {  // nobody
      } else if (f == 20) {  // a crowd of 50
        for (int k = 0; k < 50; ++k) person(20.0 * k, 100 + 3.0 * k, 100 + k, k == 0);
      } else {
        person(200 + f, 300, 7, true);
        person(f < 15 ? 500 : 950, 300, 8, false);  // id 8 jumps 450 px at frame 15
        if (f == 5) person(50, 900, 9, false);       // one frame only
      }
      j << "]}";
      std::ofstream(dir + "/f." + std::to_string(f) + ".json") << j.str();
    }
  }
  ImportOptions o;
  o.detector = "openpose";
  o.format = "body25";
  o.inputs = inputs;
  o.image_width = 1200;
  o.image_height = 1000;
  o.out = root + "/capture";
  o.tracking.max_people = 20;
  const ImportSummary s = RunImportImpl(o);
  std::printf("%s", s.BriefReport().c_str());
  const TrackingStats& t = s.cameras[0].tracking;
  EXPECT_EQ(t.frames_without_people, 1);
  EXPECT_EQ(t.max_people_in_frame, 20);
  EXPECT_EQ(t.detections_dropped, 30);
  EXPECT_EQ(t.source_id_jumps, 1);
  EXPECT_GE(t.single_frame_tracks, 1);
  const Json j = ReadJsonFile(o.out + "/import.json");
  EXPECT_EQ(j["cameras"][0]["people"]["detections_dropped"], 30);
  EXPECT_EQ(j["cameras"][0]["people"]["source_id_jumps"], 1);
  const Capture cap = ReadCapture(o.out);
  EXPECT_EQ(cap.LoadPeople(0, 0).size(), static_cast<size_t>(t.tracks));
  // --main-only writes version 1.
  o.out = root + "/capture_v1";
  o.people = false;
  RunImportImpl(o);
  EXPECT_EQ(ReadJsonFile(o.out + "/capture.json")["version"], 1);
  EXPECT_FALSE(ReadCapture(o.out).HasPeople());
}

// MMPose/RTMPose predictions of a video (demo --save-predictions layout),
// two people per frame in random order: imported with every person.
TEST(People, MmposePredictionsImportEveryone) {
  const std::string root = TempDir("mmpose");
  fs::create_directories(root);
  std::mt19937 rng(2);
  std::vector<std::string> inputs;
  for (int cam = 0; cam < 2; ++cam) {
    std::ostringstream j;
    j << "{\"meta_info\":{\"num_keypoints\":17},\"instance_info\":[";
    for (int f = 0; f < 40; ++f) {
      j << (f ? "," : "") << "{\"frame_id\":" << f + 1 << ",\"instances\":[";
      const bool swap = rng() % 2;
      for (int k = 0; k < 2; ++k) {
        const int who = swap ? 1 - k : k;
        const double x0 = who == 0 ? 200 + 3 * f : 700 - 3 * f, y0 = 300 + 40 * who;
        j << (k ? "," : "") << "{\"keypoints\":[";
        for (int q = 0; q < 17; ++q) j << (q ? "," : "") << "[" << x0 + 9 * (q % 4) << "," << y0 + 25 * (q / 4) << "]";
        j << "],\"keypoint_scores\":[";
        for (int q = 0; q < 17; ++q) j << (q ? "," : "") << 0.9;
        j << "],\"bbox\":[[0,0,1,1]],\"bbox_score\":0.95}";
      }
      j << "]}";
    }
    j << "]}";
    const std::string path = root + "/cam" + std::to_string(cam) + ".json";
    std::ofstream(path) << j.str();
    inputs.push_back(path);
  }
  ImportOptions o;
  o.detector = "mmpose";
  o.inputs = inputs;
  o.image_width = 1000;
  o.image_height = 800;
  o.fps = 30;
  o.out = root + "/capture";
  const ImportSummary s = RunImportImpl(o);
  std::printf("%s", s.BriefReport().c_str());
  ASSERT_EQ(s.cameras.size(), 2u);
  EXPECT_EQ(s.cameras[0].format, "coco17");
  EXPECT_EQ(s.frames, 40);
  for (const ImportCameraSummary& c : s.cameras) {
    EXPECT_EQ(c.tracking.tracks, 2) << c.name;  // the two people, whatever their order in the file
    EXPECT_EQ(c.tracking.detections, 80);
  }
  const std::vector<PersonTrack> t = ReadCapture(o.out).LoadPeople(0, 0);
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0].kp2d_px.frames, 40);
}

// A synthetic scene of 3 people: calibrate and triangulate every person.
TEST(People, SyntheticThreePeopleCalibratedAndTriangulatedEach) {
  SynthOptions so;
  so.builtin = {"walk", "jog", "walk"};
  so.builtin_seconds = 8;  // the walkers leave some cameras' views and come back: broken tracks
  so.people = 3;
  so.rig = "ring:4";
  so.synth.noise_px = 2;
  so.synth.fps = 25;
  so.synth.seed = 5;
  so.out = TempDir("synth3");
  const SynthSummary ss = RunSynthImpl(so);
  ASSERT_EQ(ss.sequences.size(), 1u);
  ASSERT_EQ(ss.sequences[0].people3d_world.size(), 3u);

  CalibrateOptions co;
  co.capture_dir = so.out;
  co.out_path = so.out + "/cameras.json";
  co.progress = false;
  const CalibrateResult cr = RunCalibrateImpl(co);
  ASSERT_EQ(cr.people.matchings.size(), 1u);
  EXPECT_EQ(cr.people.matchings[0].people[0].cameras, 4) << cr.people.matchings[0].BriefReport();
  std::vector<double> err;
  for (int a = 0; a < 4; ++a)
    for (int b = a + 1; b < 4; ++b) err.push_back(RelativeRotationErrorDeg(cr.rig.cameras, ss.rig, a, b));
  EXPECT_LT(*std::max_element(err.begin(), err.end()), 0.3);

  TriangulateOptions to;
  to.capture_dir = so.out;
  to.cameras_path = co.out_path;
  to.out_dir = TempDir("synth3_tri");
  to.progress = false;
  const TriangulateResult tr = RunTriangulateImpl(to);
  ASSERT_EQ(tr.sequences.size(), 3u) << "one entry per person";
  // Each output person is one of the true people, P-MPJPE small.
  std::vector<int> used(3, 0);
  for (const TriangulatedSequence& ts : tr.sequences) {
    double best = 1e9;
    int who = -1;
    for (int k = 0; k < 3; ++k) {
      const JointArray& gt = ss.sequences[0].people3d_world[k];
      double sum = 0;
      int n = 0;
      for (int64_t f = 0; f < gt.frames; ++f) {
        bool ok = true;
        for (int j = 0; j < kNumJoints; ++j) ok = ok && std::isfinite(ts.pose3d_world(f, j, 0));
        if (!ok) continue;
        Pose17 p, g;
        for (int j = 0; j < kNumJoints; ++j)
          for (int c = 0; c < 3; ++c) {
            p(c, j) = ts.pose3d_world(f, j, c);
            g(c, j) = gt(f, j, c);
          }
        sum += PMpjpe(p, g);
        ++n;
      }
      const double v = n ? sum / n : 1e9;
      if (v < best) {
        best = v;
        who = k;
      }
    }
    std::printf("output person %d = true person %d, P-MPJPE %.1f mm\n", ts.person, who, 1000 * best);
    ASSERT_GE(who, 0);
    ++used[who];
    EXPECT_LT(best, 0.03);
  }
  EXPECT_EQ(used, (std::vector<int>{1, 1, 1}));
  // Each person's matched 2D is written beside its 3D.
  for (int k = 0; k < 3; ++k)
    EXPECT_TRUE(PathExists(to.out_dir + "/" + ss.sequences[0].name + "/p" + std::to_string(k) + "/" + ss.rig[2].name +
                           ".kp2d.npy"));
  {
    // Render and viewer draw every person in the 3D panel.
    auto drawn = [&](const std::vector<std::string>& people) {
      RenderOptions ro;
      ro.pose3d = to.out_dir + "/" + ss.sequences[0].name + "/pose3d_world.npy";
      ro.people = people;
      ro.stills_dir = TempDir(people.empty() ? "stills_one" : "stills_all");
      ro.still_frames = {50};
      ro.html = ro.stills_dir + "/viewer.html";
      ro.progress = false;
      RunRenderImpl(ro);
      const cv::Mat img = cv::imread(ro.stills_dir + "/frame_50.png");
      EXPECT_FALSE(img.empty());
      int64_t bright = 0;  // the joints are drawn in near-white
      for (int y = 0; y < img.rows; ++y)
        for (int x = 0; x < img.cols; ++x) {
          const cv::Vec3b v = img.at<cv::Vec3b>(y, x);
          bright += v[0] > 200 && v[1] > 200 && v[2] > 200;
        }
      const bool listed = ReadFile(ro.html).find("person 2") != std::string::npos;
      return std::make_pair(bright, listed);
    };
    const std::string base = to.out_dir + "/" + ss.sequences[0].name;
    const auto one = drawn({});
    const auto all = drawn({base + "/p1/pose3d_world.npy", base + "/p2/pose3d_world.npy"});
    EXPECT_GT(all.first, one.first + one.first / 2) << one.first << " vs " << all.first;
    EXPECT_FALSE(one.second);
    EXPECT_TRUE(all.second);
  }
#ifdef TRIPOSE_HAVE_TORCH
  {
    // Training samples from every person, each with its own 2D.
    WindowDatasetOptions d;
    d.capture_dir = so.out;
    d.sequences = {ss.sequences[0].name};
    d.triangulation_dir = to.out_dir;
    d.filter = SampleFilter::kValidTarget;
    const WindowDataset ds(d);
    std::printf("dataset: %s\n", ds.BriefReport().c_str());
    ASSERT_EQ(ds.sequence_names().size(), 3u);
    EXPECT_EQ(ds.sequence_names()[1], ss.sequences[0].name + "/p1");
    std::vector<int64_t> per(3, 0);
    for (int64_t i = 0; i < ds.size(); ++i) ++per[ds.sample(i).sequence];
    for (int k = 0; k < 3; ++k) EXPECT_GT(per[k], 100) << "person " << k;
    d.people = false;
    EXPECT_EQ(WindowDataset(d).sequence_names().size(), 1u);
  }
#endif

  // One camera's main pick follows another person (the version 1
  // keypoints of cam3 replaced by person 1's detections): said, and the
  // calibration, made from the matched people, stays right.
  const GroundTruth gt = ReadGroundTruth(ReadCapture(so.out));
  const std::string seq = ss.sequences[0].name, cam = ss.rig[3].name;
  const std::vector<PersonTrack> tracks = ReadCapture(so.out).LoadPeople(0, 3);
  const std::vector<int>& labels = gt.track_people.at(seq).at(cam);
  JointArray other(ss.sequences[0].poses3d_world.frames, kNumJoints, 3, std::nanf(""));
  for (int64_t f = 0; f < other.frames; ++f)
    for (int j = 0; j < kNumJoints; ++j) other(f, j, 2) = 0.f;
  size_t i = 0;
  for (const PersonTrack& t : tracks)
    for (int64_t r = 0; r < t.kp2d_px.frames; ++r, ++i)
      if (labels[i] == 1)
        std::copy(t.kp2d_px.at(r, 0), t.kp2d_px.at(r, 0) + 3 * kNumJoints, other.at(t.first_row + r, 0));
  WriteJointArray(so.out + "/" + seq + "/" + cam + ".npy", other);
  const CalibrateResult wrong = RunCalibrateImpl(co);
  bool said = false;
  for (const std::string& w : wrong.calib.warnings)
    said = said || (w.find("camera " + cam) != std::string::npos && w.find("main pick") != std::string::npos);
  EXPECT_TRUE(said);
  err.clear();
  for (int a = 0; a < 4; ++a)
    for (int b = a + 1; b < 4; ++b) err.push_back(RelativeRotationErrorDeg(wrong.rig.cameras, ss.rig, a, b));
  EXPECT_LT(*std::max_element(err.begin(), err.end()), 0.3);
}

}  // namespace
}  // namespace tripose
