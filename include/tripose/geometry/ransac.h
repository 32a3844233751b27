// Generic RANSAC (PoseLib ransac_impl.h style). An Estimator provides:
//   static constexpr int kSampleSize;            // minimal sample size
//   int num_data() const;
//   // writes models for the sample (appends to *models, which the loop
//   // clears before each call); returns the count
//   int GenerateModels(const std::vector<int>& sample, std::vector<Model>* models) const;
//   // MSAC: *score = sum_i min(r_i^2, threshold^2) (optionally weighted per
//   // datum) over all data; returns the number of inliers (r_i^2 <= threshold^2).
//   int Score(const Model& m, double threshold_sq, double* score) const;   // lower score is better (MSAC)
//   // least-squares refit on inliers (may return false); *m holds the
//   // current model on entry (a starting point for iterative refits)
//   bool Refine(const std::vector<int>& inliers, Model* m) const;
//   bool IsInlier(const Model& m, int i, double threshold_sq) const;
// and optionally a batch path (EpipolarEstimator has one):
//   int BatchLanes() const;   // samples per call (<= 1: none)
//   void GenerateAndScoreBatch(const int* samples, int count, double threshold_sq, Model* models,
//                              double* scores, int* inliers, char* ok) const;  // one model or none per sample
// The loop then draws the same samples in the same order and stops at the
// same sample as one by one; every call fills all lanes (samples drawn past
// the stopping point are solved and never taken).
//
// Loop (Torr & Zisserman 2000, MSAC; Chum et al. 2003, LO-RANSAC):
//   repeat: draw a minimal sample (seeded, deterministic), generate models,
//   keep the one with the lowest MSAC score. When a new best model also has
//   more inliers than at the last local optimisation, or a score lower by
//   more than 1e-3 threshold^2, LO' (Lebeda, Matas and Chum 2012): refit it on its inliers at a threshold shrinking
//   from lo_threshold_multiplier * threshold to threshold in lo_iterations steps; every refit is scored at the
//   threshold and competes for the best model.
// Adaptive stopping: N = log(1-confidence) / log(1 - w^s), w the largest
// inlier ratio of any model scored so far, clamped to [min_iterations,
// max_iterations].
// Finally (refine) the best model is refit on its inliers while that clearly
// lowers the score (at most 3 rounds). The same seed and data give the same
// result.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace tripose {

struct RansacOptions {
  double threshold = 1.0;                // inlier threshold, in the estimator's residual unit
  double confidence = 0.999;             // stopping confidence, in (0, 1)
  int min_iterations = 10;               // samples drawn at least (unless the data allow fewer distinct ones)
  int max_iterations = 10000;            // samples drawn at most
  uint64_t seed = 0;                     // deterministic sampling
  bool refine = true;                    // least-squares refit on the final inliers
  bool local_optimization = true;        // LO' on new best models (see above)
  double lo_threshold_multiplier = 3.0;  // initial LO inlier threshold, in units of threshold (>= 1)
  int lo_iterations = 4;                 // LO refits, threshold shrinking to threshold (>= 1)
  void Check() const;                    // throws Error on a bad value
};

struct RansacStats {
  int iterations = 0;  // minimal samples drawn
  int num_models = 0;  // models scored (a sample may give 0..k)
  int num_inliers = 0;
  double inlier_ratio = 0.0;      // num_inliers / num_data
  double score = 0.0;             // MSAC score of the returned model
  std::vector<char> inlier_mask;  // one per datum
  bool success = false;           // a model with >= kSampleSize inliers was found
  std::string BriefReport() const;
};

// Number of iterations for the adaptive stopping rule above (not clamped);
// returns a huge value when the inlier ratio is 0.
int64_t RansacRequiredIterations(double inlier_ratio, int sample_size, double confidence);

}  // namespace tripose

#include "tripose/geometry/ransac_impl.h"  // template Ransac<Estimator>(estimator, options, &model) -> RansacStats
