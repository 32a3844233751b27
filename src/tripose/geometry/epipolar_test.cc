#include "tripose/geometry/epipolar.h"

#include "tripose/geometry/epipolar_estimator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <gtest/gtest.h>

#include "tripose/core/error.h"
#include "tripose/geometry/ransac.h"
#include "tripose/geometry/rotation.h"
#include "tripose/geometry/smallest_eigenvector.h"
#include "tripose/geometry/test_scene.h"

namespace tripose {
namespace {

using testing_scene::RandomPoints;
using testing_scene::RingRig;

struct TwoViews {
  Camera c1, c2;
  Eigen::Matrix3d R;  // cam2_from_cam1
  Eigen::Vector3d t;
  std::vector<Eigen::Vector3d> X;
  std::vector<Eigen::Vector2d> px1, px2, n1, n2;
};

// Two cameras of a 4-camera ring (adjacent: ~90 degrees apart), n points.
TwoViews MakeTwoViews(int n, double noise_px, uint64_t seed, int second = 1) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_px);
  const auto rig = RingRig(4);
  TwoViews v;
  v.c1 = rig[0];
  v.c2 = rig[second];
  v.R = v.c2.cam_from_world_R * v.c1.cam_from_world_R.transpose();
  v.t = v.c2.cam_from_world_t - v.R * v.c1.cam_from_world_t;
  v.X = RandomPoints(n, &rng);
  for (const auto& X : v.X) {
    Eigen::Vector2d p1 = v.c1.Project(X), p2 = v.c2.Project(X);
    if (noise_px > 0) {
      p1 += Eigen::Vector2d(noise(rng), noise(rng));
      p2 += Eigen::Vector2d(noise(rng), noise(rng));
    }
    v.px1.push_back(p1);
    v.px2.push_back(p2);
    v.n1.push_back(v.c1.PixelToNormalized(p1));
    v.n2.push_back(v.c2.PixelToNormalized(p2));
  }
  return v;
}

Eigen::Matrix3d TrueF(const TwoViews& v) {
  const Eigen::Matrix3d E = EssentialFromPose(v.R, v.t);
  Eigen::Matrix3d F = v.c2.K.inverse().transpose() * E * v.c1.K.inverse();
  return F / F.norm();
}

double SignedDistanceUpToScale(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  const Eigen::Matrix3d a = A / A.norm(), b = B / B.norm();
  return std::min((a - b).norm(), (a + b).norm());
}

TEST(Epipolar, EightPointRecoversFOnExactData) {
  const TwoViews v = MakeTwoViews(40, 0.0, 1);
  Eigen::Matrix3d F;
  ASSERT_TRUE(EightPointFundamental(v.px1, v.px2, &F));
  for (size_t i = 0; i < v.px1.size(); ++i) {
    const double algebraic = v.px2[i].homogeneous().dot(F * v.px1[i].homogeneous());
    EXPECT_LT(std::abs(algebraic), 1e-10);
    EXPECT_LT(std::sqrt(SampsonErrorSq(F, v.px1[i], v.px2[i])), 1e-8);  // pixels
  }
  EXPECT_LT(SignedDistanceUpToScale(F, TrueF(v)), 1e-9);
  EXPECT_NEAR(F.norm(), 1.0, 1e-12);
  EXPECT_LT(std::abs(F.determinant()), 1e-14);  // rank 2
}

TEST(Epipolar, EightPointMinimalSampleIsExact) {
  const TwoViews v = MakeTwoViews(8, 0.0, 2);
  Eigen::Matrix3d F;
  ASSERT_TRUE(EightPointFundamental(v.px1, v.px2, &F));
  EXPECT_LT(SignedDistanceUpToScale(F, TrueF(v)), 1e-8);
}

