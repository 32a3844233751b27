#include "tripose/io/capture.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>

#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/npy.h"
#include "tripose/io/cameras_file.h"

namespace tripose {
namespace {

std::string TempDir(const std::string& name) {
  const std::string d =
      (std::filesystem::temp_directory_path() / ("tripose_capture_" + name + "_" + std::to_string(::getpid())))
          .string();
  std::filesystem::remove_all(d);
  MakeDirs(d);
  return d;
}

Camera TestCamera(const std::string& name) {
  Camera c;
  c.name = name;
  c.width = 640;
  c.height = 480;
  c.K << 500, 0, 320, 0, 500, 240, 0, 0, 1;
  return c;
}

// A capture with cameras a, b and one sequence "s" of `frames` frames.
std::string TwoCameraCapture(const std::string& name, int64_t frames) {
  const std::string dir = TempDir(name);
  Capture cap;
  cap.cameras = {TestCamera("a"), TestCamera("b")};
  CaptureSequence seq;
  seq.name = "s";
  seq.frames = frames;
  cap.sequences.push_back(seq);
  JointArray kp(frames, kNumJoints, 3, 0.5f);
  WriteCapture(dir, cap, {{kp, kp}});
  return dir;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(CaptureRobustness, NonFiniteKeypointsBecomeMissing) {
  const std::string dir = TwoCameraCapture("naninf", 2);
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  JointArray kp(2, kNumJoints, 3, 0.5f);
  kp(0, 0, 0) = nan;   // NaN x
  kp(0, 1, 1) = inf;   // inf y
  kp(0, 2, 0) = -inf;  // -inf x
  kp(0, 3, 2) = inf;   // inf confidence
  kp(0, 4, 2) = nan;   // NaN confidence
  kp(0, 5, 2) = 0.f;   // zero confidence, finite position
  kp(0, 6, 2) = -1.f;  // negative confidence
  kp(0, 7, 2) = 7.f;   // confidence above 1: clamped
  WriteJointArray(JoinPath(dir, "s/a.npy"), kp);
  const Capture cap = ReadCapture(dir);
  const JointArray a = cap.LoadKeypoints(0, 0);
  for (int j = 0; j <= 6; ++j) {
    EXPECT_TRUE(std::isnan(a(0, j, 0)) && std::isnan(a(0, j, 1))) << j;
    EXPECT_EQ(a(0, j, 2), 0.f) << j;
  }
  EXPECT_EQ(a(0, 7, 2), 1.f);
  EXPECT_EQ(a(0, 7, 0), 0.5f);
  EXPECT_EQ(a(0, 8, 2), 0.5f);  // untouched joints stay as written
  EXPECT_EQ(a(1, 0, 0), 0.5f);
  std::filesystem::remove_all(dir);
}

TEST(CaptureRobustness, CameraWithoutKeypointFileIsAllMissing) {
  const std::string dir = TwoCameraCapture("nofile", 3);
  Json j = ReadJsonFile(JoinPath(dir, "capture.json"));
  j["sequences"][0]["keypoints"].erase("b");
  WriteJsonFile(JoinPath(dir, "capture.json"), j);
  const JointArray b = ReadCapture(dir).LoadKeypoints(0, 1);
  ASSERT_EQ(b.frames, 3);
  for (int64_t f = 0; f < 3; ++f)
    for (int k = 0; k < kNumJoints; ++k) {
      EXPECT_TRUE(std::isnan(b(f, k, 0)) && std::isnan(b(f, k, 1)));
      EXPECT_EQ(b(f, k, 2), 0.f);
    }
  std::filesystem::remove_all(dir);
}

TEST(CaptureRobustness, DuplicatedCameraNamesAreRejected) {
  const std::string dir = TwoCameraCapture("dup", 2);
  Json j = ReadJsonFile(JoinPath(dir, "capture.json"));
  j["cameras"][1]["name"] = "a";
  j["sequences"][0]["keypoints"].erase("b");
  WriteJsonFile(JoinPath(dir, "capture.json"), j);
  EXPECT_NE(ErrorOf([&] { ReadCapture(dir); }).find("capture.json: duplicated camera name 'a'"), std::string::npos);
  // The cameras file has the same rule.
  RigFile rig;
  rig.cameras = {TestCamera("a"), TestCamera("a")};
  WriteCamerasFile(JoinPath(dir, "cameras.json"), rig);
  EXPECT_NE(ErrorOf([&] { ReadCamerasFile(JoinPath(dir, "cameras.json")); }).find("duplicated camera name 'a'"),
            std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(CaptureRobustness, OneFrameSequenceAndFrameCountMismatch) {
  const std::string dir = TwoCameraCapture("one", 1);
  const Capture cap = ReadCapture(dir);
  EXPECT_EQ(cap.sequences[0].frames, 1);
  EXPECT_EQ(cap.LoadKeypoints(0, 0).frames, 1);
  // A file whose frame count differs from capture.json is an error, not a silent crop.
  WriteJointArray(JoinPath(dir, "s/b.npy"), JointArray(2, kNumJoints, 3, 0.5f));
  EXPECT_NE(ErrorOf([&] { cap.LoadKeypoints(0, 1); }).find("has 2 frames but capture.json says sequence 's' has 1"),
            std::string::npos);
  // Zero frames are rejected in capture.json.
  Json j = ReadJsonFile(JoinPath(dir, "capture.json"));
  j["sequences"][0]["frames"] = 0;
  WriteJsonFile(JoinPath(dir, "capture.json"), j);
  EXPECT_NE(ErrorOf([&] { ReadCapture(dir); }).find("'frames' must be a positive integer"), std::string::npos);
  std::filesystem::remove_all(dir);
}

// Regressions from the reliability review / fuzzing (docs/robustness.md):
// each input used to hit undefined behaviour, a foreign exception or a huge
// allocation; now each is one Error line.
TEST(CaptureReader, HostileValuesGiveErrors) {
  const std::string dir = TwoCameraCapture("hostile", 2);
  const Json good = ReadJsonFile(JoinPath(dir, "capture.json"));
  auto error_with = [&](const std::function<void(Json*)>& edit) {
    Json j = good;
    edit(&j);
    WriteJsonFile(JoinPath(dir, "capture.json"), j);
    return ErrorOf([&] {
      const Capture cap = ReadCapture(dir);
      for (size_t c = 0; c < cap.cameras.size(); ++c) cap.LoadKeypoints(0, static_cast<int>(c));
    });
  };
  // image_size 1e20: was a float->int conversion overflow (UBSan).
  EXPECT_NE(error_with([](Json* j) { (*j)["cameras"][0]["image_size"] = {1e20, 480}; })
                .find("cameras[0] camera 'a': image_size must be two positive whole numbers of pixels below 1e6"),
            std::string::npos);
  EXPECT_NE(error_with([](Json* j) { (*j)["cameras"][1]["image_size"] = {640.5, 480}; }).find("image_size"),
            std::string::npos);
  // "skeleton": 5 was nlohmann::type_error escaping the reader.
  EXPECT_NE(error_with([](Json* j) { (*j)["skeleton"] = 5; }).find("field 'skeleton' must be a string"),
            std::string::npos);
  // frames 1e300: float->int64 overflow; frames 1e9 with a camera without a
  // file: a 200 GB allocation in LoadKeypoints.
  EXPECT_NE(error_with([](Json* j) { (*j)["sequences"][0]["frames"] = 1e300; }).find("more than the 10000000 frames"),
            std::string::npos);
  EXPECT_NE(error_with([](Json* j) {
              (*j)["sequences"][0]["frames"] = 1e9;
              (*j)["sequences"][0]["keypoints"] = Json::object();
            }).find("'frames' is 1e+09, more than the 10000000 frames"),
            std::string::npos);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace tripose
