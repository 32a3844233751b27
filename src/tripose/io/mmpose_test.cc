#include "tripose/io/mmpose.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"

namespace tripose {
namespace {

namespace fs = std::filesystem;

// A fresh temp folder per test.
std::string TempDir(const std::string& tag) {
  const fs::path d = fs::temp_directory_path() / ("tripose_mmpose_" + tag + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d.string();
}

// One MMPose instance as split_instances writes it: keypoint i at
// (x0 + step * i, y0 + 2 * step * i) with score s0 + 0.01 * i, and the box
// as a one-element list.
Json Instance(int k, double x0, double y0, double step = 5.0, double s0 = 0.5, double bbox_score = 0.9) {
  Json e;
  e["keypoints"] = Json::array();
  e["keypoint_scores"] = Json::array();
  for (int i = 0; i < k; ++i) {
    e["keypoints"].push_back(Json::array({x0 + step * i, y0 + 2 * step * i}));
    e["keypoint_scores"].push_back(s0 + 0.01 * i);
  }
  e["bbox"] = Json::array({Json::array({x0, y0, x0 + step * k, y0 + 2 * step * k})});
  e["bbox_score"] = bbox_score;
  return e;
}

Json Frame(int64_t frame_id, std::vector<Json> instances) {
  Json f;
  f["frame_id"] = frame_id;
  f["instances"] = Json::array();
  for (Json& i : instances) f["instances"].push_back(std::move(i));
  return f;
}

float X(const Json& inst, int i) { return inst["keypoints"][i][0].get<float>(); }
float Y(const Json& inst, int i) { return inst["keypoints"][i][1].get<float>(); }
float S(const Json& inst, int i) { return inst["keypoint_scores"][i].get<float>(); }

// COCO-17: LHip 11, RHip 12. Pelvis = mid-hips with the smaller score.
void ExpectPelvisIsMidHips(const KeypointTrack& t, int row, const Json& inst) {
  EXPECT_FLOAT_EQ(t.kp2d_px(row, kHip, 0), 0.5f * (X(inst, 11) + X(inst, 12)));
  EXPECT_FLOAT_EQ(t.kp2d_px(row, kHip, 1), 0.5f * (Y(inst, 11) + Y(inst, 12)));
  EXPECT_FLOAT_EQ(t.kp2d_px(row, kHip, 2), std::min(S(inst, 11), S(inst, 12)));
  EXPECT_FLOAT_EQ(t.kp2d_px(row, kRHip, 0), X(inst, 12));
  EXPECT_FLOAT_EQ(t.kp2d_px(row, kLHip, 1), Y(inst, 11));
}

TEST(Mmpose, InferencerFolderOfPerImageFiles) {
  // MMPoseInferencer pred_out_dir on a folder of images: one list per image.
  const std::string d = TempDir("folder");
  const Json a = Instance(17, 100, 50);
  const Json big = Instance(17, 300, 40, 12.0, 0.6, 0.95);
  const Json small = Instance(17, 20, 30, 2.0, 0.4, 0.5);
  WriteJsonFile(d + "/img_000001.json", Json::array({a}));
  WriteJsonFile(d + "/img_000002.json", Json::array());  // nobody detected
  WriteJsonFile(d + "/img_000003.json", Json::array({small, big}));
  WriteFileAtomic(d + "/notes.txt", "not a prediction");
  const KeypointTrack t = ReadMmpose(d);
  EXPECT_EQ(t.source, d);
  EXPECT_EQ(t.format, KeypointFormat::kCoco17);
  EXPECT_EQ(t.frame_numbers, (std::vector<int64_t>{1, 2, 3}));
  ASSERT_EQ(t.kp2d_px.frames, 3);
  ASSERT_EQ(t.detections.size(), 3u);
  EXPECT_EQ(t.detections[0].frame_number, 1);
  EXPECT_EQ(t.detections[0].people.size(), 1u);
  EXPECT_EQ(t.detections[1].people.size(), 0u);
  ASSERT_EQ(t.detections[2].people.size(), 2u);
  // Detector layout: x, y, score per keypoint; bbox_score is the score.
  const PersonDetection& p = t.detections[0].people[0];
  ASSERT_EQ(p.kp.size(), 51u);
  EXPECT_FLOAT_EQ(p.kp[3 * 5], X(a, 5));
  EXPECT_FLOAT_EQ(p.kp[3 * 5 + 1], Y(a, 5));
  EXPECT_FLOAT_EQ(p.kp[3 * 5 + 2], S(a, 5));
  EXPECT_DOUBLE_EQ(p.score, 0.9);
  EXPECT_EQ(p.source_id, -1);
  EXPECT_DOUBLE_EQ(t.detections[2].people[1].score, 0.95);
  // H36M-17: frame 1 is `a`; frame 2 has nobody; frame 3's main person is the big one.
  ExpectPelvisIsMidHips(t, 0, a);
  EXPECT_TRUE(std::isnan(t.kp2d_px(1, kHip, 0)));
  EXPECT_EQ(t.kp2d_px(1, kHip, 2), 0.f);
  ExpectPelvisIsMidHips(t, 2, big);
  EXPECT_EQ(t.stats.frames_with_person, 2);
  EXPECT_EQ(t.stats.multi_person_frames, 1);
  fs::remove_all(d);
}

Json MetaInfo(int num_keypoints) {
  // The dataset meta as json_tricks writes it (arrays as __ndarray__).
  Json m;
  m["dataset_name"] = "coco";
  m["num_keypoints"] = num_keypoints;
  m["keypoint_id2name"] = {{"0", "nose"}, {"1", "left_eye"}};
  m["sigmas"] = {{"__ndarray__", Json::array({0.026, 0.025})}, {"dtype", "float32"}, {"shape", {2}}};
  return m;
}

TEST(Mmpose, DemoVideoMetaInfoAndInstanceInfo) {
  // topdown_demo_with_mmdet.py --save-predictions on a video (frame_id from 1).
  Json a = Instance(17, 100, 50, 6.0);
  a["track_id"] = 4;
  Json b = Instance(17, 500, 60, 3.0, 0.3, 0.4);
  b["track_id"] = 7;
  const Json c = Instance(17, 110, 55, 6.0);
  Json doc;
  doc["meta_info"] = MetaInfo(17);
  doc["instance_info"] = Json::array({Frame(1, {a}), Frame(3, {}), Frame(2, {c, b})});
  const ParsedResults r = ParseMmposeJson(doc, "results_walk.json", "auto");
  EXPECT_EQ(r.format, KeypointFormat::kCoco17);
  ASSERT_EQ(r.frames.size(), 3u);
  EXPECT_EQ(r.frames[0].frame_number, 1);
  EXPECT_EQ(r.frames[1].frame_number, 2);
  EXPECT_EQ(r.frames[2].frame_number, 3);
  ASSERT_EQ(r.frames[0].people.size(), 1u);
  ASSERT_EQ(r.frames[1].people.size(), 2u);
  EXPECT_EQ(r.frames[2].people.size(), 0u);
  EXPECT_EQ(r.frames[0].people[0].source_id, 4);
  EXPECT_EQ(r.frames[1].people[0].source_id, -1);
  EXPECT_EQ(r.frames[1].people[1].source_id, 7);
  EXPECT_DOUBLE_EQ(r.frames[1].people[1].score, 0.4);
  EXPECT_FLOAT_EQ(r.frames[1].people[1].kp[3 * 16], X(b, 16));
  EXPECT_FLOAT_EQ(r.frames[1].people[1].kp[3 * 16 + 2], S(b, 16));

  const std::string d = TempDir("demo");
  WriteJsonFile(d + "/results_walk.json", doc);
  const KeypointTrack t = ReadMmpose(d + "/results_walk.json");
  EXPECT_EQ(t.frame_numbers, (std::vector<int64_t>{1, 2, 3}));
  ASSERT_EQ(t.detections.size(), 3u);
  EXPECT_EQ(t.detections[1].people[1].source_id, 7);
  ExpectPelvisIsMidHips(t, 0, a);
  ExpectPelvisIsMidHips(t, 1, c);  // the larger person, overlapping frame 1's pick
  EXPECT_TRUE(std::isnan(t.kp2d_px(2, kHip, 0)));
  fs::remove_all(d);
}

TEST(Mmpose, InferencerVideoFrameListHalpe26) {
  // MMPoseInferencer pred_out_dir on a video: [{frame_id (from 0), instances}].
  const Json a = Instance(26, 200, 80, 4.0, 0.7);
  Json b = Instance(26, 210, 85, 4.0, 1.5);      // RTMPose SimCC scores can exceed 1
  b["bbox"] = Json::array({210, 85, 314, 293});  // a flat box is read too
  const Json doc = Json::array({Frame(0, {a}), Frame(1, {b})});
  const ParsedResults r = ParseMmposeJson(doc, "walk.json", "auto");
  EXPECT_EQ(r.format, KeypointFormat::kHalpe26);
  ASSERT_EQ(r.frames.size(), 2u);
  EXPECT_EQ(r.frames[0].frame_number, 0);
  EXPECT_EQ(r.frames[1].frame_number, 1);
  ASSERT_EQ(r.frames[1].people.size(), 1u);
  ASSERT_EQ(r.frames[1].people[0].kp.size(), 78u);
  EXPECT_FLOAT_EQ(r.frames[1].people[0].kp[3 * 25 + 2], S(b, 25));  // kept above 1

  const std::string d = TempDir("video");
  WriteJsonFile(d + "/walk.json", doc);
  const KeypointTrack t = ReadMmpose(d + "/walk.json");
  EXPECT_EQ(t.format, KeypointFormat::kHalpe26);
  EXPECT_EQ(t.frame_numbers, (std::vector<int64_t>{0, 1}));
  // HALPE-26: Head 17, Neck 18, Hip 19 are the detector's own.
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kHip, 0), X(a, 19));
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kHip, 1), Y(a, 19));
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kHip, 2), S(a, 19));
  EXPECT_FLOAT_EQ(t.kp2d_px(0, kHead, 0), X(a, 17));
  EXPECT_FLOAT_EQ(t.kp2d_px(1, kRHip, 0), X(b, 12));
  EXPECT_EQ(t.kp2d_px(1, kRHip, 2), 1.f);  // clamped in the track
  fs::remove_all(d);
}