// The closest rank-2 matrix: against the SVD on random matrices, and on
// matrices whose two smallest singular values are (nearly) equal, where the
// answer is not unique but its distance to F must still be the smallest
// singular value.
TEST(Epipolar, ProjectToRank2IsTheClosestRankTwoMatrix) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0, 1);
  std::uniform_real_distribution<double> e(-12, 0);
  for (int trial = 0; trial < 3000; ++trial) {
    const Eigen::Matrix3d U = AngleAxisToRotation(Eigen::Vector3d(g(rng), g(rng), g(rng)));
    const Eigen::Matrix3d V = AngleAxisToRotation(Eigen::Vector3d(g(rng), g(rng), g(rng)));
    Eigen::Vector3d sv;
    sv(0) = 1.0;
    if (trial % 3 == 2) {  // sigma_2 ~ sigma_3
      sv(1) = std::pow(10.0, e(rng) / 3);
      sv(2) = sv(1) * (1 - std::pow(10.0, e(rng)));
    } else {
      sv(1) = std::pow(10.0, e(rng) / 6);
      sv(2) = sv(1) * std::pow(10.0, e(rng) / 2) * (trial % 3 == 0 ? 1.0 : 0.3);
    }
    const double scale = std::pow(10.0, 3 * g(rng));
    const Eigen::Matrix3d F = scale * U * sv.asDiagonal() * V.transpose();
    const Eigen::Matrix3d P = ProjectToRank2(F);
    ASSERT_TRUE(P.allFinite()) << trial;
    // Rank 2 and the optimal distance sigma_3.
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(P);
    EXPECT_LE(svd.singularValues()(2), 1e-12 * scale) << trial;
    EXPECT_NEAR((F - P).norm(), scale * sv(2), 1e-10 * scale) << trial;
    if (trial % 3 != 2 && sv(1) - sv(2) > 1e-3 * sv(1)) {
      Eigen::Vector3d s2 = sv;
      s2(2) = 0;
      const Eigen::Matrix3d expected = scale * U * s2.asDiagonal() * V.transpose();
      EXPECT_LT((P - expected).norm(), 1e-9 * scale) << trial;
    }
  }
  EXPECT_TRUE(ProjectToRank2(Eigen::Matrix3d::Zero()).isZero());
}

// The minimal samples of the estimator (null vector from rows normalised over
// the whole set, rank 2 in the sample's frame) give the same F as the
// 8-point on the sample alone, to rounding, with and without noise.
// The refit's inverse iteration against the full eigendecomposition: the same
// accept/reject decision, a Rayleigh quotient as low (to rounding), the same
// vector where the gap is clear; both paths taken; degenerate input rejected.
TEST(Epipolar, SmallestEigenvectorMatchesTheEigensolver) {
  using epipolar_internal::SmallestEigenvector9;
  using epipolar_internal::SmallestEigenvector9ByEigensolver;
  int fast = 0, full = 0, rejected = 0;
  for (const double noise : {0.0, 2.0, 5.0, 10.0})
    for (int trial = 0; trial < 150; ++trial) {
      const int n = 9 + trial % 9;
      // Boxes from a body-sized volume (ill-conditioned) to the whole room.
      const Eigen::Vector3d half = trial % 3 == 0   ? Eigen::Vector3d(0.2, 0.5, 0.2)
                                   : trial % 3 == 1 ? Eigen::Vector3d(0.4, 0.8, 0.4)
                                                    : Eigen::Vector3d(0.6, 0.6, 0.9);
      const auto M = testing_scene::HartleyNormalMatrix(n, noise, half, 1000 + trial);
      Eigen::Matrix<double, 9, 1> v, ve;
      bool used = false;
      const bool ok = SmallestEigenvector9(M, &v, &used);
      const bool oke = SmallestEigenvector9ByEigensolver(M, &ve);
      ASSERT_EQ(ok, oke) << "noise " << noise << " trial " << trial;
      (used ? full : fast) += 1;
      if (!ok) {
        ++rejected;
        continue;
      }
      EXPECT_NEAR(v.norm(), 1.0, 1e-14);
      const double tr = M.trace();
      EXPECT_LE(v.dot(M * v), ve.dot(M * ve) + 1e-15 * tr) << "noise " << noise << " trial " << trial;
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> eig(M);
      const double gap = eig.eigenvalues()(1) - eig.eigenvalues()(0);
      if (gap > 1e-6 * tr) {
        EXPECT_LT(std::min((v - ve).norm(), (v + ve).norm()), 1e-9) << "noise " << noise << " trial " << trial;
      }
    }
  EXPECT_GT(fast, 300);  // the fast path carries most cases
  EXPECT_GT(full, 0);    // and some go to the eigensolver (slow convergence)
  EXPECT_EQ(rejected, 0);

  // A two-dimensional null space (8 rows of rank 7, plus a copy): rejected
  // by both paths.
  Eigen::Matrix<double, 9, 9> D = Eigen::Matrix<double, 9, 9>::Zero();
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int i = 0; i < 7; ++i) {
    Eigen::Matrix<double, 9, 1> r;
    for (int j = 0; j < 9; ++j) r(j) = g(rng);
    D += r * r.transpose();
  }
  Eigen::Matrix<double, 9, 1> v;
  EXPECT_FALSE(SmallestEigenvector9(D, &v));
  EXPECT_FALSE(SmallestEigenvector9ByEigensolver(D, &v));
  // Not finite, or zero.
  Eigen::Matrix<double, 9, 9> bad = testing_scene::HartleyNormalMatrix(12, 2.0, {0.6, 0.6, 0.9}, 3);
  bad(2, 3) = bad(3, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(SmallestEigenvector9(bad, &v));
  EXPECT_FALSE(SmallestEigenvector9(Eigen::Matrix<double, 9, 9>::Zero(), &v));
}

