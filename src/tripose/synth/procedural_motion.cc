#include "tripose/synth/procedural_motion.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <random>

#include <Eigen/Geometry>

#include "tripose/core/error.h"
#include "tripose/core/skeleton.h"

namespace tripose {

namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr double kTwoPi = 2.0 * M_PI;
constexpr double kGravity = 9.81;           // m/s^2
constexpr double kReferenceStature = 1.72;  // m, taken for the H36M mean bone lengths
constexpr int kLeft = 0, kRight = 1;

using Rng = std::mt19937_64;

double Uniform(Rng& rng, double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }
double Sign(Rng& rng) { return Uniform(rng, 0, 1) < 0.5 ? -1.0 : 1.0; }

double Smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

// Periodic Gaussian bump over the cycle fraction x in [0, 1).
double Bump(double x, double center, double width) {
  double d = x - center;
  d -= std::round(d);
  return std::exp(-0.5 * (d / width) * (d / width));
}

double Frac(double x) { return x - std::floor(x); }

// Joint angles (radians), flight height (m) and root velocity of one instant.
struct PoseParams {
  double lean = 0, twist = 0, side = 0, neck = 0;
  std::array<double, 2> hip_flex{}, hip_abd{}, knee{};
  std::array<double, 2> sh_flex{}, sh_abd{}, sh_rot{}, elbow{};
  double flight = 0;    // m above the ground rule
  double speed = 0;     // m/s along the heading
  double yaw_rate = 0;  // rad/s

  static constexpr int kAngles = 4 + 3 * 2 + 4 * 2;
  double* Angle(int i) {
    double* base[] = {&lean, &twist, &side, &neck};
    if (i < 4) return base[i];
    i -= 4;
    std::array<double, 2>* arrays[] = {&hip_flex, &hip_abd, &knee, &sh_flex, &sh_abd, &sh_rot, &elbow};
    return &(*arrays[i / 2])[i % 2];
  }
};

PoseParams Blend(PoseParams a, PoseParams b, double w) {
  PoseParams out = a;
  for (int i = 0; i < PoseParams::kAngles; ++i) *out.Angle(i) = (1 - w) * *a.Angle(i) + w * *b.Angle(i);
  out.flight = (1 - w) * a.flight + w * b.flight;
  out.speed = (1 - w) * a.speed + w * b.speed;
  out.yaw_rate = (1 - w) * a.yaw_rate + w * b.yaw_rate;
  return out;
}

struct Body {
  double hip_half, thigh, shank, spine, thorax, neck, head, shoulder, upper_arm, forearm, ankle_height;
};

Body MakeBody(double stature, Rng& rng) {
  const std::vector<double>& mean = H36mMeanBoneLengths();  // H36mBones() order
  const double s = stature / kReferenceStature;
  const double leg = 1 + Uniform(rng, -0.04, 0.04);
  const double trunk = 1 + Uniform(rng, -0.04, 0.04);
  auto jitter = [&] { return 1 + std::clamp(std::normal_distribution<double>(0, 0.03)(rng), -0.06, 0.06); };
  Body b;
  b.hip_half = s * mean[0] * jitter();
  b.thigh = s * leg * mean[1] * jitter();
  b.shank = s * leg * mean[2] * jitter();
  b.spine = s * trunk * mean[6] * jitter();
  b.thorax = s * trunk * mean[7] * jitter();
  b.neck = s * mean[8] * jitter();
  b.head = s * mean[9] * jitter();
  b.shoulder = s * mean[10] * jitter();
  b.upper_arm = s * mean[11] * jitter();
  b.forearm = s * mean[12] * jitter();
  b.ankle_height = 0.08 * s;
  return b;
}

// Per-subject habits shared by all actions.
struct Style {
  double freq = 1, arm_swing = 1, lean = 0, elbow = 0, amplitude = 1;
  int wave_arm = kLeft;
  // Smooth wobble: per angle, three sinusoids.
  std::array<std::array<double, 3>, PoseParams::kAngles> amp{}, freq_hz{}, phase{};

