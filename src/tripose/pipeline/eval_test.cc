#include "tripose/pipeline/eval.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include <gtest/gtest.h>

#include "tripose/calib/synthetic_scene.h"
#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/io/capture.h"

namespace tripose {
namespace {

// A capture with ground truth and two sequences ("walk" of `frames` frames,
// "one" of 1 frame), and a TRIANG_DIR holding the exact poses in camera 0's frame.
struct EvalFixture {
  std::string root, cap, pred;
  SyntheticScene scene;
};

EvalFixture MakeFixture(const std::string& name, int64_t frames) {
  EvalFixture fx;
  const std::string root =
      (std::filesystem::temp_directory_path() / ("tripose_eval_" + name + "_" + std::to_string(::getpid()))).string();
  std::filesystem::remove_all(root);
  fx.root = root;
  fx.cap = JoinPath(root, "cap");
  fx.pred = JoinPath(root, "tri");
  SyntheticSceneOptions so;
  so.frames = frames;
  fx.scene = MakeSyntheticScene(so);
  Capture cap;
  for (const Camera& c : fx.scene.cameras) {
    Camera k = c;
    k.cam_from_world_R.setIdentity();
    k.cam_from_world_t.setZero();
    cap.cameras.push_back(k);
  }
  CaptureSequence walk, one;
  walk.name = "walk";
  walk.frames = frames;
  one.name = "one";
  one.frames = 1;
  cap.sequences = {walk, one};
  JointArray one_gt(1);
  std::copy(fx.scene.pose3d_world.data.begin(), fx.scene.pose3d_world.data.begin() + kNumJoints * 3,
            one_gt.data.begin());
  std::vector<JointArray> one_kp;
  for (const JointArray& a : fx.scene.sequence.kp2d_px) {
    JointArray b(1);
    std::copy(a.data.begin(), a.data.begin() + kNumJoints * 3, b.data.begin());
    one_kp.push_back(b);
  }
  GroundTruth gt;
  for (const Camera& c : fx.scene.cameras) gt.cameras[c.name] = c;
  gt.poses3d_world["walk"] = fx.scene.pose3d_world;
  gt.poses3d_world["one"] = one_gt;
  WriteCapture(fx.cap, cap, {fx.scene.sequence.kp2d_px, one_kp}, &gt);
  WriteJointArray(JoinPath(fx.pred, "walk/pose3d_world.npy"),
                  WorldToCamPoses(fx.scene.pose3d_world, fx.scene.cameras[0]));
  WriteJointArray(JoinPath(fx.pred, "one/pose3d_world.npy"), WorldToCamPoses(one_gt, fx.scene.cameras[0]));
  return fx;
}

TEST(EvalRobustness, ExactPredictionsIncludingAOneFrameSequence) {
  const EvalFixture fx = MakeFixture("exact", 20);
  EvalOptions o;
  o.pred = fx.pred;
  o.gt = fx.cap;
  o.quiet = true;
  const EvalResult r = RunEvalImpl(o);
  ASSERT_EQ(r.sequences.size(), 2u);
  for (const EvalSequenceResult& s : r.sequences) {
    EXPECT_LT(s.errors.mpjpe_mm, 0.01) << s.name;
    EXPECT_EQ(s.coverage, 1.0) << s.name;
  }
  EXPECT_EQ(r.sequences[1].name, "one");
  EXPECT_EQ(r.sequences[1].errors.frames, 1);
  EXPECT_EQ(r.overall.frames, 21);
  std::filesystem::remove_all(fx.root);
}

TEST(EvalRobustness, NanAndInfPredictionsAreSkippedFrames) {
  const EvalFixture fx = MakeFixture("naninf", 20);
  const std::string walk = JoinPath(fx.pred, "walk/pose3d_world.npy");
  JointArray p = ReadJointArray(walk, 3);
  p(3, 5, 0) = std::numeric_limits<float>::quiet_NaN();
  p(7, 0, 2) = std::numeric_limits<float>::infinity();
  p(9, 16, 1) = -std::numeric_limits<float>::infinity();
  WriteJointArray(walk, p);
  // Sequence "one": nothing predicted at all.
  WriteJointArray(JoinPath(fx.pred, "one/pose3d_world.npy"), JointArray(1, kNumJoints, 3, std::nanf("")));
  EvalOptions o;
  o.pred = fx.pred;
  o.gt = fx.cap;
  o.quiet = true;
  o.json_out = JoinPath(fx.pred, "eval.json");
  const EvalResult r = RunEvalImpl(o);
  ASSERT_EQ(r.sequences.size(), 2u);
  EXPECT_EQ(r.sequences[0].errors.frames, 17);
  EXPECT_EQ(r.sequences[0].errors.frames_skipped, 3);
  EXPECT_NEAR(r.sequences[0].coverage, 17.0 / 20.0, 1e-12);
  EXPECT_LT(r.sequences[0].errors.mpjpe_mm, 0.01);
  // The unscored sequence is NaN (null in JSON) and does not poison the overall figure.
  EXPECT_EQ(r.sequences[1].errors.frames, 0);
  EXPECT_TRUE(std::isnan(r.sequences[1].errors.mpjpe_mm));
  EXPECT_TRUE(std::isfinite(r.overall.mpjpe_mm));
  EXPECT_LT(r.overall.mpjpe_mm, 0.01);
  EXPECT_EQ(r.overall.frames, 17);
  EXPECT_EQ(r.overall.frames_skipped, 4);
  const Json j = ReadJsonFile(o.json_out);
  EXPECT_TRUE(j["sequences"][1]["mpjpe"].is_null());
  EXPECT_TRUE(j["overall"]["mpjpe"].is_number());
  // Nothing scorable anywhere: the overall figures are NaN, not 0 mm.
  o.seqs = {"one"};
  o.json_out.clear();
  const EvalResult none = RunEvalImpl(o);
  EXPECT_EQ(none.overall.frames, 0);
  EXPECT_TRUE(std::isnan(none.overall.mpjpe_mm));
  std::filesystem::remove_all(fx.root);
}

}  // namespace
}  // namespace tripose
