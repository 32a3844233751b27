#include "tripose/pipeline/export.h"

#include <stdlib.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <vector>
#include <map>
#include <sstream>

#include <gtest/gtest.h>
#include <toml.hpp>

#include <Eigen/Geometry>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/temp_dir_testing.h"
#include "tripose/core/joint_array.h"
#include "tripose/pipeline/filter.h"
#include "tripose/io/c3d.h"
#include "tripose/io/calibration_toml.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/export_testing.h"

namespace tripose {
namespace {

std::string TempDir() { return testing::NewTempDir("export"); }

std::map<std::string, Camera> CamerasFromPose2SimToml(const toml::value& v);

size_t CountLines(const std::string& s) {
  size_t n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

TEST(ExportCommand, C3dAndFilteringBeforeWriting) {
  const std::string dir = TempDir();
  JointArray poses = MakeExportTestMotion(40, 25);
  for (int64_t f = 10; f < 13; ++f)
    for (int c = 0; c < 3; ++c) poses(f, kHead, c) = std::numeric_limits<float>::quiet_NaN();
  WriteJointArray(dir + "/walk.npy", poses);
  ExportOptions o;
  o.poses = dir + "/walk.npy";
  o.fps = 25;
  o.outs = {dir + "/walk.c3d"};
  ExportResult r = RunExportImpl(o);
  EXPECT_FALSE(r.filtered);
  EXPECT_EQ(r.frames_with_missing, 3);
  C3dPoints c = ReadC3d(ReadFile(dir + "/walk.c3d"), "walk.c3d");
  EXPECT_EQ(c.frames, 40);
  EXPECT_EQ(c.points(), kNumJoints);
  EXPECT_TRUE(std::isnan(c.xyz[(11 * kNumJoints + kHead) * 3]));
  // Input Z up, file Z up, millimetres.
  EXPECT_NEAR(c.xyz[(5 * kNumJoints + 0) * 3 + 2], 1000.0 * poses(5, 0, 2), 1e-2);
  o.filter.fill_gaps = 5;
  o.filter.cutoff_hz = 4;
  r = RunExportImpl(o);
  EXPECT_TRUE(r.filtered);
  EXPECT_EQ(r.filter.gaps_filled, 1);
  EXPECT_EQ(r.frames_with_missing, 0);
  c = ReadC3d(ReadFile(dir + "/walk.c3d"), "walk.c3d");
  EXPECT_FALSE(std::isnan(c.xyz[(11 * kNumJoints + kHead) * 3]));
  o.filter.cutoff_hz = 20;  // above fps / 2
  EXPECT_THROW(RunExportImpl(o), Error);
}

TEST(FilterCommand, WritesTheFilteredPosesAndAReportAndNeverTheInput) {
  const std::string dir = TempDir();
  JointArray poses = MakeExportTestMotion(60, 30);
  for (int64_t f = 20; f < 24; ++f)
    for (int c = 0; c < 3; ++c) poses(f, 3, c) = std::numeric_limits<float>::quiet_NaN();
  WriteJointArray(dir + "/p.npy", poses);
  FilterOptions o;
  o.poses = dir + "/p.npy";
  o.out = dir + "/p.f.npy";
  o.filter.fps = 30;
  const FilterResult r = RunFilterImpl(o);
  EXPECT_EQ(r.stats.gaps_filled, 1);
  EXPECT_EQ(r.stats.samples_filled, 4);
  const JointArray out = ReadJointArray(dir + "/p.f.npy");
  EXPECT_EQ(out.frames, 60);
  EXPECT_FALSE(std::isnan(out(21, 3, 0)));
  const Json rep = ParseJson(ReadFile(dir + "/p.f.npy.filter.json"), "filter.json");
  EXPECT_EQ(rep["gaps_filled"], 1);
  EXPECT_EQ(rep["interpolation"], "linear");
  o.out = dir + "/./p.npy";
  EXPECT_THROW(RunFilterImpl(o), Error);
  EXPECT_TRUE(std::isnan(ReadJointArray(dir + "/p.npy")(21, 3, 0))) << "the input was overwritten";
  o.out = dir + "/q.npy";
  o.filter.fps = 0;
  EXPECT_THROW(RunFilterImpl(o), Error);  // no fps, no capture
}

TEST(ExportCommand, WritesEveryFormatFromOneNpy) {
  const std::string dir = TempDir();
  JointArray poses = MakeExportTestMotion(25, 25);
  for (int c = 0; c < 3; ++c) poses(3, kHead, c) = std::numeric_limits<float>::quiet_NaN();
  WriteJointArray(dir + "/walk.npy", poses);
  RigFile rig;
  for (int i = 0; i < 2; ++i) {
    Camera c;
    c.name = "cam" + std::to_string(i);
    c.width = 640;
    c.height = 480;
    c.K << 500, 0, 320, 0, 500, 240, 0, 0, 1;
    c.cam_from_world_t = Eigen::Vector3d(0.5 * i, 0, 3);
    rig.cameras.push_back(c);
  }
  rig.summary["reprojection_px"] = {{"median", 6.39}, {"p90", 12.0}};  // as calibrate writes it
  WriteCamerasFile(dir + "/cameras.json", rig);

  ExportOptions o;
  o.poses = dir + "/walk.npy";
  o.cameras = dir + "/cameras.json";
  o.fps = 25;
  o.outs = {dir + "/out/walk.csv", dir + "/out/walk.json", dir + "/out/walk.trc", dir + "/out/walk.bvh",
            dir + "/out/calib.toml"};
  const ExportResult r = RunExportImpl(o);
  ASSERT_EQ(r.written.size(), 5u);
  EXPECT_EQ(r.frames, 25);
  EXPECT_EQ(r.frames_with_missing, 1);
  EXPECT_TRUE(r.has_bvh);
  EXPECT_LT(r.bvh.fk_error_max_all_m, 1e-4);
  EXPECT_EQ(CountLines(ReadFile(dir + "/out/walk.csv")), 1u + 25u * 17u);
  EXPECT_EQ(ParseJson(ReadFile(dir + "/out/walk.json"), "json")["frames"], 25);
  const std::string trc = ReadFile(dir + "/out/walk.trc");
  EXPECT_EQ(trc.substr(0, trc.find('\n')), "PathFileType\t4\t(X/Y/Z)\twalk.trc");
  EXPECT_EQ(CountLines(trc), 5u + 25u);
  const std::string bvh = ReadFile(dir + "/out/walk.bvh");
  EXPECT_NE(bvh.find("Frames: 25\nFrame Time: 0.04000000\n"), std::string::npos);
  const auto cams = CamerasFromPose2SimToml(toml::parse(dir + "/out/calib.toml"));
  ASSERT_EQ(cams.size(), 2u);
  EXPECT_EQ(cams.at("cam1").width, 640);
  EXPECT_NEAR(cams.at("cam1").cam_from_world_t.x(), 0.5, 1e-15);
  // [metadata] error is the calibration's reprojection median, not 0.
  EXPECT_NEAR(toml::find<double>(toml::parse(dir + "/out/calib.toml"), "metadata", "error"), 6.39, 1e-12);
  EXPECT_NE(r.BriefReport().find("bvh"), std::string::npos);

  // The wide CSV layout and a forced format.
  o.outs = {dir + "/out/walk_wide.txt"};
  o.format = "csv";
  o.csv_layout = "wide";
  RunExportImpl(o);
  EXPECT_EQ(CountLines(ReadFile(dir + "/out/walk_wide.txt")), 1u + 25u);
}

TEST(ExportCommand, ClearErrors) {
  ExportOptions o;
  o.outs = {"/tmp/x.xyz"};
  o.poses = "/tmp/none.npy";
  EXPECT_THROW(o.Check(), Error);
  o.outs = {"/tmp/calib.toml"};
  try {
    o.Check();
    FAIL() << "a .toml without --cameras must be rejected";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--cameras"), std::string::npos);
  }
  o.outs = {"/tmp/walk.trc"};
  EXPECT_THROW(ParseUpAxis("sideways", "export: --up"), Error);  // parsed at the command line
  o.up = UpAxis::kZ;
  EXPECT_THROW(RunExportImpl(o), Error);  // /tmp/none.npy does not exist
}

// ----------------------------------------------------------------- TOML, read back with toml11 directly

// The Pose2Sim calibration TOML read as Pose2Sim reads it: every table but
// [metadata] is a camera; rotation is a Rodrigues vector of cam_from_world.
std::map<std::string, Camera> CamerasFromPose2SimToml(const toml::value& v) {
  std::map<std::string, Camera> out;
  for (const auto& [key, table] : v.as_table()) {
    if (key == "metadata") continue;
    Camera c;
    c.name = toml::find<std::string>(table, "name");
    const auto size = toml::find<std::vector<double>>(table, "size");
    c.width = static_cast<int>(size.at(0));
    c.height = static_cast<int>(size.at(1));
    const auto K = toml::find<std::vector<std::vector<double>>>(table, "matrix");
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 3; ++col) c.K(r, col) = K.at(r).at(col);
    const auto d = toml::find<std::vector<double>>(table, "distortions");
    EXPECT_GE(d.size(), 4u);
    for (size_t k = 0; k < d.size() && k < 5; ++k) c.dist[k] = d[k];
    const auto r = toml::find<std::vector<double>>(table, "rotation");
    const Eigen::Vector3d rv(r.at(0), r.at(1), r.at(2));
    c.cam_from_world_R =
        rv.norm() > 0 ? Eigen::AngleAxisd(rv.norm(), rv.normalized()).toRotationMatrix() : Eigen::Matrix3d::Identity();
    const auto t = toml::find<std::vector<double>>(table, "translation");
    c.cam_from_world_t = Eigen::Vector3d(t.at(0), t.at(1), t.at(2));
    EXPECT_FALSE(toml::find<bool>(table, "fisheye"));
    out[key] = c;
  }
  EXPECT_FALSE(toml::find<bool>(v, "metadata", "adjusted"));
  return out;
}

TEST(ExportCommand, TomlHoldsTheRig) {
  const std::string dir = TempDir();
  RigFile rig;
  for (int i = 0; i < 3; ++i) {
    Camera c;
    c.name = "cam" + std::to_string(i);
    c.width = 1000 + i;
    c.height = 1002;
    c.K << 1145.5 + i, 0, 512.25, 0, 1143.75, 515.5, 0, 0, 1;
    c.dist = {-0.2 + 0.01 * i, 0.24, -0.0014, -0.001, i == 1 ? 0.01 : 0.0};
    c.cam_from_world_R = Eigen::AngleAxisd(0.4 + i, Eigen::Vector3d(0.2, 1, 0.1 * i).normalized()).toRotationMatrix();
    c.cam_from_world_t = Eigen::Vector3d(0.1 * i, -0.2, 4.5);
    rig.cameras.push_back(c);
  }
  WriteCamerasFile(dir + "/cameras.json", rig);
  ExportOptions o;
  o.cameras = dir + "/cameras.json";
  o.outs = {dir + "/Calib.toml"};
  RunExportImpl(o);
  const auto back = CamerasFromPose2SimToml(toml::parse(dir + "/Calib.toml"));
  ASSERT_EQ(back.size(), 3u);
  for (const Camera& c : rig.cameras) {
    ASSERT_TRUE(back.count(c.name)) << c.name;
    const Camera& b = back.at(c.name);
    EXPECT_EQ(b.width, c.width);
    EXPECT_EQ(b.height, c.height);
    EXPECT_LT((b.K - c.K).norm(), 1e-12);
    for (int k = 0; k < 5; ++k) EXPECT_DOUBLE_EQ(b.dist[k], c.dist[k]) << c.name << " k" << k;
    EXPECT_LT((b.cam_from_world_R - c.cam_from_world_R).norm(), 1e-12);
    EXPECT_LT((b.cam_from_world_t - c.cam_from_world_t).norm(), 1e-15);
  }
}

TEST(ExportCommand, TomlHasThePose2SimDemoLayout) {
  const std::string path =
      std::string(TRIPOSE_SHARED_DIR) + "/data/pose2sim/S00_Demo_Session/S00_Calibration/Calib_qualisys.toml";
  if (!PathExists(path)) GTEST_SKIP() << "shared data absent: " << path;
  // Their cameras through our CAMERAS.json and `export`: the same tables, the
  // same keys per table, the same numbers.
  const toml::value theirs = toml::parse(path);
  const auto their_cams = CamerasFromPose2SimToml(theirs);
  ASSERT_EQ(their_cams.size(), 4u);
  const std::string dir = TempDir();
  RigFile rig;
  for (const auto& kv : their_cams) rig.cameras.push_back(kv.second);
  WriteCamerasFile(dir + "/cameras.json", rig);
  ExportOptions o;
  o.cameras = dir + "/cameras.json";
  o.outs = {dir + "/Calib.toml"};
  RunExportImpl(o);
  const toml::value ours = toml::parse(dir + "/Calib.toml");
  const auto our_cams = CamerasFromPose2SimToml(ours);
  ASSERT_EQ(our_cams.size(), their_cams.size());
  for (const auto& [key, t] : their_cams) {
    ASSERT_TRUE(our_cams.count(key)) << key;
    const Camera& b = our_cams.at(key);
    EXPECT_EQ(b.name, t.name);
    EXPECT_EQ(b.width, t.width);
    EXPECT_LT((b.K - t.K).norm(), 1e-12);
    for (int k = 0; k < 4; ++k) EXPECT_DOUBLE_EQ(b.dist[k], t.dist[k]);
    EXPECT_LT((b.cam_from_world_R - t.cam_from_world_R).norm(), 1e-12);
    EXPECT_LT((b.cam_from_world_t - t.cam_from_world_t).norm(), 1e-12);
    std::vector<std::string> a, c;
    for (const auto& kv : toml::find(theirs, key).as_table()) a.push_back(kv.first);
    for (const auto& kv : toml::find(ours, key).as_table()) c.push_back(kv.first);
    std::sort(a.begin(), a.end());
    std::sort(c.begin(), c.end());
    EXPECT_EQ(a, c) << key;
  }
  std::vector<std::string> a, c;
  for (const auto& kv : toml::find(theirs, "metadata").as_table()) a.push_back(kv.first);
  for (const auto& kv : toml::find(ours, "metadata").as_table()) c.push_back(kv.first);
  std::sort(a.begin(), a.end());
  std::sort(c.begin(), c.end());
  EXPECT_EQ(a, c);
}

}  // namespace
}  // namespace tripose
