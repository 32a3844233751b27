// NumPy .npy reader and writer (format versions 1.0, 2.0 and 3.0).
//
// Supported: little-endian float32 ('<f4') and float64 ('<f8'), C order.
// Anything else (big endian, Fortran order, other dtypes, truncated data,
// a malformed header) is rejected with an Error naming the file and the
// problem. Writing always produces version 1.0 (2.0 when the header needs
// it), C order, little endian, atomically.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace tripose {

enum class DType { kFloat32, kFloat64 };

struct NpyArray {
  DType dtype = DType::kFloat32;
  std::vector<int64_t> shape;
  std::vector<float> f32;   // the data when dtype == kFloat32
  std::vector<double> f64;  // the data when dtype == kFloat64

  int64_t size() const;
  // The data converted to float32 / float64, whatever the stored dtype.
  std::vector<float> AsFloat32() const;
  std::vector<double> AsFloat64() const;
};

// Parses the bytes of an .npy file; `name` is used in error messages.
NpyArray ParseNpy(const std::string& bytes, const std::string& name);
NpyArray ReadNpy(const std::string& path);

std::string SerializeNpy(const NpyArray& array);
void WriteNpy(const std::string& path, const NpyArray& array);
void WriteNpyF32(const std::string& path, const std::vector<int64_t>& shape, const std::vector<float>& data);

}  // namespace tripose
