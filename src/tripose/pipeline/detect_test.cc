// `tripose detect` on small videos written here (a moving stick figure,
// MJPG): the chunks, resuming after a lost chunk with the same detections,
// frame ranges, the import into a capture, and the errors a user gets.
// Needs the vendored MoveNet Lightning (scripts/vendor_models.sh); skipped
// without it. The real-video check is tests/cli/detect_pose2sim.sh.
#ifdef TRIPOSE_HAVE_TORCH
#include "tripose/pipeline/detect.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "tripose/core/error.h"
#include "tripose/core/error_testing.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/io/capture.h"

namespace tripose {
namespace {

bool HaveLightning() {
  try {
    (void)DefaultMoveNetModel(MoveNetKind::kLightning);
    return true;
  } catch (const Error&) {
    return false;
  }
}

std::string Dir(const std::string& name) {
  const std::string d = std::string(::testing::TempDir()) + "/detect_test_" + name;
  std::system(("rm -rf '" + d + "' '" + d + ".detections'").c_str());
  MakeDirs(d);
  return d;
}

// A stick figure walking left to right on a grey floor.
void WriteVideo(const std::string& path, int frames, int w, int h, double phase, double fps = 25.0) {
  cv::VideoWriter vw(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, cv::Size(w, h));
  ASSERT_TRUE(vw.isOpened()) << path;
  for (int f = 0; f < frames; ++f) {
    cv::Mat img(h, w, CV_8UC3, cv::Scalar(90, 100, 110));
    const double x = w * (0.3 + 0.4 * f / frames), s = h / 240.0, swing = std::sin(f * 0.4 + phase);
    auto P = [&](double dx, double dy) { return cv::Point(static_cast<int>(x + dx * s), static_cast<int>(dy * s)); };
    const cv::Scalar skin(150, 170, 210), shirt(40, 40, 200), legs(120, 60, 30);
    cv::circle(img, P(0, 45), static_cast<int>(12 * s), skin, cv::FILLED);
    cv::line(img, P(0, 58), P(0, 130), shirt, static_cast<int>(14 * s));
    cv::line(img, P(0, 70), P(-25 * swing, 115), shirt, static_cast<int>(6 * s));
    cv::line(img, P(0, 70), P(25 * swing, 115), shirt, static_cast<int>(6 * s));
    cv::line(img, P(0, 130), P(-20 * swing, 215), legs, static_cast<int>(8 * s));
    cv::line(img, P(0, 130), P(20 * swing, 215), legs, static_cast<int>(8 * s));
    vw.write(img);
  }
}

DetectOptions Options(const std::string& dir, const std::vector<std::string>& videos) {
  DetectOptions o;
  o.videos = videos;
  o.out = dir + "/capture";
  o.detections = dir + "/det";
  o.model.kind = MoveNetKind::kLightning;
  o.chunk_frames = 16;
  o.threads = 2;
  o.import = false;
  return o;
}

TEST(Detect, ChunksResumeAndRanges) {
  if (!HaveLightning()) GTEST_SKIP() << "MoveNet not vendored (scripts/vendor_models.sh)";
  const std::string d = Dir("chunks");
  WriteVideo(d + "/camA.avi", 40, 320, 240, 0.0);
  WriteVideo(d + "/camB.avi", 40, 320, 240, 1.0);
  DetectOptions o = Options(d, {d + "/camA.avi", d + "/camB.avi"});
  const DetectSummary s1 = RunDetectImpl(o);
  ASSERT_EQ(s1.cameras.size(), 2u);
  EXPECT_EQ(s1.cameras[0].name, "camA");
  EXPECT_EQ(s1.cameras[1].name, "camB");
  for (const auto& c : s1.cameras) {
    EXPECT_EQ(c.frames_detected, 40);
    EXPECT_EQ(c.frames_reused, 0);
    EXPECT_EQ(c.frames_failed, 0);
  }
  // Three chunks per camera (16 + 16 + 8), and one result per frame (one person).
  EXPECT_TRUE(PathExists(d + "/det/camA/00000000-00000015.json"));
  EXPECT_TRUE(PathExists(d + "/det/camA/00000016-00000031.json"));
  EXPECT_TRUE(PathExists(d + "/det/camA/00000032-00000039.json"));
  const std::string merged = ReadFile(d + "/det/camA.json");
  const Json a = ParseJson(merged, "camA.json");
  ASSERT_EQ(a.size(), 40u);
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i]["image_id"].get<int64_t>(), static_cast<int64_t>(i));
    EXPECT_EQ(a[i]["keypoints"].size(), 51u);
  }
  // A rerun reuses every chunk and writes the same detections.
  const DetectSummary s2 = RunDetectImpl(o);
  EXPECT_EQ(s2.cameras[0].frames_detected, 0);
  EXPECT_EQ(s2.cameras[0].frames_reused, 40);
  EXPECT_EQ(ReadFile(d + "/det/camA.json"), merged);
  // A run killed before its middle chunk was written: only that chunk is
  // detected again, and the result is the same (each chunk starts afresh).
  std::remove((d + "/det/camA/00000016-00000031.json").c_str());
  const DetectSummary s3 = RunDetectImpl(o);
  EXPECT_EQ(s3.cameras[0].frames_detected, 16);
  EXPECT_EQ(s3.cameras[0].frames_reused, 24);
  EXPECT_EQ(s3.cameras[1].frames_detected, 0);
  EXPECT_EQ(ReadFile(d + "/det/camA.json"), merged);
  // A frame range: only those frames, from chunks of their own.
  DetectOptions r = o;
  r.first_frame = 5;
  r.last_frame = 20;
  const DetectSummary s4 = RunDetectImpl(r);
  EXPECT_EQ(s4.cameras[0].frames_detected, 16);  // 5-15 and 16-20 are new chunks
  const Json ra = ReadJsonFile(d + "/det/camA.json");
  ASSERT_EQ(ra.size(), 16u);
  EXPECT_EQ(ra.front()["image_id"].get<int64_t>(), 5);
  EXPECT_EQ(ra.back()["image_id"].get<int64_t>(), 20);
  // Other settings in the same detections folder: refused, nothing replaced.
  DetectOptions other = o;
  other.model.crop_min_score = 0.5f;
  EXPECT_NE(testing::ErrorOf([&] { RunDetectImpl(other); }).find("other settings"), std::string::npos);
  EXPECT_TRUE(PathExists(d + "/det/camA/00000000-00000015.json"));
}