// COCO-WholeBody (RTMW, DWPose): all 133 keypoints by default (the feet put
// the floor and go to the TRC), its COCO-17 body alone with --format coco17.
TEST(Mmpose, WholeBody133KeptWholeOrReadAsItsCoco17Body) {
  const Json w = Instance(133, 50, 20, 1.0);
  Json doc;
  doc["meta_info"] = MetaInfo(133);
  doc["instance_info"] = Json::array({Frame(1, {w}), Frame(2, {Instance(133, 52, 21, 1.0)})});
  {
    const ParsedResults r = ParseMmposeJson(doc, "results_rtmw.json", "auto");
    EXPECT_EQ(r.format, KeypointFormat::kCocoWholeBody133);
    ASSERT_EQ(r.frames[0].people[0].kp.size(), 399u);
    EXPECT_FLOAT_EQ(r.frames[0].people[0].kp[3 * 19], X(w, 19));  // LHeel
    EXPECT_EQ(KeypointNames(KeypointFormat::kCocoWholeBody133)[19], "LHeel");
    EXPECT_EQ(KeypointNames(KeypointFormat::kCocoWholeBody133)[93], "LThumb");
    EXPECT_EQ(KeypointNames(KeypointFormat::kCocoWholeBody133)[129], "RPinky");
    EXPECT_EQ(KeypointNames(KeypointFormat::kCocoWholeBody133)[132], "RHand20");
  }
  {
    const ParsedResults r = ParseMmposeJson(doc, "results_rtmw.json", "coco17");
    EXPECT_EQ(r.format, KeypointFormat::kCoco17);
    ASSERT_EQ(r.frames.size(), 2u);
    const PersonDetection& p = r.frames[0].people[0];
    ASSERT_EQ(p.kp.size(), 51u);
    for (int i = 0; i < 17; ++i) {
      EXPECT_FLOAT_EQ(p.kp[3 * i], X(w, i));
      EXPECT_FLOAT_EQ(p.kp[3 * i + 1], Y(w, i));
      EXPECT_FLOAT_EQ(p.kp[3 * i + 2], S(w, i));
    }
  }
  for (const char* bad : {"halpe26"}) {
    try {
      ParseMmposeJson(doc, "results_rtmw.json", bad);
      ADD_FAILURE() << "no error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("133 keypoints"), std::string::npos) << e.what();
    }
  }
  Json small;
  small["instance_info"] = Json::array({Frame(1, {Instance(17, 50, 20, 1.0)})});
  EXPECT_THROW(ParseMmposeJson(small, "results.json", "coco133"), Error);
  const std::string d = TempDir("wholebody");
  WriteJsonFile(d + "/results_rtmw.json", doc);
  const KeypointTrack t = ReadMmpose(d + "/results_rtmw.json");
  EXPECT_EQ(t.format, KeypointFormat::kCocoWholeBody133);
  ExpectPelvisIsMidHips(t, 0, w);
  ASSERT_EQ(t.kp_full_px.joints, 133);
  EXPECT_FLOAT_EQ(t.kp_full_px(0, 22, 0), X(w, 22));  // RHeel kept
  fs::remove_all(d);
}

