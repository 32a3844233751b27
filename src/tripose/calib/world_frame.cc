#include "tripose/calib/world_frame.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <tuple>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "tripose/core/error.h"
#include "tripose/core/skeleton.h"
#include "tripose/core/statistics.h"

namespace tripose {

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

bool Finite(const Eigen::Vector3d& v) { return v.allFinite(); }

Eigen::Vector3d Joint(const JointArray& a, int64_t f, int j) {
  const float* p = a.at(f, j);
  return Eigen::Vector3d(p[0], p[1], p[2]);
}

// The sequence is (a people sequence of) the trial `name`.
bool OfSequence(const std::string& seq, const std::string& name) {
  return seq == name || (seq.size() > name.size() + 2 && seq.compare(0, name.size(), name) == 0 &&
                         seq.compare(name.size(), 2, ".p") == 0);
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / kPi;
}

// Weighted mean direction of unit vectors, then twice again without the
// ones more than `trim_deg` from it. *spread: median angle to the result.
Eigen::Vector3d RobustMeanDirection(const std::vector<Eigen::Vector3d>& v, const std::vector<double>& w,
                                    double trim_deg, double* spread) {
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < v.size(); ++i) m += w[i] * v[i];
  TRIPOSE_CHECK(m.norm() > 0, "world: the per-frame verticals cancel out");
  m.normalize();
  for (int it = 0; it < 2; ++it) {
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < v.size(); ++i)
      if (AngleDeg(v[i], m) <= trim_deg) n += w[i] * v[i];
    if (n.norm() > 0) m = n.normalized();
  }
  std::vector<double> ang;
  for (const auto& x : v) ang.push_back(AngleDeg(x, m));
  *spread = ang.empty() ? std::numeric_limits<double>::quiet_NaN() : Median(ang);
  return m;
}

// Speed of joint j at frame f, metres per frame (central difference, one
// side at the ends); NaN when a neighbour is missing.
double SpeedPerFrame(const JointArray& a, int64_t f, int j) {
  const int64_t lo = std::max<int64_t>(0, f - 1), hi = std::min<int64_t>(a.frames - 1, f + 1);
  if (hi == lo) return std::numeric_limits<double>::quiet_NaN();
  const Eigen::Vector3d d = Joint(a, hi, j) - Joint(a, lo, j);
  return d.allFinite() ? d.norm() / static_cast<double>(hi - lo) : std::numeric_limits<double>::quiet_NaN();
}

double WeightedMedian(std::vector<std::pair<double, double>> vw) {  // (value, weight)
  std::sort(vw.begin(), vw.end());
  double total = 0;
  for (const auto& p : vw) total += p.second;
  double acc = 0;
  for (const auto& p : vw) {
    acc += p.second;
    if (acc >= 0.5 * total) return p.first;
  }
  return vw.empty() ? std::numeric_limits<double>::quiet_NaN() : vw.back().first;
}

}  // namespace

void WorldFrameOptions::Check() const {
  TRIPOSE_CHECK(std::isfinite(still_speed_mps) && still_speed_mps > 0, "world: still speed must be > 0 m/s");
  TRIPOSE_CHECK(std::isfinite(fps) && fps > 0, "world: fps must be > 0");
  TRIPOSE_CHECK(std::isfinite(ankle_height_ratio) && ankle_height_ratio >= 0 && ankle_height_ratio < 0.5,
                "world: the ankle height ratio must be in [0, 0.5)");
  TRIPOSE_CHECK(std::isfinite(ankle_height_m) && ankle_height_m >= 0 && ankle_height_m < 0.5,
                "world: --ankle-height must be in [0, 0.5) m");
  TRIPOSE_CHECK(mode != WorldFrameMode::kUp || (up_in_rig.allFinite() && up_in_rig.norm() > 1e-9),
                "world: the up direction must be a non-zero vector");
}

std::string WorldSpecHelp() {
  return "camera0 (camera 0's frame, as calibrated) | auto (static if a trial's name contains 'static', else "
         "motion) | static[:TRIAL] (shanks of a standing trial) | motion (pelvis over the supporting foot) | "
         "up:X,Y,Z (the up direction in camera 0's frame); every mode but camera0 puts +Z up, the floor at Z=0 "
         "and +X along camera 0's view";
}

