#include "tripose/core/npy.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <unistd.h>
#include <limits>
#include <random>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/joint_array.h"

namespace tripose {
namespace {

std::string TmpPath(const std::string& name) { return "/tmp/tripose_test_" + std::to_string(::getpid()) + "_" + name; }

TEST(Npy, Float32RoundTripIsBitExact) {
  NpyArray a;
  a.dtype = DType::kFloat32;
  a.shape = {5, 17, 3};
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(-1e6f, 1e6f);
  for (int64_t i = 0; i < a.size(); ++i) a.f32.push_back(u(rng));
  a.f32[3] = std::numeric_limits<float>::quiet_NaN();
  a.f32[4] = std::numeric_limits<float>::infinity();
  a.f32[5] = -0.0f;
  a.f32[6] = std::numeric_limits<float>::denorm_min();
  const std::string path = TmpPath("rt32.npy");
  WriteNpy(path, a);
  const std::string bytes1 = ReadFile(path);
  NpyArray b = ReadNpy(path);
  ASSERT_EQ(b.dtype, DType::kFloat32);
  ASSERT_EQ(b.shape, a.shape);
  ASSERT_EQ(0, std::memcmp(a.f32.data(), b.f32.data(), a.f32.size() * 4));
  // Re-serialising gives the identical file.
  EXPECT_EQ(bytes1, SerializeNpy(b));
  std::remove(path.c_str());
}

TEST(Npy, Float64RoundTripIsBitExact) {
  NpyArray a;
  a.dtype = DType::kFloat64;
  a.shape = {7};
  for (int i = 0; i < 7; ++i) a.f64.push_back(std::sqrt(2.0) * i - 1e-300);
  const std::string path = TmpPath("rt64.npy");
  WriteNpy(path, a);
  NpyArray b = ReadNpy(path);
  ASSERT_EQ(b.dtype, DType::kFloat64);
  ASSERT_EQ(b.shape, a.shape);
  ASSERT_EQ(0, std::memcmp(a.f64.data(), b.f64.data(), a.f64.size() * 8));
  std::remove(path.c_str());
}

TEST(Npy, HeaderIsAlignedAndNumpyCompatible) {
  NpyArray a;
  a.shape = {2, 3};
  a.f32 = {1, 2, 3, 4, 5, 6};
  const std::string s = SerializeNpy(a);
  const size_t hl = static_cast<unsigned char>(s[8]) | (static_cast<unsigned char>(s[9]) << 8);
  EXPECT_EQ((10 + hl) % 64, 0u);
  EXPECT_NE(s.find("'shape': (2, 3)"), std::string::npos);
  EXPECT_EQ(s[10 + hl - 1], '\n');
}

TEST(Npy, ScalarAndOneDimShapes) {
  NpyArray a;
  a.shape = {4};
  a.f32 = {1, 2, 3, 4};
  EXPECT_NE(SerializeNpy(a).find("(4,)"), std::string::npos);
  NpyArray b = ParseNpy(SerializeNpy(a), "x");
  EXPECT_EQ(b.shape, std::vector<int64_t>{4});
}

void ExpectRejected(const std::string& bytes, const std::string& needle) {
  try {
    ParseNpy(bytes, "bad.npy");
    FAIL() << "accepted a bad file; expected: " << needle;
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("bad.npy"), std::string::npos) << msg;
    EXPECT_NE(msg.find(needle), std::string::npos) << msg;
  }
}

std::string Header(const std::string& dict) {
  std::string h = dict;
  while ((10 + h.size() + 1) % 64) h += ' ';
  h += '\n';
  std::string out("\x93NUMPY\x01\x00", 8);
  out += static_cast<char>(h.size() & 0xff);
  out += static_cast<char>(h.size() >> 8);
  return out + h;
}

TEST(Npy, RejectsBadInputWithClearMessage) {
  ExpectRejected("", "not an .npy");
  ExpectRejected("hello world, not npy", "bad magic");
  ExpectRejected(Header("{'descr': '>f4', 'fortran_order': False, 'shape': (2,), }") + std::string(8, 0), "dtype");
  ExpectRejected(Header("{'descr': '<i4', 'fortran_order': False, 'shape': (2,), }") + std::string(8, 0), "dtype");
  ExpectRejected(Header("{'descr': '<f4', 'fortran_order': True, 'shape': (2,), }") + std::string(8, 0), "Fortran");
  ExpectRejected(Header("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }") + std::string(7, 0), "truncated");
  ExpectRejected(Header("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }") + std::string(9, 0), "trailing");
  ExpectRejected(Header("{'descr': '<f4', 'fortran_order': False, 'shape': (x,), }"), "shape");
  ExpectRejected(Header("{'descr': '<f4', 'fortran_order': False, }"), "shape");
  ExpectRejected(std::string("\x93NUMPY\x01\x00\xff\x00", 10), "truncated");
}

TEST(Npy, JointArrayShapeIsChecked) {
  const std::string path = TmpPath("ja.npy");
  WriteNpyF32(path, {2, 16, 3}, std::vector<float>(2 * 16 * 3, 0.f));
  EXPECT_THROW(ReadJointArray(path, 3), Error);
  JointArray a(3);
  a(2, 16, 2) = 7.f;
  WriteJointArray(path, a);
  JointArray b = ReadJointArray(path, 3);
  EXPECT_EQ(b.frames, 3);
  EXPECT_EQ(b(2, 16, 2), 7.f);
  std::remove(path.c_str());
}

}  // namespace
}  // namespace tripose
