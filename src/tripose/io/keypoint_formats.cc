#include "tripose/io/keypoint_formats.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>

#include "tripose/core/error.h"

namespace tripose {

namespace {

// Head-top estimate coefficients (unitless), fitted by least squares on the
// BODY_25B HeadTop keypoints of the Pose2Sim demo (S00, balancing and static
// trials, 4 cameras, 398 people with shoulders, hips and head top):
//   eyes: head = mid(eyes) + 0.29 (thorax - pelvis)      median error 7% of thorax-head
//   ears: head = mid(ears) + 0.82 (mid(ears) - thorax)   median error 8%
//   nose: head = nose      + 0.36 (thorax - pelvis)      median error 11%
constexpr double kHeadFromEyes = 0.29;
constexpr double kHeadFromEars = 0.82;
constexpr double kHeadFromNose = 0.36;

const std::vector<std::string>& Coco17Names() {
  static const std::vector<std::string> n = {"Nose",      "LEye",   "REye",   "LEar",   "REar",   "LShoulder",
                                             "RShoulder", "LElbow", "RElbow", "LWrist", "RWrist", "LHip",
                                             "RHip",      "LKnee",  "RKnee",  "LAnkle", "RAnkle"};
  return n;
}

const std::vector<std::string>& Body25Names() {
  static const std::vector<std::string> n = {
      "Nose", "Neck",    "RShoulder", "RElbow", "RWrist",  "LShoulder", "LElbow", "LWrist", "MidHip",
      "RHip", "RKnee",   "RAnkle",    "LHip",   "LKnee",   "LAnkle",    "REye",   "LEye",   "REar",
      "LEar", "LBigToe", "LSmallToe", "LHeel",  "RBigToe", "RSmallToe", "RHeel"};
  return n;
}

const std::vector<std::string>& Body25BNames() {
  static const std::vector<std::string> n = [] {
    std::vector<std::string> v = Coco17Names();
    for (const char* s : {"UpperNeck", "HeadTop", "LBigToe", "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel"})
      v.push_back(s);
    return v;
  }();
  return n;
}

const std::vector<std::string>& Halpe26Names() {
  static const std::vector<std::string> n = [] {
    std::vector<std::string> v = Coco17Names();
    for (const char* s : {"Head", "Neck", "Hip", "LBigToe", "RBigToe", "LSmallToe", "RSmallToe", "LHeel", "RHeel"})
      v.push_back(s);
    return v;
  }();
  return n;
}

// MediaPipe BlazePose's landmark order, under Pose2Sim's names (foot_index
// is the big toe).
const std::vector<std::string>& BlazePose33Names() {
  static const std::vector<std::string> n = {
      "Nose",   "LEyeInner", "LEye",   "LEyeOuter", "REyeInner", "REye",      "REyeOuter", "LEar",   "REar",
      "LMouth", "RMouth",    "LShoulder", "RShoulder", "LElbow",  "RElbow",    "LWrist",    "RWrist", "LPinky",
      "RPinky", "LIndex",    "RIndex", "LThumb",    "RThumb",    "LHip",      "RHip",      "LKnee",  "RKnee",
      "LAnkle", "RAnkle",    "LHeel",  "RHeel",     "LBigToe",   "RBigToe"};
  return n;
}

// COCO-WholeBody: the body, the feet, 68 face points, two 21-point hands
// (wrist, then thumb, index, middle, ring, pinky from the knuckle out); the
// knuckles Pose2Sim marks carry its names.
const std::vector<std::string>& CocoWholeBody133Names() {
  static const std::vector<std::string> n = [] {
    std::vector<std::string> v = Coco17Names();
    for (const char* s : {"LBigToe", "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel"}) v.push_back(s);
    for (int i = 0; i < 68; ++i) v.push_back("Face" + std::to_string(i));
    for (const char* side : {"L", "R"})
      for (int i = 0; i < 21; ++i) {
        const std::string s(side);
        v.push_back(i == 2 ? s + "Thumb" : i == 5 ? s + "Index" : i == 17 ? s + "Pinky" : s + "Hand" + std::to_string(i));
      }
    return v;
  }();
  return n;
}

// Builds the rules of one format from keypoint names.
class RuleBuilder {
 public:
  explicit RuleBuilder(KeypointFormat f) : f_(f) {}

