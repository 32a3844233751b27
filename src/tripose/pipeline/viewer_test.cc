// The HTML viewer: self-contained, and it draws in a real browser (headless
// Chromium; the test skips when no Chromium is installed).
#include "tripose/pipeline/viewer.h"

#include <stdlib.h>

#include <cmath>
#include <filesystem>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/temp_dir_testing.h"
#include "tripose/io/export.h"
#include "tripose/io/export_testing.h"
#include "tripose/pipeline/render.h"

namespace tripose {
namespace {

std::string TempDir() { return testing::NewTempDir("viewer"); }

// The first of the usual Chromium/Chrome binaries on PATH, or "".
std::string FindChromium() {
  for (const char* name : {"chromium", "chromium-browser", "google-chrome", "google-chrome-stable"}) {
    const std::string cmd = std::string("command -v ") + name + " >/dev/null 2>&1";
    if (std::system(cmd.c_str()) == 0) return name;
  }
  return "";
}

int CountNear(const cv::Mat& img, const std::array<uint8_t, 3>& bgr, int tol) {
  int n = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      if (std::abs(p[0] - bgr[0]) <= tol && std::abs(p[1] - bgr[1]) <= tol && std::abs(p[2] - bgr[2]) <= tol) ++n;
    }
  return n;
}

RenderOptions ViewerOptions(const std::string& dir) {
  JointArray gt = MakeExportTestMotion(60, 50);
  JointArray pred = MakeExportTestMotion(60, 50, 0.02, 5);
  for (int c = 0; c < 3; ++c) pred(3, kLWrist, c) = std::numeric_limits<float>::quiet_NaN();
  WriteJointArray(dir + "/pred.npy", pred);
  WriteJointArray(dir + "/gt.npy", gt);
  RenderOptions o;
  o.pose3d = dir + "/pred.npy";
  o.pose3d_label = "prediction";
  o.gt3d = dir + "/gt.npy";
  o.html = dir + "/viewer.html";
  return o;
}

TEST(Viewer, FailsClearlyWithoutVendoredThreeJs) {
  if (ViewerAvailable())
    GTEST_SKIP() << "three.js is vendored in this build (the failure path needs a build without it)";
  const std::string dir = TempDir();
  try {
    RunRenderImpl(ViewerOptions(dir));
    FAIL() << "render --html must fail without three.js";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("vendor_web.sh"), std::string::npos) << e.what();
  }
}

TEST(Viewer, OneSelfContainedFile) {
  if (!ViewerAvailable()) GTEST_SKIP() << "three.js was not vendored at build time (run scripts/vendor_web.sh)";
  const std::string dir = TempDir();
  const RenderResult r = RunRenderImpl(ViewerOptions(dir));
  ASSERT_EQ(r.html_path, dir + "/viewer.html");
  const std::string html = ReadFile(r.html_path);
  EXPECT_GT(html.size(), 500000u);  // three.js inlined
  EXPECT_EQ(html.find("<script src"), std::string::npos);
  EXPECT_EQ(html.find("<link"), std::string::npos);
  EXPECT_EQ(html.find("import("), std::string::npos);
  EXPECT_NE(html.find(std::string("three.js ") + VendoredThreeJsVersion() + " inlined"), std::string::npos);
  // The data block parses and holds both sequences with every frame.
  const std::string open_tag = "<script id=\"tripose-data\" type=\"application/json\">";
  const size_t a = html.find(open_tag);
  ASSERT_NE(a, std::string::npos);
  const size_t b = html.find("</script>", a);
  const std::string json = html.substr(a + open_tag.size(), b - a - open_tag.size());
  const Json d = ParseJson(json, "viewer data");
  ASSERT_EQ(d["sequences"].size(), 2u);
  EXPECT_EQ(d["frames"], 60);
  EXPECT_EQ(d["sequences"][0]["poses"].size(), 60u);
  EXPECT_EQ(d["sequences"][0]["poses"][0].size(), 51u);
  EXPECT_TRUE(d["sequences"][0]["poses"][3][3 * kLWrist].is_null());
}