  double Wobble(int i, double t) const {
    double v = 0;
    for (int k = 0; k < 3; ++k) v += amp[i][k] * std::sin(kTwoPi * freq_hz[i][k] * t + phase[i][k]);
    return v;
  }
};

Style MakeStyle(Rng& rng) {
  Style st;
  st.freq = Uniform(rng, 0.92, 1.08);
  st.arm_swing = Uniform(rng, 0.6, 1.4);
  st.lean = Uniform(rng, -2, 5) * kDeg;
  st.elbow = Uniform(rng, 0, 15) * kDeg;
  st.amplitude = Uniform(rng, 0.9, 1.1);
  st.wave_arm = Uniform(rng, 0, 1) < 0.5 ? kLeft : kRight;
  for (int i = 0; i < PoseParams::kAngles; ++i)
    for (int k = 0; k < 3; ++k) {
      st.amp[i][k] = Uniform(rng, 0.5, 1.5) * kDeg;
      st.freq_hz[i][k] = Uniform(rng, 0.1, 0.7);
      st.phase[i][k] = Uniform(rng, 0, kTwoPi);
    }
  return st;
}

class Action {
 public:
  virtual ~Action() = default;
  virtual PoseParams At(double t) const = 0;  // t: seconds since the action started
};

// Relaxed standing pose.
PoseParams Standing(const Style& st) {
  PoseParams p;
  p.lean = 2 * kDeg + st.lean;
  p.neck = 0;
  for (int s = 0; s < 2; ++s) {
    p.hip_flex[s] = 2 * kDeg;
    p.hip_abd[s] = 3 * kDeg;
    p.knee[s] = 4 * kDeg;
    p.sh_flex[s] = 4 * kDeg;
    p.sh_abd[s] = 8 * kDeg;
    p.elbow[s] = 12 * kDeg + st.elbow;
  }
  return p;
}

// Walking, jogging and turning in place share the gait cycle: phase x in
// [0,1) per stride, heel strike of the left leg at x = 0 (hip most flexed).
struct GaitShape {
  double speed;        // m/s
  double stride_hz;    // strides per second
  double hip_amp;      // rad
  double hip_bias;     // rad
  double knee_stance;  // rad, loading bump
  double knee_swing;   // rad, swing peak
  double knee_base;    // rad
  double arm_amp;      // rad
  double elbow_base;   // rad
  double lean;         // rad
  double flight;       // m, peak of the two flight bumps per stride (jog)
  double yaw_rate;     // rad/s
  double yaw_flip_s;   // s, reverse the turn direction every this (0 = never)
};

class Gait : public Action {
 public:
  Gait(const GaitShape& g, const Style& st, double phase0) : g_(g), st_(st), phase0_(phase0) {}

  PoseParams At(double t) const override {
    PoseParams p = Standing(st_);
    const double x0 = Frac(phase0_ + g_.stride_hz * st_.freq * t);
    for (int s = 0; s < 2; ++s) {
      const double x = Frac(x0 + 0.5 * s);
      const double c = std::cos(kTwoPi * x);
      p.hip_flex[s] = g_.hip_bias + g_.hip_amp * st_.amplitude * c;
      p.hip_abd[s] = 2 * kDeg;
      p.knee[s] = g_.knee_base + g_.knee_stance * Bump(x, 0.12, 0.07) + g_.knee_swing * Bump(x, 0.72, 0.11);
      // Arms swing against the leg of the same side.
      p.sh_flex[s] = 6 * kDeg - g_.arm_amp * st_.arm_swing * c;
      p.sh_abd[s] = 10 * kDeg;
      p.elbow[s] = g_.elbow_base + st_.elbow + 0.4 * std::max(0.0, -g_.arm_amp * st_.arm_swing * c);
    }
    const double cl = std::cos(kTwoPi * x0);
    p.lean = g_.lean + st_.lean;
    p.twist = 6 * kDeg * cl;  // thorax turns with the forward arm
    p.side = 2 * kDeg * std::sin(kTwoPi * x0);
    p.flight = g_.flight * (Bump(2 * x0, 0.45, 0.08));  // two flights per stride
    p.speed = g_.speed;
    double dir = 1;
    if (g_.yaw_flip_s > 0) dir = std::cos(M_PI * t / g_.yaw_flip_s) >= 0 ? 1 : -1;
    p.yaw_rate = g_.yaw_rate * dir;
    return p;
  }

