#include "tripose/io/calibration_toml.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <set>
#include <sstream>

#include <Eigen/Geometry>
#include <toml.hpp>

#include "tripose/core/error.h"
#include "tripose/io/toml_text.h"
#include "tripose/core/utf8.h"
#include "tripose/core/fs.h"

namespace tripose {

std::string OneLineTomlError(const std::string& what) {
  std::istringstream in(what);
  std::string first, line;
  std::getline(in, first);
  for (const char* prefix : {"[error] "}) {
    if (first.rfind(prefix, 0) == 0) first = first.substr(std::string(prefix).size());
  }
  if (first.rfind("toml::", 0) == 0) {
    const size_t colon = first.find(": ");
    if (colon != std::string::npos) first = first.substr(colon + 2);
  }
  while (std::getline(in, line)) {
    size_t i = line.find_first_not_of(' ');
    if (i == std::string::npos || !std::isdigit(static_cast<unsigned char>(line[i]))) continue;
    size_t j = i;
    while (j < line.size() && std::isdigit(static_cast<unsigned char>(line[j]))) ++j;
    if (line.compare(j, 2, " |") == 0) return "line " + line.substr(i, j - i) + ": " + first;
  }
  return first;
}

namespace {

bool IsNumber(const toml::value& v) { return v.is_integer() || v.is_floating(); }
double Number(const toml::value& v) {
  return v.is_integer() ? static_cast<double>(v.as_integer()) : static_cast<double>(v.as_floating());
}

// A list of `n` finite numbers (n < 0: any length).
std::vector<double> Numbers(const toml::value& v, int n, const std::string& where, const std::string& what) {
  TRIPOSE_CHECK(v.is_array(), where << ": " << what);
  const auto& a = v.as_array();
  TRIPOSE_CHECK(n < 0 || static_cast<int>(a.size()) == n, where << ": " << what << " (got " << a.size() << " values)");
  std::vector<double> out;
  for (const auto& x : a) {
    TRIPOSE_CHECK(IsNumber(x), where << ": " << what << " (a value is not a number)");
    out.push_back(Number(x));
    TRIPOSE_CHECK(std::isfinite(out.back()), where << ": " << what << " (a value is not finite)");
  }
  return out;
}

Eigen::Matrix3d Matrix3(const toml::value& v, const std::string& where, const std::string& what) {
  TRIPOSE_CHECK(v.is_array() && v.as_array().size() == 3, where << ": " << what);
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r) {
    const std::vector<double> row = Numbers(v.as_array()[r], 3, where, what);
    for (int c = 0; c < 3; ++c) m(r, c) = row[c];
  }
  return m;
}

const toml::value* Find(const toml::value& table, const std::string& key) {
  const auto& t = table.as_table();
  auto it = t.find(key);
  return it == t.end() ? nullptr : &it->second;
}

const toml::value& Require(const toml::value& table, const std::string& key, const std::string& where) {
  const toml::value* v = Find(table, key);
  TRIPOSE_CHECK(v, where << ": missing field '" << key << "'");
  return *v;
}

Camera ParseCamera(const std::string& key, const toml::value& t, const std::string& name, double metres_per_unit) {
  const std::string where = name + " [" + key + "]";
  Camera c;
  c.name = key;
  if (const toml::value* n = Find(t, "name")) {
    TRIPOSE_CHECK(n->is_string(), where << ": field 'name' must be a string");
    c.name = n->as_string().str;
    TRIPOSE_CHECK(!c.name.empty(), where << ": field 'name' is empty");
  }
  const std::vector<double> size =
      Numbers(Require(t, "size", where), 2, where, "field 'size' must be [width, height] in pixels");
  TRIPOSE_CHECK(size[0] >= 1 && size[1] >= 1 && size[0] == std::floor(size[0]) && size[1] == std::floor(size[1]) &&
                    size[0] < 1e6 && size[1] < 1e6,
                where << ": field 'size' must be two positive whole numbers [width, height], got [" << size[0] << ", "
                      << size[1] << "]");
  c.width = static_cast<int>(size[0]);
  c.height = static_cast<int>(size[1]);
  c.K = Matrix3(Require(t, "matrix", where), where, "field 'matrix' must be a 3x3 list of numbers");
  TRIPOSE_CHECK(c.K(0, 0) > 0 && c.K(1, 1) > 0 && c.K(1, 0) == 0 && c.K(2, 0) == 0 && c.K(2, 1) == 0 && c.K(2, 2) == 1,
                where << ": field 'matrix' must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0");
  if (const toml::value* d = Find(t, "distortions")) {
    const std::vector<double> dist = Numbers(*d, -1, where, "field 'distortions' must be a list of numbers");
    TRIPOSE_CHECK(dist.size() == 4 || dist.size() == 5,
                  where << ": field 'distortions' must have 4 or 5 values [k1, k2, p1, p2(, k3)], got " << dist.size());
    for (size_t i = 0; i < dist.size(); ++i) c.dist[i] = dist[i];
  }
  if (const toml::value* f = Find(t, "fisheye")) {
    TRIPOSE_CHECK(f->is_boolean(), where << ": field 'fisheye' must be true or false");
    TRIPOSE_CHECK(!f->as_boolean(), where << ": fisheye cameras are not supported (pinhole + Brown distortion only)");
  }
  const toml::value& rot = Require(t, "rotation", where);
  if (rot.is_array() && rot.as_array().size() == 3 && rot.as_array()[0].is_array()) {
    c.cam_from_world_R =
        Matrix3(rot, where, "field 'rotation' must be a Rodrigues vector [rx, ry, rz] or a 3x3 matrix");
    const Eigen::Matrix3d should_be_identity = c.cam_from_world_R * c.cam_from_world_R.transpose();
    TRIPOSE_CHECK(
        (should_be_identity - Eigen::Matrix3d::Identity()).norm() < 1e-6 && c.cam_from_world_R.determinant() > 0,
        where << ": field 'rotation' is a 3x3 matrix but not a rotation");
  } else {
    const std::vector<double> r =
        Numbers(rot, 3, where, "field 'rotation' must be a Rodrigues vector [rx, ry, rz] (radians)");
    c.cam_from_world_R = RotationFromRodrigues(Eigen::Vector3d(r[0], r[1], r[2]));
  }
  const std::vector<double> tr =
      Numbers(Require(t, "translation", where), 3, where, "field 'translation' must be [tx, ty, tz]");
  c.cam_from_world_t = Eigen::Vector3d(tr[0], tr[1], tr[2]) * metres_per_unit;
  return c;
}

// Shortest decimal form that reads back to the same double, always with a
// '.' or an exponent so TOML sees a float.
std::string FormatDouble(double x) {
  TRIPOSE_CHECK(std::isfinite(x), "calibration TOML: cannot write a non-finite number");
  char buf[64];
  if (x == std::floor(x) && std::abs(x) < 1e15) {  // whole numbers as "1920.0", not "1.92e+03"
    std::snprintf(buf, sizeof(buf), "%.1f", x);
    return buf;
  }
  for (int precision = 1; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof(buf), "%.*g", precision, x);
    if (std::strtod(buf, nullptr) == x) break;
  }
  std::string s = buf;
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

std::string TomlString(const std::string& s) {
  std::string out = "\"";
  for (unsigned char ch : s) {
    if (ch == '"' || ch == '\\') {
      out += '\\';
      out += static_cast<char>(ch);
    } else if (ch < 0x20 || ch == 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\u%04x", ch);
      out += buf;
    } else {
      out += static_cast<char>(ch);
    }
  }
  return out + "\"";
}

std::string TomlKey(const std::string& s) {
  bool bare = !s.empty();
  for (unsigned char ch : s) bare = bare && (std::isalnum(ch) || ch == '_' || ch == '-');
  return bare ? s : TomlString(s);
}

std::string List(const std::vector<double>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : " ") + FormatDouble(v[i]);
  return s + "]";
}

}  // namespace

