#include "tripose/io/detections.h"

#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tripose/core/error.h"

namespace tripose {
namespace {

TEST(FrameNumbers, PicksTheVaryingDigitGroup) {
  EXPECT_EQ(FrameNumbersFromNames({"cam01.0000", "cam01.0007", "cam01.0010"}, "d"), (std::vector<int64_t>{0, 7, 10}));
  EXPECT_EQ(FrameNumbersFromNames({"cam2_000000000012_keypoints", "cam2_000000000003_keypoints"}, "d"),
            (std::vector<int64_t>{12, 3}));
  // The varying group is not the last one.
  EXPECT_EQ(FrameNumbersFromNames({"f5_cam1", "f6_cam1", "f7_cam1"}, "d"), (std::vector<int64_t>{5, 6, 7}));
  // Different group counts: last group of each.
  EXPECT_EQ(FrameNumbersFromNames({"8", "frame_9", "x1_10"}, "d"), (std::vector<int64_t>{8, 9, 10}));
  EXPECT_EQ(FrameNumbersFromNames({"only"}, "d"), (std::vector<int64_t>{0}));
  EXPECT_EQ(FrameNumbersFromNames({"a42"}, "d"), (std::vector<int64_t>{42}));
}

TEST(FrameNumbers, RejectsAmbiguousNamesWithOneLine) {
  for (const std::vector<std::string>& names :
       {std::vector<std::string>{"a1", "b1"}, std::vector<std::string>{"x", "y"}, std::vector<std::string>{"1", "01"},
        std::vector<std::string>{"f1", "f12345678901234567"}}) {
    try {
      FrameNumbersFromNames(names, "/data/cam1");
      ADD_FAILURE() << "no error for " << names[0] << ", " << names[1];
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("/data/cam1"), std::string::npos) << m;
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    }
  }
}

TEST(PersonBox, BoxAndIoU) {
  // Two keypoints present, one missing (confidence 0), one NaN.
  const std::vector<float> kp = {10, 20, 0.5f, 30, 60, 0.4f, 1000, 1000, 0.f, NAN, 5, 0.9f};
  const Box b = PersonBox(kp);
  ASSERT_TRUE(b.valid);
  EXPECT_EQ(b.x0, 10);
  EXPECT_EQ(b.x1, 30);
  EXPECT_EQ(b.y0, 20);
  EXPECT_EQ(b.y1, 60);
  EXPECT_DOUBLE_EQ(b.Area(), 800);
  Box c;
  c.x0 = 20, c.x1 = 40, c.y0 = 20, c.y1 = 60, c.valid = true;
  EXPECT_NEAR(BoxIoU(b, c), 400.0 / 1200.0, 1e-12);
  EXPECT_EQ(BoxIoU(b, Box{}), 0.0);
  EXPECT_FALSE(PersonBox({1, 2, 0.f}).valid);
}

// A COCO-17 person as a box of keypoints: keypoint i on a vertical line at
// x = cx, from y = top to y = top + height, all with confidence `conf`.
PersonDetection Stick(double cx, double top, double height, double width, float conf) {
  PersonDetection p;
  for (int i = 0; i < 17; ++i) {
    p.kp.push_back(static_cast<float>(cx + (i % 2 ? 0.5 : -0.5) * width));
    p.kp.push_back(static_cast<float>(top + height * i / 16.0));
    p.kp.push_back(conf);
  }
  return p;
}

TEST(SelectMainPerson, LargestTimesConfidenceThenContinuity) {
  std::vector<DetectionFrame> frames(4);
  for (int f = 0; f < 4; ++f) frames[f].frame_number = 10 + f;
  // Frame 10: A (200x400, conf 0.8) vs a bystander B (100x200, conf 1.0): A.
  frames[0].people = {Stick(800, 100, 200, 100, 1.0f), Stick(300, 100, 400, 200, 0.8f)};
  // Frame 11: B has moved close and is 10% larger than A, A stays put: with
  // continuity A is kept, without it B would win.
  frames[1].people = {Stick(700, 100, 420, 210, 0.8f), Stick(302, 100, 400, 200, 0.8f)};
  // Frame 12: nobody.
  // Frame 13: only B.
  frames[3].people = {Stick(700, 100, 420, 210, 0.8f)};
  PersonSelectOptions opt;
  KeypointTrack t = SelectMainPerson(frames, KeypointFormat::kCoco17, opt, "test");
  ASSERT_EQ(t.kp2d_px.frames, 4);
  EXPECT_EQ(t.frame_numbers, (std::vector<int64_t>{10, 11, 12, 13}));
  // H36M RHip = COCO 12 (even index -> x = cx - width/2).
  EXPECT_NEAR(t.kp2d_px(0, kRHip, 0), 300 - 100, 1e-4);
  EXPECT_NEAR(t.kp2d_px(1, kRHip, 0), 302 - 100, 1e-4);
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_TRUE(std::isnan(t.kp2d_px(2, j, 0)));
    EXPECT_EQ(t.kp2d_px(2, j, 2), 0.f);
  }
  EXPECT_NEAR(t.kp2d_px(3, kRHip, 0), 700 - 105, 1e-4);
  EXPECT_EQ(t.stats.frames, 4);
  EXPECT_EQ(t.stats.frames_with_person, 3);
  EXPECT_EQ(t.stats.multi_person_frames, 2);
  EXPECT_EQ(t.stats.jumps, 1);  // frame 13 jumps to B (within max_gap of frame 11)
  EXPECT_NEAR(t.stats.joints_present, 3.0 / 4.0, 1e-12);
  EXPECT_NEAR(t.stats.mean_confidence, 0.8, 1e-6);

  opt.continuity = 0;
  t = SelectMainPerson(frames, KeypointFormat::kCoco17, opt, "test");
  EXPECT_NEAR(t.kp2d_px(1, kRHip, 0), 700 - 105, 1e-4);
}

TEST(SelectMainPerson, RejectsBadInput) {
  std::vector<DetectionFrame> frames(2);
  frames[0].frame_number = 3;
  frames[1].frame_number = 3;
  EXPECT_THROW(SelectMainPerson(frames, KeypointFormat::kCoco17, {}, "x"), Error);
  frames[1].frame_number = 4;
  frames[1].people = {Stick(1, 1, 1, 1, 1.f)};
  EXPECT_THROW(SelectMainPerson(frames, KeypointFormat::kHalpe26, {}, "x"), Error);  // 17 keypoints, not 26
  PersonSelectOptions bad;
  bad.min_confidence = -0.1f;
  EXPECT_THROW(bad.Check(), Error);
}

}  // namespace
}  // namespace tripose