 private:
  GaitShape g_;
  Style st_;
  double phase0_;
};

std::unique_ptr<Action> MakeWalk(const Body& b, const Style& st, Rng& rng) {
  GaitShape g{};
  g.speed = Uniform(rng, 0.9, 1.6);
  g.stride_hz = 0.9 * std::sqrt(g.speed / 1.3);
  const double step = g.speed / (2 * g.stride_hz * st.freq);
  g.hip_amp = std::asin(std::min(0.7, step / (2 * (b.thigh + b.shank))));
  g.hip_bias = 5 * kDeg;
  g.knee_stance = Uniform(rng, 8, 18) * kDeg;
  g.knee_swing = Uniform(rng, 50, 65) * kDeg;
  g.knee_base = 4 * kDeg;
  g.arm_amp = Uniform(rng, 12, 22) * kDeg;
  g.elbow_base = 15 * kDeg;
  g.lean = Uniform(rng, 2, 6) * kDeg;
  const double radius = Uniform(rng, 1.2, 2.0);
  g.yaw_rate = Sign(rng) * g.speed / radius;
  return std::make_unique<Gait>(g, st, Uniform(rng, 0, 1));
}

std::unique_ptr<Action> MakeJog(const Body& b, const Style& st, Rng& rng) {
  GaitShape g{};
  g.speed = Uniform(rng, 2.0, 3.2);
  g.stride_hz = Uniform(rng, 1.3, 1.5);
  const double step = g.speed / (2 * g.stride_hz * st.freq);
  g.hip_amp = std::min(35 * kDeg, std::asin(std::min(0.8, 0.8 * step / (2 * (b.thigh + b.shank)))));
  g.hip_bias = 12 * kDeg;
  g.knee_stance = Uniform(rng, 25, 40) * kDeg;
  g.knee_swing = Uniform(rng, 85, 110) * kDeg;
  g.knee_base = 10 * kDeg;
  g.arm_amp = Uniform(rng, 25, 40) * kDeg;
  g.elbow_base = Uniform(rng, 75, 95) * kDeg;
  g.lean = Uniform(rng, 7, 12) * kDeg;
  g.flight = Uniform(rng, 0.03, 0.07);
  const double radius = Uniform(rng, 1.5, 2.2);
  g.yaw_rate = Sign(rng) * g.speed / radius;
  return std::make_unique<Gait>(g, st, Uniform(rng, 0, 1));
}

std::unique_ptr<Action> MakeTurn(const Body&, const Style& st, Rng& rng) {
  GaitShape g{};
  g.speed = Uniform(rng, 0.05, 0.3);
  g.stride_hz = Uniform(rng, 0.9, 1.1);
  g.hip_amp = Uniform(rng, 6, 10) * kDeg;
  g.hip_bias = 8 * kDeg;
  g.knee_stance = 8 * kDeg;
  g.knee_swing = Uniform(rng, 35, 50) * kDeg;
  g.knee_base = 5 * kDeg;
  g.arm_amp = Uniform(rng, 4, 10) * kDeg;
  g.elbow_base = 20 * kDeg;
  g.lean = 3 * kDeg;
  g.yaw_rate = Sign(rng) * Uniform(rng, 50, 110) * kDeg;
  g.yaw_flip_s = Uniform(rng, 2.0, 4.0);
  return std::make_unique<Gait>(g, st, Uniform(rng, 0, 1));
}

class Jump : public Action {
 public:
  Jump(const Style& st, Rng& rng) : st_(st) {
    period_ = Uniform(rng, 1.7, 2.3);
    height_ = Uniform(rng, 0.15, 0.40);
    flight_s_ = 2 * std::sqrt(2 * height_ / kGravity);
    forward_ = Uniform(rng, 0, 1) < 0.5 ? 0.0 : Uniform(rng, 0.8, 1.8);
    crouch_hip_ = Uniform(rng, 55, 75) * kDeg;
    crouch_knee_ = Uniform(rng, 85, 110) * kDeg;
    arm_up_ = Uniform(rng, 120, 170) * kDeg;
    turn_ = Uniform(rng, 0, 1) < 0.3 ? Sign(rng) * Uniform(rng, 90, 180) * kDeg / flight_s_ : 0.0;
    t0_ = Uniform(rng, 0, period_);
  }