TEST(EpipolarEstimator, MinimalSamplesMatchTheEightPointOnTheSample) {
  for (const double noise : {0.0, 2.0}) {
    const TwoViews v = MakeTwoViews(17, noise, noise == 0 ? 5 : 6);
    EpipolarEstimatorOptions o;
    o.refit = EpipolarRefit::kLinear;
    const EpipolarEstimator<8> est(v.n1.data(), v.n2.data(), nullptr, 17, o);
    std::mt19937_64 rng(11);
    for (int trial = 0; trial < 200; ++trial) {
      std::vector<int> all(17);
      for (int i = 0; i < 17; ++i) all[i] = i;
      std::shuffle(all.begin(), all.end(), rng);
      const std::vector<int> sample(all.begin(), all.begin() + 8);
      std::vector<Eigen::Matrix3d> models;
      ASSERT_EQ(est.GenerateModels(sample, &models), 1);
      const Eigen::Matrix3d& F = models[0];
      EXPECT_NEAR(F.norm(), 1.0, 1e-12);
      EXPECT_LT(std::abs(F.determinant()), 1e-12);
      Eigen::Matrix3d Fs;
      ASSERT_TRUE(EightPointSolve(v.n1.data(), v.n2.data(), nullptr, sample.data(), 8, false, &Fs));
      EXPECT_LT(SignedDistanceUpToScale(F, Fs), 1e-8) << trial;
      if (noise == 0) {
        const Eigen::Matrix3d E = EssentialFromPose(v.R, v.t);
        EXPECT_LT(SignedDistanceUpToScale(F, E), 1e-8) << trial;
      }
    }
    // A repeated datum makes the sample degenerate.
    const std::vector<int> repeated = {0, 1, 2, 3, 4, 5, 6, 6};
    std::vector<Eigen::Matrix3d> models;
    EXPECT_EQ(est.GenerateModels(repeated, &models), 0);
  }
}

// The batch path (several minimal samples per call, one per SIMD lane)
// against the one-by-one path, sample by sample: the same model to rounding
// (up to sign), the same score and inliers, the same degenerate samples.
TEST(EpipolarEstimator, BatchSamplesMatchTheOneByOnePath) {
  for (const double noise : {0.0, 2.0, 8.0}) {
    const TwoViews v = MakeTwoViews(17, noise, 21 + static_cast<int>(noise));
    EpipolarEstimatorOptions o;
    o.refit = EpipolarRefit::kLinear;
    const EpipolarEstimator<8> est(v.n1.data(), v.n2.data(), nullptr, 17, o);
    const int lanes = est.BatchLanes();
    ASSERT_GT(lanes, 1);
    const double th = 3.0 / (v.c1.MeanFocal() + v.c2.MeanFocal());
    const double th2 = th * th;
    std::mt19937_64 rng(5);
    int compared = 0;
    for (int trial = 0; trial < 300; ++trial) {
      const int count = 1 + trial % lanes;
      std::vector<int> samples;
      for (int l = 0; l < count; ++l) {
        std::vector<int> all(17);
        for (int i = 0; i < 17; ++i) all[i] = i;
        std::shuffle(all.begin(), all.end(), rng);
        if (trial % 7 == 3 && l == count - 1) all[7] = all[6];  // a repeated datum: degenerate
        samples.insert(samples.end(), all.begin(), all.begin() + 8);
      }
      std::vector<Eigen::Matrix3d> F(lanes);
      std::vector<double> score(lanes);
      std::vector<int> inl(lanes);
      std::vector<char> ok(lanes);
      est.GenerateAndScoreBatch(samples.data(), count, th2, F.data(), score.data(), inl.data(), ok.data());
      for (int l = 0; l < count; ++l) {
        const std::vector<int> one(samples.begin() + 8 * l, samples.begin() + 8 * l + 8);
        std::vector<Eigen::Matrix3d> models;
        const int m = est.GenerateModels(one, &models);
        ASSERT_EQ(ok[l] != 0, m == 1) << "noise " << noise << " trial " << trial << " lane " << l;
        if (m == 0) continue;
        EXPECT_LT(SignedDistanceUpToScale(F[l], models[0]), 1e-9) << trial << " " << l;
        EXPECT_NEAR(F[l].norm(), 1.0, 1e-12);
        double s1 = 0.0;
        const int i1 = est.Score(models[0], th2, &s1);
        EXPECT_EQ(inl[l], i1) << trial << " " << l;
        EXPECT_NEAR(score[l], s1, 1e-9 * th2 + 1e-6 * s1) << trial << " " << l;
        ++compared;
      }
    }
    EXPECT_GT(compared, 500);
  }
}

