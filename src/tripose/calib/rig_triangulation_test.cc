#include "tripose/calib/rig_triangulation.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>

#include <gtest/gtest.h>

#include "tripose/calib/observations.h"
#include "tripose/calib/synthetic_scene.h"
#include "tripose/core/error.h"
#include "tripose/geometry/metrics.h"

namespace tripose {
namespace {

SyntheticScene Scene(double noise_px, double outliers, int cameras = 4) {
  SyntheticSceneOptions so;
  so.frames = 300;
  so.noise_px = noise_px;
  so.outlier_fraction = outliers;
  so.num_cameras = cameras;
  so.seed = 11;
  return MakeSyntheticScene(so);
}

// The measured noise follows the true one, with and without wrong detections.
TEST(RigTriangulation, NoiseEstimateFollowsTheKeypointNoise) {
  for (double noise : {1.0, 4.0, 10.0}) {
    for (double outliers : {0.0, 0.05}) {
      const SyntheticScene s = Scene(noise, outliers);
      const std::vector<NormalizedSequence> norm = NormalizeSequences(s.cameras, {s.sequence});
      int64_t n = 0;
      const double sigma = EstimateKeypointNoisePx(s.cameras, norm[0], RigTriangulationOptions(), &n);
      EXPECT_GT(n, 1000);
      EXPECT_NEAR(sigma, noise, 0.15 * noise) << "noise " << noise << " outliers " << outliers;
    }
  }
  const SyntheticScene exact = Scene(0.0, 0.0);
  const std::vector<NormalizedSequence> norm = NormalizeSequences(exact.cameras, {exact.sequence});
  EXPECT_LT(EstimateKeypointNoisePx(exact.cameras, norm[0], RigTriangulationOptions()), 1e-3);
}

// NormalizeSequences allocates its buffer unwritten (an UnwrittenResize scope)
// and writes every element itself: a missing, non-finite, zero-confidence or
// far-outside keypoint is NormalizedObs() (all bits zero), also where the
// allocator hands back memory that held other bytes. The buffer here (40
// frames, 65 KB) is below malloc's mmap threshold, so blocks of its size
// freed just before it, filled with 0xAB, are normally what it is made of.
TEST(NormalizeSequences, WritesEveryElementAMissingOneAsZero) {
  SyntheticSceneOptions so;
  so.frames = 40;
  so.noise_px = 1.0;
  so.seed = 5;
  SyntheticScene scene = MakeSyntheticScene(so);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int64_t f = 0; f < so.frames; f += 3) {
    float* p = scene.sequence.kp2d_px[f % 4].at(f, static_cast<int>(f % kNumJoints));
    p[0] = p[1] = nan;
    p[2] = 0;
  }
  scene.sequence.kp2d_px[1].at(4, 2)[2] = 0.f;                        // zero confidence
  scene.sequence.kp2d_px[2].at(5, 3)[0] = 1e6f;                       // far outside the image
  scene.sequence.kp2d_px[3].at(6, 4)[1] = nan;                        // one coordinate NaN
  scene.sequence.kp2d_px[0].at(7, 5)[2] = -0.5f;                      // a negative confidence
  const size_t bytes = static_cast<size_t>(so.frames) * kNumJoints * 4 * sizeof(NormalizedObs);
  int reused = 0;
  for (int rep = 0; rep < 4; ++rep) {
    // Eight blocks of the buffer's size filled with 0xAB, each followed by a
    // small one that stays allocated (so that the freed blocks neither merge
    // nor return to the heap's top), then freed: the small allocations
    // before the buffer may split one, the buffer takes another.
    std::vector<unsigned char*> junk(8);
    std::vector<void*> guard(8);
    for (int k = 0; k < 8; ++k) {
      junk[k] = static_cast<unsigned char*>(std::malloc(bytes));
      ASSERT_NE(junk[k], nullptr);
      std::memset(junk[k], 0xAB, bytes);
      guard[k] = std::malloc(64);
    }
    for (unsigned char* p : junk) std::free(p);
    InputStats st;
    const std::vector<NormalizedSequence> norm = NormalizeSequences(scene.cameras, {scene.sequence}, &st, 1 + rep % 2);
    const auto* at = reinterpret_cast<const unsigned char*>(norm[0].obs.data());
    for (unsigned char* p : junk) reused += at >= p && at < p + bytes;
    for (void* p : guard) std::free(p);
    int64_t missing = 0;
    for (int64_t f = 0; f < so.frames; ++f)
      for (int j = 0; j < kNumJoints; ++j)
        for (int c = 0; c < 4; ++c) {
          const NormalizedObs& o = norm[0].at(f, j, c);
          const float* p = scene.sequence.kp2d_px[c].at(f, j);
          const bool present = std::isfinite(p[0]) && std::isfinite(p[1]) && p[2] > 0 && p[0] < 1e5f;
          if (present) {
            const Eigen::Vector2d n = scene.cameras[c].PixelToNormalized(Eigen::Vector2d(p[0], p[1]));
            EXPECT_EQ(o.x, n.x());
            EXPECT_EQ(o.y, n.y());
            EXPECT_EQ(o.w, std::min(1.0, static_cast<double>(p[2])));
          } else {
            ++missing;
            const NormalizedObs zero{};
            EXPECT_EQ(std::memcmp(&o, &zero, sizeof o), 0) << "frame " << f << " joint " << j << " camera " << c;
          }
        }
    EXPECT_GE(missing, 14 + 4);
    EXPECT_EQ(missing, st.observations - st.present);
  }
  // Outside NormalizeSequences a plain resize value-initialises, also on
  // freed 0xAB memory.
  std::vector<unsigned char*> junk(8);
  for (unsigned char*& p : junk) {
    p = static_cast<unsigned char*>(std::malloc(bytes));
    ASSERT_NE(p, nullptr);
    std::memset(p, 0xAB, bytes);
  }
  void* guard = std::malloc(64);
  for (unsigned char* p : junk) std::free(p);
  NormalizedSequence plain;
  plain.obs.resize(bytes / sizeof(NormalizedObs));
  std::free(guard);
  const NormalizedObs zero{};
  for (const NormalizedObs& o : plain.obs) ASSERT_EQ(std::memcmp(&o, &zero, sizeof o), 0);
  // Whether the buffer starts inside a freed 0xAB block is malloc's choice
  // (not under a sanitizer, for one): said, not asserted.
  std::printf("NormalizeSequences: the buffer started inside a freed 0xAB block in %d of 4 runs\n", reused);
}

// At 10 px noise the fixed 15 px threshold rejects good views and loses
// complete frames; the automatic one (4 sigmas) keeps them and is at least as
// accurate, and says what it used.
// Normalisation (3 chunks of frames), triangulation (64 chunks) and the
// noise estimate (34 chunks of points) on 1, 2 and 3 threads: the same bits.
TEST(RigTriangulation, TheResultDoesNotDependOnTheThreadCount) {
  SyntheticSceneOptions so;
  so.frames = 3100;
  so.noise_px = 4.0;
  so.outlier_fraction = 0.03;
  so.seed = 12;
  SyntheticScene scene = MakeSyntheticScene(so);
  // Some missing keypoints, and one far outside the image.
  for (int64_t f = 0; f < so.frames; f += 7) {
    float* p = scene.sequence.kp2d_px[f % 4].at(f, static_cast<int>(f % kNumJoints));
    p[0] = p[1] = std::numeric_limits<float>::quiet_NaN();
    p[2] = 0;
  }
  scene.sequence.kp2d_px[2].at(5, 3)[0] = 1e6f;
  std::vector<NormalizedSequence> norm;
  std::vector<InputStats> input(3);
  std::vector<RigTriangulation> tri;
  for (int threads = 1; threads <= 3; ++threads) {
    norm.push_back(NormalizeSequences(scene.cameras, {scene.sequence}, &input[threads - 1], threads).front());
    RigTriangulationOptions o;
    o.threads = threads;
    tri.push_back(TriangulateWithRig(scene.cameras, norm.back(), o));
  }
  EXPECT_GT(input[0].outside_image, 0);
  EXPECT_GT(input[0].present, 0);
  for (int k = 1; k < 3; ++k) {
    ASSERT_EQ(norm[k].obs.size(), norm[0].obs.size());
    EXPECT_EQ(std::memcmp(norm[k].obs.data(), norm[0].obs.data(), norm[0].obs.size() * sizeof(NormalizedObs)), 0);
    EXPECT_EQ(input[k].present, input[0].present);
    EXPECT_EQ(input[k].outside_image, input[0].outside_image);
    EXPECT_EQ(input[k].present_per_camera, input[0].present_per_camera);
    // Bit for bit (NaN where missing).
    ASSERT_EQ(tri[k].pose3d_world.data.size(), tri[0].pose3d_world.data.size());
    EXPECT_EQ(std::memcmp(tri[k].pose3d_world.data.data(), tri[0].pose3d_world.data.data(),
                          tri[0].pose3d_world.data.size() * sizeof(float)),
              0);
    ASSERT_EQ(tri[k].quality_px.size(), tri[0].quality_px.size());
    EXPECT_EQ(std::memcmp(tri[k].quality_px.data(), tri[0].quality_px.data(), tri[0].quality_px.size() * sizeof(float)),
              0);
    EXPECT_EQ(tri[k].views_used, tri[0].views_used);
    EXPECT_EQ(tri[k].stats.noise_sigma_px, tri[0].stats.noise_sigma_px);
    EXPECT_EQ(tri[k].stats.camera_used, tri[0].stats.camera_used);
  }
  EXPECT_TRUE(std::isfinite(tri[0].stats.noise_sigma_px));
}

TEST(RigTriangulation, AutomaticViewOutlierThresholdAtHighNoise) {
  const SyntheticScene s = Scene(10.0, 0.05, 3);
  // The threshold alone: no gap filling, which would hide the dropped joints.
  RigTriangulationOptions fixed, automatic;
  fixed.auto_view_outlier = false;
  fixed.fill_gap_frames = automatic.fill_gap_frames = 0;
  const RigTriangulation a = TriangulateSequence(s.cameras, s.sequence, fixed);
  const RigTriangulation b = TriangulateSequence(s.cameras, s.sequence, automatic);
  EXPECT_EQ(a.stats.view_outlier_px, 15.0);
  EXPECT_FALSE(a.stats.view_outlier_auto);
  EXPECT_TRUE(b.stats.view_outlier_auto);
  EXPECT_NEAR(b.stats.noise_sigma_px, 10.0, 1.5);
  EXPECT_NEAR(b.stats.view_outlier_px, 4.0 * b.stats.noise_sigma_px, 1e-9);
  EXPECT_GT(b.stats.coverage, a.stats.coverage + 0.05) << a.stats.BriefReport() << "\n" << b.stats.BriefReport();
  const PoseErrorSummary ea = ScorePoses(a.pose3d_world, s.pose3d_world);
  const PoseErrorSummary eb = ScorePoses(b.pose3d_world, s.pose3d_world);
  EXPECT_LE(eb.p_mpjpe_mm, 1.02 * ea.p_mpjpe_mm);
  // The floor: at low noise the automatic threshold is the fixed one.
  const SyntheticScene low = Scene(1.0, 0.0);
  EXPECT_EQ(TriangulateSequence(low.cameras, low.sequence, RigTriangulationOptions()).stats.view_outlier_px, 15.0);
  RigTriangulationOptions bad;
  bad.view_outlier_sigmas = 0;
  EXPECT_THROW(bad.Check(), Error);
}

TEST(RigTriangulation, WarningsNameACameraWhoseKeypointsAreRejected) {
  const std::vector<std::string> names = {"a", "b", "c", "d"};
  EXPECT_TRUE(TriangulationWarnings(names, {100, 100, 100, 100}, {98, 97, 99, 96}, 10, 10).empty());
  const std::vector<std::string> w = TriangulationWarnings(names, {100, 100, 100, 100}, {98, 97, 99, 60}, 10, 4);
  ASSERT_EQ(w.size(), 2u);
  EXPECT_NE(w[0].find("camera 'd': 40.0% of its keypoints were rejected"), std::string::npos) << w[0];
  EXPECT_NE(w[1].find("only 40.0% of the frames"), std::string::npos) << w[1];
  // A camera with no counts is not compared.
  EXPECT_TRUE(TriangulationWarnings(names, {0, 100, 100, 100}, {0, 97, 99, 96}, 10, 10).empty());
  EXPECT_THROW(TriangulationWarnings(names, {1}, {1}, 1, 1), Error);

  // In a triangulation: camera 3 follows another moment of the motion in a
  // third of the frames.
  SyntheticScene s = Scene(1.0, 0.0);
  JointArray& kp = s.sequence.kp2d_px[3];
  const JointArray orig = kp;
  for (int64_t f = 0; f < kp.frames; f += 3)
    for (int j = 0; j < kNumJoints; ++j)
      for (int k = 0; k < 3; ++k) kp(f, j, k) = orig((f + kp.frames / 2) % kp.frames, j, k);
  const RigTriangulation t = TriangulateSequence(s.cameras, s.sequence, RigTriangulationOptions());
  std::vector<std::string> cams;
  for (const Camera& c : s.cameras) cams.push_back(c.name);
  const std::vector<std::string> tw =
      TriangulationWarnings(cams, t.stats.camera_offered, t.stats.camera_used, t.stats.frames, t.stats.frames_complete);
  ASSERT_EQ(tw.size(), 1u) << t.stats.ToJson().dump();
  EXPECT_NE(tw[0].find("camera 'cam3'"), std::string::npos) << tw[0];
}

}  // namespace
}  // namespace tripose

