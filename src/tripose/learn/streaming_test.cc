#include "tripose/learn/streaming.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include <torch/torch.h>

#include "tripose/core/error.h"
#include "tripose/core/joint_array.h"
#include "tripose/core/skeleton.h"
#include "tripose/learn/trainer.h"

namespace tripose {
namespace {

LoadedLifter RandomLifter(const LifterSpec& spec, uint64_t seed) {
  torch::manual_seed(seed);
  LoadedLifter l;
  l.options.model = spec;
  l.model = MakeLifter(spec);
  l.model->eval();
  return l;
}

// A walking-ish 2D sequence in pixels with some missing joints and a frame
// with none.
JointArray Sequence(int64_t frames) {
  std::mt19937 rng(7);
  std::normal_distribution<float> n(0.f, 1.f);
  JointArray a(frames, kNumJoints, 3);
  for (int64_t f = 0; f < frames; ++f)
    for (int j = 0; j < kNumJoints; ++j) {
      float* p = a.at(f, j);
      p[0] = 640 + 3.f * f + 60.f * std::sin(0.7f * j + 0.1f * f) + n(rng);
      p[1] = 360 + 150.f * std::cos(0.5f * j) + n(rng);
      p[2] = 0.5f + 0.5f * std::abs(std::sin(0.3f * j + f));
    }
  for (int k = 0; k < 3; ++k) a.at(5, 3)[k] = std::numeric_limits<float>::quiet_NaN();
  a.at(9, 0)[2] = 0;  // the root missing in one frame
  for (int j = 0; j < kNumJoints; ++j) a.at(17, j)[2] = 0;  // a frame without any joint
  return a;
}

// Streaming gives the offline causal outputs, one Push per frame.
TEST(StreamingLifter, EqualsTheOfflineCausalLifter) {
  for (int64_t window : {int64_t{9}, int64_t{1}}) {
    for (LifterInputNorm norm : {LifterInputNorm::kFrame, LifterInputNorm::kWidth}) {
      SCOPED_TRACE("window " + std::to_string(window) + " norm " + LifterInputNormName(norm));
      LifterSpec spec;
      spec.kind = window == 1 ? LifterKind::kSingle : LifterKind::kGru;
      spec.window = window;
      spec.hidden = 24;
      spec.num_blocks = 1;
      spec.causal = true;
      spec.input = norm;
      spec.confidence = norm == LifterInputNorm::kFrame;
      const LoadedLifter l = RandomLifter(spec, 11);
      const JointArray kp = Sequence(30);
      const LiftResult off = LiftSequence(l, kp, 1280, 720);
      StreamingLifter live(l, 1280, 720);
      float pose[kNumJoints * 3];
      double worst = 0;
      for (int64_t f = 0; f < kp.frames; ++f) {
        live.Push(kp.at(f, 0), pose);
        for (int k = 0; k < kNumJoints * 3; ++k) {
          const float want = off.pose3d_cam.data[f * kNumJoints * 3 + k];
          if (std::isnan(want)) {
            EXPECT_TRUE(std::isnan(pose[k])) << "frame " << f;
            continue;
          }
          ASSERT_TRUE(std::isfinite(pose[k])) << "frame " << f;
          worst = std::max(worst, static_cast<double>(std::abs(pose[k] - want)));
        }
      }
      EXPECT_EQ(live.frames(), 30);
      EXPECT_LT(worst, 1e-5);
      std::printf("window %lld, %s: max |streaming - offline| = %.2g m\n", static_cast<long long>(window),
                  LifterInputNormName(norm).c_str(), worst);
      // After Reset, the stream starts again as at frame 0.
      live.Reset();
      live.Push(kp.at(0, 0), pose);
      EXPECT_NEAR(pose[5], off.pose3d_cam.data[5], 1e-5);
    }
  }
}

// The joint order with left and right exchanged.
std::vector<int> LeftRightSwapped() {
  std::vector<int> perm(kNumJoints);
  for (int j = 0; j < kNumJoints; ++j) perm[j] = j;
  for (auto [a, b] : H36mLeftRightPairs()) {
    perm[a] = b;
    perm[b] = a;
  }
  return perm;
}

// The mirror image of a pixel sequence of a width-W image: x -> W - x, left
// and right joints exchanged (what the lifter's normalised x -> -x is).
JointArray MirrorPixels(const JointArray& kp, int width) {
  JointArray m = kp;
  const std::vector<int> perm = LeftRightSwapped();
  for (int64_t f = 0; f < kp.frames; ++f)
    for (int j = 0; j < kNumJoints; ++j) {
      const float* src = kp.at(f, perm[j]);
      float* dst = m.at(f, j);
      dst[0] = width - src[0];
      dst[1] = src[1];
      dst[2] = src[2];
    }
  return m;
}

// A 3D prediction mirrored back: x -> -x, left and right exchanged.
std::vector<float> Mirror3d(const JointArray& p) {
  std::vector<float> out(p.data.size());
  const std::vector<int> perm = LeftRightSwapped();
  for (int64_t f = 0; f < p.frames; ++f)
    for (int j = 0; j < kNumJoints; ++j)
      for (int k = 0; k < 3; ++k)
        out[(f * kNumJoints + j) * 3 + k] = (k == 0 ? -1.f : 1.f) * p(f, perm[j], k);
  return out;
}

// Test-time flip: the average of the lift and of the mirrored input's lift
// mirrored back; so the flip-tested lifter is exactly mirror-equivariant.
TEST(LiftSequence, FlipTestAveragesTheLiftAndTheMirroredLift) {
  for (LifterInputNorm norm : {LifterInputNorm::kFrame, LifterInputNorm::kWidth}) {
    SCOPED_TRACE("norm " + LifterInputNormName(norm));
    LifterSpec spec;
    spec.window = 9;
    spec.hidden = 24;
    spec.num_blocks = 1;
    spec.input = norm;
    spec.confidence = norm == LifterInputNorm::kFrame;
    const LoadedLifter l = RandomLifter(spec, 5);
    const JointArray kp = Sequence(30), mk = MirrorPixels(kp, 1280);
    LiftOptions plain, flip;
    plain.batch = 7;  // several batches
    flip.batch = 7;
    flip.flip_test = true;
    const LiftResult a = LiftSequence(l, kp, 1280, 720, plain);
    const LiftResult b = LiftSequence(l, mk, 1280, 720, plain);
    const LiftResult t = LiftSequence(l, kp, 1280, 720, flip);
    const LiftResult tm = LiftSequence(l, mk, 1280, 720, flip);
    EXPECT_EQ(t.frames_without_2d, 1);
    const std::vector<float> mb = Mirror3d(b.pose3d_cam), mtm = Mirror3d(tm.pose3d_cam);
    double worst_avg = 0, worst_equiv = 0, changed = 0;
    for (size_t k = 0; k < t.pose3d_cam.data.size(); ++k) {
      const float v = t.pose3d_cam.data[k];
      if (std::isnan(a.pose3d_cam.data[k])) {
        EXPECT_TRUE(std::isnan(v)) << k;
        continue;
      }
      ASSERT_TRUE(std::isfinite(v)) << k;
      worst_avg = std::max(worst_avg, std::abs(v - 0.5 * (a.pose3d_cam.data[k] + mb[k])));
      worst_equiv = std::max(worst_equiv, static_cast<double>(std::abs(v - mtm[k])));
      changed = std::max(changed, static_cast<double>(std::abs(v - a.pose3d_cam.data[k])));
    }
    EXPECT_LT(worst_avg, 1e-5);
    EXPECT_LT(worst_equiv, 1e-5);
    EXPECT_GT(changed, 1e-3);  // a random lifter is not mirror-symmetric: the flip changes the poses
    std::printf("%s: |flip - (lift + mirrored lift) / 2| <= %.2g m, |flip(mirror) - mirror(flip)| <= %.2g m, "
                "flip moved the poses by up to %.3f m\n",
                LifterInputNormName(norm).c_str(), worst_avg, worst_equiv, changed);
  }
}

TEST(StreamingLifter, RefusesModelsThatLookAheadOrScaleByTheWindow) {
  LifterSpec spec;
  spec.hidden = 8;
  spec.window = 5;
  spec.input = LifterInputNorm::kFrame;
  spec.causal = false;
  try {
    StreamingLifter s(RandomLifter(spec, 1), 640, 480);
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--causal"), std::string::npos) << e.what();
  }
  spec.causal = true;
  spec.input = LifterInputNorm::kRoot;
  EXPECT_THROW(StreamingLifter(RandomLifter(spec, 1), 640, 480), Error);
  spec.input = LifterInputNorm::kFrame;
  spec.kind = LifterKind::kTcn;
  spec.window = 9;
  EXPECT_THROW(StreamingLifter(RandomLifter(spec, 1), 640, 480), Error);
}

}  // namespace
}  // namespace tripose
