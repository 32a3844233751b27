#include "tripose/io/openpose.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/error_testing.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"

namespace tripose {
namespace {

namespace fs = std::filesystem;

const std::string kFixtures = std::string(TRIPOSE_SOURCE_DIR) + "/tests/fixtures/import";
const std::string kTrial = std::string(TRIPOSE_SHARED_DIR) +
                           "/data/pose2sim/S00_Demo_Session/S00_P00_SingleParticipant/S00_P00_T01_BalancingTrial";

std::string TempDir(const std::string& name) {
  const std::string d =
      (fs::temp_directory_path() / ("tripose_openpose_" + std::to_string(::getpid()) + "_" + name)).string();
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Raw keypoint i of person p of an OpenPose fixture file.
std::vector<float> RawPerson(const std::string& file, int p) {
  const Json j = ReadJsonFile(file);
  std::vector<float> kp;
  for (const Json& v : j["people"][p]["pose_keypoints_2d"]) kp.push_back(v.get<float>());
  return kp;
}

void ExpectFrom(const JointArray& a, int64_t row, int joint, const std::vector<float>& kp, int index) {
  EXPECT_FLOAT_EQ(a(row, joint, 0), kp[3 * index]) << H36mJointNames()[joint];
  EXPECT_FLOAT_EQ(a(row, joint, 1), kp[3 * index + 1]) << H36mJointNames()[joint];
  EXPECT_FLOAT_EQ(a(row, joint, 2), kp[3 * index + 2]) << H36mJointNames()[joint];
}

void ExpectAllMissing(const JointArray& a, int64_t row) {
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_TRUE(std::isnan(a(row, j, 0)) && std::isnan(a(row, j, 1))) << j;
    EXPECT_EQ(a(row, j, 2), 0.f) << j;
  }
}

TEST(OpenPose, Body25FixtureAutoDetectedAndMapped) {
  const std::string dir = kFixtures + "/openpose_body25";
  const KeypointTrack t = ReadOpenPose(dir);
  EXPECT_EQ(t.format, KeypointFormat::kBody25);
  ASSERT_EQ(t.kp2d_px.frames, 4);
  EXPECT_EQ(t.frame_numbers, (std::vector<int64_t>{0, 1, 2, 3}));
  // Frame 0: BODY_25 indices RHip 9, RKnee 10, RAnkle 11, LHip 12, LKnee 13,
  // LAnkle 14, Nose 0, LShoulder 5, LElbow 6, LWrist 7, RShoulder 2, RElbow 3,
  // RWrist 4; pelvis = MidHip 8, thorax = Neck 1.
  const auto kp0 = RawPerson(dir + "/walk_000000000000_keypoints.json", 0);
  const std::vector<std::pair<int, int>> direct = {{kRHip, 9},   {kRKnee, 10}, {kRFoot, 11},    {kLHip, 12},
                                                   {kLKnee, 13}, {kLFoot, 14}, {kNeck, 0},      {kLShoulder, 5},
                                                   {kLElbow, 6}, {kLWrist, 7}, {kRShoulder, 2}, {kRElbow, 3},
                                                   {kRWrist, 4}, {kHip, 8},    {kThorax, 1}};
  for (auto [joint, index] : direct) ExpectFrom(t.kp2d_px, 0, joint, kp0, index);
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kSpine, 0), 0.5f * (kp0[3 * 8] + kp0[3 * 1]));
  // Anatomy of the synthetic figure (y down): head above nose above thorax.
  EXPECT_LT(t.kp2d_px(0, kHead, 1), t.kp2d_px(0, kNeck, 1));
  // Frame 1: the main person is the second one (the first is a small bystander).
  const auto kp1 = RawPerson(dir + "/walk_000000000001_keypoints.json", 1);
  ExpectFrom(t.kp2d_px, 1, kRKnee, kp1, 10);
  ExpectFrom(t.kp2d_px, 1, kLWrist, kp1, 7);
  // Frame 2: empty people.
  ExpectAllMissing(t.kp2d_px, 2);
  // Frame 3: no LHip and no Neck: LHip missing, pelvis still MidHip, thorax = mid-shoulders.
  const auto kp3 = RawPerson(dir + "/walk_000000000003_keypoints.json", 0);
  EXPECT_TRUE(std::isnan(t.kp2d_px(3, kLHip, 0)));
  EXPECT_EQ(t.kp2d_px(3, kLHip, 2), 0.f);
  ExpectFrom(t.kp2d_px, 3, kHip, kp3, 8);
  EXPECT_FLOAT_EQ(t.kp2d_px(3, kThorax, 0), 0.5f * (kp3[3 * 2] + kp3[3 * 5]));
  EXPECT_FLOAT_EQ(t.kp2d_px(3, kThorax, 2), std::min(kp3[3 * 2 + 2], kp3[3 * 5 + 2]));
  EXPECT_EQ(t.stats.frames_with_person, 3);
  EXPECT_EQ(t.stats.multi_person_frames, 1);
}

