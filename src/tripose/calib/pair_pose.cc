#include "tripose/calib/pair_pose.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <Eigen/Eigenvalues>

#include "tripose/calib/parallel.h"
#include "tripose/core/error.h"
#include "tripose/core/random.h"
#include "tripose/core/statistics.h"
#include "tripose/geometry/epipolar_estimator.h"
#include "tripose/geometry/ransac.h"
#include "tripose/geometry/rotation.h"

namespace tripose {

void PoolingOptions::Check() const {
  TRIPOSE_CHECK(min_confidence >= 0 && min_confidence <= 1,
                "PoolingOptions.min_confidence: expected a value in [0, 1], got " << min_confidence);
  view_filter.Check();
}

void PairPoseOptions::Check() const {
  TRIPOSE_CHECK(std::isfinite(sampson_threshold_px) && sampson_threshold_px > 0,
                "PairPoseOptions.sampson_threshold_px: expected a positive value, got " << sampson_threshold_px);
  TRIPOSE_CHECK(max_ransac_points >= 8, "PairPoseOptions.max_ransac_points: expected >= 8, got " << max_ransac_points);
  TRIPOSE_CHECK(ransac_confidence > 0 && ransac_confidence < 1,
                "PairPoseOptions.ransac_confidence: expected a value in (0, 1), got " << ransac_confidence);
  TRIPOSE_CHECK(ransac_max_iterations >= 1,
                "PairPoseOptions.ransac_max_iterations: expected >= 1, got " << ransac_max_iterations);
  TRIPOSE_CHECK(refine_max_points >= 8, "PairPoseOptions.refine_max_points: expected >= 8, got " << refine_max_points);
  TRIPOSE_CHECK(std::isfinite(refine_loss_px) && refine_loss_px >= 0,
                "PairPoseOptions.refine_loss_px: expected >= 0 (0: automatic), got " << refine_loss_px);
  TRIPOSE_CHECK(min_inliers >= 8, "PairPoseOptions.min_inliers: expected >= 8, got " << min_inliers);
  TRIPOSE_CHECK(min_parallax_deg >= 0 && min_parallax_deg < 90,
                "PairPoseOptions.min_parallax_deg: expected a value in [0, 90), got " << min_parallax_deg);
  TRIPOSE_CHECK(min_spread_ratio >= 0 && min_spread_ratio < 1,
                "PairPoseOptions.min_spread_ratio: expected a value in [0, 1), got " << min_spread_ratio);
  TRIPOSE_CHECK(threads >= 1, "PairPoseOptions.threads: expected >= 1, got " << threads);
}

namespace {

void CheckPoolingInput(const std::vector<NormalizedSequence>& sequences, const PoolingOptions& options,
                       const std::vector<std::vector<int64_t>>* frames_by_sequence) {
  options.Check();
  TRIPOSE_CHECK(!sequences.empty(), "PoolCorrespondences: no sequences");
  const int C = sequences[0].num_cameras;
  for (const NormalizedSequence& seq : sequences)
    TRIPOSE_CHECK(seq.num_cameras == C, "PoolCorrespondences: sequence '" << seq.name << "' has " << seq.num_cameras
                                                                          << " cameras, expected " << C);
  TRIPOSE_CHECK(!frames_by_sequence || frames_by_sequence->size() == sequences.size(),
                "PoolCorrespondences: frames for " << frames_by_sequence->size() << " sequences, expected "
                                                   << sequences.size());
}

}  // namespace

PairCorrespondences PoolPairCorrespondences(const std::vector<NormalizedSequence>& sequences,
                                            const PoolingOptions& options,
                                            const std::vector<std::vector<int64_t>>* frames_by_sequence, int cam_a,
                                            int cam_b) {
  CheckPoolingInput(sequences, options, frames_by_sequence);
  const int C = sequences[0].num_cameras;
  TRIPOSE_CHECK(0 <= cam_a && cam_a < cam_b && cam_b < C,
                "PoolPairCorrespondences: cameras " << cam_a << ", " << cam_b << " are not a pair of 0.." << C - 1);
  const int a = cam_a, b = cam_b;
  // Per sequence: the frames pooled (null: all) and the offset of its point ids.
  std::vector<const std::vector<int64_t>*> frames(sequences.size(), nullptr);
  int64_t total_frames = 0;
  for (size_t s = 0; s < sequences.size(); ++s) {
    const std::vector<int64_t>* fr = frames_by_sequence ? &(*frames_by_sequence)[s] : nullptr;
    frames[s] = fr && !fr->empty() ? fr : nullptr;
    total_frames += frames[s] ? static_cast<int64_t>(frames[s]->size()) : sequences[s].frames;
  }
  PairCorrespondences p;
  p.cam_a = a;
  p.cam_b = b;
  const size_t cap = static_cast<size_t>(total_frames) * kNumJoints;
  p.xa.reserve(cap);
  p.xb.reserve(cap);
  p.weight.reserve(cap);
  p.point_id.reserve(cap);
  int64_t offset = 0;
  for (size_t s = 0; s < sequences.size(); ++s) {
    const NormalizedSequence& seq = sequences[s];
    const int64_t n = frames[s] ? static_cast<int64_t>(frames[s]->size()) : seq.frames;
    for (int64_t i = 0; i < n; ++i) {
      const int64_t f = frames[s] ? (*frames[s])[static_cast<size_t>(i)] : i;
      const NormalizedObs* fr = seq.frame(f);
      if (options.use_view_filter &&
          (!PassesViewFilter(fr, a, C, options.view_filter) || !PassesViewFilter(fr, b, C, options.view_filter)))
        continue;
      for (int j = 0; j < kNumJoints; ++j) {
        const NormalizedObs* o = fr + j * C;
        if (o[a].w < options.min_confidence || o[b].w < options.min_confidence) continue;
        if (o[a].w <= 0 || o[b].w <= 0) continue;
        p.xa.emplace_back(o[a].x, o[a].y);
        p.xb.emplace_back(o[b].x, o[b].y);
        p.weight.push_back(std::min(o[a].w, o[b].w));
        p.point_id.push_back((offset + f) * kNumJoints + j);
      }
    }
    offset += seq.frames;
  }
  return p;
}

std::vector<PairCorrespondences> PoolCorrespondences(const std::vector<NormalizedSequence>& sequences,
                                                     const PoolingOptions& options,
                                                     const std::vector<std::vector<int64_t>>* frames_by_sequence,
                                                     int threads) {
  CheckPoolingInput(sequences, options, frames_by_sequence);
  TRIPOSE_CHECK(threads >= 1, "PoolCorrespondences: threads must be >= 1, got " << threads);
  const int C = sequences[0].num_cameras;
  std::vector<std::pair<int, int>> ab;
  for (int a = 0; a < C; ++a)
    for (int b = a + 1; b < C; ++b) ab.emplace_back(a, b);
  std::vector<PairCorrespondences> pairs(ab.size());
  ParallelFor(static_cast<int64_t>(ab.size()), threads, [&](int64_t k) {
    pairs[static_cast<size_t>(k)] =
        PoolPairCorrespondences(sequences, options, frames_by_sequence, ab[static_cast<size_t>(k)].first,
                                ab[static_cast<size_t>(k)].second);
  });
  return pairs;
}

std::string PairPoseResult::BriefReport() const {
  std::ostringstream os;
  os << "pair " << cam_a << "-" << cam_b << ": ";
  if (!valid) os << "NOT VALID (" << failure << "), ";
  os << num_inliers << "/" << num_correspondences << " inliers, " << ransac_iterations << " RANSAC iterations, median "
     << "Sampson " << median_sampson_px << " px, median parallax " << median_parallax_deg << " deg, spread "
     << spread_ratio;
  return os.str();
}

namespace {

// Sampson distance of x_b^T [t]x R x_a = 0 in pixels, with R = exp(w) R0 and
// t on the unit sphere; ya = R0 (xa, 1) is precomputed.
struct SampsonCost {
  SampsonCost(const Eigen::Vector3d& ya, const Eigen::Vector3d& xb, const Eigen::Matrix3d& R0, double scale)
      : ya_(ya), xb_(xb), R0_(R0), scale_(scale) {}

