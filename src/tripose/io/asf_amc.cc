#include "tripose/io/asf_amc.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>

#include <Eigen/Geometry>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/io/mocap_text.h"

namespace tripose {

namespace {

constexpr double kDegToRad = M_PI / 180.0;
constexpr int kMaxBones = 10000;

struct Line {
  int number = 0;  // 1-based
  std::vector<std::string> words;
};

// Splits into non-empty, non-comment lines of whitespace-separated words.
std::vector<Line> SplitLines(const std::string& text) {
  std::vector<Line> lines;
  int number = 0;
  size_t i = 0;
  while (i <= text.size()) {
    size_t e = text.find('\n', i);
    if (e == std::string::npos) e = text.size();
    ++number;
    Line l;
    l.number = number;
    std::string w;
    for (size_t k = i; k < e; ++k) {
      const char c = text[k];
      if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
        if (!w.empty()) l.words.push_back(w);
        w.clear();
      } else {
        w.push_back(c);
      }
    }
    if (!w.empty()) l.words.push_back(w);
    if (!l.words.empty() && l.words[0][0] != '#') lines.push_back(std::move(l));
    if (e == text.size()) break;
    i = e + 1;
  }
  return lines;
}

[[noreturn]] void FailLine(const std::string& file, int line, const std::string& msg) {
  throw Error(file + ":" + std::to_string(line) + ": " + msg);
}

double Number(const std::string& file, const Line& l, size_t k, const char* what, bool bounded = true) {
  if (k >= l.words.size()) FailLine(file, l.number, std::string("missing ") + what);
  double v = 0;
  if (!ParseFiniteDouble(l.words[k], &v))
    FailLine(file, l.number, std::string("expected ") + what + " (a finite number), got '" + l.words[k] + "'");
  if (bounded && std::abs(v) > kMaxMocapValue)
    FailLine(file, l.number, std::string(what) + " '" + l.words[k] + "' is beyond 1e9 in magnitude (not a recording)");
  return v;
}

Eigen::Vector3d Vec3(const std::string& file, const Line& l, size_t first, const char* what) {
  if (l.words.size() < first + 3)
    FailLine(file, l.number, std::string("'") + l.words[0] + "' needs 3 numbers (" + what + ")");
  return {Number(file, l, first, what), Number(file, l, first + 1, what), Number(file, l, first + 2, what)};
}

bool ParseDof(const std::string& w, AsfDof* d) {
  const std::string s = ToLower(w);
  if (s == "tx")
    *d = AsfDof::kTx;
  else if (s == "ty")
    *d = AsfDof::kTy;
  else if (s == "tz")
    *d = AsfDof::kTz;
  else if (s == "rx")
    *d = AsfDof::kRx;
  else if (s == "ry")
    *d = AsfDof::kRy;
  else if (s == "rz")
    *d = AsfDof::kRz;
  else if (s == "l")
    *d = AsfDof::kL;
  else
    return false;
  return true;
}

bool ValidAxisOrder(const std::string& s) {
  if (s.size() != 3) return false;
  std::string u = s;
  std::sort(u.begin(), u.end());
  return u == "XYZ";
}

Eigen::Matrix3d AxisRotation(char axis, double rad) {
  const Eigen::Vector3d a = axis == 'X'   ? Eigen::Vector3d::UnitX()
                            : axis == 'Y' ? Eigen::Vector3d::UnitY()
                                          : Eigen::Vector3d::UnitZ();
  return Eigen::AngleAxisd(rad, a).toRotationMatrix();
}

// "first listed acts first": order "XYZ", angles (a,b,c) -> Rz(c) Ry(b) Rx(a).
Eigen::Matrix3d EulerFirstActsFirst(const std::string& order, const Eigen::Vector3d& angles_rad) {
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  for (int i = 0; i < 3; ++i) {
    const char a = order[i];
    const int k = a - 'X';
    r = AxisRotation(a, angles_rad[k]) * r;
  }
  return r;
}

// Strips "(" and ")" from limit words and parses the numbers.
std::vector<double> LimitNumbers(const std::string& file, const Line& l, size_t first) {
  std::vector<double> out;
  for (size_t k = first; k < l.words.size(); ++k) {
    std::string w = l.words[k];
    w.erase(std::remove(w.begin(), w.end(), '('), w.end());
    w.erase(std::remove(w.begin(), w.end(), ')'), w.end());
    if (w.empty()) continue;
    double v = 0;
    const std::string lw = ToLower(w);
    if (lw == "inf" || lw == "+inf")
      v = HUGE_VAL;
    else if (lw == "-inf")
      v = -HUGE_VAL;
    else if (!ParseFiniteDouble(w, &v))
      FailLine(file, l.number, "expected a limit number, got '" + l.words[k] + "'");
    out.push_back(v);
  }
  return out;
}

}  // namespace

