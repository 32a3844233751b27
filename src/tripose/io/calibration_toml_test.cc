#include "tripose/io/calibration_toml.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"

namespace tripose {
namespace {

namespace fs = std::filesystem;

const std::string kDemo = std::string(TRIPOSE_SHARED_DIR) + "/data/pose2sim/S00_Demo_Session";
const std::string kDemoToml = kDemo + "/S00_Calibration/Calib_qualisys.toml";
const std::string kFixture = std::string(TRIPOSE_SOURCE_DIR) + "/tests/fixtures/import/calib_two_cameras.toml";

Eigen::Matrix3d CvRodrigues(const Eigen::Vector3d& r) {
  cv::Mat rv = (cv::Mat_<double>(3, 1) << r.x(), r.y(), r.z()), R;
  cv::Rodrigues(rv, R);
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m(i, j) = R.at<double>(i, j);
  return m;
}

TEST(CalibrationToml, Pose2SimDemoValuesExactly) {
  if (!fs::exists(kDemoToml)) GTEST_SKIP() << "shared data absent: " << kDemoToml;
  const TomlCalibration c = ReadCalibrationToml(kDemoToml);
  ASSERT_EQ(c.cameras.size(), 4u);
  EXPECT_EQ(c.cameras[0].name, "cam_01");
  EXPECT_EQ(c.cameras[3].name, "cam_04");
  for (const Camera& cam : c.cameras) {
    EXPECT_EQ(cam.width, 1088);
    EXPECT_EQ(cam.height, 1920);
    EXPECT_EQ(cam.dist[4], 0.0);
  }
  const Camera& c1 = c.cameras[0];
  EXPECT_EQ(c1.K(0, 0), 1681.244873046875);
  EXPECT_EQ(c1.K(1, 1), 1681.075439453125);
  EXPECT_EQ(c1.K(0, 2), 532.97369384375);
  EXPECT_EQ(c1.K(1, 2), 948.137390140625);
  EXPECT_EQ(c1.K(0, 1), 0.0);
  EXPECT_EQ(c1.dist[0], -0.000721609375);
  EXPECT_EQ(c1.dist[3], 1.078125e-05);
  EXPECT_EQ(c1.cam_from_world_t.x(), 0.3211048899999996);
  EXPECT_EQ(c1.cam_from_world_t.z(), 2.8907130499999996);
  const Camera& c4 = c.cameras[3];
  EXPECT_EQ(c4.K(0, 0), 1675.234985359375);
  EXPECT_EQ(c4.K(1, 2), 964.0302734375);
  EXPECT_EQ(c4.cam_from_world_t.y(), 0.04894934000000107);
  // Rotation = Rodrigues(rotation), as OpenCV computes it.
  const Eigen::Matrix3d R1 = CvRodrigues({1.6882754799999993, 1.0483220499999997, -0.41955852000000016});
  EXPECT_LT((c1.cam_from_world_R - R1).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_TRUE(c.has_metadata);
  EXPECT_FALSE(c.adjusted);
  EXPECT_EQ(c.error_px, 0.0);
  // world-to-camera: the cameras are 2.5-5 m from the world origin (the
  // capture volume), which lies in front of each of them.
  for (const Camera& cam : c.cameras) {
    EXPECT_GT(cam.CenterInWorld().norm(), 2.5);
    EXPECT_LT(cam.CenterInWorld().norm(), 5.0);
    EXPECT_GT(cam.WorldToCam(Eigen::Vector3d::Zero()).z(), 0.0) << cam.name;
  }
}

TEST(CalibrationToml, SizeIsWidthHeightAsTheVideosShow) {
  if (!fs::exists(kDemoToml)) GTEST_SKIP() << "shared data absent: " << kDemoToml;
  const TomlCalibration c = ReadCalibrationToml(kDemoToml);
  int checked = 0;
  for (int i = 0; i < 4; ++i) {
    const std::string video =
        kDemo + "/S00_P00_SingleParticipant/S00_P00_T01_BalancingTrial/videos/cam0" + std::to_string(i + 1) + ".mp4";
    cv::VideoCapture v(video);
    if (!v.isOpened()) continue;
    const int w = static_cast<int>(v.get(cv::CAP_PROP_FRAME_WIDTH));
    const int h = static_cast<int>(v.get(cv::CAP_PROP_FRAME_HEIGHT));
    // Portrait videos: 1080 or 1088 wide, 1920 high (cam01/02 are 1080 wide,
    // their calibration says 1088: the Qualisys sensor size).
    EXPECT_EQ(c.cameras[i].height, h);
    EXPECT_LE(std::abs(c.cameras[i].width - w), 8);
    EXPECT_LT(w, h);
    ++checked;
  }
  if (checked == 0) GTEST_SKIP() << "OpenCV cannot open the demo videos here";
}

TEST(CalibrationToml, FixtureFileOrderNamesIntegersAndFiveDistortions) {
  const TomlCalibration c = ReadCalibrationToml(kFixture);
  ASSERT_EQ(c.cameras.size(), 2u);
  EXPECT_EQ(c.cameras[0].name, "side");   // [cam_10] first: file order, not key order
  EXPECT_EQ(c.cameras[1].name, "cam 2");  // name defaults to the (quoted) key
  EXPECT_EQ(c.cameras[0].width, 1920);
  EXPECT_EQ(c.cameras[0].height, 1080);
  EXPECT_EQ(c.cameras[0].K(0, 0), 1500.0);
  EXPECT_EQ(c.cameras[0].K(1, 1), 1500.5);
  EXPECT_EQ(c.cameras[0].dist[4], 0.01);
  EXPECT_NEAR(c.cameras[0].cam_from_world_R(0, 2), 1.0, 1e-15);  // 90 degrees about y
  EXPECT_TRUE(c.adjusted);
  EXPECT_EQ(c.error_px, 0.42);
  const TomlCalibration mm = ReadCalibrationToml(kFixture, 0.001);
  EXPECT_EQ(mm.cameras[0].cam_from_world_t.z(), 3.0 * 0.001);
}

TEST(CalibrationToml, RoundTripIsExact) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  TomlCalibration in;
  for (int i = 0; i < 6; ++i) {
    Camera c;
    c.name = i == 2 ? "with space" : i == 3 ? "quote\"d" : "cam_" + std::to_string(i);
    c.width = 640 + 97 * i;
    c.height = 480 + 31 * i;
    c.K << 1000 + 123.456789 * u(rng), 0.01 * i, 320 + u(rng), 0, 1000 + 111.1 * u(rng), 240 + u(rng), 0, 0, 1;
    for (int k = 0; k < 5; ++k) c.dist[k] = (k == 4 && i % 2) ? 0.0 : 0.1 * u(rng);
    Eigen::Vector3d r(u(rng), u(rng), u(rng));
    if (i == 4) r = r.normalized() * (M_PI - 1e-9);  // near pi
    if (i == 5) r *= 1e-12;                          // near identity
    c.cam_from_world_R = RotationFromRodrigues(r);
    c.cam_from_world_t = Eigen::Vector3d(u(rng), u(rng), 3 + u(rng)) * 1.234567890123;
    in.cameras.push_back(c);
  }
  in.error_px = 0.3141592653589793;
  in.adjusted = true;
  const std::string text = CalibrationTomlToString(in);
  const TomlCalibration out = ParseCalibrationToml(text, "roundtrip.toml");
  ASSERT_EQ(out.cameras.size(), in.cameras.size());
  for (size_t i = 0; i < in.cameras.size(); ++i) {
    const Camera &a = in.cameras[i], &b = out.cameras[i];
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.width, b.width);
    EXPECT_EQ(a.height, b.height);
    for (int k = 0; k < 9; ++k) EXPECT_EQ(a.K.data()[k], b.K.data()[k]) << i;
    for (int k = 0; k < 5; ++k) EXPECT_EQ(a.dist[k], b.dist[k]) << i;
    for (int k = 0; k < 3; ++k) EXPECT_EQ(a.cam_from_world_t[k], b.cam_from_world_t[k]) << i;
    EXPECT_LT((a.cam_from_world_R - b.cam_from_world_R).cwiseAbs().maxCoeff(), 1e-14) << i;
  }
  EXPECT_EQ(out.error_px, in.error_px);
  EXPECT_TRUE(out.adjusted);
  // Pose2Sim's layout: 4 distortions when k3 = 0, fisheye key, metadata.
  EXPECT_NE(text.find("[cam_1]\nname = \"cam_1\"\nsize = [ 737.0, 511.0]\n"), std::string::npos) << text;
  EXPECT_NE(text.find("[\"with space\"]"), std::string::npos);
  EXPECT_NE(text.find("fisheye = false"), std::string::npos);
  EXPECT_NE(text.find("[metadata]\nadjusted = true\nerror = 0.3141592653589793\n"), std::string::npos);
  // The demo file survives a write/read cycle.
  if (fs::exists(kDemoToml)) {
    const TomlCalibration demo = ReadCalibrationToml(kDemoToml);
    const std::string path =
        (fs::temp_directory_path() / ("tripose_calib_" + std::to_string(::getpid()) + ".toml")).string();
    WriteCalibrationToml(path, demo.cameras);
    const TomlCalibration again = ReadCalibrationToml(path);
    for (size_t i = 0; i < demo.cameras.size(); ++i) {
      EXPECT_EQ(demo.cameras[i].K, again.cameras[i].K);
      EXPECT_EQ(demo.cameras[i].cam_from_world_t, again.cameras[i].cam_from_world_t);
      EXPECT_LT((demo.cameras[i].cam_from_world_R - again.cameras[i].cam_from_world_R).cwiseAbs().maxCoeff(), 1e-14);
    }
    const std::string written = ReadFile(path);
    EXPECT_NE(written.find("size = [ 1088.0, 1920.0]\n"), std::string::npos) << written;
    EXPECT_NE(written.find("distortions = [ -0.000721609375, 0.002187234375, 9.5e-06, 1.078125e-05]"),
              std::string::npos)
        << written;
    fs::remove(path);
  }
}

TEST(CalibrationToml, RodriguesMatchesOpenCV) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 200; ++i) {
    Eigen::Vector3d r(u(rng), u(rng), u(rng));
    r = r.normalized() * (i < 10 ? 1e-9 * i : i < 20 ? M_PI - 1e-6 * (i - 10) : std::abs(u(rng)) * M_PI);
    const Eigen::Matrix3d R = RotationFromRodrigues(r);
    EXPECT_LT((R - CvRodrigues(r)).cwiseAbs().maxCoeff(), 1e-12) << i;
    const Eigen::Vector3d back = RodriguesFromRotation(R);
    EXPECT_LT((RotationFromRodrigues(back) - R).cwiseAbs().maxCoeff(), 1e-12) << i;
  }
}