  template <typename T>
  bool operator()(const T* w, const T* t, T* residual) const {
    const T ya[3] = {T(ya_[0]), T(ya_[1]), T(ya_[2])};
    T a[3];
    ceres::AngleAxisRotatePoint(w, ya, a);  // R x_a
    // l = E x_a = t x (R x_a)
    const T l0 = t[1] * a[2] - t[2] * a[1];
    const T l1 = t[2] * a[0] - t[0] * a[2];
    const T l2 = t[0] * a[1] - t[1] * a[0];
    const T e = T(xb_[0]) * l0 + T(xb_[1]) * l1 + T(xb_[2]) * l2;
    // m = E^T x_b = -R^T (t x x_b), R^T = R0^T exp(-w)
    const T u[3] = {t[1] * T(xb_[2]) - t[2] * T(xb_[1]), t[2] * T(xb_[0]) - t[0] * T(xb_[2]),
                    t[0] * T(xb_[1]) - t[1] * T(xb_[0])};
    const T mw[3] = {-w[0], -w[1], -w[2]};
    T v[3];
    ceres::AngleAxisRotatePoint(mw, u, v);
    const T m0 = -(T(R0_(0, 0)) * v[0] + T(R0_(1, 0)) * v[1] + T(R0_(2, 0)) * v[2]);
    const T m1 = -(T(R0_(0, 1)) * v[0] + T(R0_(1, 1)) * v[1] + T(R0_(2, 1)) * v[2]);
    const T den = l0 * l0 + l1 * l1 + m0 * m0 + m1 * m1;
    if (!(den > T(0))) return false;
    residual[0] = T(scale_) * e / ceres::sqrt(den);
    return true;
  }