int AsfSkeleton::BoneIndex(const std::string& n) const {
  for (size_t i = 0; i < bones.size(); ++i)
    if (bones[i].name == n) return static_cast<int>(i);
  return -1;
}

AsfSkeleton ParseAsf(const std::string& text, const std::string& file) {
  const std::vector<Line> lines = SplitLines(text);
  AsfSkeleton s;
  s.source = file;
  TRIPOSE_CHECK(!lines.empty(), file << ":1: empty ASF file");
  bool have_units = false, have_root = false, have_bonedata = false, have_hierarchy = false;
  std::vector<AsfBone> bones;  // file order
  std::vector<int> bone_lines;
  // hierarchy as (parent name, child name, line)
  struct Edge {
    std::string parent, child;
    int line;
  };
  std::vector<Edge> edges;
  size_t i = 0;
  while (i < lines.size()) {
    const Line& l = lines[i];
    const std::string key = ToLower(l.words[0]);
    if (key[0] != ':') FailLine(file, l.number, "expected a ':section' keyword, got '" + l.words[0] + "'");
    ++i;
    if (key == ":version" || key == ":name" || key == ":documentation") {
      if (key == ":name" && l.words.size() > 1) s.name = l.words[1];
      // free text until the next ':' keyword
      while (i < lines.size() && lines[i].words[0][0] != ':') ++i;
    } else if (key == ":units") {
      have_units = true;
      while (i < lines.size() && lines[i].words[0][0] != ':') {
        const Line& u = lines[i++];
        const std::string k = ToLower(u.words[0]);
        if (k == "length") {
          s.length_multiplier = Number(file, u, 1, "the length multiplier");
          if (!(s.length_multiplier >= 1e-6 && s.length_multiplier <= 1e6))
            FailLine(file, u.number, "units length must be positive and between 1e-6 and 1e6");
          s.metres_per_unit = 0.0254 / s.length_multiplier;
        } else if (k == "angle") {
          if (u.words.size() < 2) FailLine(file, u.number, "units angle needs 'deg' or 'rad'");
          const std::string a = ToLower(u.words[1]);
          if (a == "deg" || a == "degrees")
            s.degrees = true;
          else if (a == "rad" || a == "radians")
            s.degrees = false;
          else
            FailLine(file, u.number, "units angle must be 'deg' or 'rad', got '" + u.words[1] + "'");
        } else if (k == "mass") {
          Number(file, u, 1, "the mass multiplier");
        } else {
          FailLine(file, u.number, "unknown :units entry '" + u.words[0] + "'");
        }
      }
    } else if (key == ":root") {
      have_root = true;
      while (i < lines.size() && lines[i].words[0][0] != ':') {
        const Line& r = lines[i++];
        const std::string k = ToLower(r.words[0]);
        if (k == "order") {
          s.root_order.clear();
          for (size_t w = 1; w < r.words.size(); ++w) {
            AsfDof d;
            if (!ParseDof(r.words[w], &d) || d == AsfDof::kL)
              FailLine(file, r.number, "unknown root order entry '" + r.words[w] + "' (expected TX TY TZ RX RY RZ)");
            s.root_order.push_back(d);
          }
        } else if (k == "axis") {
          if (r.words.size() != 2 || !ValidAxisOrder(r.words[1]))
            FailLine(file, r.number, "root axis must be a permutation of XYZ");
          s.root_axis_order = r.words[1];
        } else if (k == "position") {
          s.root_position = Vec3(file, r, 1, "root position");
        } else if (k == "orientation") {
          s.root_orientation_deg = Vec3(file, r, 1, "root orientation");
        } else {
          FailLine(file, r.number, "unknown :root entry '" + r.words[0] + "'");
        }
      }
      if (s.root_order.empty()) FailLine(file, l.number, ":root has no 'order' line");
    } else if (key == ":bonedata") {
      have_bonedata = true;
      while (i < lines.size() && lines[i].words[0][0] != ':') {
        const Line& b = lines[i++];
        if (ToLower(b.words[0]) != "begin")
          FailLine(file, b.number, "expected 'begin' of a bone, got '" + b.words[0] + "'");
        if (bones.size() >= static_cast<size_t>(kMaxBones)) FailLine(file, b.number, "too many bones");
        AsfBone bone;
        bool have_name = false, have_dir = false, have_len = false, closed = false;
        int limits_expected = -1;
        std::vector<double> limit_values;
        while (i < lines.size()) {
          const Line& e = lines[i];
          const std::string k = ToLower(e.words[0]);
          if (k[0] == ':') break;
          ++i;
          if (k == "end") {
            closed = true;
            break;
          }
          if (k == "id") {
            const double id = Number(file, e, 1, "the bone id", /*bounded=*/false);
            if (!(id == std::floor(id) && std::abs(id) <= 1e9))
              FailLine(file, e.number, "the bone id must be a whole number of at most 1e9 in magnitude");
            bone.id = static_cast<int>(id);
          } else if (k == "name") {
            if (e.words.size() != 2) FailLine(file, e.number, "'name' needs one word");
            bone.name = e.words[1];
            have_name = true;
          } else if (k == "direction") {
            bone.direction = Vec3(file, e, 1, "bone direction");
            const double n = bone.direction.norm();
            if (!(n > 1e-12)) FailLine(file, e.number, "bone direction must be non-zero");
            bone.direction /= n;
            have_dir = true;
          } else if (k == "length") {
            bone.length = Number(file, e, 1, "the bone length");
            if (bone.length < 0) FailLine(file, e.number, "bone length must be >= 0");
            have_len = true;
          } else if (k == "axis") {
            bone.axis_deg = Vec3(file, e, 1, "bone axis angles");
            if (e.words.size() != 5 || !ValidAxisOrder(e.words[4]))
              FailLine(file, e.number, "bone axis needs 3 angles and an order such as XYZ");
            bone.axis_order = e.words[4];
          } else if (k == "dof") {
            for (size_t w = 1; w < e.words.size(); ++w) {
              AsfDof d;
              if (!ParseDof(e.words[w], &d))
                FailLine(file, e.number, "unknown dof '" + e.words[w] + "' (expected rx ry rz tx ty tz l)");
              bone.dofs.push_back(d);
            }
          } else if (k == "limits") {
            limits_expected = static_cast<int>(bone.dofs.size());
            limit_values = LimitNumbers(file, e, 1);
            // continuation lines start with '('
            while (i < lines.size() && lines[i].words[0][0] == '(') {
              auto more = LimitNumbers(file, lines[i], 0);
              limit_values.insert(limit_values.end(), more.begin(), more.end());
              ++i;
            }
            if (static_cast<int>(limit_values.size()) != 2 * limits_expected)
              FailLine(file, e.number,
                       "bone '" + bone.name + "' has " + std::to_string(limits_expected) + " dofs but " +
                           std::to_string(limit_values.size()) + " limit numbers");
            for (int d = 0; d < limits_expected; ++d)
              bone.limits.emplace_back(limit_values[2 * d], limit_values[2 * d + 1]);
          } else if (k == "bodymass" || k == "cofmass") {
            Number(file, e, 1, k.c_str());
          } else {
            FailLine(file, e.number, "unknown bone entry '" + e.words[0] + "'");
          }
        }
        if (!closed)
          FailLine(file, i < lines.size() ? lines[i].number : b.number,
                   "bone block opened here is not closed by 'end'");
        if (!have_name) FailLine(file, b.number, "bone without a name");
        if (!have_dir || !have_len) FailLine(file, b.number, "bone '" + bone.name + "' needs direction and length");
        for (AsfDof d : bone.dofs)
          if (d != AsfDof::kRx && d != AsfDof::kRy && d != AsfDof::kRz)
            FailLine(file, b.number, "bone '" + bone.name + "': translation/length dofs are not supported");
        if (bone.name == "root") FailLine(file, b.number, "a bone may not be called 'root'");
        for (const AsfBone& o : bones)
          if (o.name == bone.name) FailLine(file, b.number, "duplicated bone name '" + bone.name + "'");
        bones.push_back(bone);
        bone_lines.push_back(b.number);
      }
    } else if (key == ":hierarchy") {
      have_hierarchy = true;
      bool open = false, closed = false;
      while (i < lines.size() && lines[i].words[0][0] != ':') {
        const Line& h = lines[i++];
        const std::string k = ToLower(h.words[0]);
        if (k == "begin") {
          open = true;
          continue;
        }
        if (k == "end") {
          closed = true;
          break;
        }
        if (!open) FailLine(file, h.number, "expected 'begin' in :hierarchy");
        if (h.words.size() < 2) FailLine(file, h.number, "hierarchy line needs a parent and at least one child");
        for (size_t w = 1; w < h.words.size(); ++w) edges.push_back({h.words[0], h.words[w], h.number});
      }
      if (!closed) FailLine(file, lines.back().number, ":hierarchy is not closed by 'end' (truncated file?)");
    } else {
      FailLine(file, l.number, "unknown section '" + l.words[0] + "'");
    }
  }
  const int last = lines.back().number;
  if (!have_root) FailLine(file, last, "no :root section");
  if (!have_bonedata) FailLine(file, last, "no :bonedata section");
  if (!have_hierarchy) FailLine(file, last, "no :hierarchy section (truncated file?)");
  (void)have_units;

  // Resolve parents and sort parents-first (breadth first from the root).
  std::map<std::string, int> index;
  for (size_t b = 0; b < bones.size(); ++b) index[bones[b].name] = static_cast<int>(b);
  std::vector<int> parent(bones.size(), -2);  // -2 = unset, -1 = root
  for (const Edge& e : edges) {
    auto c = index.find(e.child);
    if (c == index.end()) FailLine(file, e.line, "hierarchy names unknown bone '" + e.child + "'");
    int p = -1;
    if (e.parent != "root") {
      auto pi = index.find(e.parent);
      if (pi == index.end()) FailLine(file, e.line, "hierarchy names unknown bone '" + e.parent + "'");
      p = pi->second;
    }
    if (parent[c->second] != -2) FailLine(file, e.line, "bone '" + e.child + "' has two parents");
    parent[c->second] = p;
  }
  std::vector<int> order;
  std::vector<int> new_index(bones.size(), -1);
  std::vector<int> frontier = {-1};
  while (!frontier.empty()) {
    std::vector<int> next;
    for (int p : frontier)
      for (size_t b = 0; b < bones.size(); ++b)
        if (parent[b] == p && new_index[b] < 0) {
          new_index[b] = static_cast<int>(order.size());
          order.push_back(static_cast<int>(b));
          next.push_back(static_cast<int>(b));
        }
    frontier = std::move(next);
  }
  for (size_t b = 0; b < bones.size(); ++b)
    if (new_index[b] < 0)
      FailLine(file, bone_lines[b], "bone '" + bones[b].name + "' is not connected to the root in :hierarchy");
  for (int b : order) {
    AsfBone bone = bones[b];
    bone.parent = parent[b] < 0 ? -1 : new_index[parent[b]];
    s.bones.push_back(bone);
  }
  return s;
}

