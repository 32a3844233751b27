// 64-bit FNV-1a: the change detector of the files tripose writes with a
// checksum (the checkpoint frame, learn/checkpoint.h; the paper method's
// per-frame cache and its keys, calib/paper_method.h). Not cryptographic.
#pragma once

#include <cstddef>
#include <cstdint>

namespace tripose {

class Fnv1a64 {
 public:
  Fnv1a64& Bytes(const void* data, size_t n) {
    const unsigned char* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < n; ++i) {
      h_ ^= p[i];
      h_ *= 0x100000001B3ull;
    }
    return *this;
  }
  // The bytes of a trivially copyable value, as this machine stores them.
  template <typename T>
  Fnv1a64& Value(const T& v) {
    return Bytes(&v, sizeof(T));
  }
  uint64_t value() const { return h_; }

 private:
  uint64_t h_ = 0xCBF29CE484222325ull;
};

inline uint64_t Fnv1a64Of(const void* data, size_t n) { return Fnv1a64().Bytes(data, n).value(); }

}  // namespace tripose