  Eigen::Vector3d ya_, xb_;
  Eigen::Matrix3d R0_;
  double scale_;
};

// Levenberg-Marquardt on sum rho(r_i^2), rho the Cauchy loss c^2 log(1 +
// s / c^2), over w (R = exp(w) R0, additive) and t on the unit sphere (a
// 2-dimensional tangent step, renormalised): IRLS weights 1 / (1 + s / c^2),
// derivatives by forward-mode automatic differentiation of the terms, the
// 5x5 normal equations damped by mu * diag (Ceres' default LM step control,
// at most 30 iterations, function tolerance 1e-10). False when the start is
// not finite.
bool RefineSampson(const std::vector<SampsonCost>& terms, double c, Eigen::Vector3d* w, Eigen::Vector3d* t) {
  using Jet = ceres::Jet<double, 6>;
  const double c2 = c * c;
  auto cost_of = [&](const Eigen::Vector3d& wv, const Eigen::Vector3d& tv) {
    double sum = 0.0;
    for (const SampsonCost& term : terms) {
      double r;
      if (!term(wv.data(), tv.data(), &r)) continue;  // as Ceres drops a failed block's step
      sum += c2 * std::log1p(r * r / c2);
    }
    return 0.5 * sum;
  };
  double cost = cost_of(*w, *t);
  if (!std::isfinite(cost)) return false;
  double mu = 1e-4, nu = 2.0;
  for (int it = 0; it < 30; ++it) {
    // Tangent basis of the sphere at t.
    const Eigen::Vector3d n = t->normalized();
    const Eigen::Vector3d a = std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    Eigen::Matrix<double, 3, 2> B;
    B.col(0) = (a - a.dot(n) * n).normalized();
    B.col(1) = n.cross(B.col(0));
    Eigen::Matrix<double, 5, 5> H = Eigen::Matrix<double, 5, 5>::Zero();
    Eigen::Matrix<double, 5, 1> g = Eigen::Matrix<double, 5, 1>::Zero();
    Jet wj[3], tj[3];
    for (int q = 0; q < 3; ++q) {
      wj[q] = Jet((*w)(q), q);
      tj[q] = Jet((*t)(q), 3 + q);
    }
    for (const SampsonCost& term : terms) {
      Jet r;
      if (!term(wj, tj, &r)) continue;
      const double irls = 1.0 / (1.0 + r.a * r.a / c2);
      Eigen::Matrix<double, 5, 1> J;
      J.head<3>() = r.v.head<3>();
      J.tail<2>() = B.transpose() * r.v.tail<3>();
      H.noalias() += irls * J * J.transpose();
      g.noalias() += irls * r.a * J;
    }
    bool accepted = false;
    while (!accepted) {
      Eigen::Matrix<double, 5, 5> A = H;
      for (int q = 0; q < 5; ++q) A(q, q) += mu * std::min(1e32, std::max(1e-6, H(q, q)));
      const Eigen::Matrix<double, 5, 1> d = A.ldlt().solve(-g);
      const double model = 0.5 * (-g.dot(d) + mu * (d.array().square() * H.diagonal().array().max(1e-6)).sum());
      const Eigen::Vector3d w_new = *w + d.head<3>();
      const Eigen::Vector3d t_new = (*t + B * d.tail<2>()).normalized();
      const double new_cost = d.allFinite() ? cost_of(w_new, t_new) : std::numeric_limits<double>::infinity();
      const double rho = model > 0 ? (cost - new_cost) / model : -1.0;
      if (std::isfinite(new_cost) && new_cost < cost && rho > 0) {
        const double decrease = cost - new_cost;
        *w = w_new;
        *t = t_new;
        cost = new_cost;
        mu = std::max(1e-16, mu * std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3)));
        nu = 2.0;
        accepted = true;
        if (decrease <= 1e-10 * (cost + decrease)) return true;
      } else {
        mu *= nu;
        nu *= 2.0;
        if (mu > 1e32) return true;
        if (++it >= 30) return true;
      }
    }
  }
  return true;
}

