#include "tripose/pipeline/synth.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/core/skeleton.h"
#include "tripose/io/capture.h"

namespace tripose {
namespace {

const std::string kCmu = std::string(TRIPOSE_SHARED_DIR) + "/data/cmu";

std::string TempDir(const std::string& name) {
  const std::string d = (std::filesystem::temp_directory_path() / ("tripose_synth_cmd_test_" + name)).string();
  std::filesystem::remove_all(d);
  return d;
}

TEST(SynthCommand, BuiltinMotionsOnTheH36mRig) {
  SynthOptions o;
  o.builtin = {"walk", "jog"};
  o.motions = {"builtin:squat"};
  o.builtin_seconds = 4;
  o.rig = "h36m:S1";
  o.synth.noise_px = 5;
  o.synth.outlier_fraction = 0.02;
  o.synth.fps = 25;
  o.out = TempDir("builtin");
  const SynthSummary s = RunSynthImpl(o);
  std::printf("%s", s.BriefReport().c_str());
  const Capture cap = ReadCapture(o.out);
  ASSERT_EQ(cap.sequences.size(), 3u);
  EXPECT_EQ(cap.sequences[0].name, "builtin_squat");  // --motion first, then --builtin
  EXPECT_EQ(cap.sequences[1].name, "builtin_walk");
  EXPECT_EQ(cap.sequences[2].name, "builtin_jog");
  EXPECT_EQ(cap.fps, 25.0);
  EXPECT_EQ(cap.sequences[1].frames, 100);  // 4 s at 25 fps, from 200 frames at 50 fps
  ASSERT_EQ(cap.cameras.size(), 4u);
  EXPECT_EQ(cap.cameras[0].name, "54138969");
  EXPECT_NEAR(cap.cameras[0].dist[0], -0.20709891617298126, 1e-15);
  EXPECT_TRUE(cap.has_ground_truth);
  const GroundTruth gt = ReadGroundTruth(cap);
  EXPECT_EQ(gt.cameras.size(), 4u);
  EXPECT_EQ(gt.poses3d_world.size(), 3u);
  // Noise level as asked.
  EXPECT_NEAR(s.stats.CleanNoiseStdPx(), 5.0, 0.5);
  EXPECT_NEAR(static_cast<double>(s.stats.outliers_swap + s.stats.outliers_uniform) / s.stats.Visible(), 0.02, 0.006);
  // Different subjects per sequence.
  const JointArray& w = gt.poses3d_world.at("builtin_walk");
  const JointArray& j = gt.poses3d_world.at("builtin_jog");
  auto thigh = [](const JointArray& a) {
    return Eigen::Vector3d(a(0, kLHip, 0) - a(0, kLKnee, 0), a(0, kLHip, 1) - a(0, kLKnee, 1),
                           a(0, kLHip, 2) - a(0, kLKnee, 2))
        .norm();
  };
  EXPECT_NE(thigh(w), thigh(j));
  // The person stays in view: no warning, and the report says so.
  EXPECT_TRUE(s.warnings.empty());
  const Json report = ReadJsonFile(o.out + "/synth_report.json");
  ASSERT_EQ(report["sequences"].size(), 3u);
  EXPECT_LT(report["sequences"][1]["out_of_view_fraction"].get<double>(), kSynthOutOfViewWarn);
  EXPECT_TRUE(report["warnings"].empty());
}

// A rig the person walks out of (a ring of 1.2 m radius around a walk of
// 1.2-2 m radius): most keypoints are out of view, and synth says so in its
// summary and in synth_report.json.
TEST(SynthCommand, WarnsWhenThePersonLeavesTheRig) {
  SynthOptions o;
  o.builtin = {"walk"};
  o.builtin_seconds = 4;
  o.rig = "ring:4";
  o.ring.radius_m = 1.2;
  o.out = TempDir("out_of_view");
  const SynthSummary s = RunSynthImpl(o);
  ASSERT_EQ(s.warnings.size(), 1u);
  EXPECT_NE(s.warnings[0].find("builtin_walk"), std::string::npos) << s.warnings[0];
  EXPECT_NE(s.warnings[0].find("out of view"), std::string::npos) << s.warnings[0];
  const Json report = ReadJsonFile(o.out + "/synth_report.json");
  EXPECT_GT(report["sequences"][0]["out_of_view_fraction"].get<double>(), kSynthOutOfViewWarn);
  ASSERT_EQ(report["warnings"].size(), 1u);
}

// Mocap files end to end: the CMU 01_01 take as AMC and as BVH (T-pose
// skipped), resampled to 50 fps, in a ring; the written ground truths agree
// on the legs, and the zero-noise 2D is the projection of the written 3D.
TEST(SynthCommand, CmuFilesIntoARing) {
  const std::string amc = kCmu + "/asf_amc/01_01.amc", bvh = kCmu + "/bvh/01_01_mb.bvh";
  if (!PathExists(amc) || !PathExists(bvh)) GTEST_SKIP() << "shared data absent: " << kCmu;
  SynthOptions amc_o;
  amc_o.motions = {amc};
  amc_o.rig = "ring:3";
  amc_o.ring.radius_m = 5;
  amc_o.synth.fps = 50;
  amc_o.synth.max_frames = 300;
  amc_o.out = TempDir("cmu_amc");
  RunSynthImpl(amc_o);
  SynthOptions bvh_o = amc_o;
  bvh_o.motions = {bvh, bvh};
  bvh_o.load.skip_frames = 1;
  bvh_o.out = TempDir("cmu_bvh");
  RunSynthImpl(bvh_o);
  const Capture ca = ReadCapture(amc_o.out), cb = ReadCapture(bvh_o.out);
  ASSERT_EQ(ca.sequences.size(), 1u);
  ASSERT_EQ(cb.sequences.size(), 2u);
  EXPECT_EQ(ca.sequences[0].name, "01_01");
  EXPECT_EQ(cb.sequences[0].name, "01_01_mb");
  EXPECT_EQ(cb.sequences[1].name, "01_01_mb_2");
  EXPECT_EQ(ca.sequences[0].frames, 300);
  const JointArray pa = ReadGroundTruth(ca).poses3d_world.at("01_01");
  const GroundTruth gb = ReadGroundTruth(cb);
  const JointArray& pb = gb.poses3d_world.at("01_01_mb");
  double worst = 0;
  for (int64_t f = 0; f < pa.frames; ++f)
    for (int jnt : {kRHip, kRKnee, kRFoot, kLHip, kLKnee, kLFoot})
      for (int c = 0; c < 3; ++c)
        worst = std::max<double>(worst, std::abs((pa(f, jnt, c) - pa(f, kHip, c)) - (pb(f, jnt, c) - pb(f, kHip, c))));
  EXPECT_LT(worst, 1e-3);
  double worst_px = 0;
  for (size_t c = 0; c < cb.cameras.size(); ++c) {
    const Camera& cam = gb.cameras.at(cb.cameras[c].name);
    const JointArray kp = cb.LoadKeypoints(0, static_cast<int>(c));
    for (int64_t f = 0; f < kp.frames; ++f)
      for (int jnt = 0; jnt < kNumJoints; ++jnt) {
        if (kp(f, jnt, 2) <= 0) continue;
        const Eigen::Vector2d uv = cam.Project({pb(f, jnt, 0), pb(f, jnt, 1), pb(f, jnt, 2)});
        worst_px = std::max({worst_px, std::abs(double(float(uv.x())) - kp(f, jnt, 0)),
                             std::abs(double(float(uv.y())) - kp(f, jnt, 1))});
      }
  }
  EXPECT_LE(worst_px, 1e-6);
}

TEST(SynthCommand, BadOptionsThrow) {
  SynthOptions o;
  o.out = TempDir("bad");
  EXPECT_THROW(RunSynthImpl(o), Error);  // nothing to synthesize
  o.builtin = {"moonwalk"};
  EXPECT_THROW(RunSynthImpl(o), Error);
  o.builtin = {"walk"};
  o.rig = "h36m:S42";
  try {
    RunSynthImpl(o);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("h36m:S42"), std::string::npos) << e.what();
  }
  o.rig = "ring:4";
  o.motions = {"/nonexistent/clip.bvh"};
  EXPECT_THROW(RunSynthImpl(o), Error);
  o.motions.clear();
  o.out.clear();
  EXPECT_THROW(RunSynthImpl(o), Error);
}

}  // namespace
}  // namespace tripose
