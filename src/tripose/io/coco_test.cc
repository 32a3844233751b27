#include "tripose/io/coco.h"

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

TEST(CocoResults, FixtureOrderedByImageIdPersonsOnly) {
  const std::string file = kFixtures + "/coco_results.json";
  const KeypointTrack t = ReadCocoResults(file);
  EXPECT_EQ(t.format, KeypointFormat::kCoco17);
  EXPECT_EQ(t.frame_numbers, (std::vector<int64_t>{5, 6, 8}));
  const Json j = ReadJsonFile(file);
  auto raw = [&](int entry, int i, int c) { return j[entry]["keypoints"][3 * i + c].get<float>(); };
  // Row 0 is image 5 (entry 1), row 1 image 6 (entry 0): the larger entry 2
  // is category 2, not a person, and is skipped.
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kRHip, 0), raw(1, 12, 0));
  EXPECT_FLOAT_EQ(t.kp2d_px(1, kRHip, 0), raw(0, 12, 0));
  EXPECT_FLOAT_EQ(t.kp2d_px(1, kRHip, 2), raw(0, 12, 2));
  EXPECT_EQ(t.stats.multi_person_frames, 0);
  // Pelvis = mid-hips with the smaller confidence.
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kHip, 0), 0.5f * (raw(1, 11, 0) + raw(1, 12, 0)));
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kHip, 2), std::min(raw(1, 11, 2), raw(1, 12, 2)));
  // Image 8 lacks LShoulder: no thorax, hence no spine; the head estimates
  // need the thorax too.
  for (int joint : {kLShoulder, kThorax, kSpine, kHead}) {
    EXPECT_TRUE(std::isnan(t.kp2d_px(2, joint, 0))) << H36mJointNames()[joint];
    EXPECT_EQ(t.kp2d_px(2, joint, 2), 0.f) << H36mJointNames()[joint];
  }
  EXPECT_GT(t.kp2d_px(2, kRShoulder, 2), 0.f);
}

TEST(CocoResults, AnnotationFileAndFormatChecks) {
  const std::string d = (fs::temp_directory_path() / ("tripose_coco_" + std::to_string(::getpid()))).string();
  fs::create_directories(d);
  // A COCO annotation file: {"annotations": [...]} with visibility flags.
  Json ann;
  ann["images"] = Json::array();
  ann["annotations"] = Json::array();
  for (int id : {3, 1}) {
    Json a;
    a["image_id"] = id;
    a["category_id"] = 1;
    a["keypoints"] = Json::array();
    for (int i = 0; i < 17; ++i) a["keypoints"].insert(a["keypoints"].end(), {10.0 * i + id, 20.0 * i, 2});
    ann["annotations"].push_back(a);
  }
  WriteJsonFile(d + "/ann.json", ann);
  const KeypointTrack t = ReadCocoResults(d + "/ann.json");
  EXPECT_EQ(t.frame_numbers, (std::vector<int64_t>{1, 3}));
  EXPECT_FLOAT_EQ(t.kp2d_px(1, kRKnee, 0), 140 + 3);
  EXPECT_EQ(t.kp2d_px(1, kRKnee, 2), 1.f);  // visibility 2 clamps to 1
  // HALPE-26 is not COCO: an error naming the file.
  try {
    ReadCocoResults(kFixtures + "/alphapose_halpe26.json");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("alphapose_halpe26.json"), std::string::npos) << m;
    EXPECT_NE(m.find("26 keypoints"), std::string::npos) << m;
  }
  KeypointResultsOptions o;
  o.format = "halpe26";
  EXPECT_THROW(ReadCocoResults(kFixtures + "/coco_results.json", o), Error);
  fs::remove_all(d);
}

TEST(CocoResults, MalformedFilesGiveOneLineErrorsNamingTheFile) {
  const std::string d = (fs::temp_directory_path() / ("tripose_coco_bad_" + std::to_string(::getpid()))).string();
  fs::create_directories(d);
  const std::string file = d + "/results.json";
  auto expect = [&](const std::string& text, const std::string& what) {
    WriteFileAtomic(file, text);
    try {
      ReadCocoResults(file);
      ADD_FAILURE() << "no error for " << what;
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(file), std::string::npos) << what << ": " << m;
      EXPECT_EQ(m.find('\n'), std::string::npos) << what << ": " << m;
    }
  };
  const std::string good = ReadFile(kFixtures + "/coco_results.json");
  for (size_t cut : {size_t{0}, size_t{1}, good.size() / 4, good.size() / 2, good.size() - 2})
    expect(good.substr(0, cut), "truncated at " + std::to_string(cut));
  expect("{}", "object without annotations");
  expect(R"({"annotations": 5})", "annotations not a list");
  expect(R"([{"image_id": 1, "category_id": 2, "keypoints": [1,2,3]}])", "no person entries");
  std::string k17 = "[";
  for (int i = 0; i < 51; ++i) k17 += (i ? "," : "") + std::string("1");
  k17 += "]";
  expect(R"([{"image_id": -1, "keypoints": )" + k17 + "}]", "negative image id");
  expect(R"([{"image_id": 18446744073709551615, "keypoints": )" + k17 + "}]", "huge image id");
  expect(R"([{"image_id": 1, "keypoints": )" + k17 + R"(}, {"image_id": 2, "keypoints": [1,2,3]}])",
         "keypoint count changes");
  expect(R"([{"image_id": 1, "category_id": "person", "keypoints": [1,2,3]}])", "category a string");
  expect(R"([7])", "entry not an object");
  fs::remove_all(d);
}

}  // namespace
}  // namespace tripose