AsfSkeleton ReadAsf(const std::string& path) { return ParseAsf(ReadFile(path), path); }

AmcMotion ParseAmc(const std::string& text, const std::string& file, const AsfSkeleton& skel) {
  const std::vector<Line> lines = SplitLines(text);
  AmcMotion m;
  m.source = file;
  m.degrees = skel.degrees;
  m.bone_values.assign(skel.bones.size(), {});
  std::map<std::string, int> index;
  for (size_t b = 0; b < skel.bones.size(); ++b) index[skel.bones[b].name] = static_cast<int>(b);
  const size_t root_n = skel.root_order.size();
  size_t i = 0;
  while (i < lines.size() && lines[i].words[0][0] == ':') {
    const std::string k = ToLower(lines[i].words[0]);
    if (k == ":degrees")
      m.degrees = true;
    else if (k == ":radians")
      m.degrees = false;
    ++i;
  }
  if (i >= lines.size()) FailLine(file, lines.empty() ? 1 : lines.back().number, "no frames in AMC file");
  std::vector<int> seen(skel.bones.size(), 0);
  bool root_seen = false;
  int frame_line = 0;
  double first_number = 1;
  auto close_frame = [&](int line_for_error) {
    if (m.frames == 0) return;
    if (!root_seen)
      FailLine(file, line_for_error,
               "frame " + std::to_string(m.frames) + " (line " + std::to_string(frame_line) + ") has no 'root' line");
    for (size_t b = 0; b < skel.bones.size(); ++b)
      if (!skel.bones[b].dofs.empty() && !seen[b])
        FailLine(file, line_for_error,
                 "frame " + std::to_string(m.frames) + " (line " + std::to_string(frame_line) +
                     ") has no values for bone '" + skel.bones[b].name + "' (truncated file?)");
  };
  for (; i < lines.size(); ++i) {
    const Line& l = lines[i];
    double num = 0;
    if (l.words.size() == 1 && ParseFiniteDouble(l.words[0], &num)) {
      close_frame(l.number);
      // Frame numbers are consecutive; CMU starts at 1, other exporters at 0.
      if (num != std::floor(num) || num < 0 || num > 1e12 ||
          (m.frames > 0 && num != first_number + static_cast<double>(m.frames)))
        FailLine(file, l.number,
                 "expected frame number " + std::to_string(static_cast<int64_t>(first_number) + m.frames) + ", got '" +
                     l.words[0] + "'");
      if (m.frames == 0) first_number = num;
      ++m.frames;
      frame_line = l.number;
      std::fill(seen.begin(), seen.end(), 0);
      root_seen = false;
      m.root_values.resize(m.root_values.size() + root_n, 0.0);
      for (size_t b = 0; b < skel.bones.size(); ++b)
        m.bone_values[b].resize(m.bone_values[b].size() + skel.bones[b].dofs.size(), 0.0);
      continue;
    }
    if (m.frames == 0) FailLine(file, l.number, "expected a frame number, got '" + l.words[0] + "'");
    const std::string& name = l.words[0];
    size_t n = 0;
    double* dst = nullptr;
    if (name == "root") {
      if (root_seen) FailLine(file, l.number, "'root' given twice in frame " + std::to_string(m.frames));
      root_seen = true;
      n = root_n;
      dst = m.root_values.data() + (m.frames - 1) * root_n;
    } else {
      auto it = index.find(name);
      if (it == index.end())
        FailLine(file, l.number, "unknown bone '" + name + "' (not in the ASF skeleton " + skel.source + ")");
      const int b = it->second;
      if (seen[b]) FailLine(file, l.number, "bone '" + name + "' given twice in frame " + std::to_string(m.frames));
      seen[b] = 1;
      n = skel.bones[b].dofs.size();
      dst = m.bone_values[b].data() + (m.frames - 1) * n;
    }
    if (l.words.size() != n + 1)
      FailLine(file, l.number,
               "'" + name + "' needs " + std::to_string(n) + " values, got " + std::to_string(l.words.size() - 1));
    for (size_t k = 0; k < n; ++k) dst[k] = Number(file, l, k + 1, "a dof value");
  }
  close_frame(lines.back().number);
  return m;
}