WorldFrameOptions ParseWorldSpec(const std::string& spec, const std::string& where) {
  WorldFrameOptions o;
  const std::string s = Lower(spec);
  if (s == "camera0" || s == "camera 0" || s == "none") {
    o.mode = WorldFrameMode::kCamera0;
  } else if (s == "auto") {
    o.mode = WorldFrameMode::kAuto;
  } else if (s == "static") {
    o.mode = WorldFrameMode::kStatic;
  } else if (s.rfind("static:", 0) == 0) {
    o.mode = WorldFrameMode::kStatic;
    o.static_sequence = spec.substr(7);
    TRIPOSE_CHECK(!o.static_sequence.empty(), where << ": static: needs a trial name");
  } else if (s == "motion") {
    o.mode = WorldFrameMode::kMotion;
  } else if (s.rfind("up:", 0) == 0) {
    o.mode = WorldFrameMode::kUp;
    std::istringstream in(spec.substr(3));
    double v[3];
    char c1 = 0, c2 = 0;
    in >> v[0] >> c1 >> v[1] >> c2 >> v[2];
    TRIPOSE_CHECK(in && c1 == ',' && c2 == ',' && (in >> std::ws).eof(),
                  where << ": up:X,Y,Z needs three comma-separated numbers, got '" << spec << "'");
    o.up_in_rig = Eigen::Vector3d(v[0], v[1], v[2]);
    TRIPOSE_CHECK(o.up_in_rig.allFinite() && o.up_in_rig.norm() > 1e-9, where << ": the up direction is zero");
  } else {
    TRIPOSE_FAIL(where << ": expected camera0, auto, static, static:TRIAL, motion or up:X,Y,Z, got '" << spec
                       << "'");
  }
  return o;
}

std::string WorldFrame::Describe() const {
  if (!aligned) return "camera 0";
  return "gravity: +Z up, floor Z=0, +X camera 0's view (vertical: " + method + ")";
}

std::string WorldFrame::BriefReport() const {
  if (!aligned) return "world: camera 0's frame (not levelled)";
  std::ostringstream os;
  os.precision(3);
  os << "world: +Z up from " << source;
  if (std::isfinite(vertical_spread_deg)) os << " (per-frame spread " << vertical_spread_deg << " deg)";
  if (floor_from_feet) {
    os << "; floor from " << floor_samples << " still feet (their lowest heel or toe keypoint; the ankles stand "
       << ankle_height_m << " m above it)";
    return os.str();
  }
  os << "; floor from " << floor_samples << " still ankle samples less an ankle height of " << ankle_height_m
     << " m (";
  if (ankle_given)
    os << "given";
  else
    os << ankle_height_m / leg_length_m << " of the leg";
  os << ")";
  return os.str();
}

Json WorldFrame::ToJson() const {
  Json j;
  j["aligned"] = aligned;
  j["method"] = method;
  j["source"] = source;
  j["axes"] = aligned ? "+Z up (against gravity), floor Z=0, +X camera 0's horizontal view direction, +Y = Z x X, "
                        "origin on the floor below the median pelvis"
                      : "camera 0";
  Json R = Json::array();
  for (int r = 0; r < 3; ++r) R.push_back({world_from_rig_R(r, 0), world_from_rig_R(r, 1), world_from_rig_R(r, 2)});
  j["world_from_camera0_R"] = R;
  j["world_from_camera0_t"] = {world_from_rig_t.x(), world_from_rig_t.y(), world_from_rig_t.z()};
  auto num = [](double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); };
  j["frames_used"] = frames_used;
  j["vertical_spread_deg"] = num(vertical_spread_deg);
  j["ankle_height_m"] = num(ankle_height_m);
  j["leg_length_m"] = num(leg_length_m);
  j["floor_samples"] = floor_samples;
  j["floor_spread_m"] = num(floor_spread_m);
  j["floor_from"] = floor_from_feet ? "feet: the lowest heel or toe keypoint of each still foot"
                                    : (ankle_given ? "ankles less the given ankle height"
                                                   : "ankles less 0.12 of the hip-to-ankle leg");
  j["feet_spread_m"] = {num(feet_spread_m[0]), num(feet_spread_m[1])};
  j["support_vs_result_deg"] = num(support_vs_result_deg);
  j["warnings"] = warnings;
  return j;
}