// Score against the plain sum
// of w_i min(r_i^2, th2) over the Sampson errors, for every n from 0 to 23,
// with a non-finite point and with and without weights.
TEST(EpipolarEstimator, ScoreIsTheWeightedSumOfTruncatedSampsonErrors) {
  const TwoViews v = MakeTwoViews(23, 3.0, 77);
  std::vector<Eigen::Vector2d> x1 = v.n1, x2 = v.n2;
  x2[5] = Eigen::Vector2d(std::nan(""), 0.1);
  x1[9] += Eigen::Vector2d(0.2, -0.1);  // an outlier
  std::vector<double> w(23);
  for (int i = 0; i < 23; ++i) w[i] = 0.25 + 0.05 * i;
  const Eigen::Matrix3d F = TrueF(v);
  const double th = 3.0 / (v.c1.MeanFocal() + v.c2.MeanFocal()), th2 = th * th;
  for (const bool weighted : {false, true})
    for (int n = 0; n <= 23; ++n) {
      EpipolarEstimatorOptions o;
      const EpipolarEstimator<8> est(x1.data(), x2.data(), weighted ? w.data() : nullptr, n, o);
      double want = 0.0;
      int want_inliers = 0;
      for (int i = 0; i < n; ++i) {
        const double e2 = SampsonErrorSq(F, x1[i], x2[i]);
        const bool in = e2 <= th2;  // NaN is never an inlier
        want += (weighted ? w[i] : 1.0) * (in ? e2 : th2);
        want_inliers += in;
      }
      double got = 0.0;
      EXPECT_EQ(est.Score(F, th2, &got), want_inliers) << "n " << n;
      EXPECT_NEAR(got, want, 1e-12 * (1.0 + want)) << "n " << n;
    }
}

// RANSAC through the batch path draws the same samples and stops at the
// same sample as one by one: over paper-like pairs (17 joints, 2-10 px,
// some outliers) the iterations, models scored and inliers agree.
TEST(EpipolarEstimator, BatchRansacStopsWhereTheOneByOneLoopStops) {
  int same = 0, total = 0;
  for (int trial = 0; trial < 120; ++trial) {
    const double noise = 2.0 + (trial % 5) * 2.0;
    TwoViews v = MakeTwoViews(17, noise, 100 + trial, 1 + trial % 3);
    std::mt19937_64 rng(trial);
    for (int k = 0; k < 2; ++k) v.n2[rng() % 17] += Eigen::Vector2d(0.05, -0.03);  // outliers
    RansacOptions ro;
    ro.threshold = 3.0 / (v.c1.MeanFocal() + v.c2.MeanFocal());
    ro.min_iterations = 1;
    ro.max_iterations = 2000;
    ro.seed = trial;
    ro.refine = false;
    ro.local_optimization = trial % 2 == 0;
    EpipolarEstimatorOptions batched, serial;
    serial.batch = false;
    const EpipolarEstimator<8> eb(v.n1.data(), v.n2.data(), nullptr, 17, batched);
    const EpipolarEstimator<8> es(v.n1.data(), v.n2.data(), nullptr, 17, serial);
    ASSERT_GT(eb.BatchLanes(), 1);
    ASSERT_EQ(es.BatchLanes(), 0);
    Eigen::Matrix3d Fb, Fs;
    const RansacStats sb = Ransac(eb, ro, &Fb);
    const RansacStats ss = Ransac(es, ro, &Fs);
    ++total;
    if (sb.iterations == ss.iterations && sb.num_models == ss.num_models && sb.inlier_mask == ss.inlier_mask &&
        SignedDistanceUpToScale(Fb, Fs) < 1e-8)
      ++same;
    else
      ADD_FAILURE() << "trial " << trial << ": iterations " << sb.iterations << " / " << ss.iterations << ", inliers "
                    << sb.num_inliers << " / " << ss.num_inliers;
  }
  EXPECT_EQ(same, total);
}

