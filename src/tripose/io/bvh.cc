#include "tripose/io/bvh.h"

#include <cmath>
#include <sstream>

#include <Eigen/Geometry>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/io/mocap_text.h"

namespace tripose {

namespace {

constexpr double kDegToRad = M_PI / 180.0;
constexpr int kMaxBvhJoints = 100000;
constexpr int kMaxBvhDepth = 1000;

bool ParseChannel(const std::string& word, BvhChannel* c) {
  const std::string w = ToLower(word);
  if (w == "xposition")
    *c = BvhChannel::kXposition;
  else if (w == "yposition")
    *c = BvhChannel::kYposition;
  else if (w == "zposition")
    *c = BvhChannel::kZposition;
  else if (w == "xrotation")
    *c = BvhChannel::kXrotation;
  else if (w == "yrotation")
    *c = BvhChannel::kYrotation;
  else if (w == "zrotation")
    *c = BvhChannel::kZrotation;
  else
    return false;
  return true;
}

Eigen::Matrix3d AxisRotation(char axis, double deg) {
  const Eigen::Vector3d a = axis == 'X'   ? Eigen::Vector3d::UnitX()
                            : axis == 'Y' ? Eigen::Vector3d::UnitY()
                                          : Eigen::Vector3d::UnitZ();
  return Eigen::AngleAxisd(deg * kDegToRad, a).toRotationMatrix();
}

class BvhParser {
 public:
  BvhParser(const std::string& text, const std::string& name) : tok_(text, name, true, false) {}

  BvhMotion Parse() {
    BvhMotion m;
    m.source = tok_.name();
    if (tok_.AtEnd()) tok_.Fail("empty file, expected 'HIERARCHY'");
    tok_.Expect("HIERARCHY");
    if (tok_.Peek() != "ROOT") tok_.Fail("expected 'ROOT', got '" + tok_.Peek() + "'");
    tok_.Next("ROOT");
    ParseJoint(&m, -1, 0);
    while (tok_.Peek() == "ROOT") tok_.Fail("a second ROOT is not supported (one skeleton per file)");
    if (tok_.Peek() != "MOTION") tok_.Fail("expected 'MOTION' after the hierarchy, got '" + tok_.Peek() + "'");
    tok_.Next("MOTION");
    // "Frames:" may be glued ("Frames:") or split ("Frames" ":").
    ExpectLabel("Frames");
    const int frames_line = tok_.Line();
    m.frames = tok_.NextInt("the frame count");
    ExpectLabel("Frame");
    if (ToLower(tok_.Peek()) != "time:" && ToLower(tok_.Peek()) != "time")
      tok_.Fail("expected 'Frame Time:', got '" + tok_.Peek() + "'");
    ExpectLabel("Time");
    const int time_line = tok_.Line();
    m.frame_time_s = tok_.NextNumber("the frame time in seconds");
    if (!(m.frame_time_s >= kMinFrameTimeS && m.frame_time_s <= kMaxFrameTimeS)) {
      std::ostringstream os;
      os << "frame time must be positive and between " << kMinFrameTimeS << " and " << kMaxFrameTimeS
         << " s (10 kHz to 0.1 Hz), got " << m.frame_time_s;
      tok_.FailAt(time_line, os.str());
    }
    if (m.num_channels == 0) tok_.Fail("the hierarchy declares no channels");
    if (m.frames > (int64_t(1) << 40) / m.num_channels)
      tok_.FailAt(frames_line, "implausible frame count " + std::to_string(m.frames));
    m.values.reserve(static_cast<size_t>(std::min<int64_t>(m.frames * m.num_channels, int64_t(1) << 26)));
    for (int64_t f = 0; f < m.frames; ++f) {
      for (int c = 0; c < m.num_channels; ++c) {
        if (tok_.AtEnd())
          tok_.Fail("truncated MOTION data: 'Frames: " + std::to_string(m.frames) + "' but only " + std::to_string(f) +
                    " complete frames of " + std::to_string(m.num_channels) + " values");
        const double v = tok_.NextNumber("a channel value");
        if (std::abs(v) > kMaxMocapValue) {
          std::ostringstream os;
          os << "channel value " << v << " of frame " << f << " is beyond " << kMaxMocapValue
             << " in magnitude (not a recording)";
          tok_.Fail(os.str());
        }
        m.values.push_back(v);
      }
    }
    if (!tok_.AtEnd())
      tok_.Fail("unexpected data after the " + std::to_string(m.frames) + " frames announced by 'Frames:' ('" +
                tok_.Peek() + "')");
    return m;
  }

