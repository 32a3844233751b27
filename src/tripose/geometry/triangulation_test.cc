#include "tripose/geometry/triangulation.h"

#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "tripose/core/error.h"
#include "tripose/geometry/epipolar.h"
#include "tripose/geometry/test_scene.h"

namespace tripose {
namespace {

using testing_scene::LookAtCamera;
using testing_scene::NormalizedProjection;
using testing_scene::RandomPoints;
using testing_scene::RingRig;

Eigen::Matrix<double, 3, 4> PixelProjection(const Camera& c) { return c.K * NormalizedProjection(c); }

cv::Mat ToCv(const Eigen::MatrixXd& m) {
  cv::Mat out(static_cast<int>(m.rows()), static_cast<int>(m.cols()), CV_64F);
  for (int r = 0; r < m.rows(); ++r)
    for (int c = 0; c < m.cols(); ++c) out.at<double>(r, c) = m(r, c);
  return out;
}

// A random two-camera configuration looking at a cloud of points.
struct RandomPair {
  Camera c1, c2;
  Eigen::Matrix3d R;  // cam2_from_cam1
  Eigen::Vector3d t;
  Eigen::Matrix3d F;  // pixels
  std::vector<Eigen::Vector3d> X;
};

RandomPair MakeRandomPair(std::mt19937_64* rng, int n) {
  std::uniform_real_distribution<double> u(-1, 1), uf(800, 1500), ud(2.0, 6.0);
  RandomPair p;
  const Eigen::Vector3d target(0.2 * u(*rng), 0.2 * u(*rng), 1.0);
  auto random_center = [&]() -> Eigen::Vector3d {
    Eigen::Vector3d dir(u(*rng), u(*rng), 0.4 * u(*rng));
    if (dir.norm() < 0.2) dir = Eigen::Vector3d(1, 0, 0);
    return target + ud(*rng) * dir.normalized();
  };
  p.c1 = LookAtCamera(random_center(), target, uf(*rng));
  do {
    p.c2 = LookAtCamera(random_center(), target, uf(*rng));
  } while ((p.c1.CenterInWorld() - p.c2.CenterInWorld()).norm() < 0.5);
  p.R = p.c2.cam_from_world_R * p.c1.cam_from_world_R.transpose();
  p.t = p.c2.cam_from_world_t - p.R * p.c1.cam_from_world_t;
  p.F = p.c2.K.inverse().transpose() * EssentialFromPose(p.R, p.t) * p.c1.K.inverse();
  p.F /= p.F.norm();
  p.X = RandomPoints(n, rng, target, {0.5, 0.5, 0.8});
  return p;
}

Eigen::Vector2d At(const cv::Mat& m, int i) { return {m.at<cv::Vec2d>(0, i)[0], m.at<cv::Vec2d>(0, i)[1]}; }
Eigen::Vector3d Dehom(const cv::Mat& X4, int i) {
  return Eigen::Vector3d(X4.at<double>(0, i), X4.at<double>(1, i), X4.at<double>(2, i)) / X4.at<double>(3, i);
}
cv::Mat ToCvPoints(const std::vector<Eigen::Vector2d>& x, double scale = 1.0) {
  cv::Mat m(1, static_cast<int>(x.size()), CV_64FC2);
  for (size_t i = 0; i < x.size(); ++i)
    m.at<cv::Vec2d>(0, static_cast<int>(i)) = cv::Vec2d(scale * x[i].x(), scale * x[i].y());
  return m;
}

// Reference: cv::correctMatches + cv::triangulatePoints on random noisy
// two-view configurations (2 px noise, focal 800-1500 px, 2-6 m).
//  - normalised coordinates with E = [t]x R (the TriangulateOptimal path);
//  - pixel coordinates with the pixel F. cv::correctMatches is given the
//    pixels scaled by 1/1000 (the optimal correction is equivariant under a
//    common scaling, and OpenCV's root finder loses digits on raw pixel
//    coefficients); ours runs on the raw pixels.
// Both must agree within 1e-6 (px for pixels, focal-scaled for normalised)
// and 3D within 1e-6 relative. On raw pixels OpenCV is also run, and ours
// must never be farther from the observations than OpenCV's answer.
TEST(HartleySturm, MatchesOpenCvCorrectMatchesAndTriangulatePoints) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> noise(0.0, 2.0);
  double worst_norm_px = 0, worst_norm_rel = 0, worst_px = 0, worst_rel = 0, worst_methods = 0;
  int compared = 0, raw_disagree = 0;
  for (int config = 0; config < 100; ++config) {
    const RandomPair p = MakeRandomPair(&rng, 20);
    const int n = static_cast<int>(p.X.size());
    std::vector<Eigen::Vector2d> x1(n), x2(n), m1(n), m2(n);
    for (int i = 0; i < n; ++i) {
      x1[i] = p.c1.Project(p.X[i]) + Eigen::Vector2d(noise(rng), noise(rng));
      x2[i] = p.c2.Project(p.X[i]) + Eigen::Vector2d(noise(rng), noise(rng));
      m1[i] = p.c1.PixelToNormalized(x1[i]);
      m2[i] = p.c2.PixelToNormalized(x2[i]);
    }
    const double f = p.c1.MeanFocal();
    // Normalised, with E.
    const Eigen::Matrix3d E = EssentialFromPose(p.R, p.t);
    cv::Mat e1, e2, Xn4;
    cv::correctMatches(ToCv(E), ToCvPoints(m1), ToCvPoints(m2), e1, e2);
    Eigen::Matrix<double, 3, 4> I0 = Eigen::Matrix<double, 3, 4>::Zero();
    I0.leftCols<3>().setIdentity();
    Eigen::Matrix<double, 3, 4> Rt;
    Rt << p.R, p.t;
    cv::triangulatePoints(ToCv(I0), ToCv(Rt), e1, e2, Xn4);
    // Pixels, with F (OpenCV on scaled pixels, then scaled back).
    const double k = 1e-3;
    const Eigen::Matrix3d S = Eigen::Vector3d(1 / k, 1 / k, 1).asDiagonal();  // x_px = S x_scaled
    const Eigen::Matrix3d Fk = S.transpose() * p.F * S;
    cv::Mat c1, c2, X4, raw1, raw2;
    cv::correctMatches(ToCv(Fk), ToCvPoints(x1, k), ToCvPoints(x2, k), c1, c2);
    cv::Mat c1px = c1 / k, c2px = c2 / k;
    cv::triangulatePoints(ToCv(PixelProjection(p.c1)), ToCv(PixelProjection(p.c2)), c1px, c2px, X4);
    cv::correctMatches(ToCv(p.F), ToCvPoints(x1), ToCvPoints(x2), raw1, raw2);

    const HartleySturm hs_px(p.F), hs_n(E);
    const HartleySturm hs_px_companion(p.F, HartleySturm::RootMethod::kCompanion);
    for (int i = 0; i < n; ++i) {
      // Normalised.
      Eigen::Vector2d o1, o2;
      ASSERT_TRUE(hs_n.Correct(m1[i], m2[i], &o1, &o2));
      worst_norm_px = std::max({worst_norm_px, f * (o1 - At(e1, i)).norm(), f * (o2 - At(e2, i)).norm()});
      const Eigen::Vector3d Xn = TriangulateOptimal(p.R, p.t, m1[i], m2[i]);
      worst_norm_rel = std::max(worst_norm_rel, (Xn - Dehom(Xn4, i)).norm() / Dehom(Xn4, i).norm());
      // Pixels.
      ASSERT_TRUE(hs_px.Correct(x1[i], x2[i], &o1, &o2));
      EXPECT_LT(SampsonErrorSq(p.F, o1, o2), 1e-16);  // epipolar-consistent
      Eigen::Vector2d q1, q2;                         // the companion-matrix root finder gives the same
      ASSERT_TRUE(hs_px_companion.Correct(x1[i], x2[i], &q1, &q2));
      worst_methods = std::max({worst_methods, (q1 - o1).norm(), (q2 - o2).norm()});
      worst_px = std::max({worst_px, (o1 - At(c1px, i)).norm(), (o2 - At(c2px, i)).norm()});
      const Eigen::Vector3d Xo = TriangulateTwoViewLinear(PixelProjection(p.c1), PixelProjection(p.c2), o1, o2);
      worst_rel = std::max(worst_rel, (Xo - Dehom(X4, i)).norm() / Dehom(X4, i).norm());
      // Raw-pixel OpenCV: never closer to the observations than ours.
      const double d_ours = (o1 - x1[i]).squaredNorm() + (o2 - x2[i]).squaredNorm();
      const double d_cv = (At(raw1, i) - x1[i]).squaredNorm() + (At(raw2, i) - x2[i]).squaredNorm();
      EXPECT_LE(d_ours, d_cv * (1 + 1e-9) + 1e-12);
      if ((o1 - At(raw1, i)).norm() > 1e-6 || (o2 - At(raw2, i)).norm() > 1e-6) ++raw_disagree;
      ++compared;
    }
  }
  EXPECT_EQ(compared, 2000);
  EXPECT_LT(worst_norm_px, 1e-6) << "corrected normalised points, times the focal length";
  EXPECT_LT(worst_norm_rel, 1e-6) << "3D, relative (normalised E)";
  EXPECT_LT(worst_px, 1e-6) << "corrected points, pixels";
  EXPECT_LT(worst_rel, 1e-6) << "3D, relative (pixel F)";
  EXPECT_LT(worst_methods, 1e-8) << "isolation vs companion roots, pixels";
  std::printf(
      "Hartley-Sturm vs OpenCV over %d points: normalised %.3g px (focal-scaled), 3D %.3g rel; pixels %.3g px, "
      "3D %.3g rel; root methods %.3g px; raw-pixel cv::correctMatches differs by > 1e-6 px on %d points (never "
      "better)\n",
      compared, worst_norm_px, worst_norm_rel, worst_px, worst_rel, worst_methods, raw_disagree);
}

TEST(HartleySturm, IsOptimalAndExactWithoutNoise) {
  std::mt19937_64 rng(2);
  std::normal_distribution<double> noise(0.0, 3.0);
  for (int config = 0; config < 20; ++config) {
    const RandomPair p = MakeRandomPair(&rng, 10);
    for (const auto& X : p.X) {
      const Eigen::Vector2d x1 = p.c1.Project(X), x2 = p.c2.Project(X);
      Eigen::Vector2d o1, o2;
      ASSERT_TRUE(HartleySturmCorrect(p.F, x1, x2, &o1, &o2));
      EXPECT_LT((o1 - x1).norm() + (o2 - x2).norm(), 1e-8);  // already consistent: unchanged
      // Noisy: no epipolar-consistent pair is closer, in particular not the
      // reprojection of the linear triangulation or of the true point.
      const Eigen::Vector2d y1 = x1 + Eigen::Vector2d(noise(rng), noise(rng));
      const Eigen::Vector2d y2 = x2 + Eigen::Vector2d(noise(rng), noise(rng));
      ASSERT_TRUE(HartleySturmCorrect(p.F, y1, y2, &o1, &o2));
      const double d_opt = (o1 - y1).squaredNorm() + (o2 - y2).squaredNorm();
      const Eigen::Vector3d Xl = TriangulateTwoViewLinear(PixelProjection(p.c1), PixelProjection(p.c2), y1, y2);
      const double d_lin = (p.c1.Project(Xl) - y1).squaredNorm() + (p.c2.Project(Xl) - y2).squaredNorm();
      const double d_true = (x1 - y1).squaredNorm() + (x2 - y2).squaredNorm();
      EXPECT_LE(d_opt, d_lin * (1 + 1e-9) + 1e-12);
      EXPECT_LE(d_opt, d_true * (1 + 1e-9) + 1e-12);
    }
  }
}

TEST(HartleySturm, BadInputGivesFalseAndNaN) {
  std::mt19937_64 rng(3);
  const RandomPair p = MakeRandomPair(&rng, 1);
  Eigen::Vector2d o1, o2;
  EXPECT_FALSE(HartleySturmCorrect(p.F, {std::nan(""), 1.0}, {2.0, 3.0}, &o1, &o2));
  EXPECT_TRUE(std::isnan(o1.x()) && std::isnan(o2.y()));
  EXPECT_FALSE(HartleySturmCorrect(Eigen::Matrix3d::Zero(), {1.0, 1.0}, {2.0, 3.0}, &o1, &o2));
  Eigen::Matrix3d rank1 = Eigen::Vector3d(1, 2, 3) * Eigen::RowVector3d(0.5, -1, 2);
  EXPECT_FALSE(HartleySturmCorrect(rank1, {1.0, 1.0}, {2.0, 3.0}, &o1, &o2));
  // Pure rotation: E = 0.
  EXPECT_TRUE(TriangulateOptimal(p.R, Eigen::Vector3d::Zero(), {0.1, 0.1}, {0.2, 0.1}).array().isNaN().all());
}

// ---------------------------------------------------------------- DLT

std::vector<ViewObservation> Observe(const std::vector<Camera>& rig, const Eigen::Vector3d& X, double noise_px,
                                     std::mt19937_64* rng) {
  std::normal_distribution<double> noise(0.0, noise_px > 0 ? noise_px : 1.0);
  std::vector<ViewObservation> views;
  for (const Camera& c : rig) {
    ViewObservation v;
    v.P = NormalizedProjection(c);
    Eigen::Vector2d px = c.Project(X);
    if (noise_px > 0) px += Eigen::Vector2d(noise(*rng), noise(*rng));
    v.x = c.PixelToNormalized(px);
    v.focal_px = c.MeanFocal();
    v.weight = 1.0;
    views.push_back(v);
  }
  return views;
}

TEST(TriangulateDLT, ExactDataAndTheFullSvdReference) {
  std::mt19937_64 rng(4);
  const auto rig = RingRig(4);
  for (const auto& X : RandomPoints(200, &rng)) {
    auto views = Observe(rig, X, 0.0, &rng);
    for (size_t i = 0; i < views.size(); ++i) views[i].weight = 0.5 + 0.1 * i;
    Eigen::Vector3d Xd;
    ASSERT_TRUE(TriangulateDLT(views, &Xd));
    EXPECT_LT((Xd - X).norm(), 1e-9);
  }
  // Noisy: the normal-matrix solution equals the SVD of the 2N x 4 system.
  for (const auto& X : RandomPoints(200, &rng)) {
    auto views = Observe(rig, X, 3.0, &rng);
    Eigen::MatrixXd A(2 * views.size(), 4);
    for (size_t i = 0; i < views.size(); ++i) {
      views[i].weight = 0.3 + 0.2 * i;
      const auto& v = views[i];
      A.row(2 * i) = v.weight * (v.x.x() * v.P.row(2) - v.P.row(0));
      A.row(2 * i + 1) = v.weight * (v.x.y() * v.P.row(2) - v.P.row(1));
    }
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
    const Eigen::Vector4d h = svd.matrixV().col(3);
    const Eigen::Vector3d ref = h.head<3>() / h(3);
    Eigen::Vector3d Xd;
    ASSERT_TRUE(TriangulateDLT(views, &Xd));
    EXPECT_LT((Xd - ref).norm(), 1e-9);
    // The separate-array overload gives the same.
    std::vector<Eigen::Matrix<double, 3, 4>> P;
    std::vector<Eigen::Vector2d> x;
    std::vector<double> w;
    for (const auto& v : views) P.push_back(v.P), x.push_back(v.x), w.push_back(v.weight);
    Eigen::Vector3d Xa;
    ASSERT_TRUE(TriangulateDLT(P.data(), x.data(), w.data(), 4, &Xa));
    EXPECT_EQ(Xa, Xd);
  }
}

TEST(TriangulateDLT, NoisyAccuracyAndZeroWeight) {
  std::mt19937_64 rng(5);
  const auto rig = RingRig(4);
  double sum_err = 0;
  const auto pts = RandomPoints(1000, &rng);
  for (const auto& X : pts) {
    auto views = Observe(rig, X, 1.0, &rng);
    Eigen::Vector3d Xd;
    ASSERT_TRUE(TriangulateDLT(views, &Xd));
    sum_err += (Xd - X).norm();
    // A corrupted view with weight 0 is ignored.
    auto exact = Observe(rig, X, 0.0, &rng);
    exact[2].x += Eigen::Vector2d(0.2, -0.1);
    exact[2].weight = 0.0;
    ASSERT_TRUE(TriangulateDLT(exact, &Xd));
    EXPECT_LT((Xd - X).norm(), 1e-9);
  }
  const double mean_err = sum_err / pts.size();
  EXPECT_LT(mean_err, 0.006);  // 1 px at ~4.5 m with f = 1150 is ~4 mm per view
  EXPECT_GT(mean_err, 1e-4);   // and the noise is really there
}

TEST(TriangulateDLT, DegenerateInput) {
  std::mt19937_64 rng(6);
  const auto rig = RingRig(4);
  const Eigen::Vector3d X(0.1, 0.2, 1.0);
  auto views = Observe(rig, X, 0.0, &rng);
  Eigen::Vector3d out(7, 7, 7);
  EXPECT_FALSE(TriangulateDLT(views.data(), 1, &out));  // one view
  EXPECT_FALSE(TriangulateDLT(std::vector<ViewObservation>{}, &out));
  auto nan = views;
  for (size_t i = 1; i < nan.size(); ++i) nan[i].x.x() = std::nan("");
  EXPECT_FALSE(TriangulateDLT(nan, &out));  // one finite view left
  // The same camera twice, the same ray: any point on the ray fits.
  std::vector<ViewObservation> same = {views[0], views[0]};
  EXPECT_FALSE(TriangulateDLT(same, &out));
  EXPECT_EQ(out, Eigen::Vector3d(7, 7, 7));  // untouched on failure
}

// ---------------------------------------------------------------- multi-view

TEST(TriangulateMultiView, ExactAndRefined) {
  std::mt19937_64 rng(7);
  const auto rig = RingRig(4);
  TriangulationOptions opt;
  int refined_better = 0, n = 0;
  for (const auto& X : RandomPoints(300, &rng)) {
    const TriangulatedPoint e = TriangulateMultiView(Observe(rig, X, 0.0, &rng), opt);
    ASSERT_TRUE(e.valid);
    EXPECT_LT((e.point_in_world - X).norm(), 1e-9);
    EXPECT_EQ(e.views_used_mask, 0xFu);
    EXPECT_LT(e.mean_reproj_px, 1e-6);

    auto views = Observe(rig, X, 2.0, &rng);
    for (size_t i = 0; i < views.size(); ++i) views[i].weight = 0.5 + 0.15 * i;
    Eigen::Vector3d Xd;
    ASSERT_TRUE(TriangulateDLT(views, &Xd));
    const TriangulatedPoint r = TriangulateMultiView(views, opt);
    ASSERT_TRUE(r.valid);
    // Gauss-Newton lowers the weighted pixel cost it minimises.
    auto cost = [&](const Eigen::Vector3d& P) {
      double c = 0;
      for (const auto& v : views) {
        const Eigen::Vector3d p = v.P.leftCols<3>() * P + v.P.col(3);
        c += v.weight * v.focal_px * v.focal_px * (p.hnormalized() - v.x).squaredNorm();
      }
      return c;
    };
    EXPECT_LE(cost(r.point_in_world), cost(Xd) * (1 + 1e-12));
    if (cost(r.point_in_world) < cost(Xd) * (1 - 1e-6)) ++refined_better;
    EXPECT_GT(r.mean_reproj_px, 0.1);
    EXPECT_LT(r.mean_reproj_px, 6.0);
    ++n;
  }
  EXPECT_GT(refined_better, n / 2);
}

TEST(TriangulateMultiView, ViewRansacRejectsOneCorruptedViewAmongFour) {
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> ang(0, 2 * M_PI);
  std::uniform_int_distribution<int> which(0, 3);
  const auto rig = RingRig(4);
  TriangulationOptions opt;
  TriangulationOptions no_ransac = opt;
  no_ransac.ransac_over_views = false;
  int rejected = 0, n = 0;
  double err_ransac = 0, err_plain = 0;
  for (const auto& X : RandomPoints(300, &rng)) {
    auto views = Observe(rig, X, 1.0, &rng);
    const int bad = which(rng);
    const double a = ang(rng);
    views[bad].x += 60.0 / views[bad].focal_px * Eigen::Vector2d(std::cos(a), std::sin(a));  // 60 px off
    const TriangulatedPoint r = TriangulateMultiView(views, opt);
    ASSERT_TRUE(r.valid);
    if (r.views_used_mask == (0xFu & ~(1u << bad))) ++rejected;
    err_ransac += (r.point_in_world - X).norm();
    EXPECT_LT(r.mean_reproj_px, 5.0);
    const TriangulatedPoint q = TriangulateMultiView(views, no_ransac);
    ASSERT_TRUE(q.valid);
    EXPECT_EQ(q.views_used_mask, 0xFu);
    err_plain += (q.point_in_world - X).norm();
    ++n;
  }
  EXPECT_EQ(rejected, n);
  EXPECT_LT(err_ransac / n, 0.008);
  EXPECT_GT(err_plain / n, 3 * err_ransac / n);
}

TEST(TriangulateMultiView, InvalidCases) {
  std::mt19937_64 rng(9);
  const auto rig = RingRig(4);
  const Eigen::Vector3d X(0.1, -0.2, 1.2);
  TriangulationOptions opt;
  auto views = Observe(rig, X, 0.0, &rng);
  // One usable view.
  auto one = views;
  for (size_t i = 1; i < one.size(); ++i) one[i].weight = 0;
  TriangulatedPoint r = TriangulateMultiView(one, opt);
  EXPECT_FALSE(r.valid);
  EXPECT_TRUE(r.point_in_world.array().isNaN().all());
  EXPECT_EQ(r.views_used_mask, 0u);
  // NaNs everywhere.
  auto nan = views;
  for (auto& v : nan) v.x.setConstant(std::nan(""));
  EXPECT_FALSE(TriangulateMultiView(nan, opt).valid);
  // More views required than available.
  TriangulationOptions five = opt;
  five.min_views = 5;
  EXPECT_FALSE(TriangulateMultiView(views, five).valid);
  // A point behind the cameras (its projections still computed).
  std::vector<ViewObservation> behind;
  const Camera c0 = LookAtCamera({0, -4, 1}, {0, 0, 1}, 1000), c1 = LookAtCamera({0.8, -4, 1}, {0.8, 0, 1}, 1000);
  for (const Camera& c : {c0, c1}) {
    ViewObservation v;
    v.P = NormalizedProjection(c);
    const Eigen::Vector3d p = c.WorldToCam({0.3, -7, 1.1});  // behind both
    v.x = p.hnormalized();
    v.focal_px = 1000;
    behind.push_back(v);
  }
  EXPECT_FALSE(TriangulateMultiView(behind, opt).valid);
  // Too many views and bad options throw with a message.
  std::vector<ViewObservation> many(33, views[0]);
  EXPECT_THROW(TriangulateMultiView(many, opt), Error);
  TriangulationOptions bad = opt;
  bad.view_outlier_px = 0;
  EXPECT_THROW(TriangulateMultiView(views, bad), Error);
}

// Rays that meet at a tiny angle leave the depth undetermined: two cameras at
// one place (looking different ways), or a narrow baseline for the distance.
TEST(TriangulateMultiView, RaysMustMeetAtTheMinimumAngle) {
  const Eigen::Vector3d X(0.2, 0.1, 1.0);
  auto observe = [&](const std::vector<Camera>& cams, double noise_px) {
    std::mt19937_64 rng(4);
    return Observe(cams, X, noise_px, &rng);
  };
  TriangulationOptions opt;  // min_angle_deg = 1
  // Same centre, different orientation: the two rays coincide.
  const Camera a = LookAtCamera({0, -4, 1}, {0, 0, 1}, 1000), b = LookAtCamera({0, -4, 1}, {0.5, 0, 1.2}, 1000);
  const TriangulatedPoint same = TriangulateMultiView(observe({a, b}, 0.5), opt);
  EXPECT_FALSE(same.valid);
  EXPECT_TRUE(same.point_in_world.array().isNaN().all());
  // 5 cm baseline at 5 m: about 0.57 degrees.
  const Camera n0 = LookAtCamera({0, -4, 1}, X, 1000), n1 = LookAtCamera({0.05, -4, 1}, X, 1000);
  EXPECT_FALSE(TriangulateMultiView(observe({n0, n1}, 0.0), opt).valid);
  TriangulationOptions loose = opt;
  loose.min_angle_deg = 0.3;
  const TriangulatedPoint narrow = TriangulateMultiView(observe({n0, n1}, 0.0), loose);
  ASSERT_TRUE(narrow.valid);
  EXPECT_LT((narrow.point_in_world - X).norm(), 1e-6);
  loose.min_angle_deg = 0;  // no check
  EXPECT_TRUE(TriangulateMultiView(observe({n0, n1}, 0.0), loose).valid);
  // The ring rig's rays meet at tens of degrees: unaffected.
  EXPECT_TRUE(TriangulateMultiView(observe(RingRig(4), 1.0), opt).valid);
  // A third view far enough apart makes the coincident pair usable.
  const Camera c = LookAtCamera({3, -3, 1}, X, 1000);
  EXPECT_TRUE(TriangulateMultiView(observe({a, b, c}, 0.0), opt).valid);
  TriangulationOptions bad = opt;
  bad.min_angle_deg = -1;
  EXPECT_THROW(TriangulateMultiView(observe({a, b, c}, 0.0), bad), Error);
}

TEST(TriangulateMultiView, ManyViewsAndMaskUsesOriginalIndices) {
  std::mt19937_64 rng(10);
  const auto rig = RingRig(8);
  const Eigen::Vector3d X(0.3, 0.1, 0.7);
  auto views = Observe(rig, X, 0.5, &rng);
  views[1].weight = 0;                    // unusable
  views[5].x += Eigen::Vector2d(0.1, 0);  // ~115 px off: an outlier
  const TriangulatedPoint r = TriangulateMultiView(views, TriangulationOptions());
  ASSERT_TRUE(r.valid);
  EXPECT_EQ(r.views_used_mask, 0xFFu & ~(1u << 1) & ~(1u << 5));
  EXPECT_LT((r.point_in_world - X).norm(), 0.005);
}

}  // namespace
}  // namespace tripose