TEST(Epipolar, PoseFromEssentialThroughDecompositionAndCheirality) {
  for (int pair : {1, 2, 3}) {
    const TwoViews v = MakeTwoViews(50, 0.0, 10 + pair, pair);
    // Through F in pixels: E = K2^T F K1.
    Eigen::Matrix3d F;
    ASSERT_TRUE(EightPointFundamental(v.px1, v.px2, &F));
    const Eigen::Matrix3d E = ProjectToEssential(v.c2.K.transpose() * F * v.c1.K);
    RelativePose pose;
    ASSERT_TRUE(RecoverPoseFromEssential(E, v.n1, v.n2, &pose));
    EXPECT_LT(RotationErrorDeg(pose.R, v.R), 1e-6) << "pair 0-" << pair;
    EXPECT_LT(AngleBetweenDeg(pose.t, v.t), 1e-6);
    EXPECT_NEAR(pose.t.norm(), 1.0, 1e-12);
    EXPECT_EQ(pose.num_in_front, 50);
    // Directly on normalised coordinates.
    Eigen::Matrix3d E2;
    ASSERT_TRUE(EightPointEssential(v.n1, v.n2, &E2));
    RelativePose pose2;
    ASSERT_TRUE(RecoverPoseFromEssential(E2, v.n1, v.n2, &pose2));
    EXPECT_LT(RotationErrorDeg(pose2.R, v.R), 1e-6);
    EXPECT_LT(AngleBetweenDeg(pose2.t, v.t), 1e-6);
  }
}

TEST(Epipolar, DecomposeEssentialGivesFourSolutionsOneTrue) {
  const TwoViews v = MakeTwoViews(10, 0.0, 3);
  Eigen::Matrix3d R[4];
  Eigen::Vector3d t[4];
  DecomposeEssential(EssentialFromPose(v.R, v.t.normalized()), R, t);
  int matches = 0;
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(R[i].determinant(), 1.0, 1e-12);
    EXPECT_LT((R[i].transpose() * R[i] - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(t[i].norm(), 1.0, 1e-12);
    // Every solution reproduces E up to scale.
    EXPECT_LT(SignedDistanceUpToScale(EssentialFromPose(R[i], t[i]), EssentialFromPose(v.R, v.t)), 1e-12);
    if (RotationErrorDeg(R[i], v.R) < 1e-8 && AngleBetweenDeg(t[i], v.t) < 1e-8) ++matches;
  }
  EXPECT_EQ(matches, 1);
  // The two rotations differ by 180 degrees about the baseline.
  EXPECT_NEAR(RotationErrorDeg(R[0], R[2]), 180.0, 1e-6);
}

TEST(Epipolar, ProjectToEssentialHasEqualSingularValues) {
  std::mt19937_64 rng(4);
  Eigen::Matrix3d M = testing_scene::RandomRotation(&rng);
  M(0, 1) += 0.3;
  const Eigen::Matrix3d E = ProjectToEssential(M);
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(E);
  EXPECT_NEAR(svd.singularValues()(0), svd.singularValues()(1), 1e-12);
  EXPECT_LT(svd.singularValues()(2), 1e-12);
}

TEST(Epipolar, SampsonOfRectifiedPairIsHalfTheSquaredRowOffset) {
  // F of a pure x translation: x2^T F x1 = v1 - v2; the optimal correction
  // moves each point by d/2, so the squared geometric error is d^2 / 2.
  Eigen::Matrix3d F;
  F << 0, 0, 0, 0, 0, -1, 0, 1, 0;
  EXPECT_NEAR(SampsonErrorSq(F, {3.0, 2.0}, {-7.0, 5.0}), 9.0 / 2.0, 1e-15);
  EXPECT_EQ(SampsonErrorSq(F, {3.0, 2.0}, {1.0, 2.0}), 0.0);
  EXPECT_TRUE(std::isnan(SampsonErrorSq(F, {std::nan(""), 2.0}, {1.0, 2.0})));
}

TEST(Epipolar, FundamentalRansacWithOutliers) {
  TwoViews v = MakeTwoViews(300, 0.5, 5);
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> u(0, 1000);
  std::vector<char> truth(v.px1.size(), 1);
  for (size_t i = 0; i < v.px1.size(); i += 3) {  // a third are outliers
    v.px2[i] = Eigen::Vector2d(u(rng), u(rng));
    truth[i] = 0;
  }
  RansacOptions opt;
  opt.threshold = 2.0;  // pixels
  opt.seed = 1;
  const FundamentalRansacResult r = FundamentalRansac(v.px1, v.px2, opt);
  ASSERT_TRUE(r.stats.success) << r.stats.BriefReport();
  int true_inliers_found = 0, outliers_accepted = 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    if (truth[i] && r.stats.inlier_mask[i]) ++true_inliers_found;
    if (!truth[i] && r.stats.inlier_mask[i]) ++outliers_accepted;
  }
  EXPECT_GE(true_inliers_found, 195);  // of 200
  EXPECT_LE(outliers_accepted, 3);     // random pairs may fall near their epipolar line
  const Eigen::Matrix3d E = ProjectToEssential(v.c2.K.transpose() * r.F * v.c1.K);
  RelativePose pose;
  ASSERT_TRUE(RecoverPoseFromEssential(E, v.n1, v.n2, &pose, &r.stats.inlier_mask));
  EXPECT_LT(RotationErrorDeg(pose.R, v.R), 0.3);
  EXPECT_LT(AngleBetweenDeg(pose.t, v.t), 1.0);
}