  PoseParams At(double t) const override {
    const double tau = std::fmod(t + t0_, period_);
    // Timeline: stand, crouch (0.45 s), push (0.15 s), flight, land (0.15 s), recover (0.4 s).
    const double t_crouch = 0.2, t_push = t_crouch + 0.45, t_off = t_push + 0.15;
    const double t_land = t_off + flight_s_, t_absorb = t_land + 0.15, t_up = t_absorb + 0.4;
    double crouch = 0, flight = 0, arms = 0, tuck = 0;
    if (tau < t_crouch) {
    } else if (tau < t_push) {
      crouch = Smoothstep((tau - t_crouch) / (t_push - t_crouch));
      arms = -crouch;  // arms swing back
    } else if (tau < t_off) {
      const double u = (tau - t_push) / (t_off - t_push);
      crouch = 1 - Smoothstep(u);
      arms = -1 + 2 * Smoothstep(u);
    } else if (tau < t_land) {
      const double u = (tau - t_off) / flight_s_;
      flight = 4 * height_ * u * (1 - u);
      tuck = std::sin(M_PI * u);
      arms = 1 - 0.5 * u;
    } else if (tau < t_absorb) {
      crouch = 0.6 * Smoothstep((tau - t_land) / (t_absorb - t_land));
      arms = 0.5 - 0.5 * Smoothstep((tau - t_land) / (t_absorb - t_land));
    } else if (tau < t_up) {
      crouch = 0.6 * (1 - Smoothstep((tau - t_absorb) / (t_up - t_absorb)));
    }
    PoseParams p = Standing(st_);
    for (int s = 0; s < 2; ++s) {
      p.hip_flex[s] = 2 * kDeg + crouch_hip_ * crouch + 25 * kDeg * tuck;
      p.knee[s] = 4 * kDeg + crouch_knee_ * crouch + 40 * kDeg * tuck;
      p.hip_abd[s] = 5 * kDeg;
      p.sh_flex[s] = arms >= 0 ? arms * arm_up_ : arms * 45 * kDeg;
      p.sh_abd[s] = 10 * kDeg + 10 * kDeg * std::abs(arms);
      p.elbow[s] = 15 * kDeg + st_.elbow;
    }
    p.lean = st_.lean + 3 * kDeg + 35 * kDeg * crouch;
    p.neck = -15 * kDeg * crouch;  // look ahead while bent
    p.flight = flight;
    const bool airborne = tau >= t_off && tau < t_land;
    p.speed = airborne ? forward_ : 0.0;
    p.yaw_rate = airborne ? turn_ : 0.0;
    return p;
  }

 private:
  Style st_;
  double period_, height_, flight_s_, forward_, crouch_hip_, crouch_knee_, arm_up_, turn_, t0_;
};

class Squat : public Action {
 public:
  Squat(const Style& st, Rng& rng) : st_(st) {
    period_ = Uniform(rng, 2.4, 4.0);
    hip_ = Uniform(rng, 85, 115) * kDeg;
    knee_ = Uniform(rng, 105, 130) * kDeg;
    arms_forward_ = Uniform(rng, 0, 1) < 0.6;
    t0_ = Uniform(rng, 0, period_);
  }
  PoseParams At(double t) const override {
    const double d = 0.5 - 0.5 * std::cos(kTwoPi * (t + t0_) / period_);
    PoseParams p = Standing(st_);
    for (int s = 0; s < 2; ++s) {
      p.hip_flex[s] = 2 * kDeg + hip_ * d;
      p.knee[s] = 4 * kDeg + knee_ * d;
      p.hip_abd[s] = 4 * kDeg + 8 * kDeg * d;
      if (arms_forward_) {
        p.sh_flex[s] = 4 * kDeg + 80 * kDeg * d;
        p.elbow[s] = 12 * kDeg + st_.elbow * (1 - d);
      } else {  // hands on hips
        p.sh_abd[s] = 35 * kDeg;
        p.sh_flex[s] = -10 * kDeg;
        p.elbow[s] = 100 * kDeg;
        p.sh_rot[s] = 60 * kDeg;
      }
    }
    p.lean = st_.lean + 3 * kDeg + 40 * kDeg * d;
    p.neck = -20 * kDeg * d;
    return p;
  }