// MediaPipe BlazePose's 33 landmarks in OpenPose JSON (Pose2Sim's
// converter): found by the keypoint count, mapped by name, every landmark
// kept in the full keypoints (heels, big toes), and a wrong --format refused.
TEST(OpenPose, BlazePoseFixtureByItsCountWithEveryLandmarkKept) {
  const std::string dir = kFixtures + "/openpose_blazepose";
  const KeypointTrack t = ReadOpenPose(dir);
  EXPECT_EQ(t.format, KeypointFormat::kBlazePose33);
  ASSERT_EQ(t.kp2d_px.frames, 2);
  const auto kp0 = RawPerson(dir + "/cam01_000000000000_keypoints.json", 0);
  ASSERT_EQ(kp0.size(), 99u);
  const std::vector<std::pair<int, int>> direct = {{kRHip, 24},  {kRKnee, 26},      {kRFoot, 28},
                                                   {kLHip, 23},  {kLKnee, 25},      {kLFoot, 27},
                                                   {kNeck, 0},   {kLShoulder, 11},  {kRWrist, 16}};
  for (auto [joint, index] : direct) ExpectFrom(t.kp2d_px, 0, joint, kp0, index);
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kHip, 0), 0.5f * (kp0[3 * 23] + kp0[3 * 24]));
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kThorax, 1), 0.5f * (kp0[3 * 11 + 1] + kp0[3 * 12 + 1]));
  ASSERT_EQ(t.kp_full_px.joints, 33);
  EXPECT_EQ(Pose2SimMarkerNames(KeypointFormat::kBlazePose33)[29], "LHeel");
  EXPECT_FLOAT_EQ(t.kp_full_px(0, 29, 0), kp0[3 * 29]);  // LHeel
  EXPECT_TRUE(std::isnan(t.kp_full_px(1, 29, 0)));        // frame 1 lacks it
  EXPECT_EQ(t.kp_full_px(1, 29, 2), 0.f);
  OpenPoseOptions o;
  o.format = "body25b";
  EXPECT_NE(testing::ErrorOf([&] { (void)ReadOpenPose(dir, o); }).find("the files have 33"), std::string::npos);
}