  bool Has(const std::string& name) const { return KeypointIndex(f_, name) >= 0; }
  JointSource K(const std::string& name) const {
    const int i = KeypointIndex(f_, name);
    TRIPOSE_CHECK(i >= 0, "keypoint rules: format " << KeypointFormatName(f_) << " has no keypoint " << name);
    return {false, i};
  }
  static JointSource J(int h36m_joint) { return {true, h36m_joint}; }

  void Direct(int joint, const std::string& name, int tier = 0) {
    JointAlternative a;
    a.tier = tier;
    a.base = {K(name)};
    a.description = name;
    rules_[joint].alternatives.push_back(a);
  }
  void Mid(int joint, std::vector<JointSource> base, const std::string& description, int tier) {
    JointAlternative a;
    a.tier = tier;
    a.base = std::move(base);
    a.description = description;
    rules_[joint].alternatives.push_back(a);
  }
  void Extrapolate(int joint, std::vector<JointSource> base, double k, std::vector<JointSource> from,
                   std::vector<JointSource> to, const std::string& description, int tier) {
    JointAlternative a;
    a.tier = tier;
    a.base = std::move(base);
    a.extrapolate = k;
    a.from = std::move(from);
    a.to = std::move(to);
    a.description = description;
    rules_[joint].alternatives.push_back(a);
  }

  std::array<JointRule, kNumJoints> Build() {
    Direct(kRHip, "RHip");
    Direct(kRKnee, "RKnee");
    Direct(kRFoot, "RAnkle");
    Direct(kLHip, "LHip");
    Direct(kLKnee, "LKnee");
    Direct(kLFoot, "LAnkle");
    Direct(kNeck, "Nose");
    Direct(kLShoulder, "LShoulder");
    Direct(kLElbow, "LElbow");
    Direct(kLWrist, "LWrist");
    Direct(kRShoulder, "RShoulder");
    Direct(kRElbow, "RElbow");
    Direct(kRWrist, "RWrist");

    // Pelvis: the detector's own mid-hip point when it has one, else mid-hips.
    if (Has("MidHip")) Direct(kHip, "MidHip");
    if (Has("Hip")) Direct(kHip, "Hip");
    Mid(kHip, {K("LHip"), K("RHip")}, "mid(LHip, RHip)", 1);

    // Thorax: the detector's base-of-neck point when it has one, else
    // mid-shoulders. (BODY_25B's UpperNeck is higher up the neck: not used.)
    if (Has("Neck")) Direct(kThorax, "Neck");
    Mid(kThorax, {K("LShoulder"), K("RShoulder")}, "mid(LShoulder, RShoulder)", 1);

    Mid(kSpine, {J(kHip), J(kThorax)}, "mid(pelvis, thorax)", 0);

    // Head (top of the head): the detector's head top, else an estimate.
    if (Has("HeadTop")) Direct(kHead, "HeadTop");
    if (Has("Head")) Direct(kHead, "Head");
    Extrapolate(kHead, {K("LEye"), K("REye")}, kHeadFromEyes, {J(kHip)}, {J(kThorax)},
                "mid(LEye, REye) + 0.29 (thorax - pelvis)", 1);
    Extrapolate(kHead, {K("LEar"), K("REar")}, kHeadFromEars, {J(kThorax)}, {K("LEar"), K("REar")},
                "mid(LEar, REar) + 0.82 (mid(LEar, REar) - thorax)", 1);
    Extrapolate(kHead, {K("Nose")}, kHeadFromNose, {J(kHip)}, {J(kThorax)}, "Nose + 0.36 (thorax - pelvis)", 1);
    return rules_;
  }