TEST(Mmpose, SingleImageFilesAreOneFrameNumberedByName) {
  // A demo's --save-predictions on an image: instance_info is the instance list.
  Json doc;
  doc["meta_info"] = MetaInfo(17);
  doc["instance_info"] = Json::array({Instance(17, 10, 10), Instance(17, 300, 10, 8.0)});
  const ParsedResults r = ParseMmposeJson(doc, "out/results_000042.json", "auto");
  ASSERT_EQ(r.frames.size(), 1u);
  EXPECT_EQ(r.frames[0].frame_number, 42);
  EXPECT_EQ(r.frames[0].people.size(), 2u);
  // One inferencer per-image file read on its own.
  const std::string d = TempDir("image");
  const Json a = Instance(17, 40, 40);
  WriteJsonFile(d + "/frame_7.json", Json::array({a}));
  const KeypointTrack t = ReadMmpose(d + "/frame_7.json");
  EXPECT_EQ(t.frame_numbers, (std::vector<int64_t>{7}));
  ExpectPelvisIsMidHips(t, 0, a);
  fs::remove_all(d);
}

TEST(Mmpose, FormatOptionIsChecked) {
  const Json doc17 = Json::array({Frame(0, {Instance(17, 1, 1)})});
  const Json doc26 = Json::array({Frame(0, {Instance(26, 1, 1)})});
  EXPECT_EQ(ParseMmposeJson(doc17, "a.json", "coco17").format, KeypointFormat::kCoco17);
  EXPECT_EQ(ParseMmposeJson(doc26, "a.json", "halpe26").format, KeypointFormat::kHalpe26);
  EXPECT_THROW(ParseMmposeJson(doc26, "a.json", "coco17"), Error);
  EXPECT_THROW(ParseMmposeJson(doc17, "a.json", "halpe26"), Error);
  EXPECT_THROW(ParseMmposeJson(doc17, "a.json", "body25"), Error);
  const std::string d = TempDir("format");
  WriteJsonFile(d + "/a.json", doc17);
  KeypointResultsOptions o;
  o.format = "body25";
  EXPECT_THROW(ReadMmpose(d + "/a.json", o), Error);
  fs::remove_all(d);
}

