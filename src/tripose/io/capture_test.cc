#include "tripose/io/capture.h"

#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/error_testing.h"
#include "tripose/core/fs.h"
#include "tripose/core/npy.h"
#include "tripose/core/temp_dir_testing.h"
#include "tripose/io/cameras_file.h"

namespace tripose {
namespace {

std::string TempDir(const std::string& name) {
  const std::string d =
      (std::filesystem::temp_directory_path() / ("tripose_capture_" + name + "_" + std::to_string(::getpid())))
          .string();
  std::filesystem::remove_all(d);
  MakeDirs(d);
  testing::KeptTempDirs().push_back(d);  // removed at the end unless a test failed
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

using testing::ErrorOf;

// The error of reading the capture in `dir` (and every camera's keypoints
// of sequence 0) after `edit` changed a copy of its capture.json `good`.
std::string ErrorAfterEdit(const std::string& dir, const Json& good, const std::function<void(Json*)>& edit,
                           bool load_keypoints = true) {
  Json j = good;
  edit(&j);
  WriteJsonFile(JoinPath(dir, "capture.json"), j);
  return ErrorOf([&] {
    const Capture cap = ReadCapture(dir);
    if (!load_keypoints) return;
    for (size_t c = 0; c < cap.cameras.size(); ++c) cap.LoadKeypoints(0, static_cast<int>(c));
  });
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
  auto error_with = [&](const std::function<void(Json*)>& edit) { return ErrorAfterEdit(dir, good, edit); };
  // image_size 1e20: was a float->int conversion overflow (UBSan).
  EXPECT_NE(error_with([](Json* j) {
              (*j)["cameras"][0]["image_size"] = {1e20, 480};
            }).find("cameras[0] camera 'a': image_size must be two positive whole numbers of pixels below 1e6"),
            std::string::npos);
  EXPECT_NE(error_with([](Json* j) {
              (*j)["cameras"][1]["image_size"] = {640.5, 480};
            }).find("image_size"),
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

// Issue 11: names from input files become output paths; each unsafe form is
// refused when capture.json / cameras.json is read, naming the field.
TEST(CaptureIntegrity, UnsafeCameraAndSequenceNamesAreRefusedWhenRead) {
  const std::string dir = TwoCameraCapture("names", 2);
  const Json good = ReadJsonFile(JoinPath(dir, "capture.json"));
  auto error_with = [&](const std::function<void(Json*)>& edit) { return ErrorAfterEdit(dir, good, edit, false); };
  for (const std::string& bad :
       std::vector<std::string>{"../../../x", "/abs", "", "a/b", "..", ".", std::string(200, 'n'), "a b", "x\\y"}) {
    const std::string cam = error_with([&](Json* j) {
      (*j)["cameras"][0]["name"] = bad;
      Json kp = (*j)["sequences"][0]["keypoints"];
      (*j)["sequences"][0]["keypoints"] = {{bad, kp["a"]}, {"b", kp["b"]}};
    });
    EXPECT_NE(cam.find("capture.json cameras[0]: camera name"), std::string::npos) << bad << ": " << cam;
    EXPECT_NE(cam.find("is not a safe name"), std::string::npos) << bad << ": " << cam;
    const std::string seq = error_with([&](Json* j) { (*j)["sequences"][0]["name"] = bad; });
    EXPECT_NE(seq.find("capture.json sequences[0]: sequence name"), std::string::npos) << bad << ": " << seq;
  }
  // cameras.json goes through the same reader.
  RigFile rig;
  rig.cameras = {TestCamera("a"), TestCamera("b")};
  const std::string cams = JoinPath(dir, "cameras.json");
  WriteCamerasFile(cams, rig);
  Json cj = ReadJsonFile(cams);
  cj["cameras"][1]["name"] = "../../etc/x";
  WriteJsonFile(cams, cj);
  const std::string e = ErrorOf([&] { ReadCamerasFile(cams); });
  EXPECT_NE(e.find("camera name '../../etc/x' is not a safe name (contains '/')"), std::string::npos) << e;
  std::filesystem::remove_all(dir);
}

TEST(CaptureIntegrity, KeypointPathsStayInsideTheCaptureAndAreRegularFiles) {
  namespace fs = std::filesystem;
  const std::string dir = TwoCameraCapture("paths", 2);
  const std::string outside = TempDir("paths_outside");
  fs::copy_file(JoinPath(dir, "s/a.npy"), JoinPath(outside, "a.npy"));
  const Json good = ReadJsonFile(JoinPath(dir, "capture.json"));
  auto error_with_path = [&](const std::string& rel) {
    return ErrorAfterEdit(dir, good, [&](Json* j) { (*j)["sequences"][0]["keypoints"]["a"] = rel; });
  };
  EXPECT_NE(error_with_path(JoinPath(outside, "a.npy")).find("is an absolute path"), std::string::npos);
  EXPECT_NE(error_with_path("/dev/zero").find("is an absolute path"), std::string::npos);
  EXPECT_NE(error_with_path("../" + fs::path(outside).filename().string() + "/a.npy").find("leaves the folder"),
            std::string::npos);
  EXPECT_NE(error_with_path("s/../../x.npy").find("leaves the folder"), std::string::npos);
  EXPECT_EQ(error_with_path("s/../s/a.npy"), "");  // '..' that stays inside is fine
  // A symlink inside the capture that leads out of it.
  fs::create_symlink(JoinPath(outside, "a.npy"), JoinPath(dir, "s/link.npy"));
  EXPECT_NE(error_with_path("s/link.npy").find("outside"), std::string::npos);
  fs::create_symlink("/dev/zero", JoinPath(dir, "s/zero.npy"));
  EXPECT_NE(error_with_path("s/zero.npy").find("outside"), std::string::npos);
  // A FIFO (today: hangs forever) and a directory are not regular files.
  ASSERT_EQ(::mkfifo(JoinPath(dir, "s/fifo.npy").c_str(), 0600), 0);
  EXPECT_NE(error_with_path("s/fifo.npy").find("not a regular file"), std::string::npos);
  fs::create_directories(JoinPath(dir, "s/dir.npy"));
  EXPECT_NE(error_with_path("s/dir.npy").find("not a regular file"), std::string::npos);
  // The ground-truth paths follow the same rules.
  Json j = good;
  j["ground_truth"] = {{"poses3d_world", {{"s", "../x/gt_world.npy"}}}};
  WriteJsonFile(JoinPath(dir, "capture.json"), j);
  const std::string g = ErrorOf([&] { ReadGroundTruth(ReadCapture(dir)); });
  EXPECT_NE(g.find("leaves the folder"), std::string::npos) << g;
  fs::remove_all(dir);
  fs::remove_all(outside);
}

TEST(CaptureIntegrity, FileSizeIsComparedWithTheHeaderBeforeReading) {
  const std::string dir = TempDir("npysize");
  // A header that announces (1e9, 17, 3) float32 (204 GB) on a 128-byte file.
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (1000000000, 17, 3), }";
  while ((10 + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::string bytes = std::string("\x93NUMPY\x01\x00", 8);
  bytes += static_cast<char>(header.size() & 0xff);
  bytes += static_cast<char>(header.size() >> 8);
  bytes += header;
  bytes += std::string(16, '\0');
  WriteFileAtomic(JoinPath(dir, "big.npy"), bytes);
  const std::string e = ErrorOf([&] { ReadJointArray(JoinPath(dir, "big.npy"), 3); });
  EXPECT_NE(e.find("announces 204000000000 bytes of data but the file has 16 (truncated)"), std::string::npos) << e;
  std::filesystem::remove_all(dir);
}

TEST(CaptureIntegrity, SizesAreBoundedBeforeAnythingIsAllocated) {
  const std::string dir = TwoCameraCapture("bounds", 2);
  const Json good = ReadJsonFile(JoinPath(dir, "capture.json"));
  auto error_with = [&](const std::function<void(Json*)>& edit) { return ErrorAfterEdit(dir, good, edit); };
  // frames 1e7 with no keypoint files: was a 2 GB allocation per camera and a
  // bare std::bad_alloc further on.
  const std::string e = error_with([](Json* j) {
    (*j)["sequences"][0]["frames"] = 1e7;
    (*j)["sequences"][0]["keypoints"] = Json::object();
  });
  EXPECT_NE(e.find("field 'frames': the sequences hold 20000000 frames x cameras in all (2 cameras), more than the "
                   "5000000"),
            std::string::npos)
      << e;
  EXPECT_NE(error_with([](Json* j) { (*j)["fps"] = 1e9; }).find("field 'fps' must be a frame rate in (0, 1000] Hz"),
            std::string::npos);
  std::filesystem::remove_all(dir);
}

// Version 2: every person's tracks per camera, written and read back.
TEST(CapturePeople, Version2RoundTripAndVersion1StaysReadable) {
  const std::string dir = TempDir("people");
  Capture cap;
  cap.cameras = {TestCamera("a"), TestCamera("b")};
  CaptureSequence seq;
  seq.name = "s";
  seq.frames = 10;
  cap.sequences.push_back(seq);
  JointArray kp(10, kNumJoints, 3, 0.5f);
  PersonTrack t0, t1;
  t0.id = 0;
  t0.first_row = 0;
  t0.kp2d_px = JointArray(10, kNumJoints, 3, 0.25f);
  t1.id = 5;
  t1.first_row = 4;
  t1.kp2d_px = JointArray(3, kNumJoints, 3, 0.75f);
  t1.kp2d_px(1, 2, 0) = std::numeric_limits<float>::quiet_NaN();  // missing: conf becomes 0
  const CapturePeople people = {{{t0, t1}, {}}};
  WriteCapture(dir, cap, {{kp, kp}}, nullptr, &people);
  const Json j = ReadJsonFile(dir + "/capture.json");
  EXPECT_EQ(j["version"], 2);
  const Capture back = ReadCapture(dir);
  EXPECT_TRUE(back.HasPeople());
  const std::vector<PersonTrack> a = back.LoadPeople(0, 0);
  ASSERT_EQ(a.size(), 2u);
  EXPECT_EQ(a[0].id, 0);
  EXPECT_EQ(a[1].id, 5);
  EXPECT_EQ(a[1].first_row, 4);
  EXPECT_EQ(a[1].end_row(), 7);
  EXPECT_EQ(a[0].kp2d_px(9, 16, 2), 0.25f);
  EXPECT_EQ(a[1].kp2d_px(0, 0, 1), 0.75f);
  EXPECT_EQ(a[1].kp2d_px(1, 2, 2), 0.f);
  EXPECT_TRUE(back.LoadPeople(0, 1).empty());  // camera b saw nobody
  EXPECT_EQ(back.LoadKeypoints(0, 0)(3, 3, 0), 0.5f);

  // Version 1 (no people) is still written and read.
  const std::string v1 = TwoCameraCapture("people_v1", 4);
  EXPECT_EQ(ReadJsonFile(v1 + "/capture.json")["version"], 1);
  EXPECT_FALSE(ReadCapture(v1).HasPeople());
  EXPECT_TRUE(ReadCapture(v1).LoadPeople(0, 0).empty());

  // Bad people blocks name the field.
  auto error_after = [&](const std::function<void(Json*)>& edit) {
    Json e = j;
    edit(&e);
    WriteJsonFile(dir + "/capture.json", e);
    std::string msg;
    try {
      const Capture c = ReadCapture(dir);
      c.LoadPeople(0, 0);
    } catch (const Error& err) {
      msg = err.what();
    }
    WriteJsonFile(dir + "/capture.json", j);
    return msg;
  };
  EXPECT_NE(error_after([](Json* e) { (*e)["version"] = 1; }).find("needs capture version 2"), std::string::npos);
  EXPECT_NE(error_after([](Json* e) { (*e)["version"] = 3; }).find("unsupported capture version"), std::string::npos);
  EXPECT_NE(error_after([](Json* e) { (*e)["sequences"][0]["people"]["a"]["tracks"][1] = {5, 8, 3}; })
                .find("do not fit"),
            std::string::npos);
  EXPECT_NE(error_after([](Json* e) { (*e)["sequences"][0]["people"]["a"]["tracks"][1] = {0, 4, 3}; })
                .find("listed twice"),
            std::string::npos);
  EXPECT_NE(error_after([](Json* e) { (*e)["sequences"][0]["people"]["a"]["tracks"][1] = {5, 4, 2}; })
                .find("hold 12"),
            std::string::npos);
  EXPECT_NE(error_after([](Json* e) { (*e)["sequences"][0]["people"]["zz"] = (*e)["sequences"][0]["people"]["a"]; })
                .find("unknown camera 'zz'"),
            std::string::npos);
  EXPECT_NE(error_after([](Json* e) { (*e)["sequences"][0]["people"]["a"]["file"] = "../x.npy"; }).find("people"),
            std::string::npos);
  EXPECT_NE(error_after([](Json* e) { (*e)["sequences"][0]["people"]["a"]["tracks"][0] = "x"; })
                .find("[id, first_row, rows]"),
            std::string::npos);
}

// The main pick in the detector's own layout round-trips through
// capture.json ("keypoints_full"), and a bad format is an error.
TEST(CaptureFullKeypoints, WrittenReadAndChecked) {
  const std::string d = TempDir("full");
  Capture cap;
  cap.fps = 30;
  cap.cameras = {TestCamera("a"), TestCamera("b")};
  CaptureSequence seq;
  seq.name = "t";
  seq.frames = 3;
  seq.full_format = "body25b";
  cap.sequences = {seq};
  std::vector<std::vector<JointArray>> kp = {{JointArray(3), JointArray(3)}};
  std::vector<std::vector<JointArray>> full = {{JointArray(3, 25, 3, 1.f), JointArray(3, 25, 3, 2.f)}};
  full[0][1](2, 24, 2) = 0.f;  // not detected: read back as (NaN, NaN, 0)
  WriteCapture(d, cap, kp, nullptr, nullptr, &full);
  const Capture back = ReadCapture(d);
  ASSERT_EQ(back.sequences[0].full_format, "body25b");
  const JointArray b = back.LoadFullKeypoints(0, 1);
  ASSERT_EQ(b.joints, 25);
  EXPECT_EQ(b(1, 3, 0), 2.f);
  EXPECT_TRUE(std::isnan(b(2, 24, 0)));
  EXPECT_EQ(b(2, 24, 2), 0.f);
  // Wrong shapes are refused on write; an unknown format on read.
  std::vector<std::vector<JointArray>> bad = {{JointArray(3, 17, 3), JointArray(3, 25, 3)}};
  EXPECT_THROW(WriteCapture(d, cap, kp, nullptr, nullptr, &bad), Error);
  std::string text = ReadFile(JoinPath(d, "capture.json"));
  const size_t at = text.find("\"body25b\"");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 9, "\"body99\"");
  WriteFileAtomic(JoinPath(d, "capture.json"), text);
  EXPECT_NE(testing::ErrorOf([&] { (void)ReadCapture(d); }).find("body99"), std::string::npos);
  // A sequence without: frames = 0.
  seq.full_format.clear();
  cap.sequences = {seq};
  WriteCapture(d, cap, kp);
  EXPECT_EQ(ReadCapture(d).LoadFullKeypoints(0, 0).frames, 0);
  std::filesystem::remove_all(d);
}

}  // namespace
}  // namespace tripose