 private:
  void ExpectLabel(const std::string& label) {
    const std::string t = tok_.Peek();
    if (ToLower(t) == ToLower(label) + ":") {
      tok_.Next(label.c_str());
      return;
    }
    if (ToLower(t) == ToLower(label)) {
      tok_.Next(label.c_str());
      if (tok_.Peek() == ":") tok_.Next(":");
      return;
    }
    tok_.Fail("expected '" + label + ":', got '" + t + "'");
  }

  Eigen::Vector3d ParseOffset() {
    tok_.Expect("OFFSET");
    Eigen::Vector3d o;
    for (int i = 0; i < 3; ++i) {
      o[i] = tok_.NextNumber("an OFFSET coordinate");
      if (std::abs(o[i]) > kMaxMocapValue) tok_.Fail("an OFFSET coordinate is beyond 1e9 in magnitude");
    }
    return o;
  }

  // After "ROOT"/"JOINT": name { OFFSET .. CHANNELS n .. (JOINT|End Site)* }
  void ParseJoint(BvhMotion* m, int parent, int depth) {
    if (depth > kMaxBvhDepth) tok_.Fail("hierarchy nested too deeply");
    if (static_cast<int>(m->joints.size()) >= kMaxBvhJoints) tok_.Fail("too many joints");
    BvhJoint j;
    if (tok_.Peek() == "{" || tok_.AtEnd()) tok_.Fail("expected a joint name");
    j.name = tok_.Next("a joint name");
    j.parent = parent;
    tok_.Expect("{");
    j.offset = ParseOffset();
    if (tok_.Peek() == "CHANNELS") {
      tok_.Next("CHANNELS");
      const int64_t n = tok_.NextInt("the channel count");
      if (n > 6) tok_.Fail("a joint has at most 6 channels, got " + std::to_string(n));
      for (int64_t i = 0; i < n; ++i) {
        BvhChannel c;
        const std::string w = tok_.Next("a channel name");
        if (!ParseChannel(w, &c)) tok_.Fail("unknown channel '" + w + "' (expected X/Y/Zposition or X/Y/Zrotation)");
        j.channels.push_back(c);
      }
    } else if (parent < 0) {
      tok_.Fail("the ROOT needs CHANNELS");
    }
    j.first_channel = m->num_channels;
    m->num_channels += static_cast<int>(j.channels.size());
    const int self = static_cast<int>(m->joints.size());
    m->joints.push_back(j);
    bool has_end_site = false;
    while (true) {
      const std::string& t = tok_.Peek();
      if (t == "}") {
        tok_.Next("}");
        break;
      }
      if (t == "JOINT") {
        tok_.Next("JOINT");
        ParseJoint(m, self, depth + 1);
      } else if (t == "End") {
        tok_.Next("End");
        tok_.Expect("Site");
        tok_.Expect("{");
        BvhJoint e;
        e.name = m->joints[self].name + (has_end_site ? ".end" + std::to_string(self) : ".end");
        has_end_site = true;
        e.parent = self;
        e.offset = ParseOffset();
        e.end_site = true;
        e.first_channel = m->num_channels;
        tok_.Expect("}");
        m->joints.push_back(e);
      } else if (tok_.AtEnd()) {
        tok_.Fail("unexpected end of file inside joint '" + m->joints[self].name + "' (missing '}')");
      } else {
        tok_.Fail("expected JOINT, End Site or '}' in joint '" + m->joints[self].name + "', got '" + t + "'");
      }
    }
  }

