#include "tripose/io/motion.h"

#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <sstream>

#include <Eigen/Geometry>

#include "tripose/core/error.h"
#include "tripose/core/json.h"
#include "tripose/core/npy.h"
#include "tripose/core/skeleton.h"
#include "tripose/io/asf_amc.h"
#include "tripose/io/bvh.h"
#include "tripose/io/mocap_text.h"

namespace tripose {

namespace {

constexpr double kCmuMetresPerUnit = 0.0254 / 0.45;  // ASF ":units length 0.45"

JointRecipe Points(std::initializer_list<const char*> names) {
  JointRecipe r;
  for (const char* n : names) r.points.push_back({n, Eigen::Vector3d::Zero()});
  return r;
}

JointRecipe Derived(std::initializer_list<int> joints) {
  JointRecipe r;
  r.h36m.assign(joints.begin(), joints.end());
  return r;
}

// Shared by every built-in map: the pelvis is the mid-point of the hip
// joint centres (as in Human3.6M, where joint 0 lies half-way between 1 and
// 4), and Spine is the mid-point of pelvis and thorax (H36M's Spine sits in
// the middle of the trunk; no mocap skeleton has a joint there).
void SetDerivedTrunk(JointMap* m) {
  m->joints[kHip] = Derived({kLHip, kRHip});
  m->joints[kSpine] = Derived({kHip, kThorax});
}

// Evaluation order: point recipes first, then derived ones whose inputs are
// ready. Throws on a cycle or an empty recipe.
std::vector<int> RecipeOrder(const JointMap& m, const std::string& where) {
  std::vector<int> order;
  std::vector<bool> done(kNumJoints, false);
  for (int j = 0; j < kNumJoints; ++j) {
    const JointRecipe& r = m.joints[j];
    TRIPOSE_CHECK(r.points.empty() != r.h36m.empty(),
                  where << ": H36M joint '" << H36mJointNames()[j]
                        << "' needs either source joints or H36M joints to average (not both, not neither)");
    if (!r.points.empty()) {
      order.push_back(j);
      done[j] = true;
    }
  }
  bool progress = true;
  while (progress) {
    progress = false;
    for (int j = 0; j < kNumJoints; ++j) {
      if (done[j]) continue;
      bool ready = true;
      for (int k : m.joints[j].h36m) ready = ready && done[k];
      if (ready) {
        order.push_back(j);
        done[j] = true;
        progress = true;
      }
    }
  }
  for (int j = 0; j < kNumJoints; ++j)
    TRIPOSE_CHECK(done[j], where << ": H36M joint '" << H36mJointNames()[j] << "' is derived in a cycle");
  return order;
}

// A source skeleton after FK at one frame: named points with frames.
struct SourceFrame {
  std::vector<Eigen::Vector3d> positions;
  std::vector<Eigen::Matrix3d> rotations;
};

// Maps a source recipe point name to an index into SourceFrame.
using NameResolver = std::function<int(const std::string&)>;

struct ResolvedMap {
  std::vector<int> order;
  std::array<std::vector<std::pair<int, Eigen::Vector3d>>, kNumJoints> points;
  Eigen::Matrix3d world_from_source;
  double scale = 1;
};

ResolvedMap Resolve(const JointMap& m, const NameResolver& resolve, const std::string& file) {
  ResolvedMap r;
  r.order = RecipeOrder(m, file + " (joint map " + m.name + ")");
  for (int j = 0; j < kNumJoints; ++j)
    for (const JointSourcePoint& p : m.joints[j].points) {
      const int idx = resolve(p.name);
      TRIPOSE_CHECK(idx >= 0, file << ": joint map '" << m.name << "' needs source joint '" << p.name
                                   << "' for H36M joint '" << H36mJointNames()[j] << "', which the file lacks");
      r.points[j].emplace_back(idx, p.offset_local);
    }
  r.world_from_source =
      Eigen::AngleAxisd(m.yaw_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
      WorldFromSource(m.up_axis);
  r.scale = m.metres_per_unit;
  return r;
}

void MapFrame(const ResolvedMap& r, const JointMap& m, const SourceFrame& s, float* out /*17x3*/) {
  std::array<Eigen::Vector3d, kNumJoints> p;
  for (int j : r.order) {
    Eigen::Vector3d acc = Eigen::Vector3d::Zero();
    if (!r.points[j].empty()) {
      for (const auto& [idx, off] : r.points[j]) acc += s.positions[idx] + s.rotations[idx] * off;
      acc /= static_cast<double>(r.points[j].size());
      p[j] = r.world_from_source * (acc * r.scale);
    } else {
      for (int k : m.joints[j].h36m) acc += p[k];
      p[j] = acc / static_cast<double>(m.joints[j].h36m.size());
    }
  }
  for (int j = 0; j < kNumJoints; ++j)
    for (int c = 0; c < 3; ++c) out[j * 3 + c] = static_cast<float>(p[j][c]);
}

std::string Lower(const std::string& s) { return ToLower(s); }

std::string Extension(const std::string& path) { return Lower(std::filesystem::path(path).extension().string()); }

std::string Stem(const std::string& path) { return std::filesystem::path(path).stem().string(); }

// Frame times in files are rounded (".0083333", "0.016667"): snap the rate to
// the nearest integer when it is within 0.1% of it.
// Forward kinematics of huge channel values overflows; such a frame is an error.
void CheckFiniteFrame(const JointArray& a, int64_t f, const std::string& path) {
  const float* p = a.at(f, 0);
  for (int k = 0; k < kNumJoints * 3; ++k)
    TRIPOSE_CHECK(std::isfinite(p[k]), path << ": frame " << f << ": forward kinematics gives a non-finite joint "
                                            << "position (channel values too large for a recording)");
}

double SnapFps(double fps) {
  const double r = std::round(fps);
  return (r > 0 && std::abs(fps - r) < 1e-3 * r) ? r : fps;
}

void TrimFrames(int64_t total, const MotionLoadOptions& o, const std::string& path, int64_t* first, int64_t* count) {
  TRIPOSE_CHECK(o.skip_frames < total,
                path << ": skip_frames " << o.skip_frames << " leaves no frames (the file has " << total << ")");
  *first = o.skip_frames;
  *count = total - o.skip_frames;
  if (o.max_frames > 0 && *count > o.max_frames) *count = o.max_frames;
}

bool HasAll(const BvhMotion& b, std::initializer_list<const char*> names) {
  for (const char* n : names)
    if (b.JointIndex(n) < 0) return false;
  return true;
}

MotionClip LoadBvhMotion(const std::string& path, const MotionLoadOptions& o) {
  const BvhMotion bvh = ReadBvh(path);
  JointMap map;
  if (!o.joint_map_path.empty()) {
    map = ReadJointMap(o.joint_map_path);
  } else if (HasAll(bvh, {"CC_Base_L_Thigh", "CC_Base_R_Thigh", "CC_Base_Head"})) {
    map = ICloneCcJointMap();
  } else if (HasAll(bvh, {"UpperLeg_L", "LowerLeg_L", "Foot_L", "UpperLeg_R", "UpperArm_L", "LowerArm_L", "Hand_L",
                          "Neck", "Head"})) {
    map = BandaiNamcoJointMap();
  } else if (HasAll(bvh, {"LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "LeftArm", "LeftForeArm"})) {
    map = CmuBvhMotionBuilderJointMap();
  } else if (HasAll(bvh, {"LeftHip", "LeftKnee", "LeftAnkle", "RightHip", "LeftElbow", "LeftWrist"})) {
    map = CmuBvh3dsMaxJointMap();
  } else if (HasAll(bvh, {"Hip", "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "Thorax", "NeckNose", "Head",
                          "LShoulder", "LWrist", "RShoulder", "RWrist"})) {
    const double thigh =
        0.5 * (bvh.joints[bvh.JointIndex("RKnee")].offset.norm() + bvh.joints[bvh.JointIndex("LKnee")].offset.norm());
    try {
      map = TriposeBvhJointMap(thigh);
    } catch (const Error& e) {
      TRIPOSE_FAIL(path << ": " << e.what() << "; give a joint map file with its metres_per_unit");
    }
  } else {
    TRIPOSE_FAIL(path << ": unknown BVH skeleton (expected CMU MotionBuilder names like LeftUpLeg/LeftLeg, "
                         "3dsMax names like LeftHip/LeftKnee, iClone CC_Base_* names, Bandai Namco "
                         "UpperLeg_L/LowerLeg_L or the H36M names of tripose's own export); give a joint map file");
  }
  const ResolvedMap r = Resolve(
      map,
      [&](const std::string& n) {
        const int i = bvh.JointIndex(n);
        return i;
      },
      path);
  int64_t first = 0, count = 0;
  TrimFrames(bvh.frames, o, path, &first, &count);
  MotionClip clip;
  clip.name = Stem(path);
  clip.fps = SnapFps(bvh.fps());
  clip.poses3d_world = JointArray(count, kNumJoints, 3);
  SourceFrame s;
  for (int64_t f = 0; f < count; ++f) {
    BvhForwardKinematics(bvh, first + f, &s.positions, &s.rotations);
    MapFrame(r, map, s, clip.poses3d_world.at(f, 0));
    CheckFiniteFrame(clip.poses3d_world, f, path);
  }
  std::ostringstream src;
  src << "BVH " << path << " (" << bvh.joints.size() << " joints, " << bvh.frames << " frames at " << clip.fps
      << " fps; map " << map.name << ", " << map.metres_per_unit << " m/unit, " << map.up_axis << " up; frames "
      << first << ".." << first + count - 1 << ")";
  clip.source = src.str();
  return clip;
}

std::string FindAsfBeside(const std::string& amc_path) {
  namespace fs = std::filesystem;
  const fs::path p(amc_path);
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  // CMU naming: "<subject>_<trial>.amc" with "<subject>.asf".
  const std::string stem = p.stem().string();
  const size_t us = stem.find('_');
  std::vector<fs::path> candidates;
  if (us != std::string::npos) candidates.push_back(dir / (stem.substr(0, us) + ".asf"));
  candidates.push_back(dir / (stem + ".asf"));
  for (const auto& c : candidates)
    if (fs::exists(c)) return c.string();
  std::vector<std::string> found;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (Lower(e.path().extension().string()) == ".asf") found.push_back(e.path().string());
  TRIPOSE_CHECK(found.size() == 1, amc_path << ": cannot find its ASF skeleton (looked for "
                                            << candidates.front().string() << "; " << found.size()
                                            << " .asf files beside it); give it with --asf");
  return found.front();
}

MotionClip LoadAmcMotion(const std::string& path, const MotionLoadOptions& o) {
  const std::string asf_path = o.asf_path.empty() ? FindAsfBeside(path) : o.asf_path;
  const AsfSkeleton skel = ReadAsf(asf_path);
  const AmcMotion amc = ReadAmc(path, skel);
  JointMap map = o.joint_map_path.empty() ? CmuAsfJointMap(skel.metres_per_unit) : ReadJointMap(o.joint_map_path);
  // Point names: "root", "<bone>" (its start, where it rotates), "<bone>.end".
  const int nb = static_cast<int>(skel.bones.size());
  const ResolvedMap r = Resolve(
      map,
      [&](const std::string& n) -> int {
        if (n == "root") return 2 * nb;
        const bool end = n.size() > 4 && n.compare(n.size() - 4, 4, ".end") == 0;
        const int b = skel.BoneIndex(end ? n.substr(0, n.size() - 4) : n);
        if (b < 0) return -1;
        return end ? nb + b : b;
      },
      path);
  int64_t first = 0, count = 0;
  TrimFrames(amc.frames, o, path, &first, &count);
  MotionClip clip;
  clip.name = Stem(path);
  clip.fps = o.amc_fps;
  clip.poses3d_world = JointArray(count, kNumJoints, 3);
  SourceFrame s;
  s.positions.resize(2 * nb + 1);
  s.rotations.resize(2 * nb + 1);
  AsfPose pose;
  for (int64_t f = 0; f < count; ++f) {
    AsfForwardKinematics(skel, amc, first + f, &pose);
    for (int b = 0; b < nb; ++b) {
      s.positions[b] = pose.bone_start[b];
      s.positions[nb + b] = pose.bone_end[b];
      s.rotations[b] = s.rotations[nb + b] = pose.bone_frame[b];
    }
    s.positions[2 * nb] = pose.root;
    s.rotations[2 * nb] = Eigen::Matrix3d::Identity();
    MapFrame(r, map, s, clip.poses3d_world.at(f, 0));
    CheckFiniteFrame(clip.poses3d_world, f, path);
  }
  std::ostringstream src;
  src << "AMC " << path << " with ASF " << asf_path << " (" << nb << " bones, " << amc.frames << " frames at "
      << clip.fps << " fps; map " << map.name << ", " << map.metres_per_unit << " m/unit, " << map.up_axis
      << " up; frames " << first << ".." << first + count - 1 << ")";
  clip.source = src.str();
  return clip;
}

MotionClip LoadNpyMotion(const std::string& path, const MotionLoadOptions& o) {
  JointArray a = ReadJointArray(path, 3);
  TRIPOSE_CHECK(a.frames > 0, path << ": has no frames");
  for (size_t i = 0; i < a.data.size(); ++i)
    TRIPOSE_CHECK(std::isfinite(a.data[i]), path << ": non-finite coordinate at frame " << i / (kNumJoints * 3)
                                                 << " joint " << (i / 3) % kNumJoints
                                                 << " (3D motion input must be complete)");
  int64_t first = 0, count = 0;
  TrimFrames(a.frames, o, path, &first, &count);
  MotionClip clip;
  clip.name = Stem(path);
  clip.fps = o.npy_fps;
  clip.poses3d_world = JointArray(count, kNumJoints, 3);
  std::copy(a.data.begin() + first * kNumJoints * 3, a.data.begin() + (first + count) * kNumJoints * 3,
            clip.poses3d_world.data.begin());
  std::ostringstream src;
  src << "NPY " << path << " (" << a.frames << " frames, H36M-17 metres Z up, " << clip.fps << " fps assumed)";
  clip.source = src.str();
  return clip;
}

// ---- user joint map (JSON) ----

JointSourcePoint PointFromJson(const Json& v, const std::string& where) {
  JointSourcePoint p;
  if (v.is_string()) {
    p.name = v.get<std::string>();
  } else if (v.is_object()) {
    p.name = RequireString(v, "joint", where);
    if (v.contains("offset")) {
      const Json& o = v["offset"];
      TRIPOSE_CHECK(o.is_array() && o.size() == 3 && o[0].is_number() && o[1].is_number() && o[2].is_number(),
                    where << ": 'offset' must be [x, y, z] in source units");
      p.offset_local = {o[0].get<double>(), o[1].get<double>(), o[2].get<double>()};
    }
    for (auto it = v.begin(); it != v.end(); ++it)
      TRIPOSE_CHECK(it.key() == "joint" || it.key() == "offset", where << ": unknown key '" << it.key() << "'");
  } else {
    TRIPOSE_FAIL(where << ": a source point is a joint name or {\"joint\": name, \"offset\": [x,y,z]}");
  }
  TRIPOSE_CHECK(!p.name.empty(), where << ": empty source joint name");
  return p;
}

}  // namespace

void MotionLoadOptions::Check() const {
  TRIPOSE_CHECK(skip_frames >= 0, "motion options: skip_frames must be >= 0, got " << skip_frames);
  TRIPOSE_CHECK(max_frames >= 0, "motion options: max_frames must be >= 0 (0 = all), got " << max_frames);
  TRIPOSE_CHECK(npy_fps > 0 && npy_fps <= 1000, "motion options: npy_fps must be in (0, 1000] Hz, got " << npy_fps);
  TRIPOSE_CHECK(amc_fps > 0 && amc_fps <= 1000, "motion options: amc_fps must be in (0, 1000] Hz, got " << amc_fps);
}

Eigen::Matrix3d WorldFromSource(char up_axis) {
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  if (up_axis == 'Y' || up_axis == 'y')
    r << 1, 0, 0, 0, 0, -1, 0, 1, 0;  // +90 deg about X
  else
    TRIPOSE_CHECK(up_axis == 'Z' || up_axis == 'z', "up axis must be 'Y' or 'Z', got '" << up_axis << "'");
  return r;
}

JointMap CmuAsfJointMap(double metres_per_unit) {
  JointMap m;
  m.name = "cmu-asf";
  m.metres_per_unit = metres_per_unit;
  m.up_axis = 'Y';
  // A bone's name is its start, the joint it rotates about.
  m.joints[kRHip] = Points({"rfemur"});
  m.joints[kRKnee] = Points({"rtibia"});
  m.joints[kRFoot] = Points({"rfoot"});
  m.joints[kLHip] = Points({"lfemur"});
  m.joints[kLKnee] = Points({"ltibia"});
  m.joints[kLFoot] = Points({"lfoot"});
  m.joints[kThorax] = Points({"lowerneck"});  // top of the thorax bone, base of the neck
  m.joints[kNeck] = Points({"head"});         // top of upperneck, base of the skull
  m.joints[kHead] = Points({"head.end"});
  m.joints[kLShoulder] = Points({"lhumerus"});
  m.joints[kLElbow] = Points({"lradius"});
  m.joints[kLWrist] = Points({"lwrist"});
  m.joints[kRShoulder] = Points({"rhumerus"});
  m.joints[kRElbow] = Points({"rradius"});
  m.joints[kRWrist] = Points({"rwrist"});
  SetDerivedTrunk(&m);
  return m;
}

JointMap CmuBvhMotionBuilderJointMap() {
  JointMap m;
  m.name = "cmu-bvh-motionbuilder";
  m.metres_per_unit = kCmuMetresPerUnit;
  m.up_axis = 'Y';
  m.joints[kRHip] = Points({"RightUpLeg"});
  m.joints[kRKnee] = Points({"RightLeg"});
  m.joints[kRFoot] = Points({"RightFoot"});
  m.joints[kLHip] = Points({"LeftUpLeg"});
  m.joints[kLKnee] = Points({"LeftLeg"});
  m.joints[kLFoot] = Points({"LeftFoot"});
  m.joints[kThorax] = Points({"Neck"});  // = Spine1 end: the conversion dropped the ASF thorax bone
  m.joints[kNeck] = Points({"Head"});
  m.joints[kHead] = Points({"Head.end"});
  m.joints[kLShoulder] = Points({"LeftArm"});
  m.joints[kLElbow] = Points({"LeftForeArm"});
  m.joints[kLWrist] = Points({"LeftHand"});
  m.joints[kRShoulder] = Points({"RightArm"});
  m.joints[kRElbow] = Points({"RightForeArm"});
  m.joints[kRWrist] = Points({"RightHand"});
  SetDerivedTrunk(&m);
  return m;
}

JointMap CmuBvh3dsMaxJointMap() {
  JointMap m;
  m.name = "cmu-bvh-3dsmax";
  m.metres_per_unit = kCmuMetresPerUnit;
  m.up_axis = 'Y';
  m.joints[kRHip] = Points({"RightHip"});
  m.joints[kRKnee] = Points({"RightKnee"});
  m.joints[kRFoot] = Points({"RightAnkle"});
  m.joints[kLHip] = Points({"LeftHip"});
  m.joints[kLKnee] = Points({"LeftKnee"});
  m.joints[kLFoot] = Points({"LeftAnkle"});
  m.joints[kThorax] = Points({"lowerneck"});  // = Chest2 end (thorax bone dropped as in the MB files)
  m.joints[kNeck] = Points({"Head"});
  m.joints[kHead] = Points({"Head.end"});
  m.joints[kLShoulder] = Points({"LeftShoulder"});
  m.joints[kLElbow] = Points({"LeftElbow"});
  m.joints[kLWrist] = Points({"LeftWrist"});
  m.joints[kRShoulder] = Points({"RightShoulder"});
  m.joints[kRElbow] = Points({"RightElbow"});
  m.joints[kRWrist] = Points({"RightWrist"});
  SetDerivedTrunk(&m);
  return m;
}

JointMap ICloneCcJointMap() {
  JointMap m;
  m.name = "iclone-cc";
  m.metres_per_unit = 0.01;  // centimetres
  m.up_axis = 'Y';
  m.joints[kRHip] = Points({"CC_Base_R_Thigh"});
  m.joints[kRKnee] = Points({"CC_Base_R_Calf"});
  m.joints[kRFoot] = Points({"CC_Base_R_Foot"});
  m.joints[kLHip] = Points({"CC_Base_L_Thigh"});
  m.joints[kLKnee] = Points({"CC_Base_L_Calf"});
  m.joints[kLFoot] = Points({"CC_Base_L_Foot"});
  m.joints[kThorax] = Points({"CC_Base_NeckTwist01"});  // base of the neck
  m.joints[kNeck] = Points({"CC_Base_Head"});           // skull base
  // No head-top joint: 11.5 cm along the head's local +Y (up in its rest
  // frame), the Human3.6M mean Neck/Nose-Head length.
  m.joints[kHead].points = {{"CC_Base_Head", Eigen::Vector3d(0, 11.5, 0)}};
  m.joints[kLShoulder] = Points({"CC_Base_L_Upperarm"});
  m.joints[kLElbow] = Points({"CC_Base_L_Forearm"});
  m.joints[kLWrist] = Points({"CC_Base_L_Hand"});
  m.joints[kRShoulder] = Points({"CC_Base_R_Upperarm"});
  m.joints[kRElbow] = Points({"CC_Base_R_Forearm"});
  m.joints[kRWrist] = Points({"CC_Base_R_Hand"});
  SetDerivedTrunk(&m);
  return m;
}

JointMap BandaiNamcoJointMap() {
  JointMap m;
  m.name = "bandai-namco";
  m.metres_per_unit = 0.01;  // centimetres
  m.up_axis = 'Y';
  m.joints[kRHip] = Points({"UpperLeg_R"});
  m.joints[kRKnee] = Points({"LowerLeg_R"});
  m.joints[kRFoot] = Points({"Foot_R"});
  m.joints[kLHip] = Points({"UpperLeg_L"});
  m.joints[kLKnee] = Points({"LowerLeg_L"});
  m.joints[kLFoot] = Points({"Foot_L"});
  m.joints[kThorax] = Points({"Neck"});  // base of the neck (Chest's end)
  m.joints[kNeck] = Points({"Head"});    // skull base
  // The Head's end site has a zero offset: the head top is 11.5 cm along the
  // head's local +X, the direction of its chain (Hips..Neck..Head offsets are
  // all along +X in the rest pose), the Human3.6M mean Neck/Nose-Head length.
  m.joints[kHead].points = {{"Head", Eigen::Vector3d(11.5, 0, 0)}};
  m.joints[kLShoulder] = Points({"UpperArm_L"});  // Shoulder_L is the clavicle's start
  m.joints[kLElbow] = Points({"LowerArm_L"});
  m.joints[kLWrist] = Points({"Hand_L"});
  m.joints[kRShoulder] = Points({"UpperArm_R"});
  m.joints[kRElbow] = Points({"LowerArm_R"});
  m.joints[kRWrist] = Points({"Hand_R"});
  SetDerivedTrunk(&m);
  return m;
}

JointMap TriposeBvhJointMap(double mean_thigh_file_units) {
  JointMap m;
  m.name = "tripose-h36m";
  m.up_axis = 'Y';
  m.yaw_deg = 90;  // the export writes (X, Y, Z) = (y, z, x) of the Z-up world (io/export.h YUpFromInput)
  const double t = mean_thigh_file_units;
  if (t >= 0.15 && t <= 1.0) {
    m.metres_per_unit = 1.0;
  } else if (t >= 15 && t <= 100) {
    m.metres_per_unit = 0.01;
  } else if (t >= 150 && t <= 1000) {
    m.metres_per_unit = 0.001;
  } else {
    TRIPOSE_FAIL("H36M-named BVH: a mean thigh of " << t
                                                   << " file units fits none of metres, centimetres or millimetres "
                                                      "(0.15-1 m)");
  }
  for (int j = 0; j < kNumJoints; ++j) m.joints[j] = Points({H36mJointNames()[j]});
  return m;
}

JointMap ReadJointMap(const std::string& path) {
  const Json j = ReadJsonFile(path);
  TRIPOSE_CHECK(j.is_object(), path << ": a joint map is a JSON object");
  JointMap m;
  m.name = path;
  if (j.contains("format"))
    TRIPOSE_CHECK(j["format"] == "tripose-joint-map", path << ": field 'format' must be \"tripose-joint-map\"");
  for (auto it = j.begin(); it != j.end(); ++it)
    TRIPOSE_CHECK(it.key() == "format" || it.key() == "units_m" || it.key() == "up" || it.key() == "joints",
                  path << ": unknown field '" << it.key() << "' (expected format, units_m, up, joints)");
  m.metres_per_unit = RequireNumber(j, "units_m", path);
  TRIPOSE_CHECK(m.metres_per_unit > 0 && std::isfinite(m.metres_per_unit),
                path << ": 'units_m' (metres per source unit) must be positive");
  const std::string up = j.contains("up") ? RequireString(j, "up", path) : std::string("Y");
  TRIPOSE_CHECK(up == "Y" || up == "Z" || up == "y" || up == "z",
                path << ": 'up' must be \"Y\" or \"Z\", got '" << up << "'");
  m.up_axis = static_cast<char>(std::toupper(static_cast<unsigned char>(up[0])));
  const Json& joints = RequireField(j, "joints", path);
  TRIPOSE_CHECK(joints.is_object(), path << ": 'joints' maps H36M joint names to source joints");
  std::array<bool, kNumJoints> given{};
  for (auto it = joints.begin(); it != joints.end(); ++it) {
    const int h = H36mJointIndex(it.key());
    TRIPOSE_CHECK(h >= 0, path << ": joints: '" << it.key()
                               << "' is not an H36M joint name (Hip, RHip, RKnee, RFoot, "
                                  "LHip, LKnee, LFoot, Spine, Thorax, Neck, Head, LShoulder, LElbow, LWrist, "
                                  "RShoulder, RElbow, RWrist)");
    const std::string where = path + ": joints." + it.key();
    const Json& v = it.value();
    JointRecipe r;
    if (v.is_object() && v.contains("h36m")) {
      TRIPOSE_CHECK(v.size() == 1, where << ": an 'h36m' recipe has no other keys");
      const Json& list = v["h36m"];
      TRIPOSE_CHECK(list.is_array() && !list.empty(), where << ": 'h36m' must be a non-empty list of H36M joint names");
      for (const Json& n : list) {
        TRIPOSE_CHECK(n.is_string() && H36mJointIndex(n.get<std::string>()) >= 0,
                      where << ": 'h36m' entries must be H36M joint names");
        r.h36m.push_back(H36mJointIndex(n.get<std::string>()));
      }
    } else if (v.is_array()) {
      TRIPOSE_CHECK(!v.empty(), where << ": empty list");
      for (const Json& p : v) r.points.push_back(PointFromJson(p, where));
    } else {
      r.points.push_back(PointFromJson(v, where));
    }
    m.joints[h] = r;
    given[h] = true;
  }
  if (!given[kHip]) m.joints[kHip] = Derived({kLHip, kRHip});
  if (!given[kSpine]) m.joints[kSpine] = Derived({kHip, kThorax});
  for (int h = 0; h < kNumJoints; ++h)
    TRIPOSE_CHECK(given[h] || h == kHip || h == kSpine, path << ": joints: H36M joint '" << H36mJointNames()[h]
                                                             << "' is not mapped (only Hip and Spine have "
                                                                "defaults)");
  RecipeOrder(m, path);  // checks cycles now, with the file's name
  return m;
}

MotionClip LoadMotion(const std::string& path, const MotionLoadOptions& options) {
  options.Check();
  const std::string ext = Extension(path);
  if (ext == ".bvh") return LoadBvhMotion(path, options);
  if (ext == ".amc") return LoadAmcMotion(path, options);
  if (ext == ".npy") return LoadNpyMotion(path, options);
  TRIPOSE_FAIL(path << ": unknown motion file type '" << ext << "' (expected .bvh, .amc or an (F,17,3) .npy)");
}

}  // namespace tripose