TEST(Detect, ImportsIntoACapture) {
  if (!HaveLightning()) GTEST_SKIP() << "MoveNet not vendored (scripts/vendor_models.sh)";
  const std::string d = Dir("import");
  MakeDirs(d + "/trial7/videos");
  WriteVideo(d + "/trial7/videos/c1.avi", 20, 320, 240, 0.0);
  WriteVideo(d + "/trial7/videos/c2.avi", 20, 320, 240, 2.0);
  DetectOptions o = Options(d, {d + "/trial7/videos/c1.avi", d + "/trial7/videos/c2.avi"});
  o.import = true;
  o.import_options.fov_deg = 70;
  o.import_options.select.min_confidence = 0.1f;
  const DetectSummary s = RunDetectImpl(o);
  ASSERT_TRUE(s.imported);
  const Capture cap = ReadCapture(o.out);
  ASSERT_EQ(cap.cameras.size(), 2u);
  EXPECT_EQ(cap.cameras[0].name, "c1");
  EXPECT_EQ(cap.cameras[0].width, 320);
  EXPECT_EQ(cap.cameras[0].height, 240);
  ASSERT_EQ(cap.sequences.size(), 1u);
  EXPECT_EQ(cap.sequences[0].name, "trial7");  // the folder above videos/
  EXPECT_EQ(cap.sequences[0].frames, 20);
  EXPECT_NEAR(cap.fps, 25.0, 1e-6);
  EXPECT_TRUE(PathExists(o.out + "/detect.json"));
  // A second detect into the same capture needs --append or --replace.
  EXPECT_NE(testing::ErrorOf([&] { RunDetectImpl(o); }).find("already holds a capture"), std::string::npos);
}

