// Tests of `tripose merge` (RunMergeImpl): two synthetic captures on two
// different rigs, each triangulated with its own cameras, merged; the merged
// capture's keypoints, triangulation and rig equal the parts', a sequence is
// seen only by its own rig, and (with LibTorch) the training windows and a
// short weakly supervised run on the merged capture use each rig alone.
#include "tripose/pipeline/merge.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/joint_array.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"
#include "tripose/pipeline/synth.h"
#include "tripose/pipeline/synthetic_capture_testing.h"
#include "tripose/pipeline/triangulate.h"
#ifdef TRIPOSE_HAVE_TORCH
#include "tripose/learn/dataset.h"
#include "tripose/pipeline/train.h"
#endif

namespace tripose {
namespace {

namespace fs = std::filesystem;

class MergeTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = testing::FreshTempDir("merge", "parts");
    // Part a: 3 cameras on a ring; part b: 2 cameras placed at random. Both
    // triangulated with their true cameras (the merge does not care where
    // the cameras came from).
    MakePart("a", "ring:3", {"walk", "squat"}, 11);
    MakePart("b", "random:2", {"jog"}, 12);
    // Part c: a's takes, names and frame counts on another 3-camera rig
    // (camera names cam0-cam2 as a's): only the geometry tells them apart.
    MakePart("c", "random:3", {"walk", "squat"}, 13);
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }

  static void MakePart(const std::string& name, const std::string& rig, const std::vector<std::string>& motions,
                       uint64_t seed) {
    SynthOptions so;
    so.builtin = motions;
    so.builtin_seconds = 2;
    so.rig = rig;
    so.synth.noise_px = 2;
    so.synth.fps = 25;
    so.synth.seed = seed;
    so.out = Capture(name);
    RunSynthImpl(so);
    const tripose::Capture cap = ReadCapture(so.out);
    const GroundTruth gt = ReadGroundTruth(cap);
    RigFile rf;
    for (const Camera& c : cap.cameras) {
      Camera t = gt.cameras.at(c.name);
      rf.cameras.push_back(t);
    }
    WriteCamerasFile(Cameras(name), rf);
    TriangulateOptions t;
    t.capture_dir = so.out;
    t.cameras_path = Cameras(name);
    t.out_dir = Triang(name);
    t.progress = false;
    RunTriangulateImpl(t);
  }
  static std::string Capture(const std::string& n) { return JoinPath(root_, "cap_" + n); }
  static std::string Triang(const std::string& n) { return JoinPath(root_, "tri_" + n); }
  static std::string Cameras(const std::string& n) { return JoinPath(root_, "cameras_" + n + ".json"); }

  static MergeOptions Both(const std::string& out) {
    MergeOptions o;
    o.captures = {Capture("a"), Capture("b")};
    o.triangulations = {Triang("a"), Triang("b")};
    o.cameras = {Cameras("a"), Cameras("b")};
    o.names = {"ra", "rb"};
    o.out = JoinPath(root_, out);
    return o;
  }

  static std::string root_;
};

std::string MergeTest::root_;

bool SameArray(const JointArray& x, const JointArray& y) {
  if (x.frames != y.frames || x.data.size() != y.data.size()) return false;
  for (size_t i = 0; i < x.data.size(); ++i)
    if (!(x.data[i] == y.data[i] || (std::isnan(x.data[i]) && std::isnan(y.data[i])))) return false;
  return true;
}