  MocapTokens tok_;
};

}  // namespace

int BvhMotion::JointIndex(const std::string& name) const {
  for (size_t i = 0; i < joints.size(); ++i)
    if (joints[i].name == name) return static_cast<int>(i);
  return -1;
}

namespace {

// Frame 0's position channels of the non-root joints equal their non-zero
// offsets, for at least 80% of those joints (see bvh.h; a root's first
// child, such as the Bandai Hips under joint_Root, holds the body's place):
// the channels are the whole translation.
bool TranslationChannelsReplaceOffsets(const BvhMotion& m) {
  if (m.frames < 1) return false;
  const double* v = m.Frame(0);
  int with_channels = 0, equal = 0;
  for (const BvhJoint& b : m.joints) {
    if (b.parent < 0) continue;
    Eigen::Vector3d t = Eigen::Vector3d::Zero();
    bool has = false;
    for (size_t c = 0; c < b.channels.size(); ++c) {
      const int axis = b.channels[c] == BvhChannel::kXposition   ? 0
                       : b.channels[c] == BvhChannel::kYposition ? 1
                       : b.channels[c] == BvhChannel::kZposition ? 2
                                                                 : -1;
      if (axis < 0) continue;
      t[axis] = v[b.first_channel + c];
      has = true;
    }
    const double len = b.offset.norm();
    if (!has || !(len > 0)) continue;
    ++with_channels;
    if ((t - b.offset).norm() <= 1e-3 * len) ++equal;
  }
  return equal >= 1 && equal >= 0.8 * with_channels;
}

}  // namespace

BvhMotion ParseBvh(const std::string& text, const std::string& name) {
  BvhMotion m = BvhParser(text, name).Parse();
  m.translation_replaces_offset = TranslationChannelsReplaceOffsets(m);
  return m;
}

BvhMotion ReadBvh(const std::string& path) { return ParseBvh(ReadFile(path), path); }

Eigen::Matrix3d EulerDegreesToMatrix(const std::string& axes, const double* angles_deg) {
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  for (size_t i = 0; i < axes.size(); ++i) r = r * AxisRotation(axes[i], angles_deg[i]);
  return r;
}

void BvhForwardKinematics(const BvhMotion& m, int64_t f, std::vector<Eigen::Vector3d>* positions,
                          std::vector<Eigen::Matrix3d>* rotations) {
  TRIPOSE_CHECK(f >= 0 && f < m.frames, m.source << ": frame " << f << " out of range [0," << m.frames << ")");
  const double* v = m.Frame(f);
  const size_t n = m.joints.size();
  positions->resize(n);
  std::vector<Eigen::Matrix3d> rot(n);
  for (size_t j = 0; j < n; ++j) {
    const BvhJoint& b = m.joints[j];
    Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
    Eigen::Vector3d t = b.offset;
    if (m.translation_replaces_offset)
      for (BvhChannel c : b.channels)
        if (c == BvhChannel::kXposition || c == BvhChannel::kYposition || c == BvhChannel::kZposition) {
          t.setZero();
          break;
        }
    for (size_t c = 0; c < b.channels.size(); ++c) {
      const double x = v[b.first_channel + c];
      switch (b.channels[c]) {
        case BvhChannel::kXposition:
          t.x() += x;
          break;
        case BvhChannel::kYposition:
          t.y() += x;
          break;
        case BvhChannel::kZposition:
          t.z() += x;
          break;
        case BvhChannel::kXrotation:
          r = r * AxisRotation('X', x);
          break;
        case BvhChannel::kYrotation:
          r = r * AxisRotation('Y', x);
          break;
        case BvhChannel::kZrotation:
          r = r * AxisRotation('Z', x);
          break;
      }
    }
    if (b.parent < 0) {
      rot[j] = r;
      (*positions)[j] = t;
    } else {
      rot[j] = rot[b.parent] * r;
      (*positions)[j] = (*positions)[b.parent] + rot[b.parent] * t;
    }
  }
  if (rotations) *rotations = std::move(rot);
}

}  // namespace tripose
