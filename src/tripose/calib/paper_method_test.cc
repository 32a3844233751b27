#include "tripose/calib/paper_method.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "tripose/calib/synthetic_scene.h"
#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/geometry/rotation.h"

namespace tripose {
namespace {

TEST(ViewFilter, MeanAndPerJointThresholds) {
  std::vector<NormalizedObs> frame(kNumJoints * 2);
  for (int j = 0; j < kNumJoints; ++j) {
    frame[j * 2 + 0].w = 0.9;  // camera 0: passes
    frame[j * 2 + 1].w = 0.9;
  }
  frame[5 * 2 + 1].w = 0.69;  // camera 1: one joint below 0.7
  ViewFilterOptions o;
  EXPECT_TRUE(PassesViewFilter(frame.data(), 0, 2, o));
  EXPECT_FALSE(PassesViewFilter(frame.data(), 1, 2, o));
  for (int j = 0; j < kNumJoints; ++j) frame[j * 2 + 0].w = 0.79;  // mean below 0.8, every joint >= 0.7
  EXPECT_FALSE(PassesViewFilter(frame.data(), 0, 2, o));
  o.min_mean_confidence = 0.75;
  EXPECT_TRUE(PassesViewFilter(frame.data(), 0, 2, o));
  o.min_joint_confidence = 1.5;
  EXPECT_THROW(o.Check(), Error);
}

struct PairData {
  SyntheticScene scene;
  std::vector<NormalizedSequence> seqs;
};

PairData MakePair(double noise_px, uint64_t seed, int64_t frames = 20) {
  SyntheticSceneOptions so;
  so.frames = frames;
  so.noise_px = noise_px;
  so.seed = seed;
  PairData d;
  d.scene = MakeSyntheticScene(so);
  d.seqs = NormalizeSequences(d.scene.cameras, {d.scene.sequence});
  return d;
}

TEST(PaperMethod, ExactPairRecoversPoseAndMetricSkeleton) {
  const PairData d = MakePair(0.0, 3);
  const Camera& ca = d.scene.cameras[0];
  const Camera& cb = d.scene.cameras[2];
  const Eigen::Matrix3d R_true = cb.cam_from_world_R * ca.cam_from_world_R.transpose();
  const Eigen::Vector3d t_true = cb.cam_from_world_t - R_true * ca.cam_from_world_t;
  PaperOptions o;
  for (int64_t f = 0; f < 20; f += 5) {
    Eigen::Vector2d xa[kNumJoints], xb[kNumJoints];
    int ids[kNumJoints];
    for (int j = 0; j < kNumJoints; ++j) {
      xa[j] = Eigen::Vector2d(d.seqs[0].at(f, j, 0).x, d.seqs[0].at(f, j, 0).y);
      xb[j] = Eigen::Vector2d(d.seqs[0].at(f, j, 2).x, d.seqs[0].at(f, j, 2).y);
      ids[j] = j;
    }
    PaperPair p;
    ASSERT_TRUE(SolvePaperPair(xa, xb, ids, kNumJoints, 3.0 / 2300, o, H36mMeanBoneLengths(), 1, &p));
    EXPECT_EQ(p.num_inliers, kNumJoints);
    EXPECT_LT(RotationErrorDeg(p.b_from_a_R, R_true), 1e-3);
    // The skeleton has the prior's bone lengths, so the scale is exact.
    EXPECT_NEAR((p.b_from_a_t - t_true).norm(), 0.0, 1e-3);
    for (int j = 0; j < kNumJoints; ++j) {
      const Eigen::Vector3d X(d.scene.pose3d_world(f, j, 0), d.scene.pose3d_world(f, j, 1),
                              d.scene.pose3d_world(f, j, 2));
      EXPECT_LT((p.pose3d_a.col(j) - ca.WorldToCam(X)).norm(), 1e-4) << "frame " << f << " joint " << j;
    }
  }
}

TEST(PaperMethod, AgreesWithOpenCvOnNoisyPairs) {
  constexpr int64_t kFrames = 80;
  const PairData d = MakePair(1.0, 4, kFrames);
  const Camera& ca = d.scene.cameras[0];
  const Camera& cb = d.scene.cameras[1];
  const Eigen::Matrix3d R_true = cb.cam_from_world_R * ca.cam_from_world_R.transpose();
  PaperOptions o;
  std::vector<double> ours, cv;
  int valid = 0;
  for (int64_t f = 0; f < kFrames; ++f) {
    Eigen::Vector2d xa[kNumJoints], xb[kNumJoints];
    int ids[kNumJoints];
    std::vector<cv::Point2d> pa, pb;
    for (int j = 0; j < kNumJoints; ++j) {
      xa[j] = Eigen::Vector2d(d.seqs[0].at(f, j, 0).x, d.seqs[0].at(f, j, 0).y);
      xb[j] = Eigen::Vector2d(d.seqs[0].at(f, j, 1).x, d.seqs[0].at(f, j, 1).y);
      ids[j] = j;
      pa.emplace_back(xa[j].x(), xa[j].y());
      pb.emplace_back(xb[j].x(), xb[j].y());
    }
    PaperPair p;
    // At 1 px a frame can have fewer than min_inliers within the 1.5 px
    // threshold: such a pair is not valid, which is a normal outcome.
    if (!SolvePaperPair(xa, xb, ids, kNumJoints, 3.0 / 2300, o, H36mMeanBoneLengths(), f, &p)) continue;
    ++valid;
    cv::Mat mask;
    cv::Mat F = cv::findFundamentalMat(pa, pb, cv::FM_RANSAC, 3.0 / 2300, 0.999, mask);
    ASSERT_FALSE(F.empty());
    cv::Mat R, t;
    cv::recoverPose(F, pa, pb, cv::Mat::eye(3, 3, CV_64F), R, t, mask);
    Eigen::Matrix3d Rcv;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Rcv(r, c) = R.at<double>(r, c);
    ours.push_back(RotationErrorDeg(p.b_from_a_R, R_true));
    cv.push_back(RotationErrorDeg(Rcv, R_true));
  }
  // Per-frame F from 17 points of one person at 5 m is poorly conditioned
  // (the weak point the pooled method fixes): at 1 px both are degrees off,
  // and a few frames are tens of degrees off for either solver, so sums are
  // dominated by those. Compare medians over 80 frames: ours is not worse
  // than OpenCV's by more than a third.
  ASSERT_GE(valid, 40);
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  const double ours_med = median(ours), cv_med = median(cv);
  EXPECT_LT(ours_med, 1.35 * cv_med + 0.2)
      << "ours " << ours_med << " deg, OpenCV " << cv_med << " deg (medians) over " << valid << " frames";
  EXPECT_LT(ours_med, 15.0);  // a wrong (R, t) choice is tens of degrees off
  std::printf("[ median rotation error over %d frames: ours %.3f deg, OpenCV %.3f deg ]\n", valid, ours_med, cv_med);
}

TEST(PaperMethod, FrameSolverAndAggregation) {
  const PairData d = MakePair(0.0, 6);
  PaperOptions o;
  const auto frames = SolvePaperFrames(d.scene.cameras, d.seqs, o, 2);
  ASSERT_EQ(frames.size(), 1u);
  ASSERT_EQ(frames[0].size(), 20u);
  for (const PaperFrame& fr : frames[0]) {
    EXPECT_EQ(fr.pairs.size(), 6u);
    EXPECT_EQ(fr.reference_camera, 0);
    EXPECT_EQ(fr.pairs_used, 3);
  }
  const auto agg = AggregatePaperPairs(4, frames);
  ASSERT_EQ(agg.size(), 6u);
  for (const PaperPairAggregate& a : agg) {
    EXPECT_EQ(a.frames_valid, 20);
    const Camera& ca = d.scene.cameras[a.cam_a];
    const Camera& cb = d.scene.cameras[a.cam_b];
    EXPECT_LT(RotationErrorDeg(a.b_from_a_R, cb.cam_from_world_R * ca.cam_from_world_R.transpose()), 1e-3);
  }
  // A view that fails the filter removes its pairs.
  std::vector<NormalizedSequence> seqs = d.seqs;
  for (int j = 0; j < kNumJoints; ++j) seqs[0].at(0, j, 0).w = 0.5;
  const auto frames2 = SolvePaperFrames(d.scene.cameras, seqs, o, 1);
  EXPECT_EQ(frames2[0][0].pairs.size(), 3u);
  EXPECT_EQ(frames2[0][0].reference_camera, 1);
}

// A sequence's solutions do not depend on the sequences solved with it (the
// RANSAC seed is the frame's index in its own sequence), which is what lets
// the cache reuse them sequence by sequence.
TEST(PaperMethod, SequencesAreSolvedIndependently) {
  const PairData d = MakePair(1.0, 21, 12);
  const PairData e = MakePair(1.0, 22, 9);
  PaperOptions o;
  std::vector<int64_t> reports;
  const auto both = SolvePaperFrames(d.scene.cameras, {e.seqs[0], d.seqs[0]}, o, 2, [&](int64_t done, int64_t total) {
    EXPECT_EQ(total, 21);
    EXPECT_LT(done, total);
    reports.push_back(done);
  });
  // Progress: at most every tenth, increasing.
  EXPECT_GE(reports.size(), 1u);
  EXPECT_LE(reports.size(), 10u);
  EXPECT_TRUE(std::is_sorted(reports.begin(), reports.end()));
  const auto alone = SolvePaperFrames(d.scene.cameras, {d.seqs[0]}, o, 1);
  ASSERT_EQ(both[1].size(), alone[0].size());
  int compared = 0;
  for (size_t f = 0; f < alone[0].size(); ++f) {
    ASSERT_EQ(both[1][f].reference_camera, alone[0][f].reference_camera);
    for (size_t k = 0; k < alone[0][f].pairs.size(); ++k) {
      EXPECT_EQ(both[1][f].pairs[k].iterations, alone[0][f].pairs[k].iterations);
      EXPECT_EQ(both[1][f].pairs[k].b_from_a_R, alone[0][f].pairs[k].b_from_a_R);
      ++compared;
    }
  }
  EXPECT_GT(compared, 50);
}

TEST(PaperFrameCache, RoundTripKeysAndDamage) {
  const PairData d = MakePair(1.0, 23, 15);
  PaperOptions o;
  const auto frames = SolvePaperFrames(d.scene.cameras, d.seqs, o, 1);
  const uint64_t key = PaperSequenceKey(d.scene.cameras, d.seqs[0], o);
  // The key follows the observations, the focal lengths and the options,
  // not the extrinsics.
  NormalizedSequence moved = d.seqs[0];
  moved.at(3, 5, 2).x += 1e-12;
  EXPECT_NE(PaperSequenceKey(d.scene.cameras, moved, o), key);
  std::vector<Camera> cams = d.scene.cameras;
  cams[1].K(0, 0) *= 1.001;
  EXPECT_NE(PaperSequenceKey(cams, d.seqs[0], o), key);
  PaperOptions o2 = o;
  o2.min_inliers = 13;
  EXPECT_NE(PaperSequenceKey(d.scene.cameras, d.seqs[0], o2), key);
  cams = d.scene.cameras;
  cams[2].cam_from_world_t.x() += 1.0;
  EXPECT_EQ(PaperSequenceKey(cams, d.seqs[0], o), key);

  const std::string dir = ::testing::TempDir() + "/tripose_paper_cache";
  MakeDirs(dir);
  const std::string path = PaperFrameCache::CachePath(dir + "/cameras.json");
  EXPECT_EQ(path, dir + "/cameras.paper-frames.bin");
  PaperFrameCache cache;
  cache.Add(key, frames[0]);
  cache.Write(path, 4);
  PaperFrameCache back;
  std::string why;
  ASSERT_TRUE(back.Read(path, 4, &why)) << why;
  const std::vector<PaperFrame>* hit = back.Find(key);
  ASSERT_NE(hit, nullptr);
  EXPECT_EQ(back.Find(key + 1), nullptr);
  // What PaperTriangulation reads comes back bit for bit, so the
  // triangulation from the cache is the fresh one.
  const RigTriangulation fresh = PaperTriangulation(d.scene.cameras, frames[0], d.seqs[0]);
  const RigTriangulation cached = PaperTriangulation(d.scene.cameras, *hit, d.seqs[0]);
  ASSERT_EQ(fresh.pose3d_world.data.size(), cached.pose3d_world.data.size());
  int finite = 0;
  for (size_t i = 0; i < fresh.pose3d_world.data.size(); ++i) {
    const float a = fresh.pose3d_world.data[i], b = cached.pose3d_world.data[i];
    EXPECT_TRUE(a == b || (std::isnan(a) && std::isnan(b))) << i;
    finite += std::isfinite(a);
  }
  EXPECT_GT(finite, 100);
  EXPECT_EQ(fresh.quality_px, cached.quality_px);
  EXPECT_EQ(fresh.views_used, cached.views_used);
  bool reused = false;
  SolveOrReusePaperFrames(d.scene.cameras, d.seqs[0], o, 1, &back, &reused);
  EXPECT_TRUE(reused);
  SolveOrReusePaperFrames(d.scene.cameras, moved, o, 1, &back, &reused);
  EXPECT_FALSE(reused);

  // Another camera count, a flipped byte, a truncation: refused whole.
  EXPECT_FALSE(back.Read(path, 3, &why));
  EXPECT_EQ(back.size(), 0u);
  const std::string bytes = ReadFile(path);
  std::string damaged = bytes;
  damaged[damaged.size() / 2] ^= 0x10;
  WriteFileAtomic(path, damaged);
  EXPECT_FALSE(back.Read(path, 4, &why));
  EXPECT_NE(why.find("checksum"), std::string::npos) << why;
  WriteFileAtomic(path, bytes.substr(0, bytes.size() - 20));
  EXPECT_FALSE(back.Read(path, 4, &why));
  WriteFileAtomic(path, "not a cache");
  EXPECT_FALSE(back.Read(path, 4, &why));
  EXPECT_FALSE(back.Read(dir + "/absent.bin", 4, &why));
  EXPECT_EQ(back.size(), 0u);
}

}  // namespace
}  // namespace tripose