WorldFrame EstimateWorldFrame(const std::vector<WorldPoses>& sequences, const std::vector<Camera>& rig,
                              const WorldFrameOptions& options) {
  options.Check();
  WorldFrame w;
  w.method = "camera0";
  if (options.mode == WorldFrameMode::kCamera0) return w;
  TRIPOSE_CHECK(!rig.empty(), "world: no cameras");
  WorldFrameMode mode = options.mode;
  std::string static_name = options.static_sequence;
  if (mode == WorldFrameMode::kAuto || (mode == WorldFrameMode::kStatic && static_name.empty())) {
    std::string found;
    for (const WorldPoses& s : sequences)
      if (Lower(s.name).find("static") != std::string::npos) {
        found = s.name;
        const size_t dot = found.rfind(".p");
        if (dot != std::string::npos) found = found.substr(0, dot);
        break;
      }
    TRIPOSE_CHECK(mode == WorldFrameMode::kAuto || !found.empty(),
                  "world static: no sequence's name contains 'static' (name one: static:TRIAL)");
    if (!found.empty()) {
      mode = WorldFrameMode::kStatic;
      static_name = found;
    } else {
      mode = WorldFrameMode::kMotion;
    }
  }
  const double still = options.still_speed_mps / options.fps;  // metres per frame

  // The vertical.
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  if (mode == WorldFrameMode::kUp) {
    up = options.up_in_rig.normalized();
    w.method = "up";
    w.source = "the given direction";
  } else if (mode == WorldFrameMode::kStatic) {
    w.method = "static";
    std::vector<Eigen::Vector3d> v;
    std::vector<double> wt;
    std::vector<double> pelvis_speed;
    bool any = false;
    for (const WorldPoses& s : sequences) {
      if (!OfSequence(s.name, static_name)) continue;
      any = true;
      for (int64_t f = 0; f < s.pose3d.frames; ++f) {
        bool used = false;
        for (const auto& [knee, ankle] : {std::pair<int, int>{kRKnee, kRFoot}, {kLKnee, kLFoot}}) {
          const Eigen::Vector3d d = Joint(s.pose3d, f, knee) - Joint(s.pose3d, f, ankle);
          if (!Finite(d) || d.norm() < 1e-6) continue;
          v.push_back(d.normalized());
          wt.push_back(1.0);
          used = true;
        }
        w.frames_used += used ? 1 : 0;
        const double sp = SpeedPerFrame(s.pose3d, f, kHip);
        if (std::isfinite(sp)) pelvis_speed.push_back(sp * options.fps);
      }
    }
    TRIPOSE_CHECK(any, "world static: no sequence named '" << static_name << "'");
    TRIPOSE_CHECK(!v.empty(), "world static: no frame of '" << static_name << "' has a knee and its ankle");
    up = RobustMeanDirection(v, wt, 15.0, &w.vertical_spread_deg);
    std::ostringstream os;
    os << "the shanks of the static trial " << static_name << " (" << w.frames_used << " frames)";
    w.source = os.str();
    if (!pelvis_speed.empty() && Median(pelvis_speed) > 0.1) {
      std::ostringstream ws;
      ws.precision(2);
      ws << "the static trial " << static_name << " is not still (median pelvis speed " << Median(pelvis_speed)
         << " m/s): its shanks may lean";
      w.warnings.push_back(ws.str());
    }
    if (w.frames_used < 5)
      w.warnings.push_back("the vertical comes from " + std::to_string(w.frames_used) + " frame(s) only");
  } else {
    w.method = "motion";
    // 1. The pelvis over the supporting foot. Two passes: the second leaves
    // out, per frame, an ankle more than 5 cm above the other along the
    // first vertical (a lifted foot that stops for an instant is no support).
    Eigen::Matrix3d B = Eigen::Matrix3d::Zero();  // sum of w v v^T of the second pass
    double b_weight = 0;
    for (int pass = 0; pass < 2; ++pass) {
      std::vector<Eigen::Vector3d> v;
      std::vector<double> wt;
      w.frames_used = 0;
      for (const WorldPoses& s : sequences)
        for (int64_t f = 0; f < s.pose3d.frames; ++f) {
          const Eigen::Vector3d pelvis = Joint(s.pose3d, f, kHip), ar = Joint(s.pose3d, f, kRFoot),
                                al = Joint(s.pose3d, f, kLFoot);
          const double sr = SpeedPerFrame(s.pose3d, f, kRFoot), sl = SpeedPerFrame(s.pose3d, f, kLFoot);
          if (!Finite(pelvis) || !Finite(ar) || !Finite(al) || !std::isfinite(sr) || !std::isfinite(sl)) continue;
          double wr = still / (sr + still), wl = still / (sl + still);
          if (pass == 1) {
            const double dh = up.dot(ar - al);
            if (dh > 0.05) wr = 0;
            if (dh < -0.05) wl = 0;
          }
          const Eigen::Vector3d support = (wr * ar + wl * al) / (wr + wl);
          const Eigen::Vector3d d = pelvis - support;
          if (d.norm() < 1e-6) continue;
          v.push_back(d.normalized());
          wt.push_back(std::max(wr, wl));
          ++w.frames_used;
        }
      TRIPOSE_CHECK(!v.empty(), "world motion: no frame has the pelvis and both ankles in it and its neighbours");
      up = RobustMeanDirection(v, wt, 20.0, &w.vertical_spread_deg);
      if (pass == 1)
        for (size_t i = 0; i < v.size(); ++i)
          if (AngleDeg(v[i], up) <= 20.0) {
            B += wt[i] * v[i] * v[i].transpose();
            b_weight += wt[i];
          }
    }
    const Eigen::Vector3d up_support = up;
    // 2. The floor plane through the planted ankles (still, and not above
    // the other ankle): where the person travels, their heights are one
    // plane and its normal is the vertical. Both are combined as one least
    // squares on the unit vertical n: sum w (n.(p - mean))^2 / sigma_h^2 -
    // sum w (n.v)^2 / sigma_v^2, the smallest eigenvector; the plane decides
    // the directions the feet travel along, the pelvis the others.
    constexpr double kSigmaHeightM = 0.02, kSigmaVerticalRad = 0.1;
    std::vector<std::pair<Eigen::Vector3d, double>> planted_ankles;
    for (const WorldPoses& s : sequences)
      for (int64_t f = 0; f < s.pose3d.frames; ++f) {
        const Eigen::Vector3d ar = Joint(s.pose3d, f, kRFoot), al = Joint(s.pose3d, f, kLFoot);
        const double sr = SpeedPerFrame(s.pose3d, f, kRFoot), sl = SpeedPerFrame(s.pose3d, f, kLFoot);
        if (!Finite(ar) || !Finite(al) || !std::isfinite(sr) || !std::isfinite(sl)) continue;
        const double dh = up.dot(ar - al);
        if (sr < still && dh <= 0.05) planted_ankles.push_back({ar, still / (sr + still)});
        if (sl < still && dh >= -0.05) planted_ankles.push_back({al, still / (sl + still)});
      }
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    double aw = 0;
    for (const auto& [p, pw] : planted_ankles) {
      mean += pw * p;
      aw += pw;
    }
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    if (aw > 0) {
      mean /= aw;
      for (const auto& [p, pw] : planted_ankles) A += pw * (p - mean) * (p - mean).transpose();
    }
    // The planted feet's horizontal spread (standard deviations along the
    // two principal directions of the floor), for the report.
    if (aw > 0) {
      const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - up * up.transpose();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> hs(P * (A / aw) * P);
      w.feet_spread_m = {std::sqrt(std::max(0.0, hs.eigenvalues()[2])), std::sqrt(std::max(0.0, hs.eigenvalues()[1]))};
    }
    const Eigen::Matrix3d M = A / (kSigmaHeightM * kSigmaHeightM) - B / (kSigmaVerticalRad * kSigmaVerticalRad);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(M);
    Eigen::Vector3d n = es.eigenvectors().col(0);
    if (n.dot(up) < 0) n = -n;
    up = n.normalized();
    w.support_vs_result_deg = AngleDeg(up_support, up);
    (void)b_weight;
    std::ostringstream os;
    os.precision(2);
    os << "the planted feet's floor plane (" << planted_ankles.size() << " samples, spread " << w.feet_spread_m[0]
       << " x " << w.feet_spread_m[1] << " m) and the pelvis over the supporting foot (" << w.frames_used
       << " frames) of " << sequences.size() << " sequence(s)";
    w.source = os.str();
    std::ostringstream ws;
    ws.precision(2);
    ws << "the vertical is estimated from motion (floor plane of the planted feet, spread " << w.feet_spread_m[0]
       << " x " << w.feet_spread_m[1] << " m, and the pelvis over the supporting foot, "
       << w.support_vs_result_deg << " deg apart)";
    if (w.feet_spread_m[1] < 0.5)
      ws << ": the feet hardly travel, so it leans on the pelvis and can be several degrees off; a trial where the "
            "person stands still (--world static:TRIAL) or walks about gives a better one";
    w.warnings.push_back(ws.str());
  }

  // The floor: still ankles' heights less the ankle height.
  std::vector<std::pair<double, double>> heights;  // (height along up, stillness)
  std::vector<double> legs;
  std::vector<double> px, py, pz;
  for (const WorldPoses& s : sequences)
    for (int64_t f = 0; f < s.pose3d.frames; ++f) {
      for (const auto& [hip, knee, ankle] : {std::tuple<int, int, int>{kRHip, kRKnee, kRFoot}, {kLHip, kLKnee, kLFoot}}) {
        const Eigen::Vector3d a = Joint(s.pose3d, f, ankle);
        const double sp = SpeedPerFrame(s.pose3d, f, ankle);
        if (Finite(a) && std::isfinite(sp)) heights.push_back({up.dot(a), still / (sp + still)});
        const Eigen::Vector3d h = Joint(s.pose3d, f, hip), k = Joint(s.pose3d, f, knee);
        if (Finite(a) && Finite(h) && Finite(k)) legs.push_back((h - k).norm() + (k - a).norm());
      }
      const Eigen::Vector3d p = Joint(s.pose3d, f, kHip);
      if (Finite(p)) {
        px.push_back(p.x());
        py.push_back(p.y());
        pz.push_back(p.z());
      }
    }
  TRIPOSE_CHECK(!heights.empty() && !legs.empty() && !px.empty(),
                "world: no frame has the ankles, knees and hips to put the floor");
  // The stiller half of the samples (a planted foot), weighted.
  std::vector<double> stillness;
  for (const auto& h : heights) stillness.push_back(h.second);
  const double still_median = Median(stillness);
  std::vector<std::pair<double, double>> planted;
  for (const auto& h : heights)
    if (h.second >= still_median) planted.push_back(h);
  w.floor_samples = static_cast<int64_t>(planted.size());
  w.ankle_given = options.ankle_height_m > 0;
  const double ankle_level = WeightedMedian(planted);
  std::vector<double> dev;
  for (const auto& h : planted) dev.push_back(std::abs(h.first - ankle_level));
  w.floor_spread_m = Median(dev);
  w.leg_length_m = Median(legs);
  w.ankle_height_m = options.ankle_height_m > 0 ? options.ankle_height_m : options.ankle_height_ratio * w.leg_length_m;
  double floor_level = ankle_level - w.ankle_height_m;
  // With the detector's foot keypoints (heels, toes): the floor is where
  // the lowest point of each still foot stands, no ankle height assumed.
  {
    std::vector<std::pair<double, double>> foot;  // (height of a foot's lowest point, stillness)
    for (const WorldPoses& s : sequences) {
      if (s.feet.frames != s.pose3d.frames || s.feet_side.size() != static_cast<size_t>(s.feet.joints)) continue;
      for (int64_t f = 0; f < s.feet.frames; ++f)
        for (int side = 0; side < 2; ++side) {
          double low = std::numeric_limits<double>::infinity(), speed = 0;
          for (int j = 0; j < s.feet.joints; ++j) {
            if (s.feet_side[j] != side) continue;
            const Eigen::Vector3d p = Joint(s.feet, f, j);
            const double sp = SpeedPerFrame(s.feet, f, j);
            if (!Finite(p) || !std::isfinite(sp)) continue;
            if (up.dot(p) < low) {
              low = up.dot(p);
              speed = sp;
            }
          }
          if (std::isfinite(low)) foot.push_back({low, still / (speed + still)});
        }
    }
    if (foot.size() >= 10) {
      std::vector<double> st;
      for (const auto& h : foot) st.push_back(h.second);
      const double m = Median(st);
      std::vector<std::pair<double, double>> planted_feet;
      for (const auto& h : foot)
        if (h.second >= m) planted_feet.push_back(h);
      floor_level = WeightedMedian(planted_feet);
      std::vector<double> d;
      for (const auto& h : planted_feet) d.push_back(std::abs(h.first - floor_level));
      w.floor_spread_m = Median(d);
      w.floor_samples = static_cast<int64_t>(planted_feet.size());
      w.floor_from_feet = true;
      w.ankle_height_m = ankle_level - floor_level;  // measured, as it came out
    }
  }

  // Heading: camera 0's view direction (its z axis in the rig), horizontal.
  const Eigen::Matrix3d& R0 = rig[0].cam_from_world_R;
  Eigen::Vector3d x = R0.row(2).transpose();
  x -= up.dot(x) * up;
  if (x.norm() < 0.1) {  // looking (almost) straight down or up: its x axis
    x = R0.row(0).transpose();
    x -= up.dot(x) * up;
  }
  x.normalize();
  const Eigen::Vector3d y = up.cross(x);
  Eigen::Matrix3d R;
  R.row(0) = x.transpose();
  R.row(1) = y.transpose();
  R.row(2) = up.transpose();
  Eigen::Vector3d origin(Median(px), Median(py), Median(pz));
  origin -= (up.dot(origin) - floor_level) * up;  // onto the floor
  w.world_from_rig_R = R;
  w.world_from_rig_t = -R * origin;
  w.aligned = true;
  if (w.floor_spread_m > 0.05) {
    std::ostringstream ws;
    ws.precision(2);
    ws << "the still ankles are spread over " << w.floor_spread_m
       << " m in height (stairs, a jump, or a tilted vertical): the floor may be off";
    w.warnings.push_back(ws.str());
  }
  return w;
}