 private:
  KeypointFormat f_;
  std::array<JointRule, kNumJoints> rules_;
};

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

struct Point {
  double x = 0, y = 0, c = 0;
  bool ok = false;
};

}  // namespace

const char* KeypointFormatName(KeypointFormat f) {
  switch (f) {
    case KeypointFormat::kCoco17:
      return "coco17";
    case KeypointFormat::kBody25:
      return "body25";
    case KeypointFormat::kBody25B:
      return "body25b";
    case KeypointFormat::kHalpe26:
      return "halpe26";
    case KeypointFormat::kBlazePose33:
      return "blazepose";
    case KeypointFormat::kCocoWholeBody133:
      return "coco133";
  }
  return "?";
}

KeypointFormat KeypointFormatFromName(const std::string& name, const std::string& where) {
  std::string n = Lower(name);
  n.erase(std::remove(n.begin(), n.end(), '_'), n.end());
  n.erase(std::remove(n.begin(), n.end(), '-'), n.end());
  if (n == "coco17" || n == "coco") return KeypointFormat::kCoco17;
  if (n == "body25") return KeypointFormat::kBody25;
  if (n == "body25b") return KeypointFormat::kBody25B;
  if (n == "halpe26" || n == "halpe") return KeypointFormat::kHalpe26;
  if (n == "blazepose" || n == "blazepose33" || n == "mediapipe") return KeypointFormat::kBlazePose33;
  if (n == "coco133" || n == "cocowholebody" || n == "wholebody" || n == "cocowholebody133")
    return KeypointFormat::kCocoWholeBody133;
  TRIPOSE_FAIL(where << ": unknown keypoint format '" << name
                     << "' (expected coco17, body25, body25b, halpe26, blazepose or coco133)");
}

int KeypointCount(KeypointFormat f) { return static_cast<int>(KeypointNames(f).size()); }

const std::vector<std::string>& KeypointNames(KeypointFormat f) {
  switch (f) {
    case KeypointFormat::kCoco17:
      return Coco17Names();
    case KeypointFormat::kBody25:
      return Body25Names();
    case KeypointFormat::kBody25B:
      return Body25BNames();
    case KeypointFormat::kHalpe26:
      return Halpe26Names();
    case KeypointFormat::kBlazePose33:
      return BlazePose33Names();
    case KeypointFormat::kCocoWholeBody133:
      return CocoWholeBody133Names();
  }
  return Coco17Names();
}

const std::vector<std::string>& Pose2SimMarkerNames(KeypointFormat f) {
  // Pose2Sim's skeletons name the keypoints as the detectors do but for
  // BODY_25B's UpperNeck and HeadTop ("Neck", "Head") and BODY_25's MidHip
  // ("CHip"); COCO-17 and HALPE-26 keep their names.
  static const std::array<std::vector<std::string>, 6> names = [] {
    std::array<std::vector<std::string>, 6> n;
    for (KeypointFormat g : {KeypointFormat::kCoco17, KeypointFormat::kBody25, KeypointFormat::kBody25B,
                             KeypointFormat::kHalpe26, KeypointFormat::kBlazePose33,
                             KeypointFormat::kCocoWholeBody133}) {
      std::vector<std::string> v = KeypointNames(g);
      for (std::string& s : v) {
        if (g == KeypointFormat::kBody25B && s == "UpperNeck") s = "Neck";
        if (g == KeypointFormat::kBody25B && s == "HeadTop") s = "Head";
        if (g == KeypointFormat::kBody25 && s == "MidHip") s = "CHip";
      }
      n[static_cast<size_t>(g)] = v;
    }
    return n;
  }();
  return names[static_cast<size_t>(f)];
}

int KeypointIndex(KeypointFormat f, const std::string& name) {
  const auto& names = KeypointNames(f);
  for (size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return static_cast<int>(i);
  return -1;
}

const std::array<JointRule, kNumJoints>& H36mRules(KeypointFormat f) {
  static const std::array<std::array<JointRule, kNumJoints>, 6> all = {
      RuleBuilder(KeypointFormat::kCoco17).Build(),      RuleBuilder(KeypointFormat::kBody25).Build(),
      RuleBuilder(KeypointFormat::kBody25B).Build(),     RuleBuilder(KeypointFormat::kHalpe26).Build(),
      RuleBuilder(KeypointFormat::kBlazePose33).Build(), RuleBuilder(KeypointFormat::kCocoWholeBody133).Build()};
  return all[static_cast<int>(f)];
}

const std::array<int, kNumJoints>& H36mEvaluationOrder() {
  static const std::array<int, kNumJoints> order = {kRHip,   kRKnee,     kRFoot,  kLHip,   kLKnee,     kLFoot,
                                                    kNeck,   kLShoulder, kLElbow, kLWrist, kRShoulder, kRElbow,
                                                    kRWrist, kHip,       kThorax, kSpine,  kHead};
  return order;
}

bool KeypointPresent(const float* kp, int i, float min_confidence) {
  const float* p = kp + 3 * i;
  return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]) && p[2] > min_confidence;
}