TEST(OpenPose, Body25BFixtureSortedByNumberWithHeadTop) {
  const std::string dir = kFixtures + "/openpose_body25b";
  const auto files = ListOpenPoseFiles(dir);
  ASSERT_EQ(files.size(), 3u);
  EXPECT_EQ(files[0].second, 8);
  EXPECT_EQ(files[1].second, 9);
  EXPECT_EQ(files[2].second, 10);  // not text order (10 < 8 < 9)
  const KeypointTrack t = ReadOpenPose(dir);
  EXPECT_EQ(t.format, KeypointFormat::kBody25B);
  ASSERT_EQ(t.kp2d_px.frames, 3);
  const auto kp0 = RawPerson(dir + "/cam01.8.json", 0);
  // BODY_25B: COCO order for the body, HeadTop 18.
  const std::vector<std::pair<int, int>> direct = {{kRHip, 12},   {kRKnee, 14}, {kRFoot, 16}, {kLHip, 11},
                                                   {kLKnee, 13},  {kLFoot, 15}, {kNeck, 0},   {kLShoulder, 5},
                                                   {kRWrist, 10}, {kHead, 18}};
  for (auto [joint, index] : direct) ExpectFrom(t.kp2d_px, 0, joint, kp0, index);
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kThorax, 1), 0.5f * (kp0[3 * 5 + 1] + kp0[3 * 6 + 1]));  // not UpperNeck (17)
  // Frame 9 lacks HeadTop and LEye: head estimated from the ears or the nose,
  // whichever is more confident.
  const auto kp1 = RawPerson(dir + "/cam01.9.json", 0);
  auto at = [&](int i, int c) { return static_cast<double>(kp1[3 * i + c]); };
  const double tx = 0.5 * (at(5, 0) + at(6, 0)), ty = 0.5 * (at(5, 1) + at(6, 1));
  const double px = 0.5 * (at(11, 0) + at(12, 0)), py = 0.5 * (at(11, 1) + at(12, 1));
  const double ex = 0.5 * (at(3, 0) + at(4, 0)), ey = 0.5 * (at(3, 1) + at(4, 1));
  const double ears_c = std::min({at(3, 2), at(4, 2), at(5, 2), at(6, 2)});
  const double nose_c = std::min({at(0, 2), at(5, 2), at(6, 2), at(11, 2), at(12, 2)});
  if (ears_c >= nose_c) {
    EXPECT_NEAR(t.kp2d_px(1, kHead, 0), ex + 0.82 * (ex - tx), 1e-3);
    EXPECT_NEAR(t.kp2d_px(1, kHead, 1), ey + 0.82 * (ey - ty), 1e-3);
    EXPECT_NEAR(t.kp2d_px(1, kHead, 2), ears_c, 1e-6);
  } else {
    EXPECT_NEAR(t.kp2d_px(1, kHead, 0), at(0, 0) + 0.36 * (tx - px), 1e-3);
    EXPECT_NEAR(t.kp2d_px(1, kHead, 1), at(0, 1) + 0.36 * (ty - py), 1e-3);
  }
  // Frame 10 holds Pose2Sim's {} person: nobody.
  ExpectAllMissing(t.kp2d_px, 2);
  // Forcing the wrong layout changes the mapping (RKnee from BODY_25's index 10 = RWrist here).
  OpenPoseOptions forced;
  forced.format = "body25";
  const KeypointTrack w = ReadOpenPose(dir, forced);
  EXPECT_FLOAT_EQ(w.kp2d_px(0, kRKnee, 0), kp0[3 * 10]);
}

TEST(OpenPose, UndecidableFormatAsksForIt) {
  const std::string d = TempDir("undecidable");
  std::string doc = R"({"people":[{"pose_keypoints_2d":[)";
  for (int i = 0; i < 75; ++i) doc += (i ? "," : "") + std::string(i % 3 == 2 ? "0" : "5");
  doc += "]}]}";
  WriteFileAtomic(d + "/f_0.json", doc);
  try {
    ReadOpenPose(d);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--format"), std::string::npos) << e.what();
  }
  OpenPoseOptions o;
  o.format = "body25b";
  const KeypointTrack t = ReadOpenPose(d, o);
  ExpectAllMissing(t.kp2d_px, 0);
  fs::remove_all(d);
}

// Every malformed input throws one line that names the file.
void ExpectOneLineError(const std::string& text, const std::string& what) {
  const std::string d = TempDir("bad");
  const std::string file = d + "/cam.0000.json";
  WriteFileAtomic(file, text);
  try {
    OpenPoseOptions o;
    o.format = "body25";
    ReadOpenPose(d, o);
    ADD_FAILURE() << "no error for " << what;
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(file), std::string::npos) << what << ": " << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << what << ": " << m;
  }
  fs::remove_all(d);
}