TEST(Detect, FramesThatFailToDecodeAreCounted) {
  if (!HaveLightning()) GTEST_SKIP() << "MoveNet not vendored (scripts/vendor_models.sh)";
  const std::string d = Dir("truncated");
  WriteVideo(d + "/whole.avi", 30, 160, 120, 0.0);
  // The file cut at 60%: the container still says 30 frames.
  const std::string bytes = ReadFile(d + "/whole.avi");
  WriteFileAtomic(d + "/cut.avi", bytes.substr(0, bytes.size() * 6 / 10));
  DetectOptions o = Options(d, {d + "/cut.avi"});
  const DetectSummary s = RunDetectImpl(o);
  ASSERT_EQ(s.cameras.size(), 1u);
  const auto& c = s.cameras[0];
  EXPECT_EQ(c.frames_in_video, 30);
  EXPECT_GT(c.frames_failed, 0);
  EXPECT_GT(c.frames_detected, 0);
  EXPECT_EQ(c.frames_detected + c.frames_failed, 30);
  bool warned = false;
  for (const auto& w : s.warnings) warned |= w.find("failed to decode") != std::string::npos;
  EXPECT_TRUE(warned);
  // The detections hold the frames that decoded, and only those.
  EXPECT_EQ(static_cast<int64_t>(ReadJsonFile(d + "/det/cut.json").size()), c.frames_detected);
}

// Results that would look right while wrong are said: intrinsics of another
// resolution, and a camera that sees nobody.
TEST(Detect, WarnsOfIntrinsicsForAnotherSizeAndOfEmptyViews) {
  if (!HaveLightning()) GTEST_SKIP() << "MoveNet not vendored (scripts/vendor_models.sh)";
  const std::string d = Dir("warnings");
  WriteVideo(d + "/c1.avi", 12, 320, 240, 0.0);
  {  // an empty grey room
    cv::VideoWriter vw(d + "/c2.avi", cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25.0, cv::Size(320, 240));
    for (int f = 0; f < 12; ++f) vw.write(cv::Mat(240, 320, CV_8UC3, cv::Scalar(90, 100, 110)));
  }
  // A Pose2Sim calibration made at 640x480.
  std::string toml;
  for (int c = 1; c <= 2; ++c)
    toml += "[cam_0" + std::to_string(c) + "]\nname = \"c" + std::to_string(c) +
            "\"\nsize = [ 640.0, 480.0]\nmatrix = [ [ 600.0, 0.0, 320.0], [ 0.0, 600.0, 240.0], [ 0.0, 0.0, 1.0]]\n"
            "distortions = [ 0.0, 0.0, 0.0, 0.0]\nrotation = [ 0.0, 0.0, 0.0]\ntranslation = [ " +
            std::to_string(c) + ".0, 0.0, 3.0]\nfisheye = false\n\n";
  WriteFileAtomic(d + "/Calib.toml", toml);
  DetectOptions o = Options(d, {d + "/c1.avi", d + "/c2.avi"});
  o.import = true;
  o.import_options.calib = d + "/Calib.toml";
  const DetectSummary s = RunDetectImpl(o);
  auto warned = [&](const std::string& camera, const std::string& text) {
    for (const auto& w : s.warnings)
      if (w.find("camera " + camera + ":") != std::string::npos && w.find(text) != std::string::npos) return true;
    return false;
  };
  EXPECT_TRUE(warned("c1", "are for 640x480"));
  EXPECT_TRUE(warned("c2", "are for 640x480"));
  EXPECT_EQ(s.cameras[1].frames_with_person, 0);
  EXPECT_TRUE(warned("c2", "in only 0 of 12 frames"));
  // The JSON summary carries them.
  EXPECT_NE(ReadFile(o.out + "/detect.json").find("are for 640x480"), std::string::npos);
  // Intrinsics of the videos' own size: no such warning.
  DetectOptions f = Options(Dir("warnings_fov"), {d + "/c1.avi"});
  f.import = true;
  f.import_options.fov_deg = 60;
  for (const auto& w : RunDetectImpl(f).warnings) EXPECT_EQ(w.find("are for"), std::string::npos) << w;
}

