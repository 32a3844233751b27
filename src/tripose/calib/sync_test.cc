#include "tripose/calib/sync.h"

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "tripose/calib/self_calibration.h"
#include "tripose/calib/synthetic_scene.h"
#include "tripose/core/error.h"
#include "tripose/geometry/rotation.h"

namespace tripose {
namespace {

// A scene whose camera c is late by offsets[c] frames: its frame f shows
// the instant f - offsets[c] (ShiftSequences with the negated offsets).
MultiViewSequence Unsynchronised(const SyntheticScene& scene, const std::vector<double>& offsets) {
  std::vector<double> neg;
  for (double o : offsets) neg.push_back(-o);
  return ShiftSequences(std::vector<MultiViewSequence>{scene.sequence}, neg)[0];
}

SyntheticScene Scene(double noise_px, int64_t frames = 600) {
  SyntheticSceneOptions so;
  so.frames = frames;
  so.noise_px = noise_px;
  so.k1 = so.k2 = 0;
  return MakeSyntheticScene(so);
}

TEST(Sync, WholeFrameOffsetsAreRecoveredExactly) {
  const SyntheticScene scene = Scene(2.0);
  const std::vector<double> truth = {0, 23, -41, 60};
  const MultiViewSequence seq = Unsynchronised(scene, truth);
  const std::vector<NormalizedSequence> norm = NormalizeSequences(scene.cameras, {seq});
  SyncOptions o;
  o.fps = 50;
  const SyncResult r = EstimateTimeOffsets(scene.cameras, norm, o);
  std::printf("[ %s ]\n", r.BriefReport().c_str());
  ASSERT_EQ(r.offset_frames.size(), 4u);
  for (int c = 0; c < 4; ++c) {
    EXPECT_TRUE(r.determined[c]) << c;
    EXPECT_EQ(r.offset_frames[c], truth[c]) << "camera " << c;
  }
  EXPECT_EQ(r.max_shift, 100);
  EXPECT_TRUE(r.warnings.empty());
  EXPECT_TRUE(r.AnyOffset());
}

// A session with a short trial beside a long one: the search range follows
// the long one (it was limited by the shortest sequence, 6 frames here).
TEST(Sync, AShortSequenceDoesNotNarrowTheSearch) {
  const SyntheticScene scene = Scene(2.0);
  const std::vector<double> truth = {0, 23, -41, 30};
  MultiViewSequence longer = Unsynchronised(scene, truth), shorter = longer;
  shorter.name = "static";
  for (JointArray& a : shorter.kp2d_px) {
    a.frames = 12;
    a.data.resize(static_cast<size_t>(12) * kNumJoints * 3);
  }
  const std::vector<NormalizedSequence> norm = NormalizeSequences(scene.cameras, {longer, shorter});
  SyncOptions o;
  o.fps = 50;
  const SyncResult r = EstimateTimeOffsets(scene.cameras, norm, o);
  EXPECT_EQ(r.max_shift, 100);
  for (int c = 0; c < 4; ++c) EXPECT_EQ(r.offset_frames[c], truth[c]) << "camera " << c;
}

TEST(Sync, SubFrameOffsetsWithTheRig) {
  const SyntheticScene scene = Scene(2.0);
  const std::vector<double> truth = {0, 7.3, -12.6, 0.45};
  const MultiViewSequence seq = Unsynchronised(scene, truth);
  SelfCalibrationOptions o;
  o.sync_mode = SyncMode::kAuto;
  o.sync.fps = 50;
  const SelfCalibrationResult r = SelfCalibrate(scene.cameras, {seq}, o);
  ASSERT_TRUE(r.synced);
  std::printf("[ %s ]\n", r.sync.BriefReport().c_str());
  for (int c = 0; c < 4; ++c) {
    EXPECT_NEAR(r.cameras[c].time_offset_frames, truth[c], 0.1) << "camera " << c;
    EXPECT_NEAR(r.sync.offset_frames[c], truth[c], 0.1) << "camera " << c;
  }
  EXPECT_TRUE(r.sync.subframe);
  EXPECT_TRUE(r.Summary().contains("sync"));
  // The rig from the aligned keypoints is as good as from synchronised ones.
  double worst = 0;
  for (size_t a = 0; a < 4; ++a)
    for (size_t b = a + 1; b < 4; ++b)
      worst = std::max(worst, RotationErrorDeg(r.cameras[b].cam_from_world_R * r.cameras[a].cam_from_world_R.transpose(),
                                               scene.cameras[b].cam_from_world_R *
                                                   scene.cameras[a].cam_from_world_R.transpose()));
  EXPECT_LT(worst, 0.2);
}

TEST(Sync, SynchronisedCamerasGetZero) {
  const SyntheticScene scene = Scene(2.0, 400);
  const std::vector<NormalizedSequence> norm = NormalizeSequences(scene.cameras, {scene.sequence});
  SyncOptions o;
  const SyncResult r = EstimateTimeOffsets(scene.cameras, norm, o);
  for (double v : r.offset_frames) EXPECT_EQ(v, 0.0);
  EXPECT_FALSE(r.AnyOffset());
}

// A person who does not move: every shift fits; the offsets cannot be
// measured, and the result says so instead of guessing.
TEST(Sync, AStaticPoseIsNotMeasuredAndSaid) {
  SyntheticScene scene = Scene(1.0, 300);
  for (int c = 0; c < 4; ++c) {
    JointArray& a = scene.sequence.kp2d_px[c];
    for (int64_t f = 1; f < a.frames; ++f)
      for (int j = 0; j < kNumJoints; ++j)
        for (int k = 0; k < 3; ++k) a(f, j, k) = a(0, j, k);
  }
  const std::vector<NormalizedSequence> norm = NormalizeSequences(scene.cameras, {scene.sequence});
  SyncOptions o;
  const SyncResult r = EstimateTimeOffsets(scene.cameras, norm, o);
  std::printf("[ static pose: %s ]\n", r.ToJson(scene.cameras)["pairs"].dump().c_str());
  for (int c = 1; c < 4; ++c) {
    EXPECT_FALSE(r.determined[c]);
    EXPECT_EQ(r.offset_frames[c], 0.0);
  }
  ASSERT_EQ(r.warnings.size(), 1u);  // one warning naming the three cameras
  EXPECT_NE(r.warnings[0].find("cameras 'cam1', 'cam2', 'cam3'"), std::string::npos) << r.warnings[0];
  EXPECT_NE(r.warnings[0].find("could not be measured"), std::string::npos) << r.warnings[0];
}

TEST(Sync, ShiftSequencesInterpolatesAndMarksTheEdgesMissing) {
  MultiViewSequence s;
  s.name = "s";
  for (int c = 0; c < 2; ++c) {
    JointArray a(5, kNumJoints, 3, 0.f);
    for (int64_t f = 0; f < 5; ++f)
      for (int j = 0; j < kNumJoints; ++j) {
        a(f, j, 0) = static_cast<float>(10 * f);
        a(f, j, 1) = 1.f;
        a(f, j, 2) = 0.9f;
      }
    s.kp2d_px.push_back(a);
  }
  s.kp2d_px[1](2, 0, 2) = 0.f;  // one missing detection
  s.kp2d_px[1](2, 0, 0) = std::numeric_limits<float>::quiet_NaN();
  const MultiViewSequence t = ShiftSequences(std::vector<MultiViewSequence>{s}, {0.0, 1.5})[0];
  EXPECT_EQ(t.kp2d_px[0].data, s.kp2d_px[0].data);  // camera 0 untouched
  const JointArray& b = t.kp2d_px[1];
  EXPECT_FLOAT_EQ(b(0, 1, 0), 15.f);  // frame 0 <- 1.5
  EXPECT_FLOAT_EQ(b(2, 1, 0), 35.f);  // frame 2 <- 3.5
  EXPECT_EQ(b(3, 1, 2), 0.f);         // 4.5: past the end
  EXPECT_TRUE(std::isnan(b(3, 1, 0)));
  EXPECT_EQ(b(0, 0, 2), 0.f);  // 1.5 needs frame 2, missing for joint 0
  EXPECT_EQ(b(1, 0, 2), 0.f);  // 2.5 too
  EXPECT_FLOAT_EQ(b(2, 0, 0), 35.f);
  EXPECT_THROW(ShiftSequences(std::vector<MultiViewSequence>{s}, {0.0}), Error);
}

TEST(Sync, BadOptionsThrow) {
  SyncOptions o;
  o.fps = 0;
  EXPECT_THROW(o.Check(), Error);
  o = SyncOptions();
  o.min_contrast = 1.5;
  EXPECT_THROW(o.Check(), Error);
  o = SyncOptions();
  o.max_offset_s = -1;
  EXPECT_THROW(o.Check(), Error);
  EXPECT_THROW(ParseSyncMode("sometimes", "--sync"), Error);
}

}  // namespace
}  // namespace tripose