TEST(OpenPose, MalformedFilesGiveOneLineErrorsNamingTheFile) {
  const std::string good = ReadFile(kFixtures + "/openpose_body25/walk_000000000001_keypoints.json");
  for (size_t cut : {size_t{0}, size_t{1}, good.size() / 7, good.size() / 3, good.size() / 2, good.size() - 3})
    ExpectOneLineError(good.substr(0, cut), "truncated at " + std::to_string(cut));
  ExpectOneLineError("[1, 2, 3]", "root is a list");
  ExpectOneLineError(R"({"version":1.3})", "no people");
  ExpectOneLineError(R"({"people":{}})", "people not a list");
  ExpectOneLineError(R"({"people":[3]})", "person not an object");
  ExpectOneLineError(R"({"people":[{"pose_keypoints_2d":[1,2,3]}]})", "3 numbers");
  ExpectOneLineError(R"({"people":[{"pose_keypoints_2d":"abc"}]})", "keypoints a string");
  std::string with_string = R"({"people":[{"pose_keypoints_2d":[)";
  for (int i = 0; i < 75; ++i) with_string += (i ? "," : "") + std::string(i == 40 ? "\"x\"" : "1");
  ExpectOneLineError(with_string + "]}]}", "a string keypoint");
  std::string huge = R"({"people":[{"pose_keypoints_2d":[)";
  for (int i = 0; i < 75; ++i) huge += (i ? "," : "") + std::string(i == 3 ? "1e300" : "1");
  ExpectOneLineError(huge + "]}]}", "a huge coordinate");
  ExpectOneLineError(std::string("\x89PNG\r\n\x1a\n", 8), "binary");
}

TEST(OpenPose, BadFoldersGiveOneLineErrors) {
  const std::string d = TempDir("folders");
  auto expect = [&](const std::string& dir, const std::string& what) {
    try {
      ReadOpenPose(dir);
      ADD_FAILURE() << "no error for " << what;
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(dir), std::string::npos) << m;
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    }
  };
  expect(d + "/absent", "missing folder");
  expect(d, "no json");
  WriteFileAtomic(d + "/a1.json", R"({"people":[]})");
  WriteFileAtomic(d + "/b1.json", R"({"people":[]})");
  expect(d, "duplicate frame numbers");
  fs::remove_all(d);
}

// ---- The real Pose2Sim demo (BODY_25B) ----

bool HaveDemo() { return fs::is_directory(kTrial + "/pose-associated/cam01_json"); }

TEST(OpenPose, Pose2SimDemoIsBody25BAndAnatomicallySane) {
  if (!HaveDemo()) GTEST_SKIP() << "shared data absent: " << kTrial;
  for (int cam = 1; cam <= 4; ++cam) {
    const std::string dir = kTrial + "/pose-associated/cam0" + std::to_string(cam) + "_json";
    SCOPED_TRACE(dir);
    std::vector<DetectionFrame> frames;
    for (const auto& [path, n] : ListOpenPoseFiles(dir)) frames.push_back({n, ParseOpenPoseJson(ReadFile(path), path)});
    const OpenPoseFormatGuess g = DetectOpenPoseFormat(frames, dir);
    EXPECT_EQ(g.format, KeypointFormat::kBody25B);
    EXPECT_EQ(g.test, "feet");
    EXPECT_GT(g.people_tested, 90);
    EXPECT_GT(g.statistic, 1.0);
    // The fallback test agrees where it can run.
    for (DetectionFrame& f : frames)
      for (PersonDetection& p : f.people) p.kp[3 * 21 + 2] = 0.f;  // hide LHeel
    const OpenPoseFormatGuess m = DetectOpenPoseFormat(frames, dir);
    EXPECT_EQ(m.test, "midpoints");
    EXPECT_EQ(m.format, KeypointFormat::kBody25B);
    EXPECT_GT(m.statistic, 0.1);
    const KeypointTrack t = ReadOpenPose(dir);
    ASSERT_EQ(t.kp2d_px.frames, 100);
    EXPECT_EQ(t.frame_numbers.front(), 0);
    EXPECT_EQ(t.frame_numbers.back(), 99);
    EXPECT_GT(t.stats.joints_present, 0.9);
    // Standing figure, image y down: head above nose above thorax above
    // pelvis above the knees above the ankles.
    int ordered = 0, complete = 0;
    for (int64_t f = 0; f < t.kp2d_px.frames; ++f) {
      auto y = [&](int j) { return t.kp2d_px(f, j, 1); };
      bool all = true;
      for (int j = 0; j < kNumJoints; ++j) all = all && t.kp2d_px(f, j, 2) > 0;
      if (!all) continue;
      ++complete;
      // (The nose is not always above the shoulders: the subject leans forward.)
      if (y(kHead) < y(kNeck) && y(kHead) < y(kThorax) && y(kNeck) < y(kHip) && y(kThorax) < y(kHip) &&
          y(kHip) < y(kLKnee) && y(kHip) < y(kRKnee) && y(kLKnee) < y(kLFoot) && y(kRKnee) < y(kRFoot))
        ++ordered;
    }
    EXPECT_GT(complete, 50);
    EXPECT_GE(ordered, complete * 95 / 100) << ordered << " of " << complete;
  }
}

