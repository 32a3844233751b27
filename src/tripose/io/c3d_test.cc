#include "tripose/io/c3d.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "tripose/core/error_testing.h"
#include "tripose/core/skeleton.h"
#include "tripose/io/export.h"

namespace tripose {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

int U8(const std::string& b, size_t at) { return static_cast<uint8_t>(b[at]); }
int U16(const std::string& b, size_t at) { return U8(b, at) | (U8(b, at + 1) << 8); }
float F32(const std::string& b, size_t at) {
  uint32_t u = static_cast<uint32_t>(U8(b, at)) | (static_cast<uint32_t>(U8(b, at + 1)) << 8) |
               (static_cast<uint32_t>(U8(b, at + 2)) << 16) | (static_cast<uint32_t>(U8(b, at + 3)) << 24);
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

C3dPoints Random(int64_t frames, int points, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-2000.f, 2000.f);
  C3dPoints c;
  c.frame_rate = 59.94;
  c.units = "mm";
  for (int p = 0; p < points; ++p) {
    c.labels.push_back("M" + std::to_string(p));
    c.descriptions.push_back("marker " + std::to_string(p));
  }
  c.frames = frames;
  for (int64_t i = 0; i < frames * points; ++i) {
    const bool missing = rng() % 7 == 0;
    for (int k = 0; k < 3; ++k) c.xyz.push_back(missing ? kNaN : u(rng));
  }
  return c;
}

TEST(C3d, RoundTripKeepsEveryPointLabelAndTheRate) {
  const C3dPoints c = Random(123, 20, 3);
  const C3dPoints back = ReadC3d(WriteC3d(c), "t.c3d");
  EXPECT_EQ(back.frames, c.frames);
  EXPECT_FLOAT_EQ(static_cast<float>(back.frame_rate), static_cast<float>(c.frame_rate));
  EXPECT_EQ(back.units, "mm");
  EXPECT_EQ(back.labels, c.labels);
  EXPECT_EQ(back.descriptions, c.descriptions);
  ASSERT_EQ(back.xyz.size(), c.xyz.size());
  for (size_t i = 0; i < c.xyz.size(); ++i) {
    if (std::isnan(c.xyz[i])) {
      EXPECT_TRUE(std::isnan(back.xyz[i])) << i;
    } else {
      EXPECT_EQ(back.xyz[i], c.xyz[i]) << i;
    }
  }
}

// The fields a C3D reader needs, read here by their byte offsets from the
// format's description (not through ReadC3d).
TEST(C3d, HeaderAndParameterSectionHaveTheFieldsReadersNeed) {
  const C3dPoints c = Random(50, 17, 4);
  const std::string b = WriteC3d(c);
  ASSERT_EQ(b.size() % 512, 0u);
  EXPECT_EQ(U8(b, 0), 2);      // first parameter block
  EXPECT_EQ(U8(b, 1), 0x50);   // C3D key
  EXPECT_EQ(U16(b, 2), 17);    // points
  EXPECT_EQ(U16(b, 4), 0);     // analog measurements per frame
  EXPECT_EQ(U16(b, 6), 1);     // first frame
  EXPECT_EQ(U16(b, 8), 50);    // last frame
  EXPECT_LT(F32(b, 12), 0.f);  // negative scale: floating point data
  const int data_start = U16(b, 16);
  EXPECT_FLOAT_EQ(F32(b, 20), 59.94f);
  // Parameter section header: key, block count, Intel processor.
  EXPECT_EQ(U8(b, 512 + 1), 0x50);
  const int blocks = U8(b, 512 + 2);
  EXPECT_EQ(U8(b, 512 + 3), 84);
  EXPECT_EQ(data_start, 2 + blocks);
  // The data: 50 frames x 17 points x 4 floats from block data_start.
  const size_t data = static_cast<size_t>(data_start - 1) * 512;
  EXPECT_EQ(b.size(), (data + 50 * 17 * 16 + 511) / 512 * 512);
  for (int p = 0; p < 17; ++p) {
    const size_t at = data + static_cast<size_t>(p) * 16;
    const float* v = c.xyz.data() + p * 3;
    if (std::isnan(v[0])) {
      EXPECT_EQ(F32(b, at + 12), -1.f);  // invalid point
    } else {
      EXPECT_EQ(F32(b, at), v[0]);
      EXPECT_EQ(F32(b, at + 12), 0.f);
    }
  }
  // Every group and parameter a reader looks up is in the section.
  const std::string params = b.substr(512, static_cast<size_t>(blocks) * 512);
  for (const char* name : {"POINT", "USED", "SCALE", "RATE", "DATA_START", "FRAMES", "LABELS", "UNITS", "ANALOG",
                           "TRIAL", "ACTUAL_END_FIELD"})
    EXPECT_NE(params.find(name), std::string::npos) << name;
}

TEST(C3d, MoreThan65535FramesAreSaidInTheTrialGroup) {
  C3dPoints c;
  c.frame_rate = 100;
  c.labels = {"A"};
  c.frames = 70000;
  c.xyz.resize(3 * 70000);
  for (int64_t f = 0; f < c.frames; ++f) c.xyz[3 * f] = static_cast<float>(f);
  const std::string b = WriteC3d(c);
  EXPECT_EQ(U16(b, 8), 65535);  // the header's 16-bit last frame is capped
  const C3dPoints back = ReadC3d(b, "long.c3d");
  ASSERT_EQ(back.frames, 70000);
  EXPECT_EQ(back.xyz[3 * 69999], 69999.f);
}

TEST(C3d, BadFilesAreErrorsThatSayWhat) {
  const std::string good = WriteC3d(Random(10, 3, 5));
  EXPECT_NE(testing::ErrorOf([&] { (void)ReadC3d("short", "x.c3d"); }).find("x.c3d: not a C3D file"), std::string::npos);
  std::string bad_key = good;
  bad_key[1] = 0x51;
  EXPECT_NE(testing::ErrorOf([&] { (void)ReadC3d(bad_key, "x.c3d"); }).find("not 80"), std::string::npos);
  std::string dec = good;
  dec[512 + 3] = 85;
  EXPECT_NE(testing::ErrorOf([&] { (void)ReadC3d(dec, "x.c3d"); }).find("85 DEC"), std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { (void)ReadC3d(good.substr(0, 3 * 512), "x.c3d"); }).find("truncated"),
            std::string::npos);
  C3dPoints c = Random(2, 1, 6);
  c.labels[0] = "a label longer than sixteen";
  EXPECT_NE(testing::ErrorOf([&] { (void)WriteC3d(c); }).find("longer than 16"), std::string::npos);
  c = Random(2, 1, 6);
  c.frame_rate = 0;
  EXPECT_NE(testing::ErrorOf([&] { (void)WriteC3d(c); }).find("frame rate"), std::string::npos);
}