 private:
  Style st_;
  double period_, hip_, knee_, t0_;
  bool arms_forward_;
};

class Wave : public Action {
 public:
  Wave(const Style& st, Rng& rng) : st_(st) {
    freq_ = Uniform(rng, 1.5, 2.5);
    abd_ = Uniform(rng, 120, 150) * kDeg;
    shift_hz_ = Uniform(rng, 0.15, 0.35);
    both_ = Uniform(rng, 0, 1) < 0.2;
    t0_ = Uniform(rng, 0, 10);
  }
  PoseParams At(double t) const override {
    t += t0_;
    PoseParams p = Standing(st_);
    const int a = st_.wave_arm;
    for (int s = 0; s < 2; ++s) {
      if (s != a && !both_) continue;
      p.sh_abd[s] = abd_;
      p.sh_flex[s] = 15 * kDeg;
      p.sh_rot[s] = 90 * kDeg;
      p.elbow[s] = 45 * kDeg + 25 * kDeg * std::sin(kTwoPi * freq_ * t);
    }
    // Weight shifts from foot to foot.
    const double w = std::sin(kTwoPi * shift_hz_ * t);
    p.side = 3 * kDeg * w;
    p.hip_abd[kLeft] = 3 * kDeg + 3 * kDeg * w;
    p.hip_abd[kRight] = 3 * kDeg - 3 * kDeg * w;
    p.knee[kLeft] = 4 * kDeg + 6 * kDeg * std::max(0.0, -w);
    p.knee[kRight] = 4 * kDeg + 6 * kDeg * std::max(0.0, w);
    return p;
  }

 private:
  Style st_;
  double freq_, abd_, shift_hz_, t0_;
  bool both_;
};

// Free exploration of the joint ranges: every `period_` seconds a new
// target pose drawn uniformly within anatomical ranges, reached by a
// smoothstep from the previous one (no locomotion). With probability 0.35 a
// keyframe stands on one leg (the other leg free: hip flexion up to 100 deg,
// abduction up to 50, knee up to 120); otherwise both legs carry the weight
// (moderate flexion, the knees alike). Arms and trunk are independent of the
// legs. The poses a detector sees in sport, rehabilitation and dance trials
// (raised legs, arms overhead, leaning and twisting) without any one script.
class Freestyle : public Action {
 public:
  Freestyle(const Style& st, Rng& rng) : st_(st) {
    period_ = Uniform(rng, 0.9, 1.6);
    seed_ = rng();
  }
  PoseParams At(double t) const override {
    const double u = std::max(0.0, t) / period_;
    const int64_t k = static_cast<int64_t>(std::floor(u));
    return Blend(Key(k), Key(k + 1), Smoothstep(u - static_cast<double>(k)));
  }