std::vector<Camera> CamerasInWorld(const std::vector<Camera>& rig, const WorldFrame& world) {
  std::vector<Camera> out = rig;
  if (!world.aligned) return out;
  const Eigen::Matrix3d Rt = world.world_from_rig_R.transpose();
  const Eigen::Vector3d origin = -Rt * world.world_from_rig_t;  // the world origin in the rig
  for (Camera& c : out) {
    // point_in_cam = R_c (Rt p_w + origin) + t_c.
    c.cam_from_world_t = c.cam_from_world_R * origin + c.cam_from_world_t;
    c.cam_from_world_R = c.cam_from_world_R * Rt;
  }
  return out;
}

JointArray PosesInWorld(const JointArray& pose3d_rig, const WorldFrame& world) {
  JointArray out = pose3d_rig;
  if (!world.aligned) return out;
  TRIPOSE_CHECK(out.channels == 3, "world: poses need 3 channels");
  for (int64_t f = 0; f < out.frames; ++f)
    for (int j = 0; j < out.joints; ++j) {
      float* p = out.at(f, j);
      const Eigen::Vector3d q = world.ToWorld(Eigen::Vector3d(p[0], p[1], p[2]));
      for (int c = 0; c < 3; ++c) p[c] = static_cast<float>(q[c]);
    }
  return out;
}

}  // namespace tripose