TEST(OpenPose, Pose2SimDemoMultiPersonPickMatchesTheAssociatedPerson) {
  if (!HaveDemo()) GTEST_SKIP() << "shared data absent: " << kTrial;
  for (int cam : {1, 2}) {  // the cameras whose raw output has 2-3 people per frame
    const std::string name = "cam0" + std::to_string(cam) + "_json";
    const KeypointTrack raw = ReadOpenPose(kTrial + "/pose/" + name);
    const KeypointTrack assoc = ReadOpenPose(kTrial + "/pose-associated/" + name);
    ASSERT_EQ(raw.kp2d_px.frames, assoc.kp2d_px.frames);
    EXPECT_GT(raw.stats.multi_person_frames, 90);
    int compared = 0, same = 0;
    for (int64_t f = 0; f < raw.kp2d_px.frames; ++f) {
      if (!(assoc.kp2d_px(f, kRShoulder, 2) > 0 && raw.kp2d_px(f, kRShoulder, 2) > 0)) continue;
      ++compared;
      if (std::hypot(raw.kp2d_px(f, kRShoulder, 0) - assoc.kp2d_px(f, kRShoulder, 0),
                     raw.kp2d_px(f, kRShoulder, 1) - assoc.kp2d_px(f, kRShoulder, 1)) < 1.0)
        ++same;
    }
    EXPECT_GT(compared, 90);
    EXPECT_EQ(same, compared) << name;
  }
}

TEST(OpenPose, HeadEstimateAgreesWithBody25BHeadTopOnTheDemo) {
  if (!HaveDemo()) GTEST_SKIP() << "shared data absent: " << kTrial;
  // Drop HeadTop from the real detections and compare the estimate with it,
  // relative to the thorax-to-head-top length.
  std::vector<double> rel;
  for (int cam = 1; cam <= 4; ++cam) {
    const std::string dir = kTrial + "/pose-associated/cam0" + std::to_string(cam) + "_json";
    for (const auto& [path, n] : ListOpenPoseFiles(dir))
      for (PersonDetection& p : ParseOpenPoseJson(ReadFile(path), path)) {
        const auto full = MapToH36m(KeypointFormat::kBody25B, p.kp);
        if (!(full[3 * kHead + 2] > 0 && full[3 * kThorax + 2] > 0)) continue;
        p.kp[3 * 18 + 2] = 0.f;
        const auto est = MapToH36m(KeypointFormat::kBody25B, p.kp);
        if (!(est[3 * kHead + 2] > 0)) continue;
        const double len = std::hypot(full[3 * kHead] - full[3 * kThorax], full[3 * kHead + 1] - full[3 * kThorax + 1]);
        rel.push_back(std::hypot(est[3 * kHead] - full[3 * kHead], est[3 * kHead + 1] - full[3 * kHead + 1]) / len);
      }
  }
  ASSERT_GT(rel.size(), 300u);
  std::sort(rel.begin(), rel.end());
  const double median = rel[rel.size() / 2];
  EXPECT_LT(median, 0.15) << "median head-top error relative to thorax-head " << median;
  std::printf("head estimate on the demo: %zu people, median error %.3f, p90 %.3f of thorax-head length\n", rel.size(),
              median, rel[rel.size() * 9 / 10]);
}

