#include "tripose/geometry/ransac.h"

#include <cmath>
#include <random>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "tripose/core/error.h"

namespace tripose {
namespace {

// A 2D line a x + b y + c = 0 with a^2 + b^2 = 1.
using Line = Eigen::Vector3d;

class LineEstimator {
 public:
  static constexpr int kSampleSize = 2;
  explicit LineEstimator(const std::vector<Eigen::Vector2d>& pts) : pts_(pts) {}
  int num_data() const { return static_cast<int>(pts_.size()); }
  int GenerateModels(const std::vector<int>& sample, std::vector<Line>* models) const {
    const Eigen::Vector2d& p = pts_[sample[0]];
    const Eigen::Vector2d& q = pts_[sample[1]];
    const Eigen::Vector2d d = q - p;
    if (d.norm() < 1e-12) return 0;
    const Eigen::Vector2d nrm = Eigen::Vector2d(-d.y(), d.x()).normalized();
    models->push_back(Line(nrm.x(), nrm.y(), -nrm.dot(p)));
    return 1;
  }
  double Residual(const Line& l, int i) const { return l.x() * pts_[i].x() + l.y() * pts_[i].y() + l.z(); }
  int Score(const Line& l, double th2, double* score) const {
    int inl = 0;
    double s = 0;
    for (int i = 0; i < num_data(); ++i) {
      const double r2 = Residual(l, i) * Residual(l, i);
      if (r2 <= th2) ++inl;
      s += std::min(r2, th2);
    }
    *score = s;
    return inl;
  }
  bool Refine(const std::vector<int>& inliers, Line* l) const {  // total least squares
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (int i : inliers) mean += pts_[i];
    mean /= inliers.size();
    Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
    for (int i : inliers) C += (pts_[i] - mean) * (pts_[i] - mean).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(C);
    const Eigen::Vector2d nrm = es.eigenvectors().col(0);
    *l = Line(nrm.x(), nrm.y(), -nrm.dot(mean));
    ++refine_calls;
    return true;
  }
  bool IsInlier(const Line& l, int i, double th2) const { return Residual(l, i) * Residual(l, i) <= th2; }
  mutable int refine_calls = 0;