// Pooled correspondences: samples of S >= 8 points. With thousands of noisy
// correspondences from a narrow field of view, minimal 8-point samples give
// poor hypotheses (the bas-relief ambiguity), while 16-point samples are
// still mostly outlier-free. Samples are solved unweighted; the score and the
// refit (weighted 8-point on the inliers, then two Sampson reweighting
// passes) use the confidences.
constexpr int kPooledSample = 16;

EpipolarEstimatorOptions PooledEstimatorOptions() {
  EpipolarEstimatorOptions o;
  o.essential = true;
  o.refit = EpipolarRefit::kLinearSampson;
  o.refit_passes = 2;
  o.weighted_samples = false;
  return o;
}

// Median transfer error (normalised units) of the best homography x_b ~ H x_a
// fitted by the normalised DLT to (a stride of) the correspondences. Small
// when the points are (nearly) coplanar, collinear, or the baseline is ~0:
// then the epipolar geometry is not determined.
double HomographyMedianError(const PairCorrespondences& c) {
  const int64_t n = static_cast<int64_t>(c.xa.size());
  const int64_t stride = std::max<int64_t>(1, n / 5000);
  Eigen::Vector2d ca = Eigen::Vector2d::Zero(), cb = Eigen::Vector2d::Zero();
  int64_t m = 0;
  for (int64_t i = 0; i < n; i += stride, ++m) {
    ca += c.xa[i];
    cb += c.xb[i];
  }
  if (m < 8) return std::numeric_limits<double>::infinity();
  ca /= static_cast<double>(m);
  cb /= static_cast<double>(m);
  double da = 0, db = 0;
  for (int64_t i = 0; i < n; i += stride) {
    da += (c.xa[i] - ca).norm();
    db += (c.xb[i] - cb).norm();
  }
  da /= m;
  db /= m;
  if (!(da > 0) || !(db > 0)) return 0;
  const double sa = std::sqrt(2.0) / da, sb = std::sqrt(2.0) / db;
  Eigen::Matrix<double, 9, 9> M = Eigen::Matrix<double, 9, 9>::Zero();
  for (int64_t i = 0; i < n; i += stride) {
    const double x = sa * (c.xa[i].x() - ca.x()), y = sa * (c.xa[i].y() - ca.y());
    const double u = sb * (c.xb[i].x() - cb.x()), v = sb * (c.xb[i].y() - cb.y());
    Eigen::Matrix<double, 9, 1> r1, r2;
    r1 << 0, 0, 0, -x, -y, -1, v * x, v * y, v;
    r2 << x, y, 1, 0, 0, 0, -u * x, -u * y, -u;
    M += r1 * r1.transpose() + r2 * r2.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> eig(M);
  const Eigen::Matrix<double, 9, 1> h = eig.eigenvectors().col(0);
  Eigen::Matrix3d Hn;
  Hn << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), h(8);
  Eigen::Matrix3d Ta, Tb_inv;
  Ta << sa, 0, -sa * ca.x(), 0, sa, -sa * ca.y(), 0, 0, 1;
  Tb_inv << 1 / sb, 0, cb.x(), 0, 1 / sb, cb.y(), 0, 0, 1;
  const Eigen::Matrix3d H = Tb_inv * Hn * Ta;
  std::vector<double> err;
  for (int64_t i = 0; i < n; i += stride) {
    const Eigen::Vector3d p = H * Eigen::Vector3d(c.xa[i].x(), c.xa[i].y(), 1.0);
    err.push_back(std::abs(p.z()) > 0 ? (Eigen::Vector2d(p.x() / p.z(), p.y() / p.z()) - c.xb[i]).norm()
                                      : std::numeric_limits<double>::infinity());
  }
  return Median(std::move(err));
}