TEST_F(MergeTest, EachSequenceKeepsItsOwnRigKeypointsAndTriangulation) {
  const MergeOptions o = Both("merged");
  const MergeSummary s = RunMergeImpl(o);
  std::printf("%s", s.BriefReport().c_str());
  EXPECT_EQ(s.cameras, 5);
  EXPECT_EQ(s.sequences, 3);
  EXPECT_TRUE(s.ground_truth && s.triangulation && s.rig);
  // Each triangulation lands on its own part's 2D (2 px noise).
  EXPECT_GT(s.worst_median_reprojection_px, 0.1);
  EXPECT_LT(s.worst_median_reprojection_px, 6.0);

  const tripose::Capture m = ReadCapture(o.out);
  const tripose::Capture a = ReadCapture(Capture("a")), b = ReadCapture(Capture("b"));
  ASSERT_EQ(m.cameras.size(), 5u);
  EXPECT_EQ(m.cameras[0].name, "ra_cam0");
  EXPECT_EQ(m.cameras[3].name, "rb_cam0");
  EXPECT_EQ(m.cameras[4].width, b.cameras[1].width);
  EXPECT_EQ(m.cameras[4].K, b.cameras[1].K);
  ASSERT_EQ(m.sequences.size(), 3u);
  EXPECT_EQ(m.sequences[0].name, "ra_builtin_walk");
  EXPECT_EQ(m.sequences[2].name, "rb_builtin_jog");
  EXPECT_EQ(m.fps, 25.0);
  // A sequence lists its own rig's cameras only; the others see nothing.
  EXPECT_EQ(m.sequences[0].keypoint_files.size(), 3u);
  EXPECT_EQ(m.sequences[2].keypoint_files.size(), 2u);
  EXPECT_EQ(m.sequences[2].keypoint_files.count("ra_cam0"), 0u);
  EXPECT_TRUE(SameArray(m.LoadKeypoints(0, 2), a.LoadKeypoints(0, 2)));
  EXPECT_TRUE(SameArray(m.LoadKeypoints(2, 4), b.LoadKeypoints(0, 1)));
  const JointArray unseen = m.LoadKeypoints(2, 0);
  ASSERT_EQ(unseen.frames, m.sequences[2].frames);
  for (int64_t f = 0; f < unseen.frames; ++f) EXPECT_EQ(unseen(f, 0, 2), 0.0f);
  // Triangulation: the per-camera poses, renamed, bit-identical.
  const JointArray ta = ReadJointArray(JoinPath(Triang("a"), "builtin_squat/cam1.pose3d_cam.npy"));
  const JointArray tm = ReadJointArray(JoinPath(o.out, "triangulation/ra_builtin_squat/ra_cam1.pose3d_cam.npy"));
  EXPECT_TRUE(SameArray(ta, tm));
  EXPECT_FALSE(PathExists(JoinPath(o.out, "triangulation/rb_builtin_jog/ra_cam0.pose3d_cam.npy")));
  EXPECT_FALSE(PathExists(JoinPath(o.out, "triangulation/rb_builtin_jog/pose3d_world.npy")));
  // Rig: each part's cameras as calibrated, renamed, in the capture's order.
  const RigFile rig = ReadCamerasFile(JoinPath(o.out, "cameras.json"));
  const RigFile rb = ReadCamerasFile(Cameras("b"));
  ASSERT_EQ(rig.cameras.size(), 5u);
  EXPECT_EQ(rig.cameras[4].name, "rb_cam1");
  EXPECT_EQ(rig.cameras[4].cam_from_world_R, rb.cameras[1].cam_from_world_R);
  EXPECT_TRUE(PathExists(JoinPath(o.out, "triangulation/cameras.json")));
  // Ground truth carried over (evaluation only).
  const GroundTruth g = ReadGroundTruth(m);
  EXPECT_EQ(g.cameras.size(), 5u);
  EXPECT_TRUE(SameArray(g.poses3d_world.at("rb_builtin_jog"), ReadGroundTruth(b).poses3d_world.at("builtin_jog")));
  // The merge again into the same folder replaces it as a whole.
  EXPECT_NO_THROW(RunMergeImpl(o));
}

