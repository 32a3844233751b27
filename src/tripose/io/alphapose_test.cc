#include "tripose/io/alphapose.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"

namespace tripose {
namespace {

namespace fs = std::filesystem;

const std::string kFixtures = std::string(TRIPOSE_SOURCE_DIR) + "/tests/fixtures/import";

std::vector<float> RawEntry(const std::string& file, size_t entry) {
  const Json j = ReadJsonFile(file);
  std::vector<float> kp;
  for (const Json& v : j[entry]["keypoints"]) kp.push_back(v.get<float>());
  return kp;
}

TEST(AlphaPose, Coco17FixtureFramesFromFileNamesAndClampedConfidences) {
  const std::string file = kFixtures + "/alphapose_coco17.json";
  const KeypointTrack t = ReadAlphaPose(file);
  EXPECT_EQ(t.format, KeypointFormat::kCoco17);
  EXPECT_EQ(t.frame_numbers, (std::vector<int64_t>{0, 1, 3}));  // "2.jpg" had nobody: no row
  ASSERT_EQ(t.kp2d_px.frames, 3);
  const auto kp0 = RawEntry(file, 0);
  // COCO-17: RKnee 14, LWrist 9; confidences above 1 are clamped.
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kRKnee, 0), kp0[3 * 14]);
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kRKnee, 1), kp0[3 * 14 + 1]);
  ASSERT_GT(kp0[3 * 14 + 2], 1.f);
  EXPECT_EQ(t.kp2d_px(0, kRKnee, 2), 1.f);
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kLWrist, 0), kp0[3 * 9]);
  // Frame 1: the main person is entry 2 (entry 1 is a small bystander).
  const auto kp2 = RawEntry(file, 2);
  EXPECT_FLOAT_EQ(t.kp2d_px(1, kLKnee, 0), kp2[3 * 13]);
  EXPECT_EQ(t.stats.multi_person_frames, 1);
  // Frame 3: no eyes, head from the ears or nose (still present).
  EXPECT_GT(t.kp2d_px(2, kHead, 2), 0.f);
  EXPECT_LT(t.kp2d_px(2, kHead, 1), t.kp2d_px(2, kNeck, 1));
}

TEST(AlphaPose, Halpe26FixtureUsesHeadNeckHip) {
  const std::string file = kFixtures + "/alphapose_halpe26.json";
  const KeypointTrack t = ReadAlphaPose(file);
  EXPECT_EQ(t.format, KeypointFormat::kHalpe26);
  EXPECT_EQ(t.frame_numbers, (std::vector<int64_t>{10, 11}));
  const auto kp0 = RawEntry(file, 0);
  // HALPE-26: Head 17, Neck 18, Hip 19.
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kHead, 0), kp0[3 * 17]);
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kHead, 1), kp0[3 * 17 + 1]);
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kThorax, 1), kp0[3 * 18 + 1]);
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kHip, 1), kp0[3 * 19 + 1]);
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kHip, 2), kp0[3 * 19 + 2]);
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kRFoot, 0), kp0[3 * 16]);
  // Frame 11 has no Head: estimated, above the nose.
  const auto kp1 = RawEntry(file, 1);
  EXPECT_EQ(kp1[3 * 17 + 2], 0.f);
  EXPECT_GT(t.kp2d_px(1, kHead, 2), 0.f);
  EXPECT_LT(t.kp2d_px(1, kHead, 1), t.kp2d_px(1, kNeck, 1));
  // Forcing COCO-17 on a 26-keypoint file is an error.
  KeypointResultsOptions o;
  o.format = "coco17";
  EXPECT_THROW(ReadAlphaPose(file, o), Error);
}

std::string TempFile(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("tripose_alphapose_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return (d / name).string();
}

void ExpectOneLineError(const std::string& text, const std::string& what) {
  const std::string file = TempFile("alphapose-results.json");
  WriteFileAtomic(file, text);
  try {
    ReadAlphaPose(file);
    ADD_FAILURE() << "no error for " << what;
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(file), std::string::npos) << what << ": " << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << what << ": " << m;
  }
}

TEST(AlphaPose, MalformedFilesGiveOneLineErrorsNamingTheFile) {
  const std::string good = ReadFile(kFixtures + "/alphapose_coco17.json");
  for (size_t cut : {size_t{0}, size_t{2}, good.size() / 5, good.size() / 2, good.size() - 2})
    ExpectOneLineError(good.substr(0, cut), "truncated at " + std::to_string(cut));
  ExpectOneLineError("[]", "empty list");
  ExpectOneLineError(R"({"people":[]})", "an OpenPose file");
  ExpectOneLineError(R"([{"image_id":"0.jpg","keypoints":[1,2,3,4]}])", "not a multiple of 3");
  ExpectOneLineError(R"([{"image_id":"0.jpg","keypoints":[1,2,3]}])", "1 keypoint");
  ExpectOneLineError(R"([{"keypoints":[1,2,3]}])", "no image_id");
  ExpectOneLineError(R"([{"image_id":1.5,"keypoints":[1,2,3]}])", "float image_id");
  std::string k17 = "[";
  for (int i = 0; i < 51; ++i) k17 += (i ? "," : "") + std::string("1");
  k17 += "]";
  ExpectOneLineError(R"([{"image_id":"0.jpg","keypoints":)" + k17 + R"(},{"image_id":1,"keypoints":)" + k17 + "}]",
                     "mixed id types");
  ExpectOneLineError(
      R"([{"image_id":"a.jpg","keypoints":)" + k17 + R"(},{"image_id":"b.jpg","keypoints":)" + k17 + "}]",
      "ids without frame numbers");
  ExpectOneLineError(R"([{"image_id":"0.jpg","keypoints":"x"}])", "keypoints a string");
  ExpectOneLineError(R"([{"image_id":"0.jpg","keypoints":)" + k17 + R"(,"score":"high"}])", "score a string");
  fs::remove_all(fs::path(TempFile("x")).parent_path());
}

}  // namespace
}  // namespace tripose