 private:
  // Keyframe k depends only on (seed, k), so At() needs no state.
  PoseParams Key(int64_t k) const {
    Rng r(seed_ ^ (static_cast<uint64_t>(k) * 0x9E3779B97F4A7C15ull + 0x2545F4914F6CDD1Dull));
    PoseParams p = Standing(st_);
    p.lean = Uniform(r, -15, 50) * kDeg;
    p.twist = Uniform(r, -35, 35) * kDeg;
    p.side = Uniform(r, -20, 20) * kDeg;
    p.neck = Uniform(r, -25, 25) * kDeg;
    const bool one_leg = Uniform(r, 0, 1) < 0.35;
    const int free_leg = Uniform(r, 0, 1) < 0.5 ? kLeft : kRight;
    const double knees = Uniform(r, 0, 55) * kDeg;
    for (int s = 0; s < 2; ++s) {
      if (one_leg && s == free_leg) {
        p.hip_flex[s] = Uniform(r, -20, 100) * kDeg;
        p.hip_abd[s] = Uniform(r, 0, 50) * kDeg;
        p.knee[s] = Uniform(r, 0, 120) * kDeg;
      } else if (one_leg) {  // the standing leg
        p.hip_flex[s] = Uniform(r, -5, 15) * kDeg;
        p.hip_abd[s] = Uniform(r, 0, 10) * kDeg;
        p.knee[s] = Uniform(r, 0, 20) * kDeg;
      } else {
        p.hip_flex[s] = knees * 0.8 + Uniform(r, -15, 25) * kDeg;
        p.hip_abd[s] = Uniform(r, -5, 30) * kDeg;
        p.knee[s] = knees + Uniform(r, 0, 10) * kDeg;
      }
      p.sh_flex[s] = Uniform(r, -40, 170) * kDeg;
      p.sh_abd[s] = Uniform(r, 0, 150) * kDeg;
      p.sh_rot[s] = Uniform(r, -30, 90) * kDeg;
      p.elbow[s] = Uniform(r, 0, 140) * kDeg;
    }
    return p;
  }

  Style st_;
  double period_;
  uint64_t seed_;
};

std::unique_ptr<Action> MakeAction(const std::string& name, const Body& b, const Style& st, Rng& rng) {
  if (name == "walk") return MakeWalk(b, st, rng);
  if (name == "jog") return MakeJog(b, st, rng);
  if (name == "turn") return MakeTurn(b, st, rng);
  if (name == "jump") return std::make_unique<Jump>(st, rng);
  if (name == "squat") return std::make_unique<Squat>(st, rng);
  if (name == "wave") return std::make_unique<Wave>(st, rng);
  if (name == "freestyle") return std::make_unique<Freestyle>(st, rng);
  TRIPOSE_FAIL("unknown procedural action '" << name << "'");
}

Eigen::Vector3d Rotate(const Eigen::Vector3d& axis, double angle, const Eigen::Vector3d& v) {
  return Eigen::AngleAxisd(angle, axis.normalized()) * v;
}

// Forward kinematics of the H36M tree from the angles; pelvis at `pelvis_xy`
// on the ground rule. Writes 17 joints to `out`.
void PoseToJoints(const Body& b, const PoseParams& p, double heading, const Eigen::Vector2d& pelvis_xy,
                  Eigen::Vector3d* out) {
  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  // Pelvis turns half as much as the thorax, the other way.
  const double pelvis_yaw = heading - 0.5 * p.twist;
  const Eigen::Vector3d fp(std::cos(pelvis_yaw), std::sin(pelvis_yaw), 0), lp(-fp.y(), fp.x(), 0);
  Eigen::Vector3d j[kNumJoints];
  j[kHip] = Eigen::Vector3d::Zero();
  j[kLHip] = lp * b.hip_half;
  j[kRHip] = -lp * b.hip_half;
  const int hip_of[2] = {kLHip, kRHip}, knee_of[2] = {kLKnee, kRKnee}, foot_of[2] = {kLFoot, kRFoot};
  for (int s = 0; s < 2; ++s) {
    const double side = s == kLeft ? 1 : -1;
    const Eigen::Vector3d thigh = Rotate(side * fp, p.hip_abd[s], Rotate(-lp, p.hip_flex[s], -up));
    const Eigen::Vector3d hinge = Rotate(side * fp, p.hip_abd[s], lp);
    const Eigen::Vector3d shank = Rotate(hinge, p.knee[s], thigh);
    j[knee_of[s]] = j[hip_of[s]] + b.thigh * thigh;
    j[foot_of[s]] = j[knee_of[s]] + b.shank * shank;
  }
  // Trunk: yaw (heading + twist), forward lean, side bend; the lower spine
  // takes half the lean.
  auto trunk_rot = [&](double lean_share) {
    return Eigen::Matrix3d(Eigen::AngleAxisd(heading + p.twist * lean_share, up) *
                           Eigen::AngleAxisd(p.lean * lean_share, Eigen::Vector3d::UnitY()) *
                           Eigen::AngleAxisd(p.side * lean_share, Eigen::Vector3d::UnitX()));
  };
  const Eigen::Matrix3d r_low = trunk_rot(0.5), r_up = trunk_rot(1.0);
  j[kSpine] = r_low * (up * b.spine);
  j[kThorax] = j[kSpine] + r_up * (up * b.thorax);
  const Eigen::Matrix3d r_neck =
      r_up * Eigen::Matrix3d(Eigen::AngleAxisd(p.neck + 20 * kDeg, Eigen::Vector3d::UnitY()));
  const Eigen::Matrix3d r_head = r_up * Eigen::Matrix3d(Eigen::AngleAxisd(p.neck - 8 * kDeg, Eigen::Vector3d::UnitY()));
  j[kNeck] = j[kThorax] + r_neck * (up * b.neck);
  j[kHead] = j[kNeck] + r_head * (up * b.head);
  const Eigen::Vector3d ft = r_up.col(0), lt = r_up.col(1), ut = r_up.col(2);
  const double drop = 12 * kDeg;  // shoulders sit a little below the thorax joint
  const int sh_of[2] = {kLShoulder, kRShoulder}, el_of[2] = {kLElbow, kRElbow}, wr_of[2] = {kLWrist, kRWrist};
  for (int s = 0; s < 2; ++s) {
    const double side = s == kLeft ? 1 : -1;
    j[sh_of[s]] = j[kThorax] + b.shoulder * (side * std::cos(drop) * lt - std::sin(drop) * ut);
    const Eigen::Vector3d d1 = Rotate(-lt, p.sh_flex[s], -ut);
    const Eigen::Vector3d h1 = -lt;
    const Eigen::Vector3d d2 = Rotate(side * ft, p.sh_abd[s], d1);
    const Eigen::Vector3d h2 = Rotate(side * ft, p.sh_abd[s], h1);
    const Eigen::Vector3d h3 = Rotate(d2, -side * p.sh_rot[s], h2);
    const Eigen::Vector3d fore = Rotate(h3, p.elbow[s], d2);
    j[el_of[s]] = j[sh_of[s]] + b.upper_arm * d2;
    j[wr_of[s]] = j[el_of[s]] + b.forearm * fore;
  }
  // Ground rule: the lower ankle at ankle height, plus the flight height.
  const double low = std::min(j[kLFoot].z(), j[kRFoot].z());
  const Eigen::Vector3d pelvis(pelvis_xy.x(), pelvis_xy.y(), b.ankle_height - low + p.flight);
  for (int k = 0; k < kNumJoints; ++k) out[k] = pelvis + j[k];
}

}  // namespace

