#include "tripose/pipeline/render.h"

#include <stdlib.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <vector>

#include <cstdio>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <Eigen/Geometry>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/temp_dir_testing.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"
#include "tripose/io/export_testing.h"
#include "tripose/pipeline/synth.h"

namespace tripose {
namespace {

std::string TempDir() { return testing::NewTempDir("render"); }

// Pixels within `tol` (per channel) of a BGR colour.
int CountColour(const cv::Mat& img, const std::array<uint8_t, 3>& bgr, int tol = 24) {
  int n = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      if (std::abs(p[0] - bgr[0]) <= tol && std::abs(p[1] - bgr[1]) <= tol && std::abs(p[2] - bgr[2]) <= tol) ++n;
    }
  return n;
}

double StdDev(const cv::Mat& img) {
  cv::Scalar mean, sd;
  cv::meanStdDev(img, mean, sd);
  return (sd[0] + sd[1] + sd[2]) / 3;
}

int64_t DecodedFrames(const std::string& path, cv::Mat* frame_k = nullptr, int k = 0) {
  cv::VideoCapture cap(path);
  EXPECT_TRUE(cap.isOpened()) << path;
  int64_t n = 0;
  cv::Mat f;
  while (cap.read(f)) {
    if (frame_k && n == k) *frame_k = f.clone();
    ++n;
  }
  return n;
}

// Four cameras on a ring around the origin, 4 m away, 1.5 m high, looking at
// (0,0,1); world Z up.
RigFile RingRig() {
  RigFile rig;
  rig.world = "test ring, Z up";
  for (int i = 0; i < 4; ++i) {
    const double a = i * M_PI / 2 + 0.3;
    const Eigen::Vector3d C(4 * std::cos(a), 4 * std::sin(a), 1.5);
    const Eigen::Vector3d z = (Eigen::Vector3d(0, 0, 1) - C).normalized();
    const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
    const Eigen::Vector3d y = z.cross(x);
    Camera c;
    c.name = "cam" + std::to_string(i);
    c.width = 1000;
    c.height = 1000;
    c.K << 1100, 0, 500, 0, 1100, 500, 0, 0, 1;
    c.cam_from_world_R.row(0) = x;
    c.cam_from_world_R.row(1) = y;
    c.cam_from_world_R.row(2) = z;
    c.cam_from_world_t = -c.cam_from_world_R * C;
    rig.cameras.push_back(c);
  }
  return rig;
}

struct Inputs {
  std::string dir, pose3d, gt3d, cameras;
};

Inputs MakeInputs(int64_t frames) {
  Inputs in;
  in.dir = TempDir();
  in.pose3d = in.dir + "/pred.npy";
  in.gt3d = in.dir + "/gt.npy";
  in.cameras = in.dir + "/cameras.json";
  JointArray gt = MakeExportTestMotion(frames, 50);
  JointArray pred = MakeExportTestMotion(frames, 50, 0.02, 11);
  for (int j = 0; j < kNumJoints; ++j)
    for (int c = 0; c < 3; ++c) pred(frames / 3, j, c) = std::numeric_limits<float>::quiet_NaN();  // a missing frame
  WriteJointArray(in.pose3d, pred);
  WriteJointArray(in.gt3d, gt);
  WriteCamerasFile(in.cameras, RingRig());
  return in;
}

TEST(Render, VideoAndStillsOfPredictionGroundTruthAndRig) {
  const Inputs in = MakeInputs(30);
  RenderOptions o;
  o.pose3d = in.pose3d;
  o.gt3d = in.gt3d;
  o.cameras = in.cameras;
  o.up = UpAxis::kZ;
  o.out = in.dir + "/out/render.mp4";
  o.stills_dir = in.dir + "/stills";
  o.still_frames = {0, 10, 29};
  o.panel_height = 360;
  ::testing::internal::CaptureStderr();
  const RenderResult r = RunRenderImpl(o);
  const std::string progress = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(progress.find("render"), std::string::npos) << progress;  // the progress bar
  EXPECT_NE(progress.find("30/30"), std::string::npos) << progress;
  EXPECT_EQ(r.frames_in, 30);
  EXPECT_EQ(r.frames_rendered, 30);
  ASSERT_FALSE(r.video_path.empty());
  EXPECT_TRUE(PathExists(r.video_path));
  EXPECT_EQ(r.frame_height, 360);
  EXPECT_EQ(r.frame_width, 2 * 480);
  // H.264 where OpenCV's FFmpeg has an encoder for it (browsers play it), else mp4v.
  std::printf("[ render: .mp4 written as '%s' ]\n", r.video_codec.c_str());
  EXPECT_TRUE(r.video_codec == "avc1" || r.video_codec == "mp4v") << r.video_codec;
  {
    cv::VideoCapture cap(r.video_path);
    const int fourcc = static_cast<int>(cap.get(cv::CAP_PROP_FOURCC));
    const std::string tag{static_cast<char>(fourcc & 255), static_cast<char>((fourcc >> 8) & 255),
                          static_cast<char>((fourcc >> 16) & 255), static_cast<char>((fourcc >> 24) & 255)};
    EXPECT_EQ(tag, r.video_codec);
  }
  cv::Mat f5;
  EXPECT_EQ(DecodedFrames(r.video_path, &f5, 5), 30);
  ASSERT_FALSE(f5.empty());
  EXPECT_EQ(f5.cols, r.frame_width);
  EXPECT_EQ(f5.rows, r.frame_height);
  EXPECT_GT(StdDev(f5), 3.0);

  ASSERT_EQ(r.still_paths.size(), 3u);
  const cv::Mat still =
      cv::imread(r.still_paths[0], cv::IMREAD_COLOR);  // frame 0 (frame 10 of the prediction is missing)
  ASSERT_FALSE(still.empty());
  EXPECT_GT(StdDev(still), 3.0);
  const cv::Mat left_panel = still(cv::Rect(0, 0, 480, 360)), right_panel = still(cv::Rect(480, 0, 480, 360));
  for (const cv::Mat& panel : {left_panel, right_panel}) {
    EXPECT_GT(CountColour(panel, kRenderLeftBgr), 40);
    EXPECT_GT(CountColour(panel, kRenderRightBgr), 40);
    EXPECT_GT(CountColour(panel, kRenderCenterBgr), 8);  // small beside the rig
  }
  // The rig's frustums are drawn in the prediction panel only.
  const std::array<uint8_t, 3> frustum = {208, 128, 192};
  EXPECT_GT(CountColour(left_panel, frustum, 40), 40);
  EXPECT_LT(CountColour(right_panel, frustum, 40), 5);
  // The prediction's missing frame (10) shows no skeleton in its panel.
  const RenderResult r2 = [&] {
    RenderOptions o2 = o;
    o2.out.clear();
    o2.still_frames = {10};
    o2.stills_dir = in.dir + "/stills_missing";
    o2.gt3d.clear();
    o2.cameras.clear();
    return RunRenderImpl(o2);
  }();
  ASSERT_EQ(r2.still_paths.size(), 1u);
  const cv::Mat missing = cv::imread(r2.still_paths[0], cv::IMREAD_COLOR);
  EXPECT_EQ(CountColour(missing, kRenderLeftBgr, 10), 0);
}

std::string MakeCapture2d(const std::string& dir, int width, int height, int64_t frames);

TEST(Render, AviWithStride) {
  const Inputs in = MakeInputs(21);
  RenderOptions o;
  o.pose3d = in.pose3d;
  o.out = in.dir + "/render.avi";
  o.stride = 2;
  o.panel_height = 240;
  const RenderResult r = RunRenderImpl(o);
  EXPECT_EQ(r.video_codec, "MJPG");
  EXPECT_EQ(r.frames_rendered, 11);
  EXPECT_EQ(DecodedFrames(r.video_path), 11);
  EXPECT_EQ(r.fps, 50.0);  // nothing says otherwise

  // A triangulation's pose: the frame rate of the capture it names.
  const std::string tri = in.dir + "/tri";
  MakeDirs(tri + "/walk");
  const std::string cap = MakeCapture2d(in.dir + "/cap60", 320, 240, 21);
  WriteFileAtomic(tri + "/triangulation.json", Json{{"capture", cap}}.dump());
  std::filesystem::copy_file(in.pose3d, tri + "/walk/pose3d_world.npy");
  o.pose3d = tri + "/walk/pose3d_world.npy";
  o.out = in.dir + "/render60.avi";
  EXPECT_EQ(RunRenderImpl(o).fps, 60.0);
}

// A capture with one camera whose keypoints are a 2D skeleton moving across the image.
std::string MakeCapture2d(const std::string& dir, int width, int height, int64_t frames) {
  Capture cap;
  cap.fps = 60;
  Camera cam;
  cam.name = "cam01";
  cam.width = width;
  cam.height = height;
  cam.K << 1600, 0, width / 2.0, 0, 1600, height / 2.0, 0, 0, 1;
  cap.cameras = {cam};
  CaptureSequence seq;
  seq.name = "trial";
  seq.frames = frames;
  cap.sequences = {seq};
  const JointArray motion = MakeExportTestMotion(frames, 60);
  JointArray kp(frames);
  for (int64_t f = 0; f < frames; ++f)
    for (int j = 0; j < kNumJoints; ++j) {
      // Side view: u from the motion's x, v from its height.
      kp(f, j, 0) = static_cast<float>(width / 2.0 + 0.35 * height * (motion(f, j, 0) - motion(0, kHip, 0)));
      kp(f, j, 1) = static_cast<float>(height * 0.9 - 0.45 * height * motion(f, j, 2));
      kp(f, j, 2) = 0.9f;
    }
  WriteCapture(dir, cap, {{kp}});
  return dir;
}

TEST(Render, KeypointsOnBlankCanvas) {
  const std::string dir = TempDir();
  MakeCapture2d(dir + "/cap", 640, 480, 12);
  RenderOptions o;
  o.capture = dir + "/cap";
  o.stills_dir = dir + "/stills";
  o.out = dir + "/kp.mp4";
  o.panel_height = 240;
  const RenderResult r = RunRenderImpl(o);
  EXPECT_EQ(r.frame_width, 320);
  EXPECT_EQ(DecodedFrames(r.video_path), 12);
  ASSERT_EQ(r.still_paths.size(), 3u);  // first, middle, last
  const cv::Mat still = cv::imread(r.still_paths[0], cv::IMREAD_COLOR);
  EXPECT_GT(StdDev(still), 3.0);
  EXPECT_GT(CountColour(still, kRenderLeftBgr), 20);
  EXPECT_GT(CountColour(still, kRenderRightBgr), 20);
}

// A capture with every person: the 2D panel draws the camera's other
// tracked people in grey (150, 150, 150) with their track ids, and only the
// main person with --main-only-2d.
TEST(Render, TwoDPanelShowsTheOtherTrackedPeople) {
  const std::string dir = TempDir();
  SynthOptions so;
  so.builtin = {"walk", "jog"};
  so.builtin_seconds = 1.0;
  so.people = 2;
  so.rig = "ring:4";
  so.out = dir + "/cap";
  RunSynthImpl(so);
  RenderOptions o;
  o.capture = so.out;
  o.stills_dir = dir + "/all";
  o.still_frames = {10};
  o.progress = false;
  const cv::Mat all = cv::imread(RunRenderImpl(o).still_paths.at(0), cv::IMREAD_COLOR);
  o.people_2d = false;
  o.stills_dir = dir + "/main";
  const cv::Mat main = cv::imread(RunRenderImpl(o).still_paths.at(0), cv::IMREAD_COLOR);
  const std::array<uint8_t, 3> grey = {150, 150, 150};
  EXPECT_GT(CountColour(all, grey, 6), 50);
  EXPECT_LT(CountColour(main, grey, 6), CountColour(all, grey, 6) / 5);
  EXPECT_GT(CountColour(main, kRenderLeftBgr), 20);
}

TEST(Render, KeypointsOverPose2SimVideo) {
  const std::string video = std::string(TRIPOSE_SHARED_DIR) +
                            "/data/pose2sim/S00_Demo_Session/S00_P00_SingleParticipant/S00_P00_T01_BalancingTrial/"
                            "videos/cam01.mp4";
  if (!PathExists(video)) GTEST_SKIP() << "shared data absent: " << video;
  const std::string dir = TempDir();
  MakeCapture2d(dir + "/cap", 1080, 1920, 100);
  RenderOptions o;
  o.capture = dir + "/cap";
  o.video = video;
  o.out = dir + "/over.mp4";
  o.max_frames = 12;
  o.still_frames = {7};
  o.stills_dir = dir + "/stills";
  o.panel_height = 480;
  const RenderResult r = RunRenderImpl(o);
  EXPECT_EQ(r.frames_in, 100);
  EXPECT_EQ(r.frames_rendered, 12);
  EXPECT_EQ(r.frame_width, 270);
  {
    // The automatic height: the camera's resolution, capped at 1080 px (the
    // 1080x1920 camera was drawn at 270x480 before).
    RenderOptions a = o;
    a.panel_height = 0;
    a.max_frames = 2;
    a.stills_dir.clear();
    a.out = dir + "/over_auto.mp4";
    const RenderResult ra = RunRenderImpl(a);
    EXPECT_EQ(ra.frame_height, 1080);
    EXPECT_EQ(ra.frame_width, 608);  // 1080 x 1080 / 1920 = 607.5, even
  }
  EXPECT_EQ(DecodedFrames(r.video_path), 12);
  // The still's background is frame 7 of the video.
  cv::VideoCapture cap(video);
  cv::Mat vf;
  for (int i = 0; i <= 7; ++i) ASSERT_TRUE(cap.read(vf));
  cv::Mat small;
  cv::resize(vf, small, cv::Size(270, 480), 0, 0, cv::INTER_AREA);
  ASSERT_EQ(r.still_paths.size(), 1u);
  const cv::Mat still = cv::imread(r.still_paths[0], cv::IMREAD_COLOR);
  ASSERT_EQ(still.size(), small.size());
  // Compare below the titles, away from the skeleton's pixels.
  cv::Mat diff;
  cv::absdiff(still, small, diff);
  cv::Mat gray;
  cv::cvtColor(diff, gray, cv::COLOR_BGR2GRAY);
  const double close_fraction = cv::countNonZero(gray(cv::Rect(0, 60, 270, 420)) < 8) / (270.0 * 420.0);
  EXPECT_GT(close_fraction, 0.8);
  cv::Mat blank(small.size(), CV_8UC3, cv::Scalar(48, 48, 48));
  cv::absdiff(still, blank, diff);
  cv::cvtColor(diff, gray, cv::COLOR_BGR2GRAY);
  EXPECT_LT(cv::countNonZero(gray(cv::Rect(0, 60, 270, 420)) < 8) / (270.0 * 420.0), 0.5);
  EXPECT_GT(CountColour(still, kRenderLeftBgr), 20);
}

TEST(Render, ClearErrors) {
  RenderOptions o;
  o.out = "/tmp/x.mp4";
  EXPECT_THROW(o.Check(), Error);  // nothing to draw
  o.pose3d = "/tmp/p.npy";
  o.out = "/tmp/x.gif";
  try {
    o.Check();
    FAIL() << "GIF must be rejected";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(".mp4"), std::string::npos);
  }
  o.out = "/tmp/x.mp4";
  o.video = "/tmp/v.mp4";
  EXPECT_THROW(o.Check(), Error);  // --video needs 2D keypoints
  o.video.clear();
  EXPECT_THROW(ParseUpAxis("q", "render: --up"), Error);  // the up axis is parsed at the command line
}

}  // namespace
}  // namespace tripose
