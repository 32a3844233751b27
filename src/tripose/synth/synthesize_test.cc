#include "tripose/synth/synthesize.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/skeleton.h"
#include "tripose/io/capture.h"
#include "tripose/synth/procedural_motion.h"
#include "tripose/synth/rig.h"

namespace tripose {
namespace {

std::string TempDir(const std::string& name) {
  const std::string d = (std::filesystem::temp_directory_path() / ("tripose_synth_test_" + name)).string();
  std::filesystem::remove_all(d);
  return d;
}

MotionClip Walk(double seconds = 10, uint64_t seed = 1, const std::string& action = "walk") {
  ProceduralMotionOptions o;
  o.action = action;
  o.duration_s = seconds;
  o.fps = 50;
  o.seed = seed;
  return MakeProceduralMotion(o);
}

// Acceptance: at zero noise, projecting the written ground truth with the
// written true cameras reproduces the written 2D. The keypoint and pose files
// are float32, so the comparison rounds the projection of the stored 3D to
// float32 (a double-precision comparison could not go below float32's half
// ulp at 1000 px, 3e-5 px); cameras round-trip exactly through JSON.
TEST(Synthesize, ZeroNoiseGroundTruthReproducesThe2dThroughTheFiles) {
  for (const char* rig_spec : {"h36m:S1", "ring:5"}) {
    const std::vector<Camera> rig = MakeRig(rig_spec);
    SynthesizeOptions o;
    std::vector<SynthSequence> seqs = {SynthesizeSequence(Walk(6, 1), rig, o, 0),
                                       SynthesizeSequence(Walk(4, 2, "jump"), rig, o, 1)};
    const std::string dir = TempDir(std::string("exact_") + (rig_spec[0] == 'h' ? "h36m" : "ring"));
    WriteSyntheticCapture(dir, rig, seqs);
    const Capture cap = ReadCapture(dir);
    const GroundTruth gt = ReadGroundTruth(cap);
    ASSERT_EQ(cap.sequences.size(), 2u);
    ASSERT_EQ(cap.cameras.size(), rig.size());
    EXPECT_EQ(cap.fps, 50.0);
    double worst_f32 = 0, worst_f64 = 0;
    int64_t visible = 0, total = 0;
    for (size_t s = 0; s < cap.sequences.size(); ++s) {
      const JointArray& pose = gt.poses3d_world.at(cap.sequences[s].name);
      for (size_t c = 0; c < cap.cameras.size(); ++c) {
        const Camera& cam = gt.cameras.at(cap.cameras[c].name);
        const JointArray kp = cap.LoadKeypoints(static_cast<int>(s), static_cast<int>(c));
        ASSERT_EQ(kp.frames, pose.frames);
        for (int64_t f = 0; f < kp.frames; ++f)
          for (int j = 0; j < kNumJoints; ++j) {
            ++total;
            const Eigen::Vector3d X(pose(f, j, 0), pose(f, j, 1), pose(f, j, 2));
            const Eigen::Vector2d uv = cam.Project(X);
            const bool in_view =
                cam.WorldToCam(X).z() > 0.05 && uv.x() >= 0 && uv.x() < cam.width && uv.y() >= 0 && uv.y() < cam.height;
            ASSERT_EQ(kp(f, j, 2) > 0, in_view) << rig_spec << " seq " << s << " cam " << c << " f " << f;
            if (!in_view) continue;
            ++visible;
            EXPECT_GE(kp(f, j, 2), 0.85f);
            worst_f32 = std::max({worst_f32, std::abs(double(float(uv.x())) - kp(f, j, 0)),
                                  std::abs(double(float(uv.y())) - kp(f, j, 1))});
            worst_f64 = std::max({worst_f64, std::abs(uv.x() - kp(f, j, 0)), std::abs(uv.y() - kp(f, j, 1))});
          }
      }
    }
    std::printf(
        "%s: %lld/%lld observations in view; reprojection of the written GT: %.3g px after float32 "
        "rounding, %.3g px in double\n",
        rig_spec, static_cast<long long>(visible), static_cast<long long>(total), worst_f32, worst_f64);
    EXPECT_LE(worst_f32, 1e-6);
    EXPECT_LT(worst_f64, 6.2e-5);  // float32 half ulp below 1024 px is 3.05e-5
    EXPECT_GT(visible, total * 9 / 10);
  }
}

// Gaussian noise: empirical per-coordinate std within 10% of sigma, zero
// mean, clean confidences in [0.85, 1].
TEST(Synthesize, NoiseStatistics) {
  const std::vector<Camera> rig = MakeRig("h36m:S9");
  for (double sigma : {1.0, 5.0}) {
    SynthesizeOptions o;
    o.noise_px = sigma;
    o.seed = 4;
    const SynthSequence s = SynthesizeSequence(Walk(10), rig, o);
    double sum = 0, sum2 = 0, conf_lo = 1, conf_hi = 0;
    int64_t n = 0;
    for (size_t c = 0; c < rig.size(); ++c) {
      const JointArray truth = ProjectJoints(rig[c], s.poses3d_world);
      for (int64_t f = 0; f < truth.frames; ++f)
        for (int j = 0; j < kNumJoints; ++j) {
          if (truth(f, j, 2) <= 0) continue;
          for (int k = 0; k < 2; ++k) {
            const double e = s.kp2d_px[c](f, j, k) - truth(f, j, k);
            sum += e;
            sum2 += e * e;
            ++n;
          }
          conf_lo = std::min<double>(conf_lo, s.kp2d_px[c](f, j, 2));
          conf_hi = std::max<double>(conf_hi, s.kp2d_px[c](f, j, 2));
        }
    }
    const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
    std::printf("sigma %.1f px: measured std %.4f px, mean %.4f px over %lld coordinates, confidence %.3f-%.3f\n",
                sigma, sd, mean, static_cast<long long>(n), conf_lo, conf_hi);
    EXPECT_NEAR(sd, sigma, 0.1 * sigma);
    EXPECT_NEAR(s.stats.CleanNoiseStdPx(), sigma, 0.1 * sigma);
    EXPECT_LT(std::abs(mean), 0.05 * sigma);
    EXPECT_GE(conf_lo, 0.85f);
    EXPECT_LE(conf_hi, 1.0f);
  }
}

// Outliers: the fraction among in-view observations, large displacements,
// lower confidence than clean points.
TEST(Synthesize, OutlierFraction) {
  const std::vector<Camera> rig = MakeRig("h36m:S1");
  SynthesizeOptions o;
  o.noise_px = 2;
  o.outlier_fraction = 0.1;
  o.seed = 5;
  const SynthSequence s = SynthesizeSequence(Walk(12, 3, "mixed"), rig, o);
  const int64_t outliers = s.stats.outliers_swap + s.stats.outliers_uniform;
  const double frac = static_cast<double>(outliers) / s.stats.Visible();
  int64_t far = 0, low_conf_far = 0;
  for (size_t c = 0; c < rig.size(); ++c) {
    const JointArray truth = ProjectJoints(rig[c], s.poses3d_world);
    for (int64_t f = 0; f < truth.frames; ++f)
      for (int j = 0; j < kNumJoints; ++j) {
        if (truth(f, j, 2) <= 0) continue;
        const double e = std::hypot(s.kp2d_px[c](f, j, 0) - truth(f, j, 0), s.kp2d_px[c](f, j, 1) - truth(f, j, 1));
        if (e > 20) {  // 10 sigma: only outliers get here
          ++far;
          low_conf_far += s.kp2d_px[c](f, j, 2) < 0.85f;
        }
      }
  }
  std::printf("outliers: %.4f of %lld visible (%lld swap, %lld uniform); %lld displaced > 20 px\n", frac,
              static_cast<long long>(s.stats.Visible()), static_cast<long long>(s.stats.outliers_swap),
              static_cast<long long>(s.stats.outliers_uniform), static_cast<long long>(far));
  EXPECT_NEAR(frac, 0.1, 0.01);
  EXPECT_NEAR(static_cast<double>(s.stats.outliers_swap) / outliers, 0.5, 0.05);
  EXPECT_GT(far, outliers * 6 / 10);
  EXPECT_LE(far, outliers);
  EXPECT_EQ(low_conf_far, far);
}

// Occlusion runs: the expected share of observations, contiguous runs of
// the configured length, half of them missing.
TEST(Synthesize, Dropouts) {
  const std::vector<Camera> rig = MakeRig("ring:4");
  SynthesizeOptions o;
  o.noise_px = 1;
  o.dropout_fraction = 0.1;
  o.dropout_min_s = 0.2;
  o.dropout_max_s = 0.6;
  o.seed = 6;
  const SynthSequence s = SynthesizeSequence(Walk(30, 4, "squat"), rig, o);
  const double occluded = static_cast<double>(s.stats.dropout_missing + s.stats.dropout_degraded) / s.stats.Visible();
  std::printf("dropouts: %.4f of visible observations occluded (%lld missing, %lld low confidence)\n", occluded,
              static_cast<long long>(s.stats.dropout_missing), static_cast<long long>(s.stats.dropout_degraded));
  EXPECT_NEAR(occluded, 0.1, 0.02);
  EXPECT_NEAR(static_cast<double>(s.stats.dropout_missing) / (s.stats.dropout_missing + s.stats.dropout_degraded), 0.5,
              0.15);
  // Missing runs (everything is in view for a squat in the ring) have 10..30 frames.
  int runs = 0, short_runs = 0;
  for (const JointArray& kp : s.kp2d_px)
    for (int j = 0; j < kNumJoints; ++j) {
      int len = 0;
      for (int64_t f = 0; f <= kp.frames; ++f) {
        const bool miss = f < kp.frames && kp(f, j, 2) == 0.f;
        if (miss) {
          ++len;
        } else if (len > 0) {
          ++runs;
          // A run cut by the clip's end, or two runs back to back, may differ.
          if (len < 10 && f != kp.frames) ++short_runs;
          len = 0;
        }
      }
    }
  EXPECT_GT(runs, 20);
  EXPECT_EQ(short_runs, 0);
  for (const JointArray& kp : s.kp2d_px)
    for (int64_t f = 0; f < kp.frames; ++f)
      for (int j = 0; j < kNumJoints; ++j)
        if (kp(f, j, 2) == 0.f) {
          EXPECT_TRUE(std::isnan(kp(f, j, 0)) && std::isnan(kp(f, j, 1)));
        }
}

// Resampling 120 -> 50 fps: the frame count covers the input's duration and
// the values are the linear interpolation at t = k / 50.
TEST(Synthesize, Resampling) {
  JointArray in(2751, kNumJoints, 3);
  for (int64_t f = 0; f < in.frames; ++f)
    for (int j = 0; j < kNumJoints; ++j) {
      const double t = f / 120.0;
      in(f, j, 0) = static_cast<float>(0.5 * t + j);
      in(f, j, 1) = static_cast<float>(std::sin(3 * t));
      in(f, j, 2) = 1.0f;
    }
  const JointArray out = ResampleJoints(in, 120, 50);
  EXPECT_EQ(out.frames, 1146);  // floor(2750 * 50 / 120) + 1
  double worst_linear = 0;
  for (int64_t k = 0; k < out.frames; ++k)
    worst_linear = std::max(worst_linear, std::abs(out(k, 3, 0) - (0.5 * k / 50.0 + 3)));
  EXPECT_LT(worst_linear, 1e-5);
  // Frame 12 is t = 0.24 s = input frame 28.8: 0.2 * in[28] + 0.8 * in[29].
  EXPECT_NEAR(out(12, 5, 1), 0.2 * in(28, 5, 1) + 0.8 * in(29, 5, 1), 1e-6);
  EXPECT_NEAR(out(0, 5, 1), in(0, 5, 1), 1e-7);
  EXPECT_EQ(ResampleJoints(in, 50, 50).data, in.data);
  // Through the synthesizer, with the real 120 fps file when present.
  MotionClip clip;
  clip.name = "lin";
  clip.fps = 120;
  clip.poses3d_world = in;
  SynthesizeOptions o;
  o.center_in_rig = false;
  o.fps = 50;
  const SynthSequence s = SynthesizeSequence(clip, MakeRig("ring:2"), o);
  EXPECT_EQ(s.poses3d_world.frames, 1146);
  EXPECT_EQ(s.fps, 50.0);
  o.max_frames = 100;
  EXPECT_EQ(SynthesizeSequence(clip, MakeRig("ring:2"), o).poses3d_world.frames, 100);
  // Playback speed 1.25: the motion runs a quarter faster, output frame k
  // shows input time 1.25 k / 50 s (x = 0.5 t + j), and there are fewer frames.
  o.max_frames = 0;
  o.speed = 1.25;
  const SynthSequence fast = SynthesizeSequence(clip, MakeRig("ring:2"), o);
  EXPECT_EQ(fast.poses3d_world.frames, 917);  // floor(2750 * 50 / 150) + 1
  double worst_speed = 0;
  for (int64_t k = 0; k < fast.poses3d_world.frames; ++k)
    worst_speed = std::max(worst_speed, std::abs(fast.poses3d_world(k, 3, 0) - (0.5 * 1.25 * k / 50.0 + 3)));
  EXPECT_LT(worst_speed, 1e-5);
  EXPECT_NE(fast.source.find("1.25x speed"), std::string::npos) << fast.source;
  o.speed = 0.05;
  EXPECT_THROW(SynthesizeSequence(clip, MakeRig("ring:2"), o), Error);
}

// Points behind a camera or outside its image are missing.
TEST(Synthesize, BehindAndOutsideAreMissing) {
  RingRigOptions r;
  r.num_cameras = 2;  // cameras at (+4,0) and (-4,0), facing each other
  const std::vector<Camera> rig = MakeRingRig(r);
  JointArray pose(3, kNumJoints, 3);
  for (int j = 0; j < kNumJoints; ++j) {
    const double z = 0.1 * j;
    const Eigen::Vector3d p[3] = {{0, 0, 1.0}, {6, 0, 1.0} /*behind cam0*/, {0, 30, 1.0} /*far left*/};
    for (int f = 0; f < 3; ++f) {
      pose(f, j, 0) = static_cast<float>(p[f].x());
      pose(f, j, 1) = static_cast<float>(p[f].y());
      pose(f, j, 2) = static_cast<float>(p[f].z() + z);
    }
  }
  MotionClip clip;
  clip.name = "pts";
  clip.fps = 50;
  clip.poses3d_world = pose;
  SynthesizeOptions o;
  o.center_in_rig = false;
  const SynthSequence s = SynthesizeSequence(clip, rig, o);
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_GT(s.kp2d_px[0](0, j, 2), 0.f);
    EXPECT_EQ(s.kp2d_px[0](1, j, 2), 0.f);  // behind cam0
    EXPECT_TRUE(std::isnan(s.kp2d_px[0](1, j, 0)));
    EXPECT_GT(s.kp2d_px[1](1, j, 2), 0.f);  // cam1 sees it, 10 m away
    EXPECT_EQ(s.kp2d_px[0](2, j, 2), 0.f);  // outside both images
    EXPECT_EQ(s.kp2d_px[1](2, j, 2), 0.f);
  }
  EXPECT_EQ(s.stats.behind, kNumJoints);
  EXPECT_EQ(s.stats.outside, 2 * kNumJoints);
}

TEST(Synthesize, CentringAndDeterminism) {
  const std::vector<Camera> rig = MakeRig("h36m:S5");
  SynthesizeOptions o;
  o.noise_px = 3;
  o.outlier_fraction = 0.05;
  o.dropout_fraction = 0.05;
  const MotionClip m = Walk(5, 8);
  const SynthSequence a = SynthesizeSequence(m, rig, o, 0);
  double mx = 0, my = 0;
  for (int64_t f = 0; f < a.poses3d_world.frames; ++f) {
    mx += a.poses3d_world(f, kHip, 0);
    my += a.poses3d_world(f, kHip, 1);
  }
  const Eigen::Vector3d focus = RigFocusPoint(rig);
  EXPECT_NEAR(mx / a.poses3d_world.frames, focus.x(), 1e-4);
  EXPECT_NEAR(my / a.poses3d_world.frames, focus.y(), 1e-4);
  // Heights are untouched.
  EXPECT_EQ(a.poses3d_world(7, kHead, 2), m.poses3d_world(7, kHead, 2));
  const SynthSequence b = SynthesizeSequence(m, rig, o, 0);
  for (size_t c = 0; c < rig.size(); ++c)
    EXPECT_EQ(std::memcmp(a.kp2d_px[c].data.data(), b.kp2d_px[c].data.data(), a.kp2d_px[c].data.size() * 4), 0);
  // A camera's stream does not depend on the other cameras (without centring,
  // which depends on the whole rig).
  SynthesizeOptions fixed = o;
  fixed.center_in_rig = false;
  const SynthSequence four = SynthesizeSequence(m, rig, fixed, 0);
  const SynthSequence two = SynthesizeSequence(m, {rig[0], rig[1]}, fixed, 0);
  EXPECT_EQ(std::memcmp(four.kp2d_px[1].data.data(), two.kp2d_px[1].data.data(), four.kp2d_px[1].data.size() * 4), 0);
  const SynthSequence other = SynthesizeSequence(m, rig, o, 1);
  EXPECT_NE(std::memcmp(a.kp2d_px[0].data.data(), other.kp2d_px[0].data.data(), a.kp2d_px[0].data.size() * 4), 0);
  std::printf("S5 walk: %s\n", a.stats.BriefReport().c_str());
}

TEST(Synthesize, BadOptionsThrow) {
  SynthesizeOptions o;
  o.outlier_fraction = 1.5;
  EXPECT_THROW(o.Check(), Error);
  o = {};
  o.noise_px = -1;
  EXPECT_THROW(o.Check(), Error);
  o = {};
  o.dropout_min_s = 2;
  o.dropout_max_s = 1;
  EXPECT_THROW(o.Check(), Error);
  o = {};
  EXPECT_THROW(SynthesizeSequence(Walk(1), {}, o), Error);
  // Sequences at different rates cannot share a capture.
  o.fps = 0;
  MotionClip a = Walk(1);
  MotionClip b = Walk(1, 2);
  b.fps = 25;
  b.name = "other";
  const std::vector<Camera> rig = MakeRig("ring:2");
  EXPECT_THROW(
      WriteSyntheticCapture(TempDir("rates"), rig, {SynthesizeSequence(a, rig, o), SynthesizeSequence(b, rig, o)}),
      Error);
}

// Several people: each person's detections are in the tracks, their true
// person is known for every track row, and the capture holds them all.
TEST(SynthesizeScene, ThreePeopleTrackedWithTheirTruth) {
  const std::vector<Camera> rig = MakeRig("ring:4");
  SynthesizeOptions o;
  o.noise_px = 2.0;
  o.max_frames = 300;
  o.seed = 7;
  const SynthSequence s = SynthesizeScene({Walk(6, 1), Walk(6, 2, "jog"), Walk(6, 3)}, rig, o);
  ASSERT_EQ(s.people3d_world.size(), 3u);
  EXPECT_EQ(s.poses3d_world.frames, 300);
  // Person k's path is turned by k x 90 degrees: the mean walking directions differ.
  ASSERT_EQ(s.tracks.size(), 4u);
  ASSERT_EQ(s.kp2d_px.size(), 4u);
  int64_t labelled = 0, rows = 0, present_rows = 0;
  for (size_t c = 0; c < 4; ++c) {
    EXPECT_GE(s.tracks[c].size(), 3u) << "camera " << c;
    int64_t n = 0;
    for (const PersonTrack& t : s.tracks[c]) n += t.kp2d_px.frames;
    ASSERT_EQ(static_cast<int64_t>(s.track_people[c].size()), n);
    size_t i = 0;
    for (const PersonTrack& t : s.tracks[c])
      for (int64_t r = 0; r < t.kp2d_px.frames; ++r, ++i) {
        ++rows;
        const bool detected = t.Detected(t.first_row + r);
        present_rows += detected;
        if (s.track_people[c][i] >= 0) {
          ++labelled;
          EXPECT_TRUE(detected);
        }
      }
  }
  EXPECT_EQ(labelled, present_rows);  // every detected row is one of the people
  EXPECT_GT(present_rows, 0.8 * 3 * 4 * 300);
  EXPECT_GT(s.stats.occluded, 0);  // the paths cross
  // The tracker alone (no other camera) swaps people now and then where
  // they overlap; calib/people_matching undoes it with the rig.
  EXPECT_LE(s.track_switches, 12) << "identity switches inside tracks";
  // Person 0's detections are the capture's main keypoints.
  int64_t main_present = 0;
  for (int64_t f = 0; f < 300; ++f) main_present += s.kp2d_px[0](f, 0, 2) > 0.f;
  EXPECT_GT(main_present, 150);

  const std::string dir = TempDir("scene");
  WriteSyntheticCapture(dir, rig, {s});
  const Capture cap = ReadCapture(dir);
  EXPECT_TRUE(cap.HasPeople());
  EXPECT_EQ(cap.LoadPeople(0, 2).size(), s.tracks[2].size());
  const GroundTruth gt = ReadGroundTruth(cap);
  ASSERT_EQ(gt.people3d_world.at(s.name).size(), 3u);
  EXPECT_EQ(gt.track_people.at(s.name).at(rig[1].name), s.track_people[1]);
}

}  // namespace
}  // namespace tripose