void ExpectOneLineError(const std::string& text, const std::string& what) {
  const std::string path =
      (fs::temp_directory_path() / ("tripose_badcalib_" + std::to_string(::getpid()) + ".toml")).string();
  WriteFileAtomic(path, text);
  try {
    ReadCalibrationToml(path);
    ADD_FAILURE() << "no error for " << what;
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(path), std::string::npos) << what << ": " << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << what << ": " << m;
  }
  fs::remove(path);
}

TEST(CalibrationToml, MalformedFilesGiveOneLineErrorsNamingTheFile) {
  const std::string good = ReadFile(kFixture);
  // Truncations that break the syntax or drop required fields (a cut at a
  // line end can leave a valid file; these do not).
  for (size_t cut : {size_t{0}, size_t{150}, size_t{200}, size_t{260}, good.size() / 2})
    ExpectOneLineError(good.substr(0, cut), "truncated at " + std::to_string(cut));
  const std::string cam =
      "[c]\nsize = [640, 480]\nmatrix = [[500, 0, 320], [0, 500, 240], [0, 0, 1]]\n"
      "distortions = [0, 0, 0, 0]\nrotation = [0, 0, 0]\ntranslation = [0, 0, 1]\n";
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string s = cam;
    s.replace(s.find(from), from.size(), to);
    return s;
  };
  ExpectOneLineError(replace("size = [640, 480]", "size = [640]"), "size with one value");
  ExpectOneLineError(replace("size = [640, 480]", "size = [-640, 480]"), "negative size");
  ExpectOneLineError(replace("size = [640, 480]", "size = [640.5, 480]"), "fractional size");
  ExpectOneLineError(replace("[0, 0, 1]]", "]"), "2x3 matrix");
  ExpectOneLineError(replace("[[500, 0", "[[-500, 0"), "negative focal");
  ExpectOneLineError(replace("[0, 0, 1]]", "[0, 0, 2]]"), "last row not 0 0 1");
  ExpectOneLineError(replace("distortions = [0, 0, 0, 0]", "distortions = [0, 0, 0]"), "3 distortions");
  ExpectOneLineError(replace("rotation = [0, 0, 0]", "rotation = [0, 0]"), "2 rotation values");
  ExpectOneLineError(replace("rotation = [0, 0, 0]", "rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 2]]"),
                     "3x3 not a rotation");
  ExpectOneLineError(replace("translation = [0, 0, 1]", "translation = [0, \"a\", 1]"), "string translation");
  ExpectOneLineError(replace("translation = [0, 0, 1]\n", ""), "no translation");
  ExpectOneLineError(cam + "fisheye = true\n", "fisheye");
  ExpectOneLineError(cam + "name = 5\n", "name a number");
  ExpectOneLineError("answer = 42\n" + cam, "top-level value");
  ExpectOneLineError("[metadata]\nadjusted = false\n", "no cameras");
  ExpectOneLineError(cam + "\n[d]\nname = \"c\"\n" + cam.substr(4), "duplicated name");
  ExpectOneLineError("[c]\nsize = [640, 480\n", "unclosed array");
  ExpectOneLineError(std::string("\0\1\2", 3), "binary");
  EXPECT_THROW(ReadCalibrationToml("/nonexistent/calib.toml"), Error);
  EXPECT_THROW(ParseCalibrationToml(cam, "x.toml", 0.0), Error);
}