TEST_F(MergeTest, RefusesWhatItCannotMergeHonestly) {
  auto fails = [](MergeOptions o, const std::string& needle) {
    try {
      RunMergeImpl(o);
      ADD_FAILURE() << "no error; expected one containing '" << needle << "'";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  MergeOptions o = Both("refused");
  o.names = {"x", "x"};
  fails(o, "twice");
  o = Both("refused");
  o.names = {"x"};
  fails(o, "1 --names for 2");
  o = Both("refused");
  o.triangulations.pop_back();
  fails(o, "1 --triangulation for 2");
  o = Both("refused");
  o.triangulations = {Triang("a"), Triang("a")};  // b's sequences are not in a's triangulation
  fails(o, "is missing");
  o = Both("refused");
  o.cameras = {Cameras("b"), Cameras("a")};  // b's cameras for a: cam0/cam1 exist, the lenses differ
  fails(o, "is it the calibration of this capture?");
  o = Both("refused");
  o.triangulations = {Triang("c"), Triang("b")};  // c's triangulation: a's names, cameras and frame counts
  fails(o, "does not project onto the 2D of camera 'cam0'");
  o = Both("refused");
  o.out = Capture("a");
  fails(o, "is the input capture");
  o = Both("refused");
  o.names = {"a/b", "c"};
  fails(o, "not a safe name");
  // Another frame rate.
  SynthOptions so;
  so.builtin = {"walk"};
  so.builtin_seconds = 1;
  so.rig = "ring:2";
  so.synth.fps = 30;
  so.out = JoinPath(root_, "cap_30fps");
  RunSynthImpl(so);
  o = Both("refused");
  o.captures[1] = so.out;
  o.triangulations.clear();
  o.cameras.clear();
  fails(o, "runs at 30 fps");
  EXPECT_FALSE(PathExists(JoinPath(root_, "refused/capture.json")));
  // More frames x cameras than a capture may hold: two parts of 2 cameras
  // and 700,000 frames each read back (1.4 M each), merged they would be
  // 1.4 M frames x 4 cameras. No keypoint files: nothing is loaded.
  const tripose::Capture small = ReadCapture(Capture("a"));
  for (const char* name : {"long1", "long2"}) {
    tripose::Capture big;
    big.fps = 25;
    big.cameras = {small.cameras[0], small.cameras[1]};
    CaptureSequence seq;
    seq.name = "long";
    seq.frames = 700000;
    big.sequences = {seq};
    WriteCapture(JoinPath(root_, name), big, {{JointArray(), JointArray()}});
    EXPECT_EQ(ReadCapture(JoinPath(root_, name)).sequences[0].keypoint_files.size(), 0u);
  }
  o = MergeOptions();
  o.captures = {JoinPath(root_, "long1"), JoinPath(root_, "long2")};
  o.out = JoinPath(root_, "refused");
  fails(o, "1400000 frames x 4 cameras = 5600000, more than the 5000000");
}

#ifdef TRIPOSE_HAVE_TORCH
TEST_F(MergeTest, TrainingWindowsAndLossesUseOneRigAtATime) {
  const MergeOptions o = Both("merged_train");
  RunMergeImpl(o);
  auto dataset = [](const std::string& cap, const std::string& tri, const std::string& cams,
                    const std::vector<std::string>& seqs) {
    WindowDatasetOptions d;
    d.capture_dir = cap;
    d.sequences = seqs;
    d.window = 9;
    d.triangulation_dir = tri;
    d.cameras_file = cams;
    d.filter = SampleFilter::kValidTarget;
    return WindowDataset(d);
  };
  const WindowDataset merged = dataset(o.out, JoinPath(o.out, "triangulation"), JoinPath(o.out, "cameras.json"),
                                       {"ra_builtin_walk", "ra_builtin_squat", "rb_builtin_jog"});
  const WindowDataset a =
      dataset(Capture("a"), Triang("a"), Cameras("a"), {"builtin_walk", "builtin_squat"});
  const WindowDataset b = dataset(Capture("b"), Triang("b"), Cameras("b"), {"builtin_jog"});
  ASSERT_EQ(merged.size(), a.size() + b.size());
  ASSERT_EQ(merged.num_views(), 5);
  // The report counts the cameras that give samples.
  const WindowDataset only_b = dataset(o.out, JoinPath(o.out, "triangulation"), JoinPath(o.out, "cameras.json"),
                                       {"rb_builtin_jog"});
  EXPECT_NE(only_b.BriefReport().find("2 of 5 camera(s)"), std::string::npos) << only_b.BriefReport();
  EXPECT_NE(merged.BriefReport().find(", 5 camera(s)"), std::string::npos) << merged.BriefReport();
  std::vector<int64_t> all(static_cast<size_t>(merged.size()));
  for (int64_t k = 0; k < merged.size(); ++k) all[static_cast<size_t>(k)] = k;
  const WindowBatch batch = merged.Batch(all);
  const WindowBatch ba = a.Batch([&] {
    std::vector<int64_t> v(static_cast<size_t>(a.size()));
    for (int64_t k = 0; k < a.size(); ++k) v[static_cast<size_t>(k)] = k;
    return v;
  }());
  int64_t checked = 0;
  for (int64_t k = 0; k < merged.size(); ++k) {
    const SampleRef& r = merged.sample(k);
    const bool part_b = r.sequence == 2;
    for (int v = 0; v < 5; ++v) {
      const bool own = part_b ? v >= 3 : v < 3;
      if (!own) {
        EXPECT_EQ(batch.view_present[k][v].item<float>(), 0.0f) << "sample " << k << " view " << v;
      }
    }
    if (!part_b) {
      // The same sample of part a alone: the same window, target and rotations.
      ASSERT_LT(k, a.size());
      EXPECT_TRUE(torch::equal(batch.kp2d[k], ba.kp2d[k]));
      EXPECT_TRUE(torch::equal(batch.target3d[k], ba.target3d[k]));
      EXPECT_TRUE(torch::allclose(batch.rot_i_to_v[k].slice(0, 0, 3), ba.rot_i_to_v[k], 1e-6, 1e-6));
      EXPECT_TRUE(torch::equal(batch.view_present[k].slice(0, 0, 3), ba.view_present[k]));
      ++checked;
    }
  }
  EXPECT_EQ(checked, a.size());

  // A short weakly supervised run on the merged capture: every loss finite.
  TrainCommandOptions t;
  t.capture = o.out;
  t.triangulation = JoinPath(o.out, "triangulation");
  t.train_seqs = {"ra_builtin_walk", "rb_builtin_jog"};
  t.val_seqs = {"ra_builtin_squat"};
  t.handle_signals = false;
  t.train.mode = ParseTrainMode("mv");
  t.train.model.window = 9;
  t.train.model.hidden = 32;
  t.train.model.num_blocks = 1;
  t.train.epochs = 1;
  t.train.max_steps_per_epoch = 8;
  t.train.batch = 16;
  t.train.threads = 1;
  t.train.out_dir = JoinPath(root_, "model");
  t.train.progress.style = ProgressOptions::Style::kSilent;
  const TrainResult r = RunTrainImpl(t);
  EXPECT_EQ(r.global_step, 8);
  ASSERT_EQ(r.step_losses.size(), 8u);
  for (double l : r.step_losses) EXPECT_TRUE(std::isfinite(l));
  EXPECT_TRUE(PathExists(JoinPath(t.train.out_dir, "best.pt")));
}
#endif

}  // namespace
}  // namespace tripose