AmcMotion ReadAmc(const std::string& path, const AsfSkeleton& skel) { return ParseAmc(ReadFile(path), path, skel); }

void AsfForwardKinematics(const AsfSkeleton& s, const AmcMotion& m, int64_t f, AsfPose* pose) {
  TRIPOSE_CHECK(f >= 0 && f < m.frames, m.source << ": frame " << f << " out of range [0," << m.frames << ")");
  TRIPOSE_CHECK(m.bone_values.size() == s.bones.size(), m.source << ": motion does not match skeleton " << s.source);
  const double ang = m.degrees ? kDegToRad : 1.0;
  // Root.
  Eigen::Vector3d root_t = s.root_position;
  Eigen::Vector3d root_r = Eigen::Vector3d::Zero();
  std::string root_rot_order;
  const double* rv = m.root_values.data() + f * s.root_order.size();
  for (size_t k = 0; k < s.root_order.size(); ++k) {
    switch (s.root_order[k]) {
      case AsfDof::kTx:
        root_t.x() += rv[k];
        break;
      case AsfDof::kTy:
        root_t.y() += rv[k];
        break;
      case AsfDof::kTz:
        root_t.z() += rv[k];
        break;
      case AsfDof::kRx:
        root_r.x() = rv[k] * ang;
        root_rot_order += 'X';
        break;
      case AsfDof::kRy:
        root_r.y() = rv[k] * ang;
        root_rot_order += 'Y';
        break;
      case AsfDof::kRz:
        root_r.z() = rv[k] * ang;
        root_rot_order += 'Z';
        break;
      case AsfDof::kL:
        break;
    }
  }
  auto euler = [](const std::string& order, const Eigen::Vector3d& a) {
    Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
    for (char c : order) r = AxisRotation(c, a[c - 'X']) * r;
    return r;
  };
  const Eigen::Matrix3d c_root = EulerFirstActsFirst(s.root_axis_order, s.root_orientation_deg * kDegToRad);
  const Eigen::Matrix3d w_root = c_root * euler(root_rot_order, root_r) * c_root.transpose();
  pose->root = root_t;
  const size_t n = s.bones.size();
  pose->bone_start.resize(n);
  pose->bone_end.resize(n);
  pose->bone_frame.resize(n);
  std::vector<Eigen::Matrix3d> w(n);
  for (size_t b = 0; b < n; ++b) {
    const AsfBone& bone = s.bones[b];
    const Eigen::Matrix3d c = EulerFirstActsFirst(bone.axis_order, bone.axis_deg * kDegToRad);
    Eigen::Matrix3d mm = Eigen::Matrix3d::Identity();
    const double* v = m.bone_values[b].data() + f * bone.dofs.size();
    for (size_t k = 0; k < bone.dofs.size(); ++k) {
      const char axis = bone.dofs[k] == AsfDof::kRx ? 'X' : bone.dofs[k] == AsfDof::kRy ? 'Y' : 'Z';
      mm = AxisRotation(axis, v[k] * ang) * mm;
    }
    const Eigen::Matrix3d& wp = bone.parent < 0 ? w_root : w[bone.parent];
    w[b] = wp * c * mm * c.transpose();
    pose->bone_start[b] = bone.parent < 0 ? root_t : pose->bone_end[bone.parent];
    pose->bone_end[b] = pose->bone_start[b] + bone.length * (w[b] * bone.direction);
    pose->bone_frame[b] = w[b] * c;
  }
}

}  // namespace tripose