TEST(Viewer, DrawsInHeadlessChromium) {
  if (!ViewerAvailable()) GTEST_SKIP() << "three.js was not vendored at build time (run scripts/vendor_web.sh)";
  const std::string chromium = FindChromium();
  if (chromium.empty()) GTEST_SKIP() << "chromium absent: install the Debian package 'chromium' to run this test";
  const std::string dir = TempDir();
  RenderOptions o = ViewerOptions(dir);
  // A rig drawn with the prediction.
  RigFile rig;
  for (int i = 0; i < 3; ++i) {
    Camera c;
    c.name = "cam" + std::to_string(i);
    c.width = 800;
    c.height = 600;
    c.K << 700, 0, 400, 0, 700, 300, 0, 0, 1;
    const double ang = 2.1 * i;
    const Eigen::Vector3d C(4 * std::cos(ang), 4 * std::sin(ang), 1.6);
    const Eigen::Vector3d z = (Eigen::Vector3d(0, 0, 1) - C).normalized();
    const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
    c.cam_from_world_R.row(0) = x;
    c.cam_from_world_R.row(1) = z.cross(x);
    c.cam_from_world_R.row(2) = z;
    c.cam_from_world_t = -c.cam_from_world_R * C;
    rig.cameras.push_back(c);
  }
  WriteCamerasFile(dir + "/cameras.json", rig);
  o.cameras = dir + "/cameras.json";
  RunRenderImpl(o);

  const std::string shot = dir + "/shot.png", dom = dir + "/dom.html";
  const std::string flags =
      " --headless --no-sandbox --disable-gpu --enable-unsafe-swiftshader --disable-quic"
      " --no-first-run --disable-background-networking --disable-component-update --disable-sync"
      " --hide-scrollbars --window-size=800,600 --virtual-time-budget=2000";
  const std::string url = " file://" + o.html;
  const std::string cmd1 = "timeout 120 " + chromium + flags + " --user-data-dir=" + dir +
                           "/profile1 --screenshot=" + shot + url + " >" + dir + "/chromium1.log 2>&1";
  ASSERT_EQ(std::system(cmd1.c_str()), 0) << cmd1 << "\n" << ReadFile(dir + "/chromium1.log");
  // On failure, the page's own verdict helps: it marks <body data-state="drawn">
  // after its first frame, or shows <pre id="tripose-error">.
  auto page_state = [&]() -> std::string {
    const std::string cmd2 = "timeout 120 " + chromium + flags + " --user-data-dir=" + dir + "/profile2 --dump-dom" +
                             url + " >" + dom + " 2>" + dir + "/chromium2.log";
    if (std::system(cmd2.c_str()) != 0) return "(--dump-dom failed)";
    const std::string dumped = ReadFile(dom);
    const size_t body = dumped.find("<body");
    const size_t err = dumped.find("<pre id=\"tripose-error\"");
    return dumped.substr(body == std::string::npos ? 0 : body, 200) +
           (err == std::string::npos ? std::string() : "\n" + dumped.substr(err, 400));
  };
  const cv::Mat img = cv::imread(shot, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty()) << shot;
  EXPECT_EQ(img.cols, 800);
  EXPECT_EQ(img.rows, 600);
  cv::Scalar mean, sd;
  cv::meanStdDev(img, mean, sd);
  EXPECT_GT(sd[0] + sd[1] + sd[2], 10.0) << "blank screenshot";
  const int background = CountNear(img, kRenderBackgroundBgr, 6);
  const int left = CountNear(img, kRenderLeftBgr, 30), right = CountNear(img, kRenderRightBgr, 30),
            center = CountNear(img, kRenderCenterBgr, 30);
  std::printf("[viewer] %dx%d screenshot: %d background, %d left-bone, %d right-bone, %d spine pixels\n", img.cols,
              img.rows, background, left, right, center);
  const bool drawn = img.cols * img.rows - background > 3000 && left > 50 && right > 50 && center > 20;
  EXPECT_GT(img.cols * img.rows - background, 3000) << "too few drawn pixels";
  EXPECT_GT(left, 50);
  EXPECT_GT(right, 50);
  EXPECT_GT(center, 20);
  if (!drawn) ADD_FAILURE() << "the page: " << page_state();
}

}  // namespace
}  // namespace tripose