// Every bad input is one Error line naming the file and the field (or what is wrong).
TEST(Mmpose, BadInputNamesFileEntryAndField) {
  const std::string d = TempDir("bad");
  const std::string file = d + "/results_cam1.json";
  auto expect = [&](const std::string& text, const std::vector<std::string>& parts) {
    WriteFileAtomic(file, text);
    try {
      ReadMmpose(file);
      ADD_FAILURE() << "no error for " << text.substr(0, 200);
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(file), std::string::npos) << m;
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
      for (const std::string& part : parts)
        EXPECT_NE(m.find(part), std::string::npos) << "want '" << part << "': " << m;
    }
  };
  auto frames = [](const std::vector<Json>& instances) {
    Json doc = Json::array({Frame(1, {Instance(17, 10, 10)})});
    int64_t id = 2;
    for (const Json& i : instances) doc.push_back(Frame(id++, {i}));
    return doc.dump();
  };
  const Json good = Instance(17, 10, 10);
  auto with = [&](const std::string& key, const Json& value) {
    Json e = good;
    e[key] = value;
    return e;
  };
  auto without = [&](const std::string& key) {
    Json e = good;
    e.erase(key);
    return e;
  };
  auto keypoint = [&](int i, const Json& value) {
    Json e = good;
    e["keypoints"][i] = value;
    return e;
  };

  const std::string text = frames({good});
  for (size_t cut : {size_t{0}, size_t{1}, text.size() / 3, text.size() - 2})
    expect(text.substr(0, cut), {"invalid JSON"});
  expect("5", {"expected MMPose predictions"});
  expect("[]", {"empty list"});
  expect("{}", {"'instance_info'"});
  expect(R"({"meta_info": {}, "instance_info": []})", {"instance_info", "empty list"});
  expect(R"({"instance_info": 5})", {"'instance_info'"});
  expect(R"({"meta_info": 5, "instance_info": [{"frame_id": 1, "instances": []}]})", {"'meta_info'"});
  expect(R"([{"frame_id": 1, "instances": []}, {"frame_id": 2, "instances": []}])", {"no person detections"});
  expect(R"([{"frame_id": 1, "instances": [7]}])", {"entry 0 (frame_id 1) instance 0", "expected an instance"});
  // Frames.
  expect(R"([{"frame_id": 1, "instances": []}, {"instances": []}])", {"entry 1", "'frame_id'"});
  expect(R"([{"frame_id": -1, "instances": []}])", {"entry 0", "'frame_id'", "[0, 1e15)"});
  expect(R"([{"frame_id": 1.5, "instances": []}])", {"'frame_id'", "integer"});
  expect(R"([{"frame_id": "3", "instances": []}])", {"'frame_id'", "integer"});
  expect(R"([{"frame_id": 18446744073709551615, "instances": []}])", {"'frame_id'", "[0, 1e15)"});
  expect(R"([{"frame_id": 1}])", {"entry 0 (frame_id 1)", "'instances'"});
  expect(R"([{"frame_id": 1, "instances": {}}])", {"'instances'"});
  Json dup = Json::array({Frame(4, {good}), Frame(5, {}), Frame(4, {})});
  expect(dup.dump(), {"entry 2", "'frame_id' 4 repeats entry 0"});
  // Instances.
  expect(frames({without("keypoints")}), {"entry 1 (frame_id 2) instance 0", "'keypoints'"});
  expect(frames({without("keypoint_scores")}), {"entry 1 (frame_id 2) instance 0", "'keypoint_scores'"});
  expect(frames({with("keypoints", 3)}), {"'keypoints'"});
  expect(frames({with("keypoints", Json::array())}), {"'keypoints'"});
  expect(frames({with("keypoint_scores", "high")}), {"'keypoint_scores'"});
  expect(frames({keypoint(3, Json::array({1.0}))}), {"'keypoints[3]'", "[x, y]"});
  expect(frames({keypoint(0, Json::array({1.0, 2.0, 3.0}))}), {"'keypoints[0]'", "[x, y]"});
  expect(frames({keypoint(2, Json::array({"a", 2.0}))}), {"'keypoints[2]' x", "not a number"});
  expect(frames({keypoint(2, Json::array({1.0, 1e300}))}), {"'keypoints[2]' y", "finite"});
  expect(frames({keypoint(2, Json::array({1e10, 1.0}))}), {"'keypoints[2]' x", "finite"});
  Json short_scores = good;
  short_scores["keypoint_scores"].erase(16);
  expect(frames({short_scores}), {"'keypoint_scores' has 16 scores", "'keypoints' has 17"});
  Json bad_score = good;
  bad_score["keypoint_scores"][4] = "x";
  expect(frames({bad_score}), {"'keypoint_scores[4]'"});
  expect(Json::array({Frame(1, {Instance(16, 1, 1)})}).dump(),
         {"entry 0 (frame_id 1) instance 0", "'keypoints' has 16 keypoints", "17 (coco17)"});
  expect(frames({Instance(26, 1, 1)}),
         {"entry 1 (frame_id 2)", "'keypoints' has 26 keypoints", "earlier instances have 17"});
  expect(frames({with("bbox", Json::array({1, 2, 3}))}), {"'bbox'"});
  expect(frames({with("bbox", Json::array({Json::array({1, 2, 3, "x"})}))}), {"'bbox'"});
  expect(frames({with("bbox_score", "sure")}), {"'bbox_score'"});
  expect(frames({with("track_id", "p1")}), {"'track_id'"});
  expect(frames({with("track_id", 1.5)}), {"'track_id'"});
  // A single layout-1 list.
  expect(Json::array({good, without("keypoint_scores")}).dump(), {"instance 1", "'keypoint_scores'"});
  // meta_info that contradicts the instances.
  Json meta;
  meta["meta_info"] = MetaInfo(26);
  meta["instance_info"] = Json::array({Frame(1, {good})});
  expect(meta.dump(), {"'meta_info.num_keypoints' is 26", "17 keypoints"});
  meta["meta_info"]["num_keypoints"] = "17";
  expect(meta.dump(), {"'meta_info.num_keypoints'"});
  fs::remove_all(d);
}