// Regression (fuzz_io_calibration_toml, docs/robustness.md): invalid UTF-8
// inside a literal-string key made toml11 read past its buffer
// (AddressSanitizer heap-buffer-overflow in toml::detail::location::reset).
TEST(CalibrationToml, InvalidUtf8IsAnErrorNotAnOverread) {
  const std::string crash("\x20\x27\xff\xff\xfb\xff\xff\xff\xff\xff\x09\x23\x4f\x20\x20\x09\x54\x27", 18);
  try {
    ParseCalibrationToml(crash, "crash.toml");
    FAIL() << "accepted";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "crash.toml: invalid TOML (line 1: byte 2 is not valid UTF-8)");
  }
  // Valid UTF-8 in a name still reads.
  const std::string ok =
      "[cam_01]\nname = \"cam\xc3\xa9\"\nsize = [ 640.0, 480.0]\n"
      "matrix = [ [ 500.0, 0.0, 320.0], [ 0.0, 500.0, 240.0], [ 0.0, 0.0, 1.0]]\n"
      "distortions = [ 0.0, 0.0, 0.0, 0.0]\nrotation = [ 0.0, 0.0, 0.0]\n"
      "translation = [ 0.0, 0.0, 0.0]\n";
  EXPECT_EQ(ParseCalibrationToml(ok, "ok.toml").cameras.at(0).name, "cam\xc3\xa9");
}

}  // namespace
}  // namespace tripose