// Videos at different frame rates are matched row by row: said, per camera.
TEST(Detect, WarnsOfCamerasAtAnotherFrameRate) {
  if (!HaveLightning()) GTEST_SKIP() << "MoveNet not vendored (scripts/vendor_models.sh)";
  const std::string d = Dir("fps");
  WriteVideo(d + "/c1.avi", 6, 160, 120, 0.0, 25.0);
  WriteVideo(d + "/c2.avi", 6, 160, 120, 1.0, 30.0);
  WriteVideo(d + "/c3.avi", 6, 160, 120, 2.0, 25.0);
  const DetectSummary s = RunDetectImpl(Options(d, {d + "/c1.avi", d + "/c2.avi", d + "/c3.avi"}));
  std::vector<std::string> fps_warnings;
  for (const auto& w : s.warnings)
    if (w.find("fps") != std::string::npos) fps_warnings.push_back(w);
  ASSERT_EQ(fps_warnings.size(), 1u) << ::testing::PrintToString(s.warnings);
  EXPECT_NE(fps_warnings[0].find("camera c2: runs at 30 fps, camera c1 at 25"), std::string::npos) << fps_warnings[0];
  EXPECT_NE(fps_warnings[0].find("frame index"), std::string::npos);
}

TEST(Detect, BadInputsSayWhatIsWrong) {
  const std::string d = Dir("bad");
  DetectOptions o = Options(d, {d + "/none.mp4"});
  EXPECT_NE(testing::ErrorOf([&] { RunDetectImpl(o); }).find("no such video"), std::string::npos);
  WriteFileAtomic(d + "/text.mp4", "not a video at all");
  o.videos = {d + "/text.mp4"};
  EXPECT_NE(testing::ErrorOf([&] { RunDetectImpl(o); }).find("cannot open"), std::string::npos);
  o.videos = {d + "/a/cam.avi", d + "/b/cam.avi"};
  MakeDirs(d + "/a");
  MakeDirs(d + "/b");
  WriteVideo(d + "/a/cam.avi", 2, 64, 64, 0);
  WriteVideo(d + "/b/cam.avi", 2, 64, 64, 0);
  EXPECT_NE(testing::ErrorOf([&] { RunDetectImpl(o); }).find("two cameras are named cam"), std::string::npos);
  o.camera_names = {"x"};
  EXPECT_NE(testing::ErrorOf([&] { RunDetectImpl(o); }).find("1 camera names for 2 videos"), std::string::npos);
  o.camera_names = {"x", "y"};
  o.model.model = d + "/missing/model.json";
  EXPECT_NE(testing::ErrorOf([&] { RunDetectImpl(o); }).find("no such model file"), std::string::npos);
  o.model.model.clear();
  o.model.multipose_size = 100;
  EXPECT_NE(testing::ErrorOf([&] { RunDetectImpl(o); }).find("multiple of 32"), std::string::npos);
  EXPECT_NE(testing::ErrorOf([] { MoveNetKindFromName("blazepose"); }).find("lightning, thunder, multipose"),
            std::string::npos);
}

}  // namespace
}  // namespace tripose
#endif  // TRIPOSE_HAVE_TORCH