TEST(Epipolar, EssentialRansacPooledAndWeighted) {
  // Pooled: 3000 correspondences of two facing cameras, 1 px noise, 10%
  // gross outliers given a low confidence.
  TwoViews v = MakeTwoViews(3000, 1.0, 6, 2);
  std::mt19937_64 rng(98);
  std::uniform_real_distribution<double> u(-0.15, 0.15);
  std::vector<double> w(v.n1.size(), 0.9);
  std::vector<char> truth(v.n1.size(), 1);
  for (size_t i = 0; i < v.n1.size(); i += 10) {
    v.n2[i] = Eigen::Vector2d(u(rng), u(rng));
    w[i] = 0.3;
    truth[i] = 0;
  }
  RansacOptions opt;
  opt.threshold = 3.0 / (v.c1.MeanFocal() + v.c2.MeanFocal());  // the paper's threshold, normalised
  opt.seed = 3;
  const EssentialRansacResult plain = EssentialRansac(v.n1, v.n2, opt, &w, /*refine_pose=*/false);
  const EssentialRansacResult r = EssentialRansac(v.n1, v.n2, opt, &w);
  ASSERT_TRUE(r.stats.success && r.pose_valid) << r.stats.BriefReport();
  ASSERT_TRUE(plain.stats.success && plain.pose_valid) << plain.stats.BriefReport();
  int outliers_in = 0;
  for (size_t i = 0; i < truth.size(); ++i) outliers_in += !truth[i] && r.stats.inlier_mask[i];
  EXPECT_LT(outliers_in, 10);  // of 300
  EXPECT_GT(r.stats.inlier_ratio, 0.7);
  const double rot = RotationErrorDeg(r.pose.R, v.R), rot_plain = RotationErrorDeg(plain.pose.R, v.R);
  EXPECT_LT(rot, 0.05);
  EXPECT_LT(AngleBetweenDeg(r.pose.t, v.t), 0.05);
  EXPECT_LT(rot, rot_plain);  // the 5-dof refinement helps
  EXPECT_GT(r.pose.num_in_front, 2000);
}

TEST(Epipolar, RefineRelativePose) {
  const TwoViews v = MakeTwoViews(500, 0.0, 12, 1);
  // Exact data from a perturbed start converges to the truth.
  RelativePose pose;
  pose.R = v.R * AngleAxisToRotation({0.01, -0.02, 0.015});
  pose.t = (v.t.normalized() + Eigen::Vector3d(0.02, 0.01, -0.03)).normalized();
  const RelativePoseRefineSummary s = RefineRelativePose(v.n1, v.n2, &pose);
  ASSERT_TRUE(s.success) << s.BriefReport();
  EXPECT_LT(RotationErrorDeg(pose.R, v.R), 1e-6) << s.BriefReport();
  EXPECT_LT(AngleBetweenDeg(pose.t, v.t), 1e-6);
  EXPECT_LT(s.final_cost, 1e-20);
  EXPECT_GT(s.initial_cost, 1e-8);
  EXPECT_EQ(pose.num_in_front, 500);
  // Too few residuals: no change, no success.
  RelativePose p2 = pose;
  std::vector<char> mask(v.n1.size(), 0);
  mask[0] = mask[1] = mask[2] = 1;
  EXPECT_FALSE(RefineRelativePose(v.n1, v.n2, &p2, {}, &mask).success);
  EXPECT_EQ(p2.R, pose.R);
}