Eigen::Matrix3d RotationFromRodrigues(const Eigen::Vector3d& r) {
  const double angle = r.norm();
  if (angle < 1e-300) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, r / angle).toRotationMatrix();
}

Eigen::Vector3d RodriguesFromRotation(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.axis() * aa.angle();
}

TomlCalibration ParseCalibrationToml(const std::string& text, const std::string& name, double metres_per_unit) {
  TRIPOSE_CHECK(std::isfinite(metres_per_unit) && metres_per_unit > 0,
                name << ": metres per calibration unit must be positive, got " << metres_per_unit);
  const toml::value data = ParseTomlText(text, name);
  TRIPOSE_CHECK(data.is_table(), name << ": expected TOML tables [cam_01], ...");
  std::vector<std::pair<size_t, std::string>> keys;  // (line, key): file order
  for (const auto& [key, value] : data.as_table()) keys.emplace_back(value.location().line(), key);
  std::sort(keys.begin(), keys.end());
  TomlCalibration calib;
  std::set<std::string> names;
  for (const auto& [line, key] : keys) {
    const toml::value& v = data.as_table().at(key);
    if (key == "metadata") {
      TRIPOSE_CHECK(v.is_table(), name << ": [metadata] must be a table");
      calib.has_metadata = true;
      const std::string where = name + " [metadata]";
      if (const toml::value* a = Find(v, "adjusted")) {
        TRIPOSE_CHECK(a->is_boolean(), where << ": field 'adjusted' must be true or false");
        calib.adjusted = a->as_boolean();
      }
      if (const toml::value* e = Find(v, "error")) {
        TRIPOSE_CHECK(IsNumber(*e), where << ": field 'error' must be a number");
        calib.error_px = Number(*e);
      }
      continue;
    }
    TRIPOSE_CHECK(v.is_table(), name << ": unexpected top-level key '" << key
                                     << "' (expected camera tables [cam_01], ... and [metadata])");
    Camera c = ParseCamera(key, v, name, metres_per_unit);
    TRIPOSE_CHECK(names.insert(c.name).second, name << ": duplicated camera name '" << c.name << "'");
    calib.cameras.push_back(std::move(c));
  }
  TRIPOSE_CHECK(!calib.cameras.empty(), name << ": no camera tables (expected [cam_01], ...)");
  return calib;
}

