// Generic RANSAC (PoseLib ransac_impl.h style). An Estimator provides:
//   static constexpr int kSampleSize;            // minimal sample size
//   int num_data() const;
//   // writes models for the sample; returns the count
//   int GenerateModels(const std::vector<int>& sample, std::vector<Model>* models) const;
//   // fills per-datum residual^2 cost and returns the number of inliers below threshold^2
//   int Score(const Model& m, double threshold_sq, double* score) const;   // lower score is better (MSAC)
//   // least-squares refit on inliers (may return false)
//   bool Refine(const std::vector<int>& inliers, Model* m) const;
//   bool IsInlier(const Model& m, int i, double threshold_sq) const;
// Adaptive stopping: N = log(1-confidence) / log(1 - w^s), clamped to
// [min_iterations, max_iterations].
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace tripose {

struct RansacOptions {
  double threshold = 1.0;         // inlier threshold, in the estimator's residual unit
  double confidence = 0.999;      // stopping confidence
  int min_iterations = 10;
  int max_iterations = 10000;
  uint64_t seed = 0;              // deterministic sampling
  bool refine = true;             // least-squares refit on the final inliers
  void Check() const;             // throws Error on a bad value
};

struct RansacStats {
  int iterations = 0;
  int num_inliers = 0;
  double inlier_ratio = 0.0;
  double score = 0.0;
  std::vector<char> inlier_mask;  // one per datum
  bool success = false;
  std::string BriefReport() const;
};

}  // namespace tripose

#include "tripose/geometry/ransac_impl.h"  // template Ransac<Estimator>(estimator, options, &model) -> RansacStats