TEST(Epipolar, DegenerateInputIsRejected) {
  const TwoViews v = MakeTwoViews(20, 0.0, 7);
  Eigen::Matrix3d F = Eigen::Matrix3d::Constant(42.0);
  const Eigen::Matrix3d untouched = F;
  // Fewer than 8 points.
  std::vector<Eigen::Vector2d> a(v.px1.begin(), v.px1.begin() + 7), b(v.px2.begin(), v.px2.begin() + 7);
  EXPECT_FALSE(EightPointFundamental(a, b, &F));
  // NaN.
  std::vector<Eigen::Vector2d> nan1 = v.px1;
  nan1[3].x() = std::nan("");
  EXPECT_FALSE(EightPointFundamental(nan1, v.px2, &F));
  // All points of image 1 collinear (a 3-dimensional family of F).
  std::vector<Eigen::Vector2d> line1;
  for (size_t i = 0; i < v.px1.size(); ++i) line1.emplace_back(10.0 + 17.0 * i, 5.0 + 3.0 * i);
  EXPECT_FALSE(EightPointFundamental(line1, v.px2, &F));
  // Coincident points.
  std::vector<Eigen::Vector2d> same(20, Eigen::Vector2d(500, 500));
  EXPECT_FALSE(EightPointFundamental(same, v.px2, &F));
  // Planar scene: points on the plane z = 1 (any [e']x H fits).
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-0.8, 0.8);
  std::vector<Eigen::Vector2d> p1, p2;
  for (int i = 0; i < 30; ++i) {
    const Eigen::Vector3d X(u(rng), u(rng), 1.0);
    p1.push_back(v.c1.Project(X));
    p2.push_back(v.c2.Project(X));
  }
  EXPECT_FALSE(EightPointFundamental(p1, p2, &F));
  // Only 7 points with a positive weight.
  std::vector<double> w(v.px1.size(), 0.0);
  for (int i = 0; i < 7; ++i) w[i] = 1.0;
  EXPECT_FALSE(EightPointFundamental(v.px1, v.px2, &F, &w));
  EXPECT_EQ(F, untouched);
  // RANSAC on too few points: a normal "no solution", not an exception.
  const FundamentalRansacResult r = FundamentalRansac(a, b, RansacOptions());
  EXPECT_FALSE(r.stats.success);
  const EssentialRansacResult re = EssentialRansac(line1, v.px2, RansacOptions());
  EXPECT_FALSE(re.stats.success);
  // Size mismatch is a precondition error with a message.
  EXPECT_THROW(EightPointFundamental(a, v.px2, &F), Error);
  RelativePose pose;
  EXPECT_FALSE(RecoverPoseFromEssential(Eigen::Matrix3d::Constant(std::nan("")), v.n1, v.n2, &pose));
}

TEST(Epipolar, WeightsDownweightCorruptedPoints) {
  TwoViews v = MakeTwoViews(60, 0.0, 9);
  std::vector<double> w(v.px1.size(), 1.0);
  for (int i = 0; i < 5; ++i) {
    v.px2[i] += Eigen::Vector2d(40, -30);
    w[i] = 0.0;  // zero weight: ignored completely
  }
  Eigen::Matrix3d F;
  ASSERT_TRUE(EightPointFundamental(v.px1, v.px2, &F, &w));
  EXPECT_LT(SignedDistanceUpToScale(F, TrueF(v)), 1e-9);
  Eigen::Matrix3d Fu;
  ASSERT_TRUE(EightPointFundamental(v.px1, v.px2, &Fu));
  EXPECT_GT(SignedDistanceUpToScale(Fu, TrueF(v)), 1e-4);
}

// The one estimator, in each refit mode: on 0.3 px noise and 20% outliers the
// refit on the true inliers, started from a minimal sample's model, lowers
// the MSAC score below that model's, keeps the true inliers in and the
// outliers out, and recovers E up to noise.
TEST(EpipolarEstimator, EveryRefitModeFitsTheInliers) {
  TwoViews v = MakeTwoViews(400, 0.3, 91);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::vector<int> inliers;
  for (int i = 0; i < 400; ++i) {
    if (i % 5 == 0) {
      v.n2[i] = Eigen::Vector2d(u(rng), u(rng));
    } else {
      inliers.push_back(i);
    }
  }
  const double th = 3.0 / v.c1.MeanFocal();
  const Eigen::Matrix3d E_true = EssentialFromPose(v.R, v.t);
  for (EpipolarRefit refit :
       {EpipolarRefit::kLinear, EpipolarRefit::kLinearSampson, EpipolarRefit::kCauchyReweighted}) {
    SCOPED_TRACE(static_cast<int>(refit));
    EpipolarEstimatorOptions o;
    o.essential = true;
    o.refit = refit;
    o.refit_passes = 2;
    o.threshold = th;
    const EpipolarEstimator<8> est(v.n1.data(), v.n2.data(), nullptr, 400, o);
    // Start (the iterative mode) from a minimal sample of inliers, as RANSAC does.
    std::vector<Eigen::Matrix3d> models;
    ASSERT_EQ(est.GenerateModels(std::vector<int>(inliers.begin(), inliers.begin() + 8), &models), 1);
    Eigen::Matrix3d E = models[0];
    double score_start = 0;
    est.Score(E, th * th, &score_start);
    ASSERT_TRUE(est.Refine(inliers, &E));
    EXPECT_LT(SignedDistanceUpToScale(E, E_true), 0.02);
    double score_fit = 0, score_true = 0;
    const int n_fit = est.Score(E, th * th, &score_fit);
    const int n_true = est.Score(E_true, th * th, &score_true);
    EXPECT_GE(n_fit, n_true - 4);
    EXPECT_LT(score_fit, score_start);
    // Outliers stay out.
    int outliers_in = 0;
    for (int i = 0; i < 400; i += 5) outliers_in += est.IsInlier(E, i, th * th);
    EXPECT_LE(outliers_in, 4);
  }
}

