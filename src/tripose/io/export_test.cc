#include "tripose/io/export.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <random>
#include <sstream>

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/skeleton.h"
#include "tripose/io/bvh.h"
#include "tripose/io/c3d.h"
#include "tripose/io/keypoint_formats.h"
#include "tripose/io/export_testing.h"

namespace tripose {
namespace {

constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream is(text);
  std::string line;
  while (std::getline(is, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    out.push_back(line);
  }
  return out;
}

// Splits on `sep`, keeping empty fields.
std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep) {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

// The tokenisation of OpenSim's TRC reader: a token per delimiter (empty ones
// kept), the piece after the last delimiter only when non-empty.
std::vector<std::string> OpenSimTokens(const std::string& s) {
  std::vector<std::string> t = Split(s, '\t');
  if (!t.empty() && t.back().empty()) t.pop_back();
  return t;
}

// ----------------------------------------------------------------- TRC reader (test side)
struct Trc {
  std::map<std::string, std::string> meta;
  std::vector<std::string> markers;
  std::vector<double> time;
  std::vector<std::vector<Eigen::Vector3d>> xyz;  // NaN for an empty cell
};

// Reads a TRC following OpenSim's TRCFileAdapter rules (header keys, marker
// row, X1..Zn row, optional blank lines, rows of exactly 2 + 3 n tokens).
Trc ParseTrc(const std::string& text) {
  const std::vector<std::string> L = Lines(text);
  EXPECT_GE(L.size(), 5u);
  Trc trc;
  EXPECT_EQ(Split(L[0], '\t')[0], "PathFileType");
  std::vector<std::string> keys, vals;
  for (auto& k : Split(L[1], '\t'))
    if (!k.empty()) keys.push_back(k);
  for (auto& v : Split(L[2], '\t'))
    if (!v.empty()) vals.push_back(v);
  EXPECT_EQ(keys.size(), vals.size());
  for (size_t i = 0; i < keys.size() && i < vals.size(); ++i) trc.meta[keys[i]] = vals[i];
  std::vector<std::string> labels;
  for (auto& k : Split(L[3], '\t'))
    if (!k.empty()) labels.push_back(k);
  EXPECT_EQ(labels.at(0), "Frame#");
  EXPECT_EQ(labels.at(1), "Time");
  trc.markers.assign(labels.begin() + 2, labels.end());
  const size_t n = trc.markers.size();
  EXPECT_EQ(std::to_string(n), trc.meta["NumMarkers"]);
  std::vector<std::string> xyz;
  for (auto& k : Split(L[4], '\t'))
    if (!k.empty()) xyz.push_back(k);
  EXPECT_EQ(xyz.size(), 3 * n);
  for (size_t i = 0; i < n && 3 * i + 2 < xyz.size(); ++i) {
    EXPECT_EQ(xyz[3 * i], "X" + std::to_string(i + 1));
    EXPECT_EQ(xyz[3 * i + 1], "Y" + std::to_string(i + 1));
    EXPECT_EQ(xyz[3 * i + 2], "Z" + std::to_string(i + 1));
  }
  size_t li = 5;
  while (li < L.size() && L[li].empty()) ++li;
  for (; li < L.size() && !L[li].empty(); ++li) {
    const std::vector<std::string> row = OpenSimTokens(L[li]);
    EXPECT_EQ(row.size(), 2 + 3 * n) << "row " << li;
    if (row.size() != 2 + 3 * n) break;
    trc.time.push_back(std::stod(row[1]));
    std::vector<Eigen::Vector3d> pts;
    for (size_t m = 0; m < n; ++m) {
      const std::string &x = row[2 + 3 * m], &y = row[3 + 3 * m], &z = row[4 + 3 * m];
      if (x.empty() || y.empty() || z.empty())
        pts.emplace_back(NAN, NAN, NAN);
      else
        pts.emplace_back(std::stod(x), std::stod(y), std::stod(z));
    }
    trc.xyz.push_back(pts);
  }
  return trc;
}

TEST(TrcExport, HeaderAndAxesFollowPose2SimAndOpenSim) {
  JointArray poses = MakeExportTestMotion(30, 30);
  for (int c = 0; c < 3; ++c) {
    poses(4, kRWrist, c) = kNaNf;  // the last marker: three empty cells at the end of the row
    poses(7, kHip, c) = kNaNf;
  }
  TrcOptions o;
  o.fps = 30;
  o.file_name = "walk.trc";
  const std::string text = PosesToTrc(poses, o);
  const std::vector<std::string> L = Lines(text);
  EXPECT_EQ(L[0], "PathFileType\t4\t(X/Y/Z)\twalk.trc");
  EXPECT_EQ(L[1],
            "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames");
  EXPECT_EQ(L[2], "30\t30\t30\t17\tm\t30\t0\t30");
  EXPECT_EQ(L[3].substr(0, 16), "Frame#\tTime\tHip\t");
  EXPECT_EQ(L[4].substr(0, 10), "\t\tX1\tY1\tZ1");
  EXPECT_EQ(L.size(), 5u + 30u);

  const Trc trc = ParseTrc(text);
  ASSERT_EQ(trc.xyz.size(), 30u);
  ASSERT_EQ(trc.markers.size(), 17u);
  for (int j = 0; j < kNumJoints; ++j) EXPECT_EQ(trc.markers[j], H36mJointNames()[j]);
  EXPECT_DOUBLE_EQ(trc.time[0], 0.0);
  EXPECT_NEAR(trc.time[29], 29.0 / 30.0, 1e-6);
  // Pose2Sim's zup2yup: X = y, Y = z (up), Z = x.
  double max_err = 0;
  for (int f = 0; f < 30; ++f)
    for (int j = 0; j < kNumJoints; ++j) {
      const Eigen::Vector3d& q = trc.xyz[f][j];
      if (!std::isfinite(poses(f, j, 0))) {
        EXPECT_TRUE(std::isnan(q.x()) && std::isnan(q.y()) && std::isnan(q.z())) << f << " " << j;
        continue;
      }
      max_err = std::max({max_err, std::abs(q.x() - poses(f, j, 1)), std::abs(q.y() - poses(f, j, 2)),
                          std::abs(q.z() - poses(f, j, 0))});
    }
  EXPECT_LT(max_err, 1e-6);
  EXPECT_GT(trc.xyz[0][kHip].y(), 0.8);  // Y up: the pelvis is ~0.95 m above the floor
  EXPECT_TRUE(std::isnan(trc.xyz[4][kRWrist].x()));
  EXPECT_TRUE(std::isnan(trc.xyz[7][kHip].y()));
  EXPECT_TRUE(std::isfinite(trc.xyz[7][kRHip].y()));
}

// A detector's keypoints go out under the given marker names; auto up
// (which needs the H36M joints) and a name count that does not match are
// refused.
TEST(TrcExport, DetectorKeypointsWithPose2SimMarkerNames) {
  JointArray p(2, 25, 3, 0.5f);
  p(1, 24, 0) = std::nanf("");
  TrcOptions o;
  o.fps = 60;
  o.marker_names = Pose2SimMarkerNames(KeypointFormat::kBody25B);
  const std::string trc = PosesToTrc(p, o);
  EXPECT_NE(trc.find("\t2\t25\tm\t"), std::string::npos);
  EXPECT_NE(trc.find("\tNeck\t\t\tHead\t\t\tLBigToe"), std::string::npos);
  EXPECT_EQ(trc.find("UpperNeck"), std::string::npos);
  C3dExportOptions c;
  c.marker_names = o.marker_names;
  const C3dPoints back = ReadC3d(PosesToC3d(p, c), "c3d");
  ASSERT_EQ(back.points(), 25);
  EXPECT_EQ(back.labels[17], "Neck");
  EXPECT_EQ(back.labels[24], "RHeel");
  o.input_up = UpAxis::kAuto;
  EXPECT_THROW(PosesToTrc(p, o), Error);
  o.input_up = UpAxis::kZ;
  o.marker_names.pop_back();
  EXPECT_THROW(PosesToTrc(p, o), Error);
  EXPECT_THROW(PosesToTrc(p, TrcOptions()), Error);  // 25 joints without names
}

TEST(TrcExport, CameraFrameInputIsTurnedYUp) {
  JointArray poses(1);
  poses(0, 0, 0) = 1;
  poses(0, 0, 1) = 2;
  poses(0, 0, 2) = 3;
  TrcOptions o;
  o.input_up = UpAxis::kNegY;
  const Trc trc = ParseTrc(PosesToTrc(poses, o));
  ASSERT_EQ(trc.xyz.size(), 1u);
  EXPECT_NEAR(trc.xyz[0][0].x(), 1, 1e-9);
  EXPECT_NEAR(trc.xyz[0][0].y(), -2, 1e-9);
  EXPECT_NEAR(trc.xyz[0][0].z(), -3, 1e-9);
  for (UpAxis up : {UpAxis::kZ, UpAxis::kY, UpAxis::kNegY}) {
    EXPECT_NEAR(YUpFromInput(up).determinant(), 1.0, 1e-12);
    EXPECT_NEAR(ZUpFromInput(up).determinant(), 1.0, 1e-12);
    // Both conversions agree on which way is up.
    const Eigen::Vector3d up_in = YUpFromInput(up).transpose() * Eigen::Vector3d::UnitY();
    EXPECT_NEAR((ZUpFromInput(up) * up_in - Eigen::Vector3d::UnitZ()).norm(), 0, 1e-12);
  }
  EXPECT_THROW(ParseUpAxis("x", "--up"), Error);
  EXPECT_THROW(YUpFromInput(UpAxis::kAuto), Error);  // needs the poses
}

TEST(TrcExport, AutoUpLevelsATiltedWorld) {
  // A Z-up motion seen in a tilted frame (like a camera-0 world).
  const JointArray poses = MakeExportTestMotion(80, 50);
  const Eigen::Matrix3d tilt = Eigen::AngleAxisd(1.9, Eigen::Vector3d(1, 0.3, -0.2).normalized()).toRotationMatrix();
  const JointArray tilted = RotatePoses(poses, tilt);
  Eigen::Vector3d mean_up = Eigen::Vector3d::Zero();  // in the Z-up frame
  for (int64_t f = 0; f < poses.frames; ++f)
    mean_up += Eigen::Vector3d(poses(f, kNeck, 0) - poses(f, kHip, 0), poses(f, kNeck, 1) - poses(f, kHip, 1),
                               poses(f, kNeck, 2) - poses(f, kHip, 2))
                   .normalized();
  const Eigen::Matrix3d L = LevelingZUp(tilted);
  EXPECT_NEAR(L.determinant(), 1.0, 1e-9);
  EXPECT_LT((L * tilt * mean_up.normalized() - Eigen::Vector3d::UnitZ()).norm(), 1e-5);
  // The TRC of the tilted poses with --up auto is Y up again: the leveled
  // mean trunk direction is +Y, and hips are above ankles by ~0.8 m.
  TrcOptions o;
  o.input_up = ParseUpAxis("auto", "--up");
  const Trc trc = ParseTrc(PosesToTrc(tilted, o));
  ASSERT_EQ(trc.xyz.size(), 80u);
  double height = 0;
  for (const auto& fr : trc.xyz) height += (fr[kHip] - 0.5 * (fr[kLFoot] + fr[kRFoot])).y() / 80.0;
  EXPECT_GT(height, 0.7);
  EXPECT_LT(height, 1.0);
}

TEST(TrcExport, TestReaderAlsoReadsPose2SimDemoTrc) {
  const std::string path = std::string(TRIPOSE_SHARED_DIR) +
                           "/data/pose2sim/S00_Demo_Session/S00_P00_SingleParticipant/S00_P00_T01_BalancingTrial/"
                           "pose-3d/S00_P00_T01_BalancingTrial_0-100.trc";
  if (!PathExists(path)) GTEST_SKIP() << "shared data absent: " << path;
  const std::string text = ReadFile(path);
  const Trc theirs = ParseTrc(text);
  EXPECT_EQ(theirs.markers.size(), 21u);
  EXPECT_EQ(theirs.xyz.size(), 100u);
  // Same metadata keys, in the same order, as ours.
  JointArray poses = MakeExportTestMotion(3);
  EXPECT_EQ(Lines(text)[1], Lines(PosesToTrc(poses, TrcOptions{}))[1]);
  EXPECT_EQ(theirs.meta.at("Units"), "m");
  // Pose2Sim's file is Y up too: the hips are the highest of hips/ankles.
  int rhip = -1, rankle = -1;
  for (size_t m = 0; m < theirs.markers.size(); ++m) {
    if (theirs.markers[m] == "RHip") rhip = static_cast<int>(m);
    if (theirs.markers[m] == "RAnkle") rankle = static_cast<int>(m);
  }
  ASSERT_GE(rhip, 0);
  ASSERT_GE(rankle, 0);
  EXPECT_GT(theirs.xyz[0][rhip].y() - theirs.xyz[0][rankle].y(), 0.5);
}

// ----------------------------------------------------------------- CSV / JSON

TEST(CsvExport, LongAndWideRoundTripWithEmptyCells) {
  JointArray poses = MakeExportTestMotion(5);
  for (int c = 0; c < 3; ++c) poses(2, kLElbow, c) = kNaNf;
  const std::vector<std::string> lo = Lines(PosesToCsv(poses, 50, CsvLayout::kLong));
  ASSERT_EQ(lo.size(), 1u + 5u * 17u);
  EXPECT_EQ(lo[0], "frame,time_s,joint,name,x_m,y_m,z_m");
  const auto row = Split(lo[1 + 2 * 17 + kLElbow], ',');
  ASSERT_EQ(row.size(), 7u);
  EXPECT_EQ(row[0], "2");
  EXPECT_EQ(row[3], "LElbow");
  EXPECT_TRUE(row[4].empty() && row[5].empty() && row[6].empty());
  const auto r2 = Split(lo[1 + 3 * 17 + kHead], ',');
  EXPECT_NEAR(std::stod(r2[1]), 3 / 50.0, 1e-9);
  EXPECT_NEAR(std::stod(r2[6]), poses(3, kHead, 2), 1e-6);

  const std::vector<std::string> wi = Lines(PosesToCsv(poses, 50, CsvLayout::kWide));
  ASSERT_EQ(wi.size(), 6u);
  const auto head = Split(wi[0], ',');
  ASSERT_EQ(head.size(), 2u + 51u);
  EXPECT_EQ(head[2], "Hip_x");
  EXPECT_EQ(head[52], "RWrist_z");
  double max_err = 0;
  for (int f = 0; f < 5; ++f) {
    const auto cells = Split(wi[1 + f], ',');
    ASSERT_EQ(cells.size(), 53u);
    for (int j = 0; j < kNumJoints; ++j)
      for (int c = 0; c < 3; ++c) {
        const std::string& cell = cells[2 + 3 * j + c];
        if (!std::isfinite(poses(f, j, c))) {
          EXPECT_TRUE(cell.empty());
          continue;
        }
        max_err = std::max(max_err, std::abs(std::stod(cell) - poses(f, j, c)));
      }
  }
  EXPECT_LT(max_err, 6e-7);
}

TEST(JsonExport, NullForMissingJoints) {
  JointArray poses = MakeExportTestMotion(4);
  for (int c = 0; c < 3; ++c) poses(1, kHead, c) = kNaNf;
  const Json j = PosesToJson(poses, 25, "world, Z up");
  EXPECT_EQ(j["format"], "tripose-poses3d");
  EXPECT_EQ(j["frames"], 4);
  EXPECT_EQ(j["joints"].size(), 17u);
  EXPECT_EQ(j["parents"][kLWrist], kLElbow);
  EXPECT_TRUE(j["poses"][1][kHead].is_null());
  EXPECT_NEAR(j["poses"][3][kRKnee][1].get<double>(), poses(3, kRKnee, 1), 1e-6);
  // It survives a text round trip (no NaN in the JSON).
  const Json back = Json::parse(j.dump());
  EXPECT_EQ(back["poses"].size(), 4u);
}

// ----------------------------------------------------------------- BVH, read back with io/bvh.h

// Forward kinematics: name -> position (file units) of every joint but the End Sites.
std::map<std::string, Eigen::Vector3d> BvhFk(const BvhMotion& b, int64_t f) {
  std::vector<Eigen::Vector3d> pos;
  BvhForwardKinematics(b, f, &pos);
  std::map<std::string, Eigen::Vector3d> out;
  for (size_t j = 0; j < b.joints.size(); ++j)
    if (!b.joints[j].end_site) out[b.joints[j].name] = pos[j];
  return out;
}

// Max FK error (metres) over finite joints, comparing with `poses` turned Y up.
double MaxFkError(const BvhMotion& b, const JointArray& poses, double units_per_metre,
                  std::array<double, 17>* per_joint_rms) {
  const Eigen::Matrix3d A = YUpFromInput(UpAxis::kZ);
  double max_err = 0;
  std::array<double, 17> sq{};
  std::array<int, 17> n{};
  for (int64_t f = 0; f < poses.frames; ++f) {
    const auto fk = BvhFk(b, f);
    for (int j = 0; j < kNumJoints; ++j) {
      if (!std::isfinite(poses(f, j, 0))) continue;
      const Eigen::Vector3d truth = A * Eigen::Vector3d(poses(f, j, 0), poses(f, j, 1), poses(f, j, 2));
      const double e = (fk.at(H36mJointNames()[j]) / units_per_metre - truth).norm();
      max_err = std::max(max_err, e);
      sq[j] += e * e;
      ++n[j];
    }
  }
  if (per_joint_rms)
    for (int j = 0; j < kNumJoints; ++j) (*per_joint_rms)[j] = n[j] ? std::sqrt(sq[j] / n[j]) : 0;
  return max_err;
}

TEST(BvhExport, RigidSkeletonIsReproducedByForwardKinematics) {
  const JointArray poses = MakeExportTestMotion(120, 50);
  BvhExportOptions o;
  o.fps = 50;
  const BvhExport out = PosesToBvh(poses, o);
  const BvhMotion b = ParseBvh(out.text, "export.bvh");
  ASSERT_EQ(b.frames, 120);
  EXPECT_NEAR(b.frame_time_s, 0.02, 1e-9);
  ASSERT_EQ(b.joints.size(), 17u + 5u);  // 17 joints + 5 End Sites
  EXPECT_EQ(b.joints[0].name, "Hip");
  EXPECT_EQ(b.joints[0].channels.size(), 6u);
  // The bone lengths written are the true ones (rigid input).
  const auto& rest = testing_motion::RestOffsets();
  for (const BvhJoint& j : b.joints) {
    if (j.end_site || j.parent < 0) continue;
    const int h = H36mJointIndex(j.name);
    ASSERT_GE(h, 0);
    EXPECT_NEAR(j.offset.norm() / 100.0, rest[h].norm(), 2e-6) << j.name;
  }
  const double err = MaxFkError(b, poses, 100.0, nullptr);
  EXPECT_LT(err, 1e-3) << "FK of the written BVH must reproduce a rigid skeleton";
  EXPECT_LT(out.summary.fk_error_max_all_m, 1e-4);
  EXPECT_EQ(out.summary.filled_values, 0);
  std::printf("[bvh] rigid: FK max error %.3g m (text), %.3g m (summary)\n", err, out.summary.fk_error_max_all_m);
}

TEST(BvhExport, NoisyInputKeepsDeterminedBoneDirectionsExact) {
  const JointArray poses = MakeExportTestMotion(200, 50, /*noise_m=*/0.005);
  const BvhExport out = PosesToBvh(poses, BvhExportOptions{});
  const BvhMotion b = ParseBvh(out.text, "export.bvh");
  const Eigen::Matrix3d A = YUpFromInput(UpAxis::kZ);
  // Bones whose direction a rotation fully determines: the bone of every
  // joint with one child (Hip and Thorax have three, fit in least squares).
  const std::vector<std::pair<int, int>> determined = {
      {kRHip, kRKnee}, {kRKnee, kRFoot},      {kLHip, kLKnee},    {kLKnee, kLFoot},      {kSpine, kThorax},
      {kNeck, kHead},  {kLShoulder, kLElbow}, {kLElbow, kLWrist}, {kRShoulder, kRElbow}, {kRElbow, kRWrist}};
  double max_angle_deg = 0;
  for (int64_t f = 0; f < poses.frames; ++f) {
    const auto fk = BvhFk(b, f);
    for (auto [p, c] : determined) {
      // The BVH bone points from its (FK) parent joint at the observed child.
      const Eigen::Vector3d fk_parent = fk.at(H36mJointNames()[p]) / 100.0;
      const Eigen::Vector3d obs = A * Eigen::Vector3d(poses(f, c, 0), poses(f, c, 1), poses(f, c, 2)) - fk_parent;
      const Eigen::Vector3d got = fk.at(H36mJointNames()[c]) / 100.0 - fk_parent;
      const double ang = std::atan2(obs.cross(got).norm(), obs.dot(got)) * 180 / M_PI;
      max_angle_deg = std::max(max_angle_deg, ang);
    }
  }
  EXPECT_LT(max_angle_deg, 0.01);
  // Against the observations, the error includes the noise itself; against
  // the noise-free motion it is what the export loses.
  std::array<double, 17> rms_obs{}, rms_truth{};
  const double max_obs = MaxFkError(b, poses, 100.0, &rms_obs);
  const JointArray truth = MakeExportTestMotion(200, 50, 0.0);
  const double max_truth = MaxFkError(b, truth, 100.0, &rms_truth);
  const double worst_obs = *std::max_element(rms_obs.begin(), rms_obs.end());
  const double worst_truth = *std::max_element(rms_truth.begin(), rms_truth.end());
  // Children of one-child joints are off their observation only by their
  // bone-length residual (sqrt(2) x 5 mm); the children of Hip and Thorax by
  // the residual of a 3-DOF fit to three noisy vectors.
  for (auto [p, c] : determined) EXPECT_LT(rms_obs[c], 0.010) << H36mJointNames()[c];
  EXPECT_LT(worst_obs, 0.015);
  EXPECT_NEAR(worst_obs, *std::max_element(out.summary.fk_error_rms_m.begin(), out.summary.fk_error_rms_m.end()), 1e-4);
  std::printf(
      "[bvh] noise 5 mm: determined bones max angle %.2g deg; joint RMS worst %.2f mm vs truth (max %.2f), "
      "%.2f mm vs observations (max %.2f)\n[bvh] RMS vs observations per joint (mm):",
      max_angle_deg, worst_truth * 1000, max_truth * 1000, worst_obs * 1000, max_obs * 1000);
  for (int j = 0; j < kNumJoints; ++j) std::printf(" %s %.1f", H36mJointNames()[j], rms_obs[j] * 1000);
  std::printf("\n");
}

TEST(BvhExport, MissingJointsHoldTheirRotation) {
  JointArray poses = MakeExportTestMotion(40, 50);
  for (int j = 0; j < kNumJoints; ++j)
    for (int c = 0; c < 3; ++c) {
      poses(0, j, c) = kNaNf;   // leading frame missing entirely
      poses(10, j, c) = kNaNf;  // a missing frame in the middle
    }
  for (int c = 0; c < 3; ++c) poses(20, kLWrist, c) = kNaNf;  // one joint missing
  const BvhExport out = PosesToBvh(poses, BvhExportOptions{});
  const BvhMotion b = ParseBvh(out.text, "export.bvh");
  ASSERT_EQ(b.frames, 40);
  EXPECT_GT(out.summary.filled_values, 0);
  EXPECT_EQ(out.summary.frames_complete, 37);
  // Frame 10 repeats frame 9 (root held, rotations held); frame 0 repeats frame 1.
  for (int c = 0; c < b.num_channels; ++c) {
    EXPECT_NEAR(b.Frame(10)[c], b.Frame(9)[c], 1e-9) << c;
    EXPECT_NEAR(b.Frame(0)[c], b.Frame(1)[c], 1e-9) << c;
  }
  // Every observed joint is still reproduced (rigid input).
  EXPECT_LT(MaxFkError(b, poses, 100.0, nullptr), 1e-3);
  // In frame 20 the wrist is missing, so the elbow's rotation (which aims at
  // the wrist) is held from frame 19.
  const BvhJoint& elbow = b.joints[b.JointIndex("LElbow")];
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(b.Frame(20)[elbow.first_channel + k], b.Frame(19)[elbow.first_channel + k], 1e-9);
}

TEST(BvhExport, RejectsAllMissingRoot) {
  JointArray poses = MakeExportTestMotion(3);
  for (int f = 0; f < 3; ++f)
    for (int c = 0; c < 3; ++c) poses(f, kHip, c) = kNaNf;
  EXPECT_THROW(PosesToBvh(poses, BvhExportOptions{}), Error);
}

}  // namespace
}  // namespace tripose