const std::vector<std::string>& ProceduralActions() {
  static const std::vector<std::string> actions = {"walk", "jog", "jump", "turn", "squat", "wave", "freestyle", "mixed"};
  return actions;
}

void ProceduralMotionOptions::Check() const {
  const auto& a = ProceduralActions();
  std::string known;
  for (const auto& s : a) known += (known.empty() ? "" : ", ") + s;
  TRIPOSE_CHECK(std::find(a.begin(), a.end(), action) != a.end(),
                "procedural motion: unknown action '" << action << "' (known: " << known << ")");
  TRIPOSE_CHECK(duration_s > 0 && duration_s <= 3600,
                "procedural motion: duration must be in (0, 3600] s, got " << duration_s);
  TRIPOSE_CHECK(fps > 0 && fps <= 1000, "procedural motion: fps must be in (0, 1000], got " << fps);
  TRIPOSE_CHECK(stature_m == 0 || (stature_m >= 1.0 && stature_m <= 2.3),
                "procedural motion: stature must be 0 (random) or 1.0-2.3 m, got " << stature_m);
}

MotionClip MakeProceduralMotion(const ProceduralMotionOptions& o) {
  o.Check();
  Rng rng(o.seed * 0x9E3779B97F4A7C15ull + 0x1234567ull);
  const double stature = o.stature_m > 0 ? o.stature_m : Uniform(rng, 1.55, 1.92);
  const Body body = MakeBody(stature, rng);
  const Style style = MakeStyle(rng);
  const int64_t frames = std::max<int64_t>(1, std::llround(o.duration_s * o.fps));
  const double dt = 1.0 / o.fps;

  // Segments: one for a plain action, several for "mixed".
  struct Segment {
    double start;
    std::unique_ptr<Action> action;
    std::string name;
  };
  std::vector<Segment> segments;
  if (o.action == "mixed") {
    const std::vector<std::string> pool = {"walk", "jog", "jump", "turn", "squat", "wave"};
    double t = 0;
    std::string last;
    while (t < o.duration_s) {
      std::string name;
      do {
        name = pool[std::uniform_int_distribution<size_t>(0, pool.size() - 1)(rng)];
      } while (name == last);
      segments.push_back({t, MakeAction(name, body, style, rng), name});
      last = name;
      t += Uniform(rng, 3.0, 6.0);
    }
  } else {
    segments.push_back({0.0, MakeAction(o.action, body, style, rng), o.action});
  }
  constexpr double kFade = 0.6;        // s
  constexpr double kHomeRadius = 1.5;  // m from the start before "mixed" turns back
  constexpr double kHomeRate = 3.0;    // rad/s at most

  MotionClip clip;
  clip.name = "builtin_" + o.action;
  clip.fps = o.fps;
  clip.poses3d_world = JointArray(frames, kNumJoints, 3);
  double heading = Uniform(rng, -M_PI, M_PI);
  Eigen::Vector2d xy(0, 0);
  size_t seg = 0;
  Eigen::Vector3d joints[kNumJoints];
  for (int64_t f = 0; f < frames; ++f) {
    const double t = f * dt;
    while (seg + 1 < segments.size() && t >= segments[seg + 1].start) ++seg;
    PoseParams p = segments[seg].action->At(t - segments[seg].start);
    if (seg > 0 && t - segments[seg].start < kFade) {
      const PoseParams prev = segments[seg - 1].action->At(t - segments[seg - 1].start);
      p = Blend(prev, p, Smoothstep((t - segments[seg].start) / kFade));
    }
    for (int i = 0; i < PoseParams::kAngles; ++i) *p.Angle(i) += style.Wobble(i, t);
    for (int s = 0; s < 2; ++s) {
      p.knee[s] = std::max(0.0, p.knee[s]);
      p.elbow[s] = std::clamp(p.elbow[s], 0.0, 150 * kDeg);
    }
    PoseToJoints(body, p, heading, xy, joints);
    for (int k = 0; k < kNumJoints; ++k)
      for (int c = 0; c < 3; ++c) clip.poses3d_world(f, k, c) = static_cast<float>(joints[k][c]);
    // "mixed" strings segments together, and the turns between them would
    // walk a long take out of any rig (a 200 s take left every camera of the
    // H36M rig for most of its frames). Beyond kHomeRadius from the start
    // its own turning gives way, over 0.5 m, to a turn back towards the
    // start of up to kHomeRate.
    double yaw_rate = p.yaw_rate;
    if (o.action == "mixed" && xy.norm() > kHomeRadius) {
      const double want = std::atan2(-xy.y(), -xy.x());
      const double err = std::remainder(want - heading, 2 * M_PI);
      const double gain = std::min(1.0, (xy.norm() - kHomeRadius) / 0.5);
      yaw_rate = (1 - gain) * yaw_rate + gain * std::clamp(3.0 * err, -kHomeRate, kHomeRate);
    }
    heading += yaw_rate * dt;
    xy += p.speed * dt * Eigen::Vector2d(std::cos(heading), std::sin(heading));
  }
  std::string names;
  for (const Segment& s : segments) names += (names.empty() ? "" : ",") + s.name;
  clip.source = "procedural " + o.action + " (seed " + std::to_string(o.seed) + ", stature " +
                std::to_string(stature).substr(0, 4) + " m, " + std::to_string(frames) + " frames at " +
                std::to_string(o.fps).substr(0, 5) + " fps; segments " + names + ")";
  return clip;
}

}  // namespace tripose