// Weights scale the MSAC score: doubling every weight doubles it; a null
// weight array is all ones; the 16-point sample solves the same model.
TEST(EpipolarEstimator, WeightsScaleTheScoreAndSixteenPointSamplesSolve) {
  const TwoViews v = MakeTwoViews(64, 0.5, 17);
  const std::vector<double> ones(64, 1.0), twos(64, 2.0);
  EpipolarEstimatorOptions o;
  o.essential = true;
  const EpipolarEstimator<16> a(v.n1.data(), v.n2.data(), nullptr, 64, o);
  const EpipolarEstimator<16> b(v.n1.data(), v.n2.data(), ones.data(), 64, o);
  const EpipolarEstimator<16> c(v.n1.data(), v.n2.data(), twos.data(), 64, o);
  std::vector<int> sample(16);
  for (int i = 0; i < 16; ++i) sample[i] = 3 * i;
  std::vector<Eigen::Matrix3d> models;
  ASSERT_EQ(a.GenerateModels(sample, &models), 1);
  EXPECT_LT(SignedDistanceUpToScale(models[0], EssentialFromPose(v.R, v.t)), 0.02);
  const double th2 = 1e-4;
  double sa = 0, sb = 0, sc = 0;
  EXPECT_EQ(a.Score(models[0], th2, &sa), b.Score(models[0], th2, &sb));
  c.Score(models[0], th2, &sc);
  EXPECT_EQ(sa, sb);
  EXPECT_NEAR(sc, 2 * sa, 1e-15);
  EXPECT_GT(sa, 0);
}

// weighted_samples = false: the sample solve ignores the weights (a sample
// with zero weights still solves), while the score still uses them.
TEST(EpipolarEstimator, UnweightedSamplesIgnoreTheWeights) {
  const TwoViews v = MakeTwoViews(16, 0.0, 4);
  std::vector<double> w(16, 1.0);
  for (int i = 0; i < 4; ++i) w[i] = 0.0;
  EpipolarEstimatorOptions o;
  o.essential = true;
  const EpipolarEstimator<8> weighted(v.n1.data(), v.n2.data(), w.data(), 16, o);
  o.weighted_samples = false;
  const EpipolarEstimator<8> unweighted(v.n1.data(), v.n2.data(), w.data(), 16, o);
  const std::vector<int> sample = {0, 1, 2, 3, 4, 5, 6, 7};
  std::vector<Eigen::Matrix3d> a, b;
  EXPECT_EQ(weighted.GenerateModels(sample, &a), 0);  // only 4 points with a positive weight
  ASSERT_EQ(unweighted.GenerateModels(sample, &b), 1);
  EXPECT_LT(SignedDistanceUpToScale(b[0], EssentialFromPose(v.R, v.t)), 1e-6);
  double score = -1;
  EXPECT_EQ(unweighted.Score(EssentialFromPose(v.R, v.t) + 1e-3 * Eigen::Matrix3d::Identity(), 1.0, &score), 16);
  double score_all = -1;
  const EpipolarEstimator<8> ones(v.n1.data(), v.n2.data(), nullptr, 16, o);
  ones.Score(EssentialFromPose(v.R, v.t) + 1e-3 * Eigen::Matrix3d::Identity(), 1.0, &score_all);
  EXPECT_LT(score, score_all);  // the zero weights drop four points from the score
}

TEST(EpipolarEstimator, OptionsAreChecked) {
  const TwoViews v = MakeTwoViews(16, 0.0, 3);
  EpipolarEstimatorOptions o;
  o.refit = EpipolarRefit::kCauchyReweighted;
  o.refit_passes = 0;
  EXPECT_THROW(EpipolarEstimator<8>(v.n1.data(), v.n2.data(), nullptr, 16, o), Error);
  o.refit_passes = 1;
  o.threshold = -1;
  EXPECT_THROW(EpipolarEstimator<8>(v.n1.data(), v.n2.data(), nullptr, 16, o), Error);
  o.refit = EpipolarRefit::kLinearSampson;
  o.refit_passes = 0;
  o.threshold = 0;
  EXPECT_NO_THROW(EpipolarEstimator<8>(v.n1.data(), v.n2.data(), nullptr, 16, o));
}

}  // namespace
}  // namespace tripose