void MapToH36m(KeypointFormat f, const float* kp, float* out, float min_confidence) {
  const auto& rules = H36mRules(f);
  std::array<Point, kNumJoints> joints;
  auto source = [&](const JointSource& s) -> Point {
    if (s.h36m) return joints[s.index];
    Point p;
    if (KeypointPresent(kp, s.index, min_confidence)) {
      p.x = kp[3 * s.index];
      p.y = kp[3 * s.index + 1];
      p.c = kp[3 * s.index + 2];
      p.ok = true;
    }
    return p;
  };
  // Mean of a set of sources; ok=false when any is missing; c = min.
  auto mean = [&](const std::vector<JointSource>& set) -> Point {
    Point m;
    m.ok = !set.empty();
    m.c = std::numeric_limits<double>::infinity();
    for (const JointSource& s : set) {
      const Point p = source(s);
      if (!p.ok) return Point{};
      m.x += p.x;
      m.y += p.y;
      m.c = std::min(m.c, p.c);
    }
    if (m.ok) {
      m.x /= static_cast<double>(set.size());
      m.y /= static_cast<double>(set.size());
    }
    return m;
  };
  for (int j : H36mEvaluationOrder()) {
    Point best;
    int best_tier = std::numeric_limits<int>::max();
    for (const JointAlternative& a : rules[j].alternatives) {
      if (a.tier > best_tier) continue;
      Point p = mean(a.base);
      if (!p.ok) continue;
      if (a.extrapolate != 0.0) {
        const Point from = mean(a.from), to = mean(a.to);
        if (!from.ok || !to.ok) continue;
        p.x += a.extrapolate * (to.x - from.x);
        p.y += a.extrapolate * (to.y - from.y);
        p.c = std::min({p.c, from.c, to.c});
      }
      if (a.tier < best_tier || p.c > best.c) {
        best = p;
        best_tier = a.tier;
      }
    }
    joints[j] = best;
  }
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int j = 0; j < kNumJoints; ++j) {
    float* o = out + 3 * j;
    if (joints[j].ok) {
      o[0] = static_cast<float>(joints[j].x);
      o[1] = static_cast<float>(joints[j].y);
      o[2] = static_cast<float>(std::min(1.0, std::max(0.0, joints[j].c)));
    } else {
      o[0] = o[1] = nan;
      o[2] = 0.f;
    }
  }
}

std::vector<float> MapToH36m(KeypointFormat f, const std::vector<float>& kp, float min_confidence) {
  TRIPOSE_CHECK(static_cast<int>(kp.size()) == 3 * KeypointCount(f), "MapToH36m: " << KeypointFormatName(f) << " needs "
                                                                                   << 3 * KeypointCount(f)
                                                                                   << " numbers, got " << kp.size());
  std::vector<float> out(3 * kNumJoints);
  MapToH36m(f, kp.data(), out.data(), min_confidence);
  return out;
}

}  // namespace tripose
