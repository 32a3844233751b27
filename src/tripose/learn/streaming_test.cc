#include "tripose/learn/streaming.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include <torch/torch.h>

#include "tripose/core/error.h"
#include "tripose/core/joint_array.h"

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
