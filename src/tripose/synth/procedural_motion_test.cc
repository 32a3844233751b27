#include "tripose/synth/procedural_motion.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/skeleton.h"

namespace tripose {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

Eigen::Vector3d P(const JointArray& a, int64_t f, int j) { return {a(f, j, 0), a(f, j, 1), a(f, j, 2)}; }

MotionClip Make(const std::string& action, uint64_t seed, double seconds = 8.0) {
  ProceduralMotionOptions o;
  o.action = action;
  o.seed = seed;
  o.duration_s = seconds;
  o.fps = 50;
  return MakeProceduralMotion(o);
}

double MeanHorizontalSpeed(const JointArray& a, double fps) {
  double d = 0;
  for (int64_t f = 1; f < a.frames; ++f) d += (P(a, f, kHip) - P(a, f - 1, kHip)).head<2>().norm();
  return d * fps / static_cast<double>(a.frames - 1);
}

// Every action: the right frame count, finite values, a rigid skeleton with
// human bone lengths, the head above the pelvis above the ankles, the lower
// ankle never below ankle height and on it most of the time.
TEST(ProceduralMotion, EveryActionIsAPlausibleHuman) {
  for (const std::string& action : ProceduralActions()) {
    const MotionClip c = Make(action, 3);
    const JointArray& a = c.poses3d_world;
    ASSERT_EQ(a.frames, 400) << action;
    EXPECT_EQ(c.name, "builtin_" + action);
    for (float v : a.data) ASSERT_TRUE(std::isfinite(v)) << action;
    for (size_t b = 0; b < H36mBones().size(); ++b) {
      const auto [p, ch] = H36mBones()[b];
      const double l0 = (P(a, 0, p) - P(a, 0, ch)).norm();
      double worst = 0;
      for (int64_t f = 0; f < a.frames; ++f) worst = std::max(worst, std::abs((P(a, f, p) - P(a, f, ch)).norm() - l0));
      EXPECT_LT(worst, 1e-5) << action << " bone " << b;
      const double mean = H36mMeanBoneLengths()[b];
      EXPECT_GT(l0, 0.7 * mean) << action << " bone " << b;
      EXPECT_LT(l0, 1.35 * mean) << action << " bone " << b;
    }
    double lowest = 1e9;
    int on_ground = 0;
    for (int64_t f = 0; f < a.frames; ++f) {
      const double low = std::min(P(a, f, kLFoot).z(), P(a, f, kRFoot).z());
      lowest = std::min(lowest, low);
      EXPECT_GT(P(a, f, kHead).z(), P(a, f, kHip).z() + 0.2) << action << " frame " << f;
      EXPECT_GT(P(a, f, kHip).z(), low + 0.2) << action << " frame " << f;
      on_ground += low < lowest + 1e-4 || low < 0.11;
    }
    EXPECT_GT(lowest, 0.05) << action;
    EXPECT_LT(lowest, 0.10) << action;
    EXPECT_GT(on_ground, a.frames / 2) << action;
  }
}

TEST(ProceduralMotion, ActionsDoWhatTheySay) {
  const double walk = MeanHorizontalSpeed(Make("walk", 5).poses3d_world, 50);
  const double jog = MeanHorizontalSpeed(Make("jog", 5).poses3d_world, 50);
  const double squat_speed = MeanHorizontalSpeed(Make("squat", 5).poses3d_world, 50);
  std::printf("mean speed walk %.2f m/s, jog %.2f m/s, squat %.2f m/s\n", walk, jog, squat_speed);
  EXPECT_GT(walk, 0.8);
  EXPECT_LT(walk, 1.8);
  EXPECT_GT(jog, 1.9);
  EXPECT_LT(jog, 3.5);
  EXPECT_LT(squat_speed, 0.1);
  // Locomotion goes round in circles and stays in a capture volume.
  for (const char* a : {"walk", "jog", "turn", "mixed"}) {
    const JointArray p = Make(a, 9, 20).poses3d_world;
    double far = 0;
    for (int64_t f = 0; f < p.frames; ++f) far = std::max(far, (P(p, f, kHip) - P(p, 0, kHip)).head<2>().norm());
    EXPECT_LT(far, 7.0) << a;
  }
  // A long "mixed" take stays there too (it turns back beyond 1.5 m from its
  // start); without that, 200 s of it wandered 10 m and more from the start.
  for (uint64_t seed : {3, 4, 5}) {
    const JointArray p = Make("mixed", seed, 300).poses3d_world;
    double far = 0;
    for (int64_t f = 0; f < p.frames; ++f) far = std::max(far, (P(p, f, kHip) - P(p, 0, kHip)).head<2>().norm());
    EXPECT_LT(far, 4.0) << "seed " << seed;
  }
  // Jumps leave the ground; squats go down.
  auto pelvis_range = [](const JointArray& p) {
    double lo = 1e9, hi = -1e9;
    for (int64_t f = 0; f < p.frames; ++f) {
      lo = std::min<double>(lo, p(f, kHip, 2));
      hi = std::max<double>(hi, p(f, kHip, 2));
    }
    return hi - lo;
  };
  const JointArray jump = Make("jump", 2).poses3d_world;
  double max_low_ankle = 0;
  for (int64_t f = 0; f < jump.frames; ++f)
    max_low_ankle = std::max(max_low_ankle, std::min<double>(jump(f, kLFoot, 2), jump(f, kRFoot, 2)));
  EXPECT_GT(max_low_ankle, 0.15) << "both feet off the ground";
  EXPECT_GT(pelvis_range(Make("squat", 2).poses3d_world), 0.25);
  // Waving: one wrist above the head much of the time.
  const JointArray wave = Make("wave", 4).poses3d_world;
  int raised = 0;
  for (int64_t f = 0; f < wave.frames; ++f)
    raised += std::max(wave(f, kLWrist, 2), wave(f, kRWrist, 2)) > wave(f, kNeck, 2);
  EXPECT_GT(raised, wave.frames * 8 / 10);
  // Freestyle: in place, smooth, one foot well off the ground and a wrist
  // above the head some of the time, the trunk leaning over a wide range.
  const JointArray fs = Make("freestyle", 6, 20).poses3d_world;
  EXPECT_LT(MeanHorizontalSpeed(fs, 50), 0.1);
  int one_leg = 0, overhead = 0;
  double fastest = 0, lean_lo = 1e9, lean_hi = -1e9;
  for (int64_t f = 0; f < fs.frames; ++f) {
    one_leg += std::abs(fs(f, kLFoot, 2) - fs(f, kRFoot, 2)) > 0.25;
    overhead += std::max(fs(f, kLWrist, 2), fs(f, kRWrist, 2)) > fs(f, kHead, 2);
    const Eigen::Vector3d trunk = (P(fs, f, kThorax) - P(fs, f, kHip)).normalized();
    const double tilt = std::acos(std::clamp(trunk.z(), -1.0, 1.0));
    lean_lo = std::min(lean_lo, tilt);
    lean_hi = std::max(lean_hi, tilt);
    if (f > 0)
      for (int j = 0; j < kNumJoints; ++j) fastest = std::max(fastest, (P(fs, f, j) - P(fs, f - 1, j)).norm());
  }
  std::printf("freestyle: one leg %d, wrist overhead %d of %lld frames; trunk tilt %.0f-%.0f deg; fastest joint %.2f m/s\n",
              one_leg, overhead, static_cast<long long>(fs.frames), lean_lo / kDegToRad, lean_hi / kDegToRad,
              fastest * 50);
  EXPECT_GT(one_leg, fs.frames / 20);
  EXPECT_GT(overhead, fs.frames / 20);
  EXPECT_GT(lean_hi - lean_lo, 30 * kDegToRad);
  EXPECT_LT(fastest * 50, 8.0) << "m/s: keyframes are blended, not jumped to";
  // Turning: the hip line sweeps through more than a full turn in 8 s.
  const JointArray turn = Make("turn", 4).poses3d_world;
  double swept = 0;
  for (int64_t f = 1; f < turn.frames; ++f) {
    const Eigen::Vector3d a = P(turn, f - 1, kLHip) - P(turn, f - 1, kRHip), b = P(turn, f, kLHip) - P(turn, f, kRHip);
    swept += std::abs(std::atan2(a.x() * b.y() - a.y() * b.x(), a.head<2>().dot(b.head<2>())));
  }
  EXPECT_GT(swept, 2 * M_PI);
}

// Deterministic per seed; different seeds give different subjects.
TEST(ProceduralMotion, SeedsGiveVariedSubjects) {
  EXPECT_EQ(Make("mixed", 7, 4).poses3d_world.data, Make("mixed", 7, 4).poses3d_world.data);
  EXPECT_NE(Make("mixed", 7, 4).poses3d_world.data, Make("mixed", 8, 4).poses3d_world.data);
  double lo = 1e9, hi = 0, thigh_lo = 1e9, thigh_hi = 0;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    const JointArray a = Make("walk", seed, 1).poses3d_world;
    const double h = P(a, 0, kHead).z();
    const double thigh = (P(a, 0, kLHip) - P(a, 0, kLKnee)).norm();
    lo = std::min(lo, h);
    hi = std::max(hi, h);
    thigh_lo = std::min(thigh_lo, thigh);
    thigh_hi = std::max(thigh_hi, thigh);
  }
  std::printf("20 seeds: head height %.2f-%.2f m, thigh %.3f-%.3f m\n", lo, hi, thigh_lo, thigh_hi);
  EXPECT_GT(hi - lo, 0.15);
  EXPECT_GT(thigh_hi - thigh_lo, 0.04);
  ProceduralMotionOptions o;
  o.stature_m = 1.80;
  o.duration_s = 1;
  const JointArray tall = MakeProceduralMotion(o).poses3d_world;
  o.stature_m = 1.60;
  const JointArray small = MakeProceduralMotion(o).poses3d_world;
  EXPECT_NEAR(P(tall, 0, kHead).z() / P(small, 0, kHead).z(), 1.8 / 1.6, 0.03);
}

TEST(ProceduralMotion, BadOptionsThrow) {
  ProceduralMotionOptions o;
  o.action = "moonwalk";
  EXPECT_THROW(MakeProceduralMotion(o), Error);
  o.action = "walk";
  o.fps = 0;
  EXPECT_THROW(MakeProceduralMotion(o), Error);
  o.fps = 50;
  o.duration_s = -1;
  EXPECT_THROW(MakeProceduralMotion(o), Error);
}

}  // namespace
}  // namespace tripose