TomlCalibration ReadCalibrationToml(const std::string& path, double metres_per_unit) {
  return ParseCalibrationToml(ReadFile(path), path, metres_per_unit);
}

std::string CalibrationTomlToString(const TomlCalibration& calib) {
  TRIPOSE_CHECK(!calib.cameras.empty(), "calibration TOML: no cameras to write");
  std::set<std::string> names;
  std::ostringstream os;
  for (const Camera& c : calib.cameras) {
    TRIPOSE_CHECK(
        !c.name.empty() && c.name != "metadata" && names.insert(c.name).second,
        "calibration TOML: camera names must be unique, non-empty and not 'metadata' (got '" << c.name << "')");
    const Eigen::Matrix3d& K = c.K;
    const Eigen::Vector3d r = RodriguesFromRotation(c.cam_from_world_R);
    const Eigen::Vector3d& t = c.cam_from_world_t;
    std::vector<double> dist(c.dist.begin(), c.dist.end());
    if (dist[4] == 0.0) dist.resize(4);
    os << "[" << TomlKey(c.name) << "]\n"
       << "name = " << TomlString(c.name) << "\n"
       << "size = " << List({static_cast<double>(c.width), static_cast<double>(c.height)}) << "\n"
       << "matrix = [ " << List({K(0, 0), K(0, 1), K(0, 2)}) << ", " << List({K(1, 0), K(1, 1), K(1, 2)}) << ", "
       << List({K(2, 0), K(2, 1), K(2, 2)}) << "]\n"
       << "distortions = " << List(dist) << "\n"
       << "rotation = " << List({r.x(), r.y(), r.z()}) << "\n"
       << "translation = " << List({t.x(), t.y(), t.z()}) << "\n"
       << "fisheye = false\n\n";
  }
  os << "[metadata]\n"
     << "adjusted = " << (calib.adjusted ? "true" : "false") << "\n"
     << "error = " << FormatDouble(calib.error_px) << "\n";
  return os.str();
}

void WriteCalibrationToml(const std::string& path, const TomlCalibration& calib) {
  WriteFileAtomic(path, CalibrationTomlToString(calib));
}

void WriteCalibrationToml(const std::string& path, const std::vector<Camera>& cameras, double error_px) {
  TomlCalibration calib;
  calib.cameras = cameras;
  calib.has_metadata = true;
  calib.error_px = error_px;
  WriteCalibrationToml(path, calib);
}

}  // namespace tripose
