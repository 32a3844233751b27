#include "tripose/io/export.h"

#include "tripose/io/c3d.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <limits>
#include <sstream>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "tripose/core/error.h"
#include "tripose/core/statistics.h"
#include "tripose/core/skeleton.h"

namespace tripose {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Vec3 JointAt(const JointArray& a, int64_t f, int j) {
  const float* p = a.at(f, j);
  return Vec3(p[0], p[1], p[2]);
}

bool IsFinite(const Vec3& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

void CheckPoses(const JointArray& pose3d, const char* what) {
  TRIPOSE_CHECK(pose3d.joints == kNumJoints && pose3d.channels == 3, what << ": poses must be (F," << kNumJoints
                                                                          << ",3), got (F," << pose3d.joints << ","
                                                                          << pose3d.channels << ")");
  TRIPOSE_CHECK(static_cast<int64_t>(pose3d.data.size()) == pose3d.frames * pose3d.joints * pose3d.channels,
                what << ": pose data size does not match its shape");
  TRIPOSE_CHECK(pose3d.frames > 0, what << ": the pose sequence has no frames");
}

// The marker names of a TRC/C3D export: the H36M names for (F,17,3) poses,
// else `given` (one per joint; the up axis must then be given, not auto).
std::vector<std::string> MarkerNames(const JointArray& pose3d, const std::vector<std::string>& given, UpAxis up,
                                     const char* what) {
  TRIPOSE_CHECK(pose3d.channels == 3 && static_cast<int64_t>(pose3d.data.size()) == pose3d.frames * pose3d.joints * 3,
                what << ": poses must be (F,J,3)");
  TRIPOSE_CHECK(pose3d.frames > 0, what << ": the pose sequence has no frames");
  if (given.empty()) {
    CheckPoses(pose3d, what);
    const auto& h = H36mJointNames();
    return std::vector<std::string>(h.begin(), h.end());
  }
  TRIPOSE_CHECK(static_cast<int>(given.size()) == pose3d.joints,
                what << ": " << given.size() << " marker names for " << pose3d.joints << " joints");
  TRIPOSE_CHECK(up != UpAxis::kAuto, what << ": --up auto needs the H36M-17 joints; give the up axis");
  return given;
}


// "%.6f", with an empty string for a non-finite value.
std::string Fixed6(double v) {
  if (!std::isfinite(v)) return std::string();
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.6f", v);
  return buf;
}

std::string FixedN(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  return buf;
}

// ---------------------------------------------------------------- BVH helpers

// Joints with several children and how their body frame is built.
struct BodyFrameDef {
  int joint, primary, left, right;
};
constexpr BodyFrameDef kBodyFrames[2] = {{kHip, kSpine, kLHip, kRHip}, {kThorax, kNeck, kLShoulder, kRShoulder}};

const BodyFrameDef* BodyFrameOf(int joint) {
  for (const BodyFrameDef& d : kBodyFrames)
    if (d.joint == joint) return &d;
  return nullptr;
}

// World-from-body rotation: Y along origin->primary, X along left-right
// orthogonalised against Y, Z = X x Y. False when degenerate or not finite.
bool BuildBodyFrame(const Vec3& origin, const Vec3& primary, const Vec3& left, const Vec3& right, Mat3* F) {
  if (!IsFinite(origin) || !IsFinite(primary) || !IsFinite(left) || !IsFinite(right)) return false;
  Vec3 u = primary - origin;
  const double un = u.norm();
  if (!(un > 1e-9)) return false;
  u /= un;
  Vec3 l = left - right;
  const double ln0 = l.norm();
  if (!(ln0 > 1e-9)) return false;
  l -= l.dot(u) * u;
  const double ln = l.norm();
  if (!(ln > 1e-3 * ln0)) return false;  // left-right line (nearly) parallel to the primary bone
  l /= ln;
  F->col(0) = l;
  F->col(1) = u;
  F->col(2) = l.cross(u);
  return true;
}

// T-pose direction of the bone ending at `child` (for bones whose parent has one child).
Vec3 TPoseDirection(int child) {
  switch (child) {
    case kRKnee:
    case kRFoot:
    case kLKnee:
    case kLFoot:
      return Vec3(0, -1, 0);
    case kThorax:
    case kHead:
    case kSpine:
    case kNeck:
      return Vec3(0, 1, 0);
    case kLElbow:
    case kLWrist:
    case kLShoulder:
    case kLHip:
      return Vec3(1, 0, 0);
    case kRElbow:
    case kRWrist:
    case kRShoulder:
    case kRHip:
      return Vec3(-1, 0, 0);
    default:
      return Vec3(0, 1, 0);
  }
}

// R = Rz(z) Rx(x) Ry(y), angles in radians.
[[maybe_unused]] Mat3 EulerZXYToMatrix(const Vec3& zxy) {  // the convention MatrixToEulerZXY inverts
  return (Eigen::AngleAxisd(zxy[0], Vec3::UnitZ()) * Eigen::AngleAxisd(zxy[1], Vec3::UnitX()) *
          Eigen::AngleAxisd(zxy[2], Vec3::UnitY()))
      .toRotationMatrix();
}

// Inverse of EulerZXYToMatrix with x in [-pi/2, pi/2]:
//   R(2,1) = sin x, R(0,1) = -sin z cos x, R(1,1) = cos z cos x,
//   R(2,0) = -cos x sin y, R(2,2) = cos x cos y.
Vec3 MatrixToEulerZXY(const Mat3& R) {
  const double sx = std::clamp(R(2, 1), -1.0, 1.0);
  const double x = std::asin(sx);
  double z, y;
  if (std::abs(sx) < 1.0 - 1e-9) {
    z = std::atan2(-R(0, 1), R(1, 1));
    y = std::atan2(-R(2, 0), R(2, 2));
  } else {  // gimbal lock: only z +- y is defined; put it all in z
    y = 0;
    z = std::atan2(R(1, 0), R(0, 0));
  }
  return Vec3(z, x, y);
}

double WrapNear(double a, double ref) {
  constexpr double kTwoPi = 2 * M_PI;
  return a + kTwoPi * std::round((ref - a) / kTwoPi);
}

// The Euler triple equal to `R` closest to `prev` (both solutions, each angle
// shifted by multiples of 2 pi).
Vec3 ContinuousEuler(const Mat3& R, const Vec3* prev) {
  const Vec3 a = MatrixToEulerZXY(R);
  if (!prev) return a;
  const Vec3 b(a[0] + M_PI, M_PI - a[1], a[2] + M_PI);  // the other solution
  Vec3 best;
  double best_d = std::numeric_limits<double>::infinity();
  for (const Vec3& c : {a, b}) {
    Vec3 w(WrapNear(c[0], (*prev)[0]), WrapNear(c[1], (*prev)[1]), WrapNear(c[2], (*prev)[2]));
    const double d = (w - *prev).squaredNorm();
    if (d < best_d) {
      best_d = d;
      best = w;
    }
  }
  return best;
}

constexpr double kRadToDeg = 180.0 / M_PI;

}  // namespace

// ---------------------------------------------------------------- axes

UpAxis ParseUpAxis(const std::string& s, const std::string& where) {
  if (s == "z" || s == "Z" || s == "+z") return UpAxis::kZ;
  if (s == "y" || s == "Y" || s == "+y") return UpAxis::kY;
  if (s == "-y" || s == "-Y") return UpAxis::kNegY;
  if (s == "auto") return UpAxis::kAuto;
  TRIPOSE_FAIL(where << ": up axis must be z, y, -y or auto, got '" << s << "'");
}

std::string UpAxisName(UpAxis up) {
  switch (up) {
    case UpAxis::kZ:
      return "z";
    case UpAxis::kY:
      return "y";
    case UpAxis::kNegY:
      return "-y";
    case UpAxis::kAuto:
      return "auto";
  }
  return "?";
}

Eigen::Matrix3d YUpFromInput(UpAxis up) {
  Mat3 R;
  switch (up) {
    case UpAxis::kZ:
      R << 0, 1, 0, 0, 0, 1, 1, 0, 0;
      break;  // (X,Y,Z) = (y,z,x)
    case UpAxis::kNegY:
      R << 1, 0, 0, 0, -1, 0, 0, 0, -1;
      break;  // (x,-y,-z)
    case UpAxis::kY:
      R.setIdentity();
      break;
    case UpAxis::kAuto:
      TRIPOSE_FAIL("up axis 'auto' is estimated from the poses (YUpFromPoses)");
  }
  return R;
}

Eigen::Matrix3d ZUpFromInput(UpAxis up) {
  Mat3 R;
  switch (up) {
    case UpAxis::kZ:
      R.setIdentity();
      break;
    case UpAxis::kY:
      R << 0, 0, 1, 1, 0, 0, 0, 1, 0;
      break;  // (x,y,z) -> (z,x,y)
    case UpAxis::kNegY:
      R << 1, 0, 0, 0, 0, 1, 0, -1, 0;
      break;  // (x,y,z) -> (x,z,-y)
    case UpAxis::kAuto:
      TRIPOSE_FAIL("up axis 'auto' is estimated from the poses (ZUpFromPoses)");
  }
  return R;
}

Eigen::Matrix3d LevelingZUp(const JointArray& pose3d) {
  Vec3 sum = Vec3::Zero();
  int64_t n = 0;
  for (int64_t f = 0; f < pose3d.frames; ++f) {
    const Vec3 hip = JointAt(pose3d, f, kHip);
    Vec3 top = JointAt(pose3d, f, kNeck);
    if (!IsFinite(top)) top = JointAt(pose3d, f, kThorax);
    if (!IsFinite(hip) || !IsFinite(top) || (top - hip).norm() < 1e-6) continue;
    sum += (top - hip).normalized();
    ++n;
  }
  TRIPOSE_CHECK(n > 0 && sum.norm() > 1e-6,
                "up axis 'auto': no frame has both the Hip and the Neck (or Thorax) to estimate the up direction");
  return Eigen::Quaterniond::FromTwoVectors(sum.normalized(), Vec3::UnitZ()).toRotationMatrix();
}

Eigen::Matrix3d ZUpFromPoses(UpAxis up, const JointArray& pose3d) {
  return up == UpAxis::kAuto ? LevelingZUp(pose3d) : ZUpFromInput(up);
}

Eigen::Matrix3d YUpFromPoses(UpAxis up, const JointArray& pose3d) {
  return up == UpAxis::kAuto ? Mat3(YUpFromInput(UpAxis::kZ) * LevelingZUp(pose3d)) : YUpFromInput(up);
}

JointArray RotatePoses(const JointArray& pose3d, const Eigen::Matrix3d& R) {
  JointArray out = pose3d;
  for (int64_t f = 0; f < pose3d.frames; ++f)
    for (int j = 0; j < pose3d.joints; ++j) {
      const Vec3 p = JointAt(pose3d, f, j);
      float* q = out.at(f, j);
      if (!IsFinite(p)) {
        q[0] = q[1] = q[2] = std::numeric_limits<float>::quiet_NaN();
        continue;
      }
      const Vec3 r = R * p;
      q[0] = static_cast<float>(r.x());
      q[1] = static_cast<float>(r.y());
      q[2] = static_cast<float>(r.z());
    }
  return out;
}

// ---------------------------------------------------------------- CSV / JSON

std::string PosesToCsv(const JointArray& pose3d, double fps, CsvLayout layout,
                       const std::vector<std::string>& marker_names) {
  const std::vector<std::string> names = MarkerNames(pose3d, marker_names, UpAxis::kZ, "csv export");
  const int nj = pose3d.joints;
  TRIPOSE_CHECK(fps > 0 && std::isfinite(fps), "csv export: fps must be > 0, got " << fps);
  std::ostringstream os;
  if (layout == CsvLayout::kLong) {
    os << "frame,time_s,joint,name,x_m,y_m,z_m\n";
    for (int64_t f = 0; f < pose3d.frames; ++f) {
      const std::string t = FixedN(f / fps, 6);
      for (int j = 0; j < nj; ++j) {
        const Vec3 p = JointAt(pose3d, f, j);
        const bool ok = IsFinite(p);
        os << f << ',' << t << ',' << j << ',' << names[j] << ',' << (ok ? Fixed6(p.x()) : "") << ','
           << (ok ? Fixed6(p.y()) : "") << ',' << (ok ? Fixed6(p.z()) : "") << '\n';
      }
    }
  } else {
    os << "frame,time_s";
    for (int j = 0; j < nj; ++j) os << ',' << names[j] << "_x," << names[j] << "_y," << names[j] << "_z";
    os << '\n';
    for (int64_t f = 0; f < pose3d.frames; ++f) {
      os << f << ',' << FixedN(f / fps, 6);
      for (int j = 0; j < nj; ++j) {
        const Vec3 p = JointAt(pose3d, f, j);
        const bool ok = IsFinite(p);
        for (int c = 0; c < 3; ++c) os << ',' << (ok ? Fixed6(p[c]) : "");
      }
      os << '\n';
    }
  }
  return os.str();
}

Json PosesToJson(const JointArray& pose3d, double fps, const std::string& frame) {
  CheckPoses(pose3d, "json export");
  TRIPOSE_CHECK(fps > 0 && std::isfinite(fps), "json export: fps must be > 0, got " << fps);
  Json j;
  j["format"] = "tripose-poses3d";
  j["version"] = 1;
  j["skeleton"] = "h36m17";
  j["joints"] = Json::array();
  for (const char* n : H36mJointNames()) j["joints"].push_back(n);
  j["parents"] = Json::array();
  for (int p : H36mParents()) j["parents"].push_back(p);
  j["units"] = "m";
  j["fps"] = fps;
  j["frame"] = frame;
  j["frames"] = pose3d.frames;
  j["missing_joint"] = "null";
  Json poses = Json::array();
  auto round6 = [](double v) { return std::round(v * 1e6) / 1e6; };
  for (int64_t f = 0; f < pose3d.frames; ++f) {
    Json fr = Json::array();
    for (int k = 0; k < kNumJoints; ++k) {
      const Vec3 p = JointAt(pose3d, f, k);
      if (IsFinite(p))
        fr.push_back({round6(p.x()), round6(p.y()), round6(p.z())});
      else
        fr.push_back(nullptr);
    }
    poses.push_back(std::move(fr));
  }
  j["poses"] = std::move(poses);
  return j;
}

// ---------------------------------------------------------------- TRC

void TrcOptions::Check() const {
  TRIPOSE_CHECK(fps > 0 && std::isfinite(fps), "trc export: fps must be > 0, got " << fps);
  TRIPOSE_CHECK(!file_name.empty() && file_name.find_first_of("\t\n\r") == std::string::npos,
                "trc export: file_name must be non-empty without tabs or line breaks");
  TRIPOSE_CHECK(orig_start_frame >= 0, "trc export: orig_start_frame must be >= 0");
}

// ---------------------------------------------------------------- C3D

std::string PosesToC3d(const JointArray& pose3d, const C3dExportOptions& o) {
  TRIPOSE_CHECK(o.fps > 0 && std::isfinite(o.fps), "c3d export: fps must be > 0, got " << o.fps);
  const std::vector<std::string> names = MarkerNames(pose3d, o.marker_names, o.input_up, "c3d export");
  const int nj = pose3d.joints;
  const Mat3 A = o.marker_names.empty() ? ZUpFromPoses(o.input_up, pose3d) : ZUpFromInput(o.input_up);
  C3dPoints c;
  c.frame_rate = o.fps;
  c.units = "mm";
  c.labels = names;
  c.frames = pose3d.frames;
  c.xyz.assign(static_cast<size_t>(pose3d.frames * nj * 3), std::numeric_limits<float>::quiet_NaN());
  for (int64_t f = 0; f < pose3d.frames; ++f)
    for (int j = 0; j < nj; ++j) {
      const Vec3 p = JointAt(pose3d, f, j);
      if (!IsFinite(p)) continue;
      const Vec3 q = 1000.0 * (A * p);
      float* out = c.xyz.data() + (f * nj + j) * 3;
      for (int k = 0; k < 3; ++k) out[k] = static_cast<float>(q[k]);
    }
  return WriteC3d(c);
}

std::string PosesToTrc(const JointArray& pose3d, const TrcOptions& o) {
  o.Check();
  const std::vector<std::string> names = MarkerNames(pose3d, o.marker_names, o.input_up, "trc export");
  const int nj = pose3d.joints;
  const Mat3 A = o.marker_names.empty() ? YUpFromPoses(o.input_up, pose3d) : YUpFromInput(o.input_up);
  // The rate as written: integers without decimals, else 6 significant decimals.
  const std::string rate = (std::abs(o.fps - std::round(o.fps)) < 1e-9)
                               ? std::to_string(static_cast<int64_t>(std::round(o.fps)))
                               : FixedN(o.fps, 6);
  std::ostringstream os;
  os << "PathFileType\t4\t(X/Y/Z)\t" << o.file_name << '\n';
  os << "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n";
  os << rate << '\t' << rate << '\t' << pose3d.frames << '\t' << nj << "\tm\t" << rate << '\t'
     << o.orig_start_frame << '\t' << pose3d.frames << '\n';
  os << "Frame#\tTime\t";
  for (int j = 0; j < nj; ++j) os << names[j] << "\t\t\t";
  os << '\n';
  os << "\t\t";
  for (int j = 1; j <= nj; ++j) os << 'X' << j << "\tY" << j << "\tZ" << j << '\t';
  os << '\n';
  for (int64_t f = 0; f < pose3d.frames; ++f) {
    os << (f + 1) << '\t' << FixedN(f / o.fps, 6) << '\t';
    for (int j = 0; j < nj; ++j) {
      const Vec3 p = JointAt(pose3d, f, j);
      if (IsFinite(p)) {
        const Vec3 q = A * p;
        os << Fixed6(q.x()) << '\t' << Fixed6(q.y()) << '\t' << Fixed6(q.z()) << '\t';
      } else {
        os << "\t\t\t";
      }
    }
    os << '\n';
  }
  return os.str();
}

// ---------------------------------------------------------------- BVH

void BvhExportOptions::Check() const {
  TRIPOSE_CHECK(fps > 0 && std::isfinite(fps), "bvh export: fps must be > 0, got " << fps);
  TRIPOSE_CHECK(units_per_metre > 0 && std::isfinite(units_per_metre),
                "bvh export: units_per_metre must be > 0, got " << units_per_metre);
  TRIPOSE_CHECK(end_site_fraction > 0 && end_site_fraction <= 1,
                "bvh export: end_site_fraction must be in (0, 1], got " << end_site_fraction);
}

std::string BvhExportSummary::BriefReport() const {
  std::ostringstream os;
  os << "BVH: " << frames << " frames (" << frames_complete << " complete), " << filled_values
     << " held values; FK error max " << FixedN(fk_error_max_all_m * 1000, 2) << " mm";
  double worst_rms = 0;
  int worst = 0;
  for (int j = 0; j < kNumJoints; ++j)
    if (fk_error_rms_m[j] > worst_rms) {
      worst_rms = fk_error_rms_m[j];
      worst = j;
    }
  os << ", worst RMS " << FixedN(worst_rms * 1000, 2) << " mm (" << H36mJointNames()[worst]
     << ")\n  FK RMS per joint (mm):";
  for (int j = 1; j < kNumJoints; ++j) os << ' ' << H36mJointNames()[j] << ' ' << FixedN(fk_error_rms_m[j] * 1000, 1);
  return os.str();
}

BvhExport PosesToBvh(const JointArray& pose3d_in, const BvhExportOptions& o) {
  o.Check();
  CheckPoses(pose3d_in, "bvh export");
  const auto& parents = H36mParents();
  const auto& names = H36mJointNames();
  const int64_t F = pose3d_in.frames;
  const Mat3 A = YUpFromPoses(o.input_up, pose3d_in);

  // Positions in the Y-up frame (metres), NaN kept.
  std::vector<std::array<Vec3, kNumJoints>> P(F);
  int64_t frames_complete = 0;
  bool root_seen = false;
  for (int64_t f = 0; f < F; ++f) {
    bool complete = true;
    for (int j = 0; j < kNumJoints; ++j) {
      const Vec3 p = JointAt(pose3d_in, f, j);
      P[f][j] = IsFinite(p) ? Vec3(A * p) : Vec3(kNaN, kNaN, kNaN);
      complete = complete && IsFinite(p);
    }
    frames_complete += complete;
    root_seen = root_seen || IsFinite(P[f][kHip]);
  }
  TRIPOSE_CHECK(root_seen, "bvh export: the root joint (Hip) is missing in every frame");

  std::array<std::vector<int>, kNumJoints> children;
  for (int j = 1; j < kNumJoints; ++j) children[parents[j]].push_back(j);

  // ---- fixed offsets (metres, parent frame at rest)
  std::array<Vec3, kNumJoints> offset;
  offset[kHip] = Vec3::Zero();
  const auto& mean_len = H36mMeanBoneLengths();
  for (int c = 1; c < kNumJoints; ++c) {
    const int p = parents[c];
    if (const BodyFrameDef* bf = BodyFrameOf(p)) {
      std::vector<double> comp[3];
      for (int64_t f = 0; f < F; ++f) {
        Mat3 Fr;
        if (!IsFinite(P[f][c]) ||
            !BuildBodyFrame(P[f][bf->joint], P[f][bf->primary], P[f][bf->left], P[f][bf->right], &Fr))
          continue;
        const Vec3 local = Fr.transpose() * (P[f][c] - P[f][p]);
        for (int k = 0; k < 3; ++k) comp[k].push_back(local[k]);
      }
      if (!comp[0].empty())
        offset[c] = Vec3(Median(comp[0]), Median(comp[1]), Median(comp[2]));
      else
        offset[c] = TPoseDirection(c) * mean_len[c - 1];
    } else {
      std::vector<double> len;
      for (int64_t f = 0; f < F; ++f)
        if (IsFinite(P[f][c]) && IsFinite(P[f][p])) len.push_back((P[f][c] - P[f][p]).norm());
      const double L = len.empty() ? mean_len[c - 1] : Median(len);
      offset[c] = TPoseDirection(c) * L;
    }
  }

  // ---- per-frame local rotations, with holds
  std::vector<std::array<Mat3, kNumJoints>> local(F);
  std::vector<std::array<bool, kNumJoints>> have(F);
  std::vector<Vec3> root(F, Vec3(kNaN, kNaN, kNaN));
  std::vector<bool> have_root(F, false);
  int64_t filled = 0;
  for (int64_t f = 0; f < F; ++f) {
    // Root position first: the bones are solved from the forward-kinematics
    // position of their parent joint (see below).
    if (IsFinite(P[f][kHip])) {
      root[f] = P[f][kHip];
      have_root[f] = true;
    } else if (f > 0 && have_root[f - 1]) {
      root[f] = root[f - 1];
      have_root[f] = true;
      ++filled;
    }
    std::array<Mat3, kNumJoints> G;
    std::array<Vec3, kNumJoints> fk;  // forward-kinematics positions of this frame so far
    fk[kHip] = root[f];
    for (int j = 0; j < kNumJoints; ++j) {
      const int p = parents[j];
      const bool parent_ok = (p < 0 ? have_root[f] : have[f][p]) && IsFinite(fk[j]);
      const Mat3 Gp = p < 0 ? Mat3::Identity() : G[p];
      bool solved = false;
      Mat3 R = Mat3::Identity();
      if (children[j].empty()) {
        solved = true;  // a leaf turns no bone: always the identity
      } else if (BodyFrameOf(j)) {
        // Several children: the rotation that best aligns their rest offsets
        // with the vectors from this joint's FK position to the observed
        // children (least squares, Kabsch), over the children seen.
        Mat3 M = Mat3::Zero();
        std::vector<Vec3> seen;
        for (int c : children[j]) {
          const Vec3 v = P[f][c] - fk[j];
          if (!IsFinite(v)) continue;
          M += v * offset[c].transpose();
          seen.push_back(v);
        }
        const bool spread = seen.size() >= 3 || (seen.size() == 2 && seen[0].cross(seen[1]).norm() >
                                                                         1e-3 * seen[0].norm() * seen[1].norm());
        if (parent_ok && spread) {
          Eigen::JacobiSVD<Mat3> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
          Mat3 D = Mat3::Identity();
          D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
          const Mat3 Gj = svd.matrixU() * D * svd.matrixV().transpose();
          R = Gp.transpose() * Gj;
          solved = true;
        }
      } else {
        // Aim from where the BVH puts this joint at the observed child, so
        // position errors do not pile up along a chain.
        const int c = children[j][0];
        const Vec3 d = P[f][c] - fk[j];
        if (parent_ok && IsFinite(d) && d.norm() > 1e-9) {
          const Vec3 d_local = Gp.transpose() * d.normalized();
          R = Eigen::Quaterniond::FromTwoVectors(offset[c].normalized(), d_local).toRotationMatrix();
          solved = true;
        }
      }
      if (solved) {
        local[f][j] = R;
        have[f][j] = true;
      } else if (f > 0 && have[f - 1][j]) {
        local[f][j] = local[f - 1][j];
        have[f][j] = true;
        ++filled;
      } else {
        local[f][j] = Mat3::Identity();
        have[f][j] = false;
      }
      G[j] = Gp * local[f][j];
      for (int c : children[j]) fk[c] = fk[j] + G[j] * offset[c];
    }
  }
  // Leading frames without a value take the first solved one (identity when never solved).
  for (int j = 0; j < kNumJoints; ++j) {
    int64_t first = 0;
    while (first < F && !have[first][j]) ++first;
    const Mat3 v = first < F ? local[first][j] : Mat3::Identity();
    for (int64_t f = 0; f < first && f < F; ++f) {
      local[f][j] = v;
      ++filled;
    }
  }
  {
    int64_t first = 0;
    while (first < F && !have_root[first]) ++first;
    for (int64_t f = 0; f < first; ++f) {
      root[f] = root[first];
      ++filled;
    }
  }

  // ---- FK check against the input
  BvhExportSummary s;
  s.frames = F;
  s.frames_complete = frames_complete;
  s.filled_values = filled;
  for (int c = 1; c < kNumJoints; ++c) s.bone_length_m.push_back(offset[c].norm());
  std::array<double, kNumJoints> sq{};
  std::array<int64_t, kNumJoints> n{};
  for (int64_t f = 0; f < F; ++f) {
    std::array<Mat3, kNumJoints> G;
    std::array<Vec3, kNumJoints> pos;
    for (int j = 0; j < kNumJoints; ++j) {
      const int p = parents[j];
      if (p < 0) {
        G[j] = local[f][j];
        pos[j] = root[f];
      } else {
        G[j] = G[p] * local[f][j];
        pos[j] = pos[p] + G[p] * offset[j];
      }
      if (IsFinite(P[f][j])) {
        const double e = (pos[j] - P[f][j]).norm();
        sq[j] += e * e;
        ++n[j];
        s.fk_error_max_m[j] = std::max(s.fk_error_max_m[j], e);
        s.fk_error_max_all_m = std::max(s.fk_error_max_all_m, e);
      }
    }
  }
  for (int j = 0; j < kNumJoints; ++j) s.fk_error_rms_m[j] = n[j] ? std::sqrt(sq[j] / n[j]) : 0.0;

  // ---- text
  const double k = o.units_per_metre;
  std::ostringstream os;
  auto vec = [&](const Vec3& v) {
    return FixedN(v.x() * k, 6) + " " + FixedN(v.y() * k, 6) + " " + FixedN(v.z() * k, 6);
  };
  os << "HIERARCHY\n";
  // Recursive writer over the H36M tree (children in index order = channel order).
  std::function<void(int, int)> write_joint = [&](int j, int depth) {
    const std::string ind(depth, '\t');
    if (j == kHip)
      os << "ROOT " << names[j] << '\n';
    else
      os << ind << "JOINT " << names[j] << '\n';
    os << ind << "{\n";
    os << ind << "\tOFFSET " << vec(offset[j]) << '\n';
    if (j == kHip)
      os << ind << "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n";
    else
      os << ind << "\tCHANNELS 3 Zrotation Xrotation Yrotation\n";
    if (children[j].empty()) {
      os << ind << "\tEnd Site\n" << ind << "\t{\n";
      os << ind << "\t\tOFFSET " << vec(offset[j] * o.end_site_fraction) << '\n';
      os << ind << "\t}\n";
    }
    for (int c : children[j]) write_joint(c, depth + 1);
    os << ind << "}\n";
  };
  write_joint(kHip, 0);
  os << "MOTION\n";
  os << "Frames: " << F << '\n';
  os << "Frame Time: " << FixedN(1.0 / o.fps, 8) << '\n';
  std::array<Vec3, kNumJoints> prev;
  for (int64_t f = 0; f < F; ++f) {
    os << vec(root[f]);
    for (int j = 0; j < kNumJoints; ++j) {
      const Vec3 e = ContinuousEuler(local[f][j], f > 0 ? &prev[j] : nullptr);
      prev[j] = e;
      os << ' ' << FixedN(e[0] * kRadToDeg, 6) << ' ' << FixedN(e[1] * kRadToDeg, 6) << ' '
         << FixedN(e[2] * kRadToDeg, 6);
    }
    os << '\n';
  }
  return {os.str(), s};
}

}  // namespace tripose
