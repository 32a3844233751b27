// The one RANSAC estimator of two-view epipolar geometry (F, or E on
// normalised coordinates) that every method uses: geometry/epipolar.h's
// FundamentalRansac and EssentialRansac, the default method's pooled pair
// pose (calib/pair_pose) and the paper's per-frame method
// (calib/paper_method). It follows the estimator interface of ransac.h (and
// the shape of PoseLib's RelativePoseEstimator): samples of S points solved
// by the normalised 8-point algorithm, the MSAC score of the squared Sampson
// distance, and one of three least-squares refits.
#pragma once

#include <vector>

#include <Eigen/Core>

namespace tripose {

// How Refine fits a model to a set of inliers.
enum class EpipolarRefit {
  // The (weighted) 8-point on the inliers, once (as OpenCV's
  // findFundamentalMat after its RANSAC loop).
  kLinear,
  // kLinear, then `refit_passes` more 8-point solves with each row divided by
  // its Sampson denominator under the previous model (the algebraic error
  // turned into a first-order geometric one).
  kLinearSampson,
  // `refit_passes` solves started from the current model: rows divided by
  // the Sampson denominator and weighted by the Cauchy factor
  // 1 / (1 + r^2 / c^2) of the current Sampson residual r, with c the
  // threshold or 2.5 robust sigmas (1.4826 MAD) of the set, whichever is
  // larger, so that outliers inside a loose LO set do not drag the fit.
  kCauchyReweighted,
};

struct EpipolarEstimatorOptions {
  bool essential = false;  // project every model to singular values (1, 1, 0) instead of rank 2 only
  EpipolarRefit refit = EpipolarRefit::kCauchyReweighted;
  int refit_passes = 3;          // >= 1 for kCauchyReweighted; >= 0 for kLinearSampson; unused by kLinear
  bool weighted_samples = true;  // the weights enter the sample solves too (not only the score and refit)
  double threshold = 0.0;        // the RANSAC threshold (input units); the Cauchy scale of kCauchyReweighted
  // Minimal samples of F (S = 8, not essential, unweighted samples) solved
  // several at a time, one per SIMD lane (BatchLanes below); false: one by
  // one. The two give the same models to rounding.
  bool batch = true;
  void Check() const;
};

// x1, x2: n correspondences (x2^T F x1 = 0), w: optional per-datum weights
// (>= 0; null: all 1) scaling the MSAC cost and each least-squares row. The
// arrays are borrowed, not copied: they must outlive the estimator.
// Instantiated for S = 8 (minimal) and S = 16 (larger samples for the
// pooled, narrow-field correspondences of calib/pair_pose).
template <int S>
class EpipolarEstimator {
 public:
  static constexpr int kSampleSize = S;

  EpipolarEstimator(const Eigen::Vector2d* x1, const Eigen::Vector2d* x2, const double* w, int n,
                    const EpipolarEstimatorOptions& options);

  int num_data() const { return n_; }
  // One model (the 8-point on the sample) or none (degenerate sample).
  int GenerateModels(const std::vector<int>& sample, std::vector<Eigen::Matrix3d>* models) const;
  // MSAC: sum of w_i min(r_i^2, th2) over the data, r the Sampson distance;
  // returns the number of inliers (r^2 <= th2; non-finite points never are).
  int Score(const Eigen::Matrix3d& F, double th2, double* score) const;
  // Refit on the inliers by options.refit; false when nothing was fitted.
  bool Refine(const std::vector<int>& inliers, Eigen::Matrix3d* F) const;
  bool IsInlier(const Eigen::Matrix3d& F, int i, double th2) const;

  // The batch path that Ransac (ransac.h) uses when this is > 1: how many
  // samples GenerateAndScoreBatch takes at once; 0 when there is none (S =
  // 16, essential, weighted samples, options.batch false, too few data).
  int BatchLanes() const;
  // For `count` (1..BatchLanes()) samples, samples[S l + k]: each sample's
  // model, as GenerateModels gives it (to rounding; F and -F are the same
  // model), its MSAC score at th2 and inlier count (Score); ok[l] = 0 for a
  // degenerate sample (no model).
  void GenerateAndScoreBatch(const int* samples, int count, double th2, Eigen::Matrix3d* models, double* scores,
                             int* inliers, char* ok) const;

 private:
  bool RefineCauchy(const std::vector<int>& inliers, Eigen::Matrix3d* F) const;
  bool RefineLinearSampson(const std::vector<int>& inliers, Eigen::Matrix3d* F) const;

  const Eigen::Vector2d* x1_;
  const Eigen::Vector2d* x2_;
  const double* w_;
  int n_;
  EpipolarEstimatorOptions options_;
  double scale2_ = 1.0;  // 1 + mean squared coordinate (for "exact to rounding")
  mutable std::vector<double> scratch_, residuals_, sorted_;
  // Minimal samples of F (S = 8, not essential): every datum's row of the
  // 8x9 system, built once in coordinates normalised over the whole set
  // (Hartley: centroid to 0, mean distance sqrt 2) and scaled by its weight
  // when the weights enter the samples; row_ok_[i] = 0 for an unusable datum
  // (non-finite, negative weight). The null vector of a minimal system does
  // not depend on the frame, so it is solved from these rows; rank 2 is then
  // enforced in the sample's own Hartley frame, as EightPointSolve does.
  bool minimal_rows_ = false;
  std::vector<double> rows_;
  std::vector<char> row_ok_;
  Eigen::Matrix3d T1_ = Eigen::Matrix3d::Identity(), T2_ = Eigen::Matrix3d::Identity();
  double set_s1_ = 1, set_s2_ = 1;  // the set frame of rows_: x_set = s (x - c)
  Eigen::Vector2d set_c1_ = Eigen::Vector2d::Zero(), set_c2_ = Eigen::Vector2d::Zero();
};

extern template class EpipolarEstimator<8>;
extern template class EpipolarEstimator<16>;

}  // namespace tripose