TEST(Mmpose, BadFoldersNameTheFile) {
  const std::string d = TempDir("badfolder");
  auto expect = [&](const std::vector<std::string>& parts) {
    try {
      ReadMmpose(d);
      ADD_FAILURE() << "no error";
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
      for (const std::string& part : parts)
        EXPECT_NE(m.find(part), std::string::npos) << "want '" << part << "': " << m;
    }
  };
  expect({d, "no .json files"});
  WriteJsonFile(d + "/0001.json", Json::array());
  WriteJsonFile(d + "/0002.json", Json::array());
  expect({d, "no person detections"});
  WriteJsonFile(d + "/0002.json", Json::array({Instance(17, 1, 1)}));
  WriteJsonFile(d + "/0003.json", Json::array({Instance(26, 1, 1)}));
  expect({d + "/0003.json instance 0", "26 keypoints", "earlier instances have 17"});
  Json video;
  video["instance_info"] = Json::array({Frame(1, {Instance(17, 1, 1)})});
  WriteJsonFile(d + "/0003.json", video);
  expect({d + "/0003.json", "per-image list of instances"});
  WriteJsonFile(d + "/0003.json", Json::array({Frame(1, {Instance(17, 1, 1)})}));
  expect({d + "/0003.json", "per-image list of instances"});
  WriteFileAtomic(d + "/0003.json", "[{\"keypoints\": ");
  expect({d + "/0003.json", "invalid JSON"});
  fs::remove(d + "/0003.json");
  EXPECT_EQ(ReadMmpose(d).frame_numbers, (std::vector<int64_t>{1, 2}));
  fs::remove_all(d);
}

}  // namespace
}  // namespace tripose