namespace tripose {
namespace {

// Short gaps are interpolated and marked; longer ones and the ends stay missing.
TEST(RigTriangulationGaps, ShortGapsAreInterpolatedAndCounted) {
  RigTriangulation t = RigTriangulation::Empty(10);
  for (int64_t f = 0; f < 10; ++f)
    for (int j = 0; j < kNumJoints; ++j)
      for (int k = 0; k < 3; ++k) t.pose3d_world(f, j, k) = static_cast<float>(f + 0.1 * k);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  auto drop = [&](int64_t f, int j) {
    for (int k = 0; k < 3; ++k) t.pose3d_world(f, j, k) = nan;
  };
  drop(3, 0);                                    // gap of 1: filled
  drop(5, 1), drop(6, 1);                        // gap of 2: filled
  drop(2, 2), drop(3, 2), drop(4, 2);            // gap of 3: kept
  drop(0, 3);                                    // at the start: kept
  drop(9, 4);                                    // at the end: kept
  const int64_t filled = FillShortGaps(2, &t);
  EXPECT_EQ(filled, 3);
  EXPECT_EQ(t.stats.joints_interpolated, 3);
  EXPECT_FLOAT_EQ(t.pose3d_world(3, 0, 0), 3.f);
  EXPECT_FLOAT_EQ(t.pose3d_world(5, 1, 2), 5.2f);
  EXPECT_FLOAT_EQ(t.pose3d_world(6, 1, 0), 6.f);
  EXPECT_TRUE(std::isnan(t.pose3d_world(3, 2, 0)));
  EXPECT_TRUE(std::isnan(t.pose3d_world(0, 3, 0)));
  EXPECT_TRUE(std::isnan(t.pose3d_world(9, 4, 0)));
  EXPECT_EQ(t.views_used[3 * kNumJoints + 0], 0);  // not triangulated
  EXPECT_TRUE(std::isnan(t.quality_px[3 * kNumJoints + 0]));
  // Complete before: 1, 7, 8 (2-4 miss joint 2, 0 joint 3, 9
  // joint 4, 3 joint 0, 5-6 joint 1); after: also 5 and 6.
  EXPECT_EQ(t.stats.frames_complete, 5);               // 1, 5, 6, 7, 8
  EXPECT_EQ(t.stats.frames_complete_triangulated, 3);  // 1, 7, 8
  EXPECT_NEAR(t.stats.coverage, 0.5, 1e-12);
  RigTriangulation u = t;
  EXPECT_EQ(FillShortGaps(0, &u), 0);  // 0: no filling
}

// A detector layout of 25 keypoints (two blocks of 17): each keypoint is
// one of the scene's joints, in another order, one of them never seen; the
// triangulation puts each on its joint's true position.
TEST(RigTriangulationKeypoints, AnyLayoutIsTriangulatedKeypointByKeypoint) {
  const SyntheticScene s = Scene(0.5, 0.0);
  constexpr int kKeypoints = 25;
  std::vector<int> source(kKeypoints);
  for (int k = 0; k < kKeypoints; ++k) source[k] = (k * 7) % kNumJoints;  // every joint, some twice
  std::vector<JointArray> kp;
  for (const JointArray& cam : s.sequence.kp2d_px) {
    JointArray a(cam.frames, kKeypoints, 3);
    for (int64_t f = 0; f < cam.frames; ++f)
      for (int k = 0; k < kKeypoints; ++k)
        for (int c = 0; c < 3; ++c) a(f, k, c) = cam(f, source[k], c);
    for (int64_t f = 0; f < cam.frames; ++f) {  // keypoint 24: never detected
      a(f, 24, 0) = a(f, 24, 1) = std::nanf("");
      a(f, 24, 2) = 0.f;
    }
    kp.push_back(std::move(a));
  }
  std::vector<RigTriangulationStats> stats;
  const JointArray out = TriangulateKeypoints(s.cameras, kp, RigTriangulationOptions(), &stats);
  ASSERT_EQ(out.joints, kKeypoints);
  EXPECT_EQ(stats.size(), 2u);
  double worst = 0;
  for (int64_t f = 0; f < out.frames; ++f)
    for (int k = 0; k < 24; ++k)
      for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(double(out(f, k, c)) - s.pose3d_world(f, source[k], c)));
  EXPECT_LT(worst, 0.02);  // metres, at 0.5 px
  for (int64_t f = 0; f < out.frames; ++f) EXPECT_TRUE(std::isnan(out(f, 24, 0)));
  kp.pop_back();
  EXPECT_THROW(TriangulateKeypoints(s.cameras, kp, RigTriangulationOptions()), Error);
}

}  // namespace
}  // namespace tripose