int64_t CountInliers(const Eigen::Matrix3d& E, const PairCorrespondences& c, double th2, std::vector<char>* mask) {
  const size_t n = c.xa.size();
  mask->assign(n, 0);
  int64_t count = 0;
  for (size_t i = 0; i < n; ++i) {
    const bool in = SampsonErrorSq(E, c.xa[i], c.xb[i]) <= th2;
    (*mask)[i] = in;
    count += in;
  }
  return count;
}

}  // namespace

PairPoseResult EstimatePairPose(const PairCorrespondences& corr, double focal_px, const PairPoseOptions& options) {
  options.Check();
  TRIPOSE_CHECK(focal_px > 0 && std::isfinite(focal_px), "EstimatePairPose: focal must be positive, got " << focal_px);
  TRIPOSE_CHECK(corr.xa.size() == corr.xb.size() && corr.xa.size() == corr.weight.size(),
                "EstimatePairPose: correspondence arrays differ in size");
  PairPoseResult r;
  r.cam_a = corr.cam_a;
  r.cam_b = corr.cam_b;
  const int64_t n = static_cast<int64_t>(corr.xa.size());
  r.num_correspondences = n;
  if (n < options.min_inliers) {
    std::ostringstream os;
    os << "only " << n << " keypoints seen by both cameras (need " << options.min_inliers << ")";
    r.failure = os.str();
    return r;
  }
  const double th = options.sampson_threshold_px / focal_px;
  // Degeneracy first: when one homography explains the correspondences, no
  // epipolar geometry is determined (planar or collinear points, no baseline).
  r.homography_median_px = HomographyMedianError(corr) * focal_px;
  if (r.homography_median_px < options.min_homography_error_px) {
    std::ostringstream os;
    os << "the keypoints seen by both cameras are nearly planar or collinear, or the cameras share a centre: one "
          "homography maps them with a median error of "
       << r.homography_median_px << " px (< " << options.min_homography_error_px
       << " px), so the relative pose is not determined";
    r.failure = os.str();
    return r;
  }

  // 1. RANSAC on a random subset.
  std::vector<int64_t> subset;
  if (n > options.max_ransac_points) {
    SplitMix64 rng(options.seed ^ (static_cast<uint64_t>(corr.cam_a) << 32) ^ static_cast<uint64_t>(corr.cam_b));
    // Partial Fisher-Yates over the index range.
    std::vector<int64_t> idx(static_cast<size_t>(n));
    std::iota(idx.begin(), idx.end(), 0);
    for (int i = 0; i < options.max_ransac_points; ++i) {
      const int64_t j = i + static_cast<int64_t>(rng.Next() % static_cast<uint64_t>(n - i));
      std::swap(idx[i], idx[j]);
    }
    subset.assign(idx.begin(), idx.begin() + options.max_ransac_points);
  } else {
    subset.resize(static_cast<size_t>(n));
    std::iota(subset.begin(), subset.end(), 0);
  }
  std::vector<Eigen::Vector2d> sa, sb;
  std::vector<double> sw;
  sa.reserve(subset.size());
  sb.reserve(subset.size());
  sw.reserve(subset.size());
  for (int64_t i : subset) {
    sa.push_back(corr.xa[i]);
    sb.push_back(corr.xb[i]);
    sw.push_back(corr.weight[i]);
  }
  RansacOptions ro;
  ro.threshold = th;
  ro.confidence = options.ransac_confidence;
  ro.min_iterations = 50;
  ro.max_iterations = std::max(50, options.ransac_max_iterations);
  ro.seed = options.seed + 31 * corr.cam_a + corr.cam_b;
  ro.refine = true;
  ro.local_optimization = true;
  Eigen::Matrix3d E0 = Eigen::Matrix3d::Zero();
  RansacStats rs;
  const int m = static_cast<int>(sa.size());
  if (m >= 4 * kPooledSample) {
    const EpipolarEstimator<kPooledSample> est(sa.data(), sb.data(), sw.data(), m, PooledEstimatorOptions());
    rs = Ransac(est, ro, &E0);
  } else {
    const EpipolarEstimator<8> est(sa.data(), sb.data(), sw.data(), m, PooledEstimatorOptions());
    rs = Ransac(est, ro, &E0);
  }
  r.ransac_iterations = rs.iterations;
  RelativePose pose0;
  if (!rs.success || !RecoverPoseFromEssential(E0, sa, sb, &pose0, &rs.inlier_mask)) {
    std::ostringstream os;
    os << "RANSAC found no epipolar geometry (" << rs.num_inliers << "/" << sa.size() << " inliers)";
    r.failure = os.str();
    return r;
  }
  // Noise level from the RANSAC model: robust sigma of the Sampson
  // distances; the refinement's inliers are within 3 sigmas.
  double sigma_px = 0;
  {
    std::vector<double> d(sa.size());
    for (size_t i = 0; i < sa.size(); ++i) d[i] = std::sqrt(SampsonErrorSq(E0, sa[i], sb[i])) * focal_px;
    sigma_px = d.empty() ? 0.0 : RobustSigmaOfAbs(std::move(d));
  }
  const double inlier_px = std::clamp(3.0 * sigma_px, 1.5, options.sampson_threshold_px);
  const double refine_th = inlier_px / focal_px;
  r.inlier_threshold_px = inlier_px;
  r.noise_sigma_px = sigma_px;
  Eigen::Matrix3d R = pose0.R;
  Eigen::Vector3d t = pose0.t.normalized();

  // 2. Refinement of the Sampson error on (a stride of) the inliers.
  std::vector<char> mask;
  const double th2r = refine_th * refine_th;
  int64_t inliers = CountInliers(EssentialFromPose(R, t), corr, th2r, &mask);
  if (options.refine && inliers >= 8) {
    const int64_t stride = std::max<int64_t>(1, (inliers + options.refine_max_points - 1) / options.refine_max_points);
    const double cauchy = options.refine_loss_px > 0 ? options.refine_loss_px : std::max(0.5, sigma_px);
    std::vector<SampsonCost> terms;
    terms.reserve(static_cast<size_t>(std::min<int64_t>(inliers, options.refine_max_points + 1)));
    int64_t k = 0;
    for (int64_t i = 0; i < n; ++i) {
      if (!mask[i]) continue;
      if ((k++ % stride) != 0) continue;
      const Eigen::Vector3d ya = R * Eigen::Vector3d(corr.xa[i].x(), corr.xa[i].y(), 1.0);
      const Eigen::Vector3d xb(corr.xb[i].x(), corr.xb[i].y(), 1.0);
      terms.emplace_back(ya, xb, R, focal_px * std::sqrt(corr.weight[i]));
    }
    Eigen::Vector3d w = Eigen::Vector3d::Zero(), tt = t;
    if (RefineSampson(terms, cauchy, &w, &tt)) {
      R = AngleAxisToRotation(w) * R;
      t = tt.normalized();
      inliers = CountInliers(EssentialFromPose(R, t), corr, th2r, &mask);
    }
  }
  r.pose.R = R;
  r.pose.t = t;
  r.num_inliers = inliers;

  // 3. Statistics and degeneracy checks on the inliers (a stride of at most 20000).
  std::vector<double> sampson, parallax;
  std::vector<Eigen::Vector3d> points;
  const Eigen::Matrix3d E = EssentialFromPose(R, t);
  const int64_t stride = std::max<int64_t>(1, inliers / 20000);
  int64_t k = 0, in_front = 0;
  for (int64_t i = 0; i < n; ++i) {
    if (!mask[i] || (k++ % stride) != 0) continue;
    sampson.push_back(std::sqrt(SampsonErrorSq(E, corr.xa[i], corr.xb[i])) * focal_px);
    const Eigen::Vector3d da(corr.xa[i].x(), corr.xa[i].y(), 1.0);
    const Eigen::Vector3d db = R.transpose() * Eigen::Vector3d(corr.xb[i].x(), corr.xb[i].y(), 1.0);
    parallax.push_back(AngleBetweenDeg(da, db));
    // Midpoint of the rays in camera a: da * s and C_b + db * u, C_b = -R^T t.
    const Eigen::Vector3d cb = -R.transpose() * t;
    const double aa = da.squaredNorm(), bb = db.squaredNorm(), ab = da.dot(db);
    const double det = aa * bb - ab * ab;
    if (!(det > 1e-14 * aa * bb)) continue;
    const double ac = da.dot(cb), bc = db.dot(cb);
    const double s = (ac * bb - ab * bc) / det;
    const double u = (ab * ac - aa * bc) / det;
    if (s > 0 && u > 0) ++in_front;
    points.push_back(0.5 * (da * s + cb + db * u));
  }
  r.median_sampson_px = sampson.empty() ? 0.0 : Median(std::move(sampson));
  r.median_parallax_deg = parallax.empty() ? 0.0 : Median(std::move(parallax));
  if (points.size() >= 3) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& p : points) mean += p;
    mean /= static_cast<double>(points.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const auto& p : points) cov += (p - mean) * (p - mean).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    const Eigen::Vector3d ev = eig.eigenvalues().cwiseMax(0.0);  // ascending
    if (ev(2) > 0) {
      r.spread_ratio = std::sqrt(ev(0) / ev(2));
      r.collinearity_ratio = std::sqrt(ev(1) / ev(2));
    }
  }
  r.inlier_mask = std::move(mask);
  std::ostringstream why;
  if (inliers < options.min_inliers) {
    why << "only " << inliers << " of " << n << " keypoints agree with one epipolar geometry (need "
        << options.min_inliers << ")";
  } else if (r.collinearity_ratio < options.min_spread_ratio) {
    why << "the keypoints seen by both cameras are nearly collinear (spread ratio " << r.collinearity_ratio << " < "
        << options.min_spread_ratio << "): the relative pose is not determined";
  } else if (r.spread_ratio < options.min_spread_ratio) {
    why << "the keypoints seen by both cameras are nearly planar (spread ratio " << r.spread_ratio << " < "
        << options.min_spread_ratio << "): the relative pose is not determined";
  } else if (r.median_parallax_deg < options.min_parallax_deg) {
    why << "median parallax " << r.median_parallax_deg << " deg < " << options.min_parallax_deg
        << " deg: the cameras are at nearly the same place, or the person is too far";
  } else if (in_front * 2 < static_cast<int64_t>(points.size())) {
    why << "most triangulated keypoints lie behind the cameras";
  }
  r.failure = why.str();
  r.valid = r.failure.empty();
  return r;
}

}  // namespace tripose
