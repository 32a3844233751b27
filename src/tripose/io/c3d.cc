#include "tripose/io/c3d.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>

#include "tripose/core/error.h"

namespace tripose {

namespace {

constexpr int kBlock = 512;
constexpr uint8_t kKey = 0x50;
constexpr uint8_t kIntel = 84;
constexpr int kLabelChars = 16;
constexpr int kDescriptionChars = 32;

// ------------------------------------------------------------ writing

void PutU8(std::string* s, int v) { s->push_back(static_cast<char>(static_cast<uint8_t>(v))); }
void PutI16(std::string* s, int v) {
  const uint16_t u = static_cast<uint16_t>(v);
  PutU8(s, u & 0xff);
  PutU8(s, u >> 8);
}
void PutF32(std::string* s, float v) {
  uint32_t u = 0;
  std::memcpy(&u, &v, 4);
  for (int i = 0; i < 4; ++i) PutU8(s, (u >> (8 * i)) & 0xff);
}
void SetI16(std::string* s, size_t at, int v) {
  const uint16_t u = static_cast<uint16_t>(v);
  (*s)[at] = static_cast<char>(u & 0xff);
  (*s)[at + 1] = static_cast<char>(u >> 8);
}
void SetF32(std::string* s, size_t at, float v) {
  uint32_t u = 0;
  std::memcpy(&u, &v, 4);
  for (int i = 0; i < 4; ++i) (*s)[at + i] = static_cast<char>((u >> (8 * i)) & 0xff);
}

std::string Upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

// One parameter: type -1 char, 2 int16, 4 float; dims as in the file.
struct Param {
  std::string name;
  int type = 2;
  std::vector<int> dims;
  std::string data;  // already encoded
  std::string description;
};

struct Group {
  std::string name;
  std::string description;
  std::vector<Param> params;
};

Param Int16Param(const std::string& name, std::vector<int> values, const std::string& desc, bool scalar = true) {
  Param p{name, 2, {}, "", desc};
  if (!scalar || values.size() != 1) p.dims = {static_cast<int>(values.size())};
  for (int v : values) PutI16(&p.data, v);
  return p;
}

Param FloatParam(const std::string& name, float v, const std::string& desc) {
  Param p{name, 4, {}, "", desc};
  PutF32(&p.data, v);
  return p;
}

// A character array of `n` strings padded to `width` (dims [width, n]), or
// one string (dims [length]).
Param CharParam(const std::string& name, const std::vector<std::string>& values, int width, const std::string& desc) {
  Param p{name, -1, {width, static_cast<int>(values.size())}, "", desc};
  for (const std::string& v : values) {
    std::string padded = v;
    padded.resize(static_cast<size_t>(width), ' ');
    p.data += padded;
  }
  return p;
}

Param StringParam(const std::string& name, const std::string& value, const std::string& desc) {
  Param p{name, -1, {static_cast<int>(value.size())}, value, desc};
  return p;
}

void CheckText(const std::string& s, size_t most, const std::string& what) {
  TRIPOSE_CHECK(s.size() <= most, "c3d: " << what << " '" << s << "' is longer than " << most << " characters");
  for (unsigned char c : s)
    TRIPOSE_CHECK(c >= 32 && c < 127, "c3d: " << what << " '" << s << "' has a character outside printable ASCII");
}

std::string ParameterSection(const std::vector<Group>& groups) {
  std::string s;
  PutU8(&s, 1);
  PutU8(&s, kKey);
  PutU8(&s, 0);  // number of parameter blocks, set below
  PutU8(&s, kIntel);
  size_t last_offset = 0;
  for (size_t g = 0; g < groups.size(); ++g) {
    const Group& gr = groups[g];
    const int id = static_cast<int>(g) + 1;
    PutU8(&s, static_cast<int>(gr.name.size()));
    PutU8(&s, -id);
    s += gr.name;
    last_offset = s.size();
    PutI16(&s, 2 + 1 + static_cast<int>(gr.description.size()));
    PutU8(&s, static_cast<int>(gr.description.size()));
    s += gr.description;
    for (const Param& p : gr.params) {
      PutU8(&s, static_cast<int>(p.name.size()));
      PutU8(&s, id);
      s += p.name;
      last_offset = s.size();
      PutI16(&s, 2 + 1 + 1 + static_cast<int>(p.dims.size()) + static_cast<int>(p.data.size()) + 1 +
                     static_cast<int>(p.description.size()));
      PutU8(&s, p.type);
      PutU8(&s, static_cast<int>(p.dims.size()));
      for (int d : p.dims) PutU8(&s, d);
      s += p.data;
      PutU8(&s, static_cast<int>(p.description.size()));
      s += p.description;
    }
  }
  SetI16(&s, last_offset, 0);  // the last record: no next one
  const size_t blocks = (s.size() + kBlock - 1) / kBlock;
  TRIPOSE_CHECK(blocks <= 255, "c3d: the parameter section needs " << blocks << " blocks (at most 255)");
  s[2] = static_cast<char>(blocks);
  s.resize(blocks * kBlock, '\0');
  return s;
}

// ------------------------------------------------------------ reading

struct Reader {
  const std::string& b;
  const std::string& what;
  int U8(size_t at) const {
    TRIPOSE_CHECK(at < b.size(), what << ": C3D file truncated (byte " << at << " of " << b.size() << ")");
    return static_cast<uint8_t>(b[at]);
  }
  int I8(size_t at) const { return static_cast<int8_t>(static_cast<uint8_t>(U8(at))); }
  int U16(size_t at) const { return U8(at) | (U8(at + 1) << 8); }
  int I16(size_t at) const { return static_cast<int16_t>(static_cast<uint16_t>(U16(at))); }
  float F32(size_t at) const {
    const uint32_t u = static_cast<uint32_t>(U8(at)) | (static_cast<uint32_t>(U8(at + 1)) << 8) |
                       (static_cast<uint32_t>(U8(at + 2)) << 16) | (static_cast<uint32_t>(U8(at + 3)) << 24);
    float f = 0;
    std::memcpy(&f, &u, 4);
    return f;
  }
};

struct ReadParam {
  int type = 0;
  std::vector<int> dims;
  size_t data_at = 0;
  size_t data_bytes = 0;
};

std::string Trim(std::string s) {
  while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
  return s;
}

}  // namespace

std::string WriteC3d(const C3dPoints& c) {
  TRIPOSE_CHECK(std::isfinite(c.frame_rate) && c.frame_rate > 0, "c3d: the frame rate must be > 0, got " << c.frame_rate);
  const int64_t np = c.points();
  TRIPOSE_CHECK(np >= 1 && np <= 65535, "c3d: 1 to 65535 points, got " << np);
  TRIPOSE_CHECK(c.frames >= 1 && c.frames <= std::numeric_limits<int32_t>::max(), "c3d: at least one frame, got " << c.frames);
  TRIPOSE_CHECK(static_cast<int64_t>(c.xyz.size()) == c.frames * np * 3,
                "c3d: xyz has " << c.xyz.size() << " values, expected frames x points x 3 = " << c.frames * np * 3);
  TRIPOSE_CHECK(c.descriptions.empty() || static_cast<int64_t>(c.descriptions.size()) == np,
                "c3d: " << c.descriptions.size() << " descriptions for " << np << " points");
  for (const std::string& l : c.labels) {
    CheckText(l, kLabelChars, "label");
    TRIPOSE_CHECK(!Trim(l).empty(), "c3d: an empty label");
  }
  for (const std::string& d : c.descriptions) CheckText(d, kDescriptionChars, "description");
  CheckText(c.units, 4, "units");
  // Character arrays have dimensions of one byte each: at most 255 labels
  // per parameter; more go to LABELS2, LABELS3 (C3D's convention).
  std::vector<Param> label_params, description_params;
  for (int64_t first = 0, k = 1; first < np; first += 255, ++k) {
    const int64_t n = std::min<int64_t>(255, np - first);
    std::vector<std::string> l(c.labels.begin() + first, c.labels.begin() + first + n), d;
    if (!c.descriptions.empty()) d.assign(c.descriptions.begin() + first, c.descriptions.begin() + first + n);
    const std::string suffix = k == 1 ? "" : std::to_string(k);
    label_params.push_back(CharParam("LABELS" + suffix, l, kLabelChars, "point labels"));
    if (!d.empty()) description_params.push_back(CharParam("DESCRIPTIONS" + suffix, d, kDescriptionChars, "point descriptions"));
  }
  const float rate = static_cast<float>(c.frame_rate);
  const int64_t frames16 = std::min<int64_t>(c.frames, 65535);
  std::vector<Group> groups(4);
  groups[0].name = "POINT";
  groups[0].description = "3D points";
  groups[0].params = {Int16Param("USED", {static_cast<int>(np)}, "number of points"),
                      FloatParam("SCALE", -1.0f, "negative: floating point data"),
                      FloatParam("RATE", rate, "frames per second"),
                      Int16Param("DATA_START", {0}, "first block of the data"),
                      Int16Param("FRAMES", {static_cast<int>(frames16)}, "frames (see TRIAL:ACTUAL_END_FIELD)")};
  for (Param& p : label_params) groups[0].params.push_back(std::move(p));
  for (Param& p : description_params) groups[0].params.push_back(std::move(p));
  groups[0].params.push_back(StringParam("UNITS", c.units, "length unit"));
  groups[1].name = "ANALOG";
  groups[1].description = "no analog data";
  groups[1].params = {Int16Param("USED", {0}, "analog channels"), FloatParam("RATE", rate, "analog samples per second"),
                      FloatParam("GEN_SCALE", 1.0f, "analog scale")};
  groups[2].name = "TRIAL";
  groups[2].description = "frame range";
  groups[2].params = {Int16Param("ACTUAL_START_FIELD", {1, 0}, "first frame (low, high word)", false),
                      Int16Param("ACTUAL_END_FIELD",
                                 {static_cast<int>(c.frames & 0xffff), static_cast<int>((c.frames >> 16) & 0xffff)},
                                 "last frame (low, high word)", false)};
  groups[3].name = "MANUFACTURER";
  groups[3].description = "writer";
  groups[3].params = {StringParam("COMPANY", "TriPose", "company"), StringParam("SOFTWARE", "tripose", "software")};
  std::string params = ParameterSection(groups);
  const int64_t data_start = 2 + static_cast<int64_t>(params.size()) / kBlock;
  TRIPOSE_CHECK(data_start <= 32767, "c3d: the data would start past block 32767");
  // Patch POINT:DATA_START (its value follows its record's header).
  {
    const std::string key = std::string(1, static_cast<char>(10)) + std::string(1, static_cast<char>(1)) + "DATA_START";
    const size_t at = params.find(key);
    TRIPOSE_CHECK(at != std::string::npos, "c3d: internal: DATA_START not written");
    SetI16(&params, at + key.size() + 2 + 1 + 1, static_cast<int>(data_start));
  }
  std::string out(kBlock, '\0');
  out[0] = 2;
  out[1] = static_cast<char>(kKey);
  SetI16(&out, 2, static_cast<int>(np));
  SetI16(&out, 4, 0);
  SetI16(&out, 6, 1);
  SetI16(&out, 8, static_cast<int>(frames16));
  SetI16(&out, 10, 0);
  SetF32(&out, 12, -1.0f);
  SetI16(&out, 16, static_cast<int>(data_start));
  SetI16(&out, 18, 0);
  SetF32(&out, 20, rate);
  out += params;
  out.reserve(out.size() + static_cast<size_t>(c.frames * np * 16 + kBlock));
  for (int64_t f = 0; f < c.frames; ++f)
    for (int64_t p = 0; p < np; ++p) {
      const float* v = c.xyz.data() + (f * np + p) * 3;
      const bool ok = std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
      PutF32(&out, ok ? v[0] : 0.f);
      PutF32(&out, ok ? v[1] : 0.f);
      PutF32(&out, ok ? v[2] : 0.f);
      PutF32(&out, ok ? 0.f : -1.f);
    }
  out.resize((out.size() + kBlock - 1) / kBlock * kBlock, '\0');
  return out;
}

C3dPoints ReadC3d(const std::string& bytes, const std::string& what) {
  const Reader r{bytes, what};
  TRIPOSE_CHECK(bytes.size() >= 2 * kBlock, what << ": not a C3D file (" << bytes.size() << " bytes, under two blocks)");
  TRIPOSE_CHECK(r.U8(1) == kKey, what << ": not a C3D file (byte 2 is " << r.U8(1) << ", not 80)");
  const int param_block = r.U8(0);
  TRIPOSE_CHECK(param_block >= 2, what << ": C3D parameter block " << param_block << " (must be >= 2)");
  const size_t pstart = static_cast<size_t>(param_block - 1) * kBlock;
  const int processor = r.U8(pstart + 3);
  TRIPOSE_CHECK(processor == kIntel, what << ": C3D processor type " << processor
                                          << " (84 Intel is read; 85 DEC and 86 SGI/MIPS files are not)");
  const size_t pend = std::min(bytes.size(), pstart + static_cast<size_t>(std::max(1, r.U8(pstart + 2))) * kBlock);
  // Every group id -> name, and every (group, parameter) -> where.
  std::map<int, std::string> group_names;
  std::map<std::pair<int, std::string>, ReadParam> params;
  size_t at = pstart + 4;
  while (at + 2 <= pend) {
    const int name_len = std::abs(r.I8(at));
    const int id = r.I8(at + 1);
    if (name_len == 0 || id == 0) break;
    TRIPOSE_CHECK(at + 2 + static_cast<size_t>(name_len) + 2 <= pend, what << ": C3D parameter record runs past the section");
    const std::string name = Upper(bytes.substr(at + 2, static_cast<size_t>(name_len)));
    const size_t off_at = at + 2 + static_cast<size_t>(name_len);
    const int offset = r.I16(off_at);
    if (id < 0) {
      group_names[-id] = name;
    } else {
      ReadParam p;
      p.type = r.I8(off_at + 2);
      const int nd = r.U8(off_at + 3);
      size_t count = 1;
      for (int d = 0; d < nd; ++d) {
        p.dims.push_back(r.U8(off_at + 4 + static_cast<size_t>(d)));
        count *= static_cast<size_t>(p.dims.back());
      }
      TRIPOSE_CHECK(p.type == -1 || p.type == 1 || p.type == 2 || p.type == 4,
                    what << ": C3D parameter " << name << " has type " << p.type << " (-1, 1, 2 or 4)");
      p.data_at = off_at + 4 + static_cast<size_t>(nd);
      p.data_bytes = count * static_cast<size_t>(std::abs(p.type));
      TRIPOSE_CHECK(p.data_at + p.data_bytes <= bytes.size(), what << ": C3D parameter " << name << " runs past the file");
      params[{id, name}] = p;
    }
    if (offset == 0) break;
    TRIPOSE_CHECK(offset > 0, what << ": C3D parameter " << name << " has a negative offset " << offset);
    at = off_at + static_cast<size_t>(offset);
  }
  auto find = [&](const std::string& group, const std::string& name) -> const ReadParam* {
    for (const auto& [id, g] : group_names)
      if (g == group) {
        const auto it = params.find({id, name});
        if (it != params.end()) return &it->second;
      }
    return nullptr;
  };
  auto number = [&](const ReadParam* p, size_t i) -> double {
    TRIPOSE_CHECK((i + 1) * static_cast<size_t>(std::abs(p->type)) <= p->data_bytes, what << ": C3D parameter too short");
    const size_t a = p->data_at + i * static_cast<size_t>(std::abs(p->type));
    switch (p->type) {
      case 1: return r.U8(a);
      case 2: return r.I16(a);
      case 4: return r.F32(a);
      default: break;
    }
    TRIPOSE_FAIL(what << ": C3D parameter is text where a number is expected");
  };
  auto strings = [&](const ReadParam* p) {
    std::vector<std::string> out;
    TRIPOSE_CHECK(p->type == -1, what << ": C3D text parameter is not of type char");
    if (p->dims.empty()) return out;
    const size_t width = static_cast<size_t>(p->dims[0]);
    const size_t n = p->dims.size() >= 2 ? static_cast<size_t>(p->dims[1]) : 1;
    for (size_t k = 0; k < n; ++k) out.push_back(Trim(bytes.substr(p->data_at + k * width, width)));
    return out;
  };

  C3dPoints c;
  // Header: points, analog measurements per frame, frames, scale, data start, rate.
  int64_t np = r.U16(2);
  const int64_t analog_per_frame = r.U16(4);
  const int64_t first = r.U16(6), last = r.U16(8);
  double scale = r.F32(12);
  int64_t data_start = r.U16(16);
  c.frame_rate = r.F32(20);
  if (const ReadParam* p = find("POINT", "USED")) np = static_cast<uint16_t>(static_cast<int16_t>(number(p, 0)));
  if (const ReadParam* p = find("POINT", "SCALE")) scale = number(p, 0);
  if (const ReadParam* p = find("POINT", "RATE")) c.frame_rate = number(p, 0);
  if (const ReadParam* p = find("POINT", "DATA_START")) data_start = static_cast<uint16_t>(static_cast<int16_t>(number(p, 0)));
  int64_t frames = last >= first ? last - first + 1 : 0;
  if (const ReadParam* p = find("TRIAL", "ACTUAL_END_FIELD"); p && p->data_bytes >= 4) {
    const ReadParam* s = find("TRIAL", "ACTUAL_START_FIELD");
    auto word32 = [&](const ReadParam* q) {
      return static_cast<int64_t>(static_cast<uint16_t>(static_cast<int16_t>(number(q, 0)))) |
             (static_cast<int64_t>(static_cast<uint16_t>(static_cast<int16_t>(number(q, 1)))) << 16);
    };
    const int64_t e = word32(p), b = s && s->data_bytes >= 4 ? word32(s) : 1;
    if (e >= b && e - b + 1 > frames) frames = e - b + 1;
  }
  TRIPOSE_CHECK(std::isfinite(c.frame_rate) && c.frame_rate > 0, what << ": C3D frame rate " << c.frame_rate);
  TRIPOSE_CHECK(std::isfinite(scale) && scale != 0, what << ": C3D POINT:SCALE is " << scale);
  TRIPOSE_CHECK(data_start >= 2, what << ": C3D data start block " << data_start);
  for (const char* name : {"LABELS", "LABELS2", "LABELS3", "LABELS4"})
    if (const ReadParam* p = find("POINT", name))
      for (std::string& s : strings(p)) c.labels.push_back(std::move(s));
  for (const char* name : {"DESCRIPTIONS", "DESCRIPTIONS2", "DESCRIPTIONS3", "DESCRIPTIONS4"})
    if (const ReadParam* p = find("POINT", name))
      for (std::string& s : strings(p)) c.descriptions.push_back(std::move(s));
  if (const ReadParam* p = find("POINT", "UNITS")) {
    const std::vector<std::string> u = strings(p);
    c.units = u.empty() ? "" : u[0];
  }
  c.labels.resize(static_cast<size_t>(np));
  for (int64_t i = 0; i < np; ++i)
    if (c.labels[static_cast<size_t>(i)].empty()) c.labels[static_cast<size_t>(i)] = "P" + std::to_string(i + 1);
  if (!c.descriptions.empty()) c.descriptions.resize(static_cast<size_t>(np));

  const bool floats = scale < 0;
  const int64_t word = floats ? 4 : 2;
  const int64_t frame_bytes = np * 4 * word + analog_per_frame * word;
  const int64_t begin = (data_start - 1) * kBlock;
  TRIPOSE_CHECK(begin <= static_cast<int64_t>(bytes.size()), what << ": C3D data starts past the end of the file");
  const int64_t available = static_cast<int64_t>(bytes.size()) - begin;
  TRIPOSE_CHECK(frame_bytes == 0 || frames <= available / frame_bytes,
                what << ": C3D file truncated: " << frames << " frames of " << frame_bytes << " bytes need "
                     << frames * frame_bytes << " bytes after block " << data_start << ", the file has " << available);
  c.frames = frames;
  c.xyz.assign(static_cast<size_t>(frames * np * 3), std::numeric_limits<float>::quiet_NaN());
  const double s = std::abs(scale);
  for (int64_t f = 0; f < frames; ++f)
    for (int64_t p = 0; p < np; ++p) {
      const size_t a = static_cast<size_t>(begin + f * frame_bytes + p * 4 * word);
      double v[4];
      for (int k = 0; k < 4; ++k)
        v[k] = floats ? r.F32(a + static_cast<size_t>(4 * k)) : r.I16(a + static_cast<size_t>(2 * k)) * (k < 3 ? s : 1.0);
      if (v[3] < 0 || !std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2])) continue;
      float* o = c.xyz.data() + (f * np + p) * 3;
      for (int k = 0; k < 3; ++k) o[k] = static_cast<float>(v[k]);
    }
  return c;
}

}  // namespace tripose
