#include "tripose/core/npy.h"

#include <cstring>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"

namespace tripose {

int64_t NpyArray::size() const {
  int64_t n = 1;
  for (auto s : shape) n *= s;
  return n;
}

std::vector<float> NpyArray::AsFloat32() const {
  if (dtype == DType::kFloat32) return f32;
  return std::vector<float>(f64.begin(), f64.end());
}

std::vector<double> NpyArray::AsFloat64() const {
  if (dtype == DType::kFloat64) return f64;
  return std::vector<double>(f32.begin(), f32.end());
}

namespace {

// Finds the value text after 'key': in a Python dict literal header.
std::string HeaderValue(const std::string& header, const std::string& key, const std::string& name) {
  const std::string k1 = "'" + key + "'";
  size_t p = header.find(k1);
  TRIPOSE_CHECK(p != std::string::npos, name << ": npy header has no '" << key << "' field");
  p = header.find(':', p + k1.size());
  TRIPOSE_CHECK(p != std::string::npos, name << ": npy header field '" << key << "' has no value");
  ++p;
  while (p < header.size() && header[p] == ' ') ++p;
  TRIPOSE_CHECK(p < header.size(), name << ": npy header field '" << key << "' is empty");
  size_t end;
  if (header[p] == '(') {
    end = header.find(')', p);
    TRIPOSE_CHECK(end != std::string::npos, name << ": npy header 'shape' is not closed");
    return header.substr(p, end - p + 1);
  }
  if (header[p] == '\'' || header[p] == '"') {
    end = header.find(header[p], p + 1);
    TRIPOSE_CHECK(end != std::string::npos, name << ": npy header field '" << key << "' is not closed");
    return header.substr(p + 1, end - p - 1);
  }
  end = header.find_first_of(",}", p);
  TRIPOSE_CHECK(end != std::string::npos, name << ": npy header field '" << key << "' is not terminated");
  std::string v = header.substr(p, end - p);
  while (!v.empty() && v.back() == ' ') v.pop_back();
  return v;
}

}  // namespace

namespace {
// Parses the magic, the header and the shape; with header_only the data is
// neither checked nor copied, and *data_bytes receives the size the header
// announces.
NpyArray ParseNpyImpl(const std::string& bytes, const std::string& name, bool header_only, size_t* header_end,
                      size_t* data_bytes);
}  // namespace

NpyArray ParseNpy(const std::string& bytes, const std::string& name) {
  size_t header_end = 0, data_bytes = 0;
  return ParseNpyImpl(bytes, name, false, &header_end, &data_bytes);
}

namespace {
NpyArray ParseNpyImpl(const std::string& bytes, const std::string& name, bool header_only, size_t* header_end,
                      size_t* data_bytes) {
  TRIPOSE_CHECK(bytes.size() >= 10, name << ": not an .npy file (only " << bytes.size() << " bytes)");
  TRIPOSE_CHECK(std::memcmp(bytes.data(), "\x93NUMPY", 6) == 0, name << ": not an .npy file (bad magic)");
  const unsigned major = static_cast<unsigned char>(bytes[6]);
  size_t header_len, header_start;
  if (major == 1) {
    header_len = static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
    header_start = 10;
  } else if (major == 2 || major == 3) {
    TRIPOSE_CHECK(bytes.size() >= 12, name << ": truncated .npy header");
    header_len = 0;
    for (int i = 0; i < 4; ++i) header_len |= static_cast<size_t>(static_cast<unsigned char>(bytes[8 + i])) << (8 * i);
    header_start = 12;
  } else {
    TRIPOSE_FAIL(name << ": unsupported .npy format version " << major);
  }
  TRIPOSE_CHECK(header_start + header_len <= bytes.size(),
                name << ": truncated .npy header (needs " << header_len << " bytes)");
  const std::string header = bytes.substr(header_start, header_len);
  TRIPOSE_CHECK(header.find('{') != std::string::npos, name << ": malformed .npy header (no dict)");

  NpyArray a;
  const std::string descr = HeaderValue(header, "descr", name);
  if (descr == "<f4") {
    a.dtype = DType::kFloat32;
  } else if (descr == "<f8") {
    a.dtype = DType::kFloat64;
  } else {
    TRIPOSE_FAIL(name << ": unsupported dtype '" << descr
                      << "' (expected little-endian float32 '<f4' or float64 '<f8')");
  }
  const std::string fortran = HeaderValue(header, "fortran_order", name);
  TRIPOSE_CHECK(fortran == "False",
                name << ": Fortran-ordered arrays are not supported (fortran_order=" << fortran << ")");

  std::string shape = HeaderValue(header, "shape", name);
  // shape is "(a, b, c)" or "(a,)" or "()".
  size_t i = 1;
  const size_t n = shape.size() - 1;
  while (i < n) {
    while (i < n && (shape[i] == ' ' || shape[i] == ',')) ++i;
    if (i >= n) break;
    TRIPOSE_CHECK(shape[i] >= '0' && shape[i] <= '9', name << ": malformed .npy shape " << shape);
    int64_t v = 0;
    while (i < n && shape[i] >= '0' && shape[i] <= '9') {
      TRIPOSE_CHECK(v < (int64_t{1} << 40), name << ": .npy dimension too large in " << shape);
      v = v * 10 + (shape[i] - '0');
      ++i;
    }
    TRIPOSE_CHECK(i >= n || shape[i] == ',' || shape[i] == ' ', name << ": malformed .npy shape " << shape);
    a.shape.push_back(v);
    TRIPOSE_CHECK(a.shape.size() <= 16, name << ": too many dimensions in .npy shape");
  }
  int64_t count = 1;
  for (auto s : a.shape) {
    TRIPOSE_CHECK(s == 0 || count <= (int64_t{1} << 40) / s, name << ": .npy array too large");
    count *= s;
  }
  const size_t elem = a.dtype == DType::kFloat32 ? 4 : 8;
  const size_t data_start = header_start + header_len;
  const size_t need = static_cast<size_t>(count) * elem;
  *header_end = data_start;
  *data_bytes = need;
  if (header_only) return a;
  TRIPOSE_CHECK(bytes.size() - data_start >= need, name << ": truncated .npy data (shape needs " << need
                                                        << " bytes, file has " << bytes.size() - data_start << ")");
  TRIPOSE_CHECK(bytes.size() - data_start == need,
                name << ": .npy file has " << (bytes.size() - data_start - need) << " trailing bytes after the data");
  if (a.dtype == DType::kFloat32) {
    a.f32.resize(count);
    if (need) std::memcpy(a.f32.data(), bytes.data() + data_start, need);
  } else {
    a.f64.resize(count);
    if (need) std::memcpy(a.f64.data(), bytes.data() + data_start, need);
  }
  return a;
}

}  // namespace

NpyArray ReadNpy(const std::string& path) {
  // The header first: the file's size must be what the header announces
  // before the data is read (a 2-byte header cannot make us read 1 TB).
  int64_t file_size = 0;
  const std::string head = ReadFilePrefix(path, 12 + 65536, &file_size);
  size_t header_end = 0, data_bytes = 0;
  ParseNpyImpl(head, path, true, &header_end, &data_bytes);
  const int64_t need = static_cast<int64_t>(header_end + data_bytes);
  TRIPOSE_CHECK(file_size == need, path << ": the .npy header announces " << data_bytes
                                        << " bytes of data but the file has "
                                        << file_size - static_cast<int64_t>(header_end)
                                        << (file_size < need ? " (truncated)" : " (trailing bytes)"));
  return ParseNpy(ReadFile(path), path);
}

std::string SerializeNpy(const NpyArray& a) {
  const bool f32 = a.dtype == DType::kFloat32;
  TRIPOSE_CHECK(static_cast<int64_t>(f32 ? a.f32.size() : a.f64.size()) == a.size(),
                "WriteNpy: data size does not match shape");
  std::string shape = "(";
  for (size_t i = 0; i < a.shape.size(); ++i) {
    shape += std::to_string(a.shape[i]);
    if (a.shape.size() == 1 || i + 1 < a.shape.size()) shape += ",";
    if (i + 1 < a.shape.size()) shape += " ";
  }
  shape += ")";
  std::string header =
      std::string("{'descr': '") + (f32 ? "<f4" : "<f8") + "', 'fortran_order': False, 'shape': " + shape + ", }";
  // Pad so that the data starts on a 64-byte boundary; header ends with '\n'.
  size_t prefix = 10;
  size_t total = prefix + header.size() + 1;
  bool v2 = false;
  if (((total + 63) / 64) * 64 - prefix > 65535) {
    v2 = true;
    prefix = 12;
    total = prefix + header.size() + 1;
  }
  size_t padded = ((total + 63) / 64) * 64;
  header.append(padded - total, ' ');
  header += '\n';
  std::string out("\x93NUMPY", 6);
  out += static_cast<char>(v2 ? 2 : 1);
  out += static_cast<char>(0);
  const size_t hl = header.size();
  out += static_cast<char>(hl & 0xff);
  out += static_cast<char>((hl >> 8) & 0xff);
  if (v2) {
    out += static_cast<char>((hl >> 16) & 0xff);
    out += static_cast<char>((hl >> 24) & 0xff);
  }
  out += header;
  if (f32)
    out.append(reinterpret_cast<const char*>(a.f32.data()), a.f32.size() * 4);
  else
    out.append(reinterpret_cast<const char*>(a.f64.data()), a.f64.size() * 8);
  return out;
}

void WriteNpy(const std::string& path, const NpyArray& a) { WriteFileAtomic(path, SerializeNpy(a)); }

void WriteNpyF32(const std::string& path, const std::vector<int64_t>& shape, const std::vector<float>& data) {
  NpyArray a;
  a.dtype = DType::kFloat32;
  a.shape = shape;
  a.f32 = data;
  WriteNpy(path, a);
}

}  // namespace tripose