TEST(OpenPose, FormatsAgreeOnTheSamePerson) {
  if (!HaveDemo()) GTEST_SKIP() << "shared data absent: " << kTrial;
  // Re-lay a real BODY_25B person out as BODY_25, COCO-17 and HALPE-26 by
  // keypoint name (BODY_25's Neck/MidHip and HALPE's Neck/Hip set to the
  // midpoints, HALPE's Head to HeadTop): every H36M joint but the head must
  // agree across the four (the head agrees between BODY_25B and HALPE-26).
  const std::string dir = kTrial + "/pose-associated/cam02_json";
  const auto files = ListOpenPoseFiles(dir);
  const auto people = ParseOpenPoseJson(ReadFile(files[10].first), files[10].first);
  ASSERT_EQ(people.size(), 1u);
  const std::vector<float>& b = people[0].kp;
  auto get = [&](const std::string& n) {
    const int i = KeypointIndex(KeypointFormat::kBody25B, n);
    return std::vector<float>{b[3 * i], b[3 * i + 1], b[3 * i + 2]};
  };
  auto mid = [&](const std::string& a, const std::string& c) {
    auto p = get(a), q = get(c);
    return std::vector<float>{0.5f * (p[0] + q[0]), 0.5f * (p[1] + q[1]), std::min(p[2], q[2])};
  };
  auto relayout = [&](KeypointFormat f) {
    std::vector<float> kp;
    for (const std::string& n : KeypointNames(f)) {
      std::vector<float> v;
      if (n == "Neck")
        v = mid("LShoulder", "RShoulder");
      else if (n == "MidHip" || n == "Hip")
        v = mid("LHip", "RHip");
      else if (n == "Head")
        v = get("HeadTop");
      else
        v = get(n);
      kp.insert(kp.end(), v.begin(), v.end());
    }
    return MapToH36m(f, kp);
  };
  const auto ref = MapToH36m(KeypointFormat::kBody25B, b);
  for (KeypointFormat f : {KeypointFormat::kBody25, KeypointFormat::kCoco17, KeypointFormat::kHalpe26}) {
    const auto out = relayout(f);
    for (int j = 0; j < kNumJoints; ++j) {
      if (j == kHead && f != KeypointFormat::kHalpe26) continue;
      EXPECT_NEAR(out[3 * j], ref[3 * j], 1e-3) << KeypointFormatName(f) << " " << H36mJointNames()[j];
      EXPECT_NEAR(out[3 * j + 1], ref[3 * j + 1], 1e-3) << KeypointFormatName(f) << " " << H36mJointNames()[j];
      EXPECT_NEAR(out[3 * j + 2], ref[3 * j + 2], 1e-6) << KeypointFormatName(f) << " " << H36mJointNames()[j];
    }
  }
  // The same person laid out as BODY_25 is recognised as BODY_25.
  std::vector<float> as25;
  for (const std::string& n : KeypointNames(KeypointFormat::kBody25)) {
    std::vector<float> v = n == "Neck" ? mid("LShoulder", "RShoulder") : n == "MidHip" ? mid("LHip", "RHip") : get(n);
    as25.insert(as25.end(), v.begin(), v.end());
  }
  std::vector<DetectionFrame> frames(1);
  frames[0].people.push_back({as25, -1});
  OpenPoseFormatGuess g = DetectOpenPoseFormat(frames, "relayout");
  EXPECT_EQ(g.format, KeypointFormat::kBody25);
  EXPECT_EQ(g.test, "feet");
  EXPECT_LT(g.statistic, -1.0);
  for (int i : {21, 24}) frames[0].people[0].kp[3 * i + 2] = 0.f;  // no heels: the midpoint test
  g = DetectOpenPoseFormat(frames, "relayout");
  EXPECT_EQ(g.format, KeypointFormat::kBody25);
  EXPECT_EQ(g.test, "midpoints");
  EXPECT_LT(g.statistic, 0.01);
}

}  // namespace
}  // namespace tripose