// Corrupted files (random bytes changed, cut short) are read or refused
// with a tripose::Error, never a crash or a huge allocation (the fuzz target
// io_c3d does this at scale).
TEST(C3d, CorruptedFilesAreReadOrRefusedNeverACrash) {
  const std::string good = WriteC3d(Random(8, 5, 7));
  std::mt19937 rng(11);
  int refused = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::string b = good;
    const int changes = 1 + static_cast<int>(rng() % 4);
    for (int k = 0; k < changes; ++k) b[rng() % b.size()] = static_cast<char>(rng() & 0xff);
    if (trial % 5 == 0) b.resize(rng() % b.size());
    try {
      const C3dPoints c = ReadC3d(b, "m.c3d");
      ASSERT_EQ(static_cast<int64_t>(c.xyz.size()), c.frames * c.points() * 3);
    } catch (const Error&) {
      ++refused;
    }
  }
  EXPECT_GT(refused, 0);
}

TEST(C3d, PosesExportInMillimetresZUpWithTheJointNames) {
  JointArray poses(3);
  for (int64_t f = 0; f < 3; ++f)
    for (int j = 0; j < kNumJoints; ++j) {
      poses(f, j, 0) = 0.1f * j;
      poses(f, j, 1) = 0.01f * f;
      poses(f, j, 2) = 1.0f;
    }
  poses(1, 5, 0) = kNaN;
  C3dExportOptions o;
  o.fps = 30;
  o.input_up = UpAxis::kNegY;  // camera frame: y down
  const C3dPoints c = ReadC3d(PosesToC3d(poses, o), "p.c3d");
  ASSERT_EQ(c.points(), kNumJoints);
  EXPECT_EQ(c.units, "mm");
  EXPECT_EQ(c.labels[0], H36mJointNames()[0]);
  EXPECT_TRUE(std::isnan(c.xyz[(1 * kNumJoints + 5) * 3]));
  // -y up to z up: the file's z is -y of the input, in mm.
  EXPECT_NEAR(c.xyz[(2 * kNumJoints + 3) * 3 + 2], -1000.0 * 0.02, 1e-3);
}

}  // namespace
}  // namespace tripose