 private:
  const std::vector<Eigen::Vector2d>& pts_;
};

struct LineData {
  std::vector<Eigen::Vector2d> pts;
  std::vector<char> is_inlier;
};

// y = 2 x + 1 with sigma 0.01 noise, a fraction of uniform outliers in [-10, 10]^2.
LineData MakeLine(int n, double outlier_fraction, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-10, 10), ux(-4, 4);
  std::normal_distribution<double> noise(0, 0.01);
  LineData d;
  const int n_out = static_cast<int>(std::round(n * outlier_fraction));
  for (int i = 0; i < n; ++i) {
    if (i < n_out) {
      Eigen::Vector2d p(u(rng), u(rng));
      // keep true outliers away from the line (distance > 0.2)
      while (std::abs(2 * p.x() - p.y() + 1) / std::sqrt(5.0) < 0.2) p = Eigen::Vector2d(u(rng), u(rng));
      d.pts.push_back(p);
      d.is_inlier.push_back(0);
    } else {
      const double x = ux(rng);
      d.pts.emplace_back(x + noise(rng), 2 * x + 1 + noise(rng));
      d.is_inlier.push_back(1);
    }
  }
  // shuffle so the outliers are not a prefix
  for (int i = n - 1; i > 0; --i) {
    const int j = static_cast<int>(rng() % (i + 1));
    std::swap(d.pts[i], d.pts[j]);
    std::swap(d.is_inlier[i], d.is_inlier[j]);
  }
  return d;
}

TEST(Ransac, FindsTheLineUnderFortyPercentOutliers) {
  const LineData d = MakeLine(500, 0.4, 11);
  LineEstimator est(d.pts);
  RansacOptions opt;
  opt.threshold = 0.05;
  opt.seed = 42;
  Line line;
  const RansacStats stats = Ransac(est, opt, &line);
  ASSERT_TRUE(stats.success) << stats.BriefReport();
  int tp = 0, fp = 0, fn = 0;
  for (size_t i = 0; i < d.pts.size(); ++i) {
    if (stats.inlier_mask[i] && d.is_inlier[i]) ++tp;
    if (stats.inlier_mask[i] && !d.is_inlier[i]) ++fp;
    if (!stats.inlier_mask[i] && d.is_inlier[i]) ++fn;
  }
  EXPECT_EQ(fp, 0);
  EXPECT_LE(fn, 3);  // 0.05 is 5 sigma of the residual
  EXPECT_EQ(stats.num_inliers, tp + fp);
  EXPECT_NEAR(stats.inlier_ratio, 0.6, 0.01);
  // The line: y = 2x + 1  <=>  (2, -1, 1)/sqrt(5) up to sign.
  Line ref(2, -1, 1);
  ref /= std::sqrt(5.0);
  if (line.dot(ref) < 0) line = -line;
  EXPECT_LT((line - ref).norm(), 2e-3);
  // Adaptive stopping: for w = 0.6, s = 2, p = 0.999 about 16 samples suffice.
  EXPECT_LT(stats.iterations, 100);
  EXPECT_GE(stats.iterations, opt.min_iterations);
  EXPECT_GT(est.refine_calls, 0);
}

TEST(Ransac, DeterministicForASeed) {
  const LineData d = MakeLine(300, 0.4, 12);
  LineEstimator est(d.pts);
  RansacOptions opt;
  opt.threshold = 0.05;
  opt.seed = 7;
  Line a, b;
  const RansacStats sa = Ransac(est, opt, &a);
  const RansacStats sb = Ransac(est, opt, &b);
  EXPECT_EQ(sa.iterations, sb.iterations);
  EXPECT_EQ(sa.inlier_mask, sb.inlier_mask);
  EXPECT_EQ(a, b);
}

TEST(Ransac, RequiredIterations) {
  // log(0.001) / log(1 - 0.6^2) = 15.48 -> 16
  EXPECT_EQ(RansacRequiredIterations(0.6, 2, 0.999), 16);
  // log(0.01) / log(1 - 0.5^8) = 1176.7 -> 1177
  EXPECT_EQ(RansacRequiredIterations(0.5, 8, 0.99), 1177);
  EXPECT_EQ(RansacRequiredIterations(1.0, 8, 0.99), 1);
  EXPECT_GT(RansacRequiredIterations(0.0, 8, 0.99), 1000000);
}

TEST(Ransac, MaxIterationsBoundsTheLoop) {
  const LineData d = MakeLine(200, 0.9, 13);
  LineEstimator est(d.pts);
  RansacOptions opt;
  opt.threshold = 0.05;
  opt.max_iterations = 25;
  opt.min_iterations = 5;
  Line l;
  const RansacStats stats = Ransac(est, opt, &l);
  EXPECT_EQ(stats.iterations, 25);
}

TEST(Ransac, TooFewDataIsNotASuccess) {
  std::vector<Eigen::Vector2d> one = {{1, 2}};
  LineEstimator est(one);
  Line l;
  const RansacStats stats = Ransac(est, RansacOptions(), &l);
  EXPECT_FALSE(stats.success);
  EXPECT_EQ(stats.iterations, 0);
  ASSERT_EQ(stats.inlier_mask.size(), 1u);
  EXPECT_EQ(stats.inlier_mask[0], 0);
}

TEST(Ransac, DegenerateSamplesOnlyIsNotASuccess) {
  std::vector<Eigen::Vector2d> same(20, Eigen::Vector2d(1, 1));
  LineEstimator est(same);
  Line l;
  RansacOptions opt;
  opt.max_iterations = 50;
  const RansacStats stats = Ransac(est, opt, &l);
  EXPECT_FALSE(stats.success);
  EXPECT_EQ(stats.num_models, 0);
  EXPECT_EQ(stats.iterations, 50);
}

TEST(Ransac, OptionsCheck) {
  RansacOptions opt;
  EXPECT_NO_THROW(opt.Check());
  opt.confidence = 1.0;
  EXPECT_THROW(opt.Check(), Error);
  opt = RansacOptions();
  opt.threshold = -1;
  EXPECT_THROW(opt.Check(), Error);
  opt = RansacOptions();
  opt.lo_threshold_multiplier = 0.5;
  EXPECT_THROW(opt.Check(), Error);
  opt = RansacOptions();
  opt.lo_iterations = 0;
  EXPECT_THROW(opt.Check(), Error);
  opt = RansacOptions();
  opt.max_iterations = 5;
  opt.min_iterations = 6;
  EXPECT_THROW(opt.Check(), Error);
  try {
    opt.Check();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("max_iterations"), std::string::npos);
  }
}

TEST(Ransac, BriefReportNamesTheCounts) {
  RansacStats s;
  s.iterations = 12;
  s.num_inliers = 3;
  s.inlier_mask.assign(4, 1);
  s.inlier_ratio = 0.75;
  s.success = true;
  const std::string r = s.BriefReport();
  EXPECT_NE(r.find("3/4"), std::string::npos) << r;
  EXPECT_NE(r.find("12 iterations"), std::string::npos) << r;
}

}  // namespace
}  // namespace tripose
