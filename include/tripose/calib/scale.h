// Metric scale from a bone-length prior. A self-calibrated rig is known up
// to scale; the person fixes it: scale = median over confident frames and
// bones of (prior length / measured length). The default prior is the mean
// Human3.6M bone lengths (core/skeleton.h H36mMeanBoneLengths). A bone counts
// when both its joints are finite; a frame counts when at least
// `min_bones_per_frame` of its bones do.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tripose/core/joint_array.h"

namespace tripose {

struct ScaleOptions {
  std::vector<double> bone_lengths_m;        // one per H36mBones(), metres; empty: H36M means
  std::string prior_source;                  // how bone_lengths_m was made ("--subject-height 1.62 m"); empty: given
  int min_bones_per_frame = 8;               // frames with fewer measurable bones are skipped
  void Check() const;                        // throws Error on a bad value
  const std::vector<double>& Prior() const;  // bone_lengths_m or the H36M means
};

struct ScaleEstimate {
  bool ok = false;     // false: no frame had enough measurable bones
  double scale = 1.0;  // multiply the input's lengths by this to get metres
  int64_t frames_used = 0;
  int64_t bones_used = 0;
  double ratio_mad = 0.0;  // median absolute deviation of the per-bone ratios, relative to the median
  // Statistical uncertainty of the scale, relative (1 sigma): 1.4826 x the
  // MAD of the per-frame median ratios / sqrt(frames). It does not include
  // the prior's own error (a subject unlike the prior).
  double relative_uncertainty = 0.0;
  std::string BriefReport() const;
};

// `poses` is (F,17,3) in any consistent unit, NaN where missing.
ScaleEstimate EstimateScaleFromBones(const std::vector<const JointArray*>& poses, const ScaleOptions& options);

// Sum of the prior's bone lengths divided by the sum of the measured ones
// over the bones whose two joints are finite, for one skeleton (17 x 3
// doubles, x y z per joint). Returns 0 when no bone is measurable or the
// skeleton has zero size. Used per frame by the paper method.
double SkeletonScaleToPrior(const double* joints_xyz, const std::vector<double>& prior);

}  // namespace tripose
