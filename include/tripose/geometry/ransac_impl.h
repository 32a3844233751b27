// The RANSAC template declared in ransac.h. Include ransac.h, not this file.
#pragma once

#include <algorithm>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <utility>
#include <vector>

#include "tripose/geometry/ransac.h"

namespace tripose {

namespace ransac_internal {

// splitmix64: small, fast, good enough for sampling; seeded deterministically.
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed ^ 0x9E3779B97F4A7C15ull) {}
  uint64_t Next() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  // Uniform in [0, n) (multiply-shift; the bias is below 2^-32 for n < 2^32).
  int Uniform(int n) {
    return static_cast<int>((static_cast<unsigned __int128>(Next()) * static_cast<uint64_t>(n)) >> 64);
  }

 private:
  uint64_t state_;
};

// Draws k distinct indices from [0, n) into out[0..k). Rejection for n >> k,
// partial Fisher-Yates over `pool` (kept between calls) otherwise: the k
// positions first (the generator does not depend on the pool), then the
// swaps.
inline void DrawSample(Rng* rng, int n, int k, std::vector<int>* pool, int* out) {
  if (n >= 4 * k) {
    for (int i = 0; i < k; ++i) {
      int idx;
      bool again;
      do {
        idx = rng->Uniform(n);
        again = false;
        for (int j = 0; j < i; ++j)
          if (out[j] == idx) {
            again = true;
            break;
          }
      } while (again);
      out[i] = idx;
    }
    return;
  }
  if (static_cast<int>(pool->size()) != n) {
    pool->resize(n);
    for (int i = 0; i < n; ++i) (*pool)[i] = i;
  }
  constexpr int kChunk = 16;
  int* p = pool->data();
  for (int i0 = 0; i0 < k; i0 += kChunk) {
    const int m = std::min(kChunk, k - i0);
    int at[kChunk];
    for (int i = 0; i < m; ++i) at[i] = i0 + i + rng->Uniform(n - i0 - i);
    for (int i = 0; i < m; ++i) {
      const int a = p[i0 + i], b = p[at[i]];
      p[at[i]] = a;
      p[i0 + i] = b;
      out[i0 + i] = b;
    }
  }
}
inline void DrawSample(Rng* rng, int n, int k, std::vector<int>* pool, std::vector<int>* sample) {
  sample->resize(k);
  DrawSample(rng, n, k, pool, sample->data());
}

// Estimators with a batch path (EpipolarEstimator): int BatchLanes() const
// and GenerateAndScoreBatch (geometry/epipolar_estimator.h).
template <typename E, typename = void>
struct HasBatch : std::false_type {};
template <typename E>
struct HasBatch<E, std::void_t<decltype(std::declval<const E&>().BatchLanes())>> : std::true_type {};

template <typename Estimator, typename Model>
void CollectInliers(const Estimator& estimator, const Model& model, double threshold_sq, std::vector<int>* inliers) {
  inliers->clear();
  const int n = estimator.num_data();
  for (int i = 0; i < n; ++i)
    if (estimator.IsInlier(model, i, threshold_sq)) inliers->push_back(i);
}

}  // namespace ransac_internal

template <typename Estimator, typename Model>
RansacStats Ransac(const Estimator& estimator, const RansacOptions& options, Model* best_model) {
  options.Check();
  constexpr int kS = Estimator::kSampleSize;
  static_assert(kS >= 1, "Estimator::kSampleSize must be positive");
  RansacStats stats;
  const int n = estimator.num_data();
  stats.inlier_mask.assign(static_cast<size_t>(std::max(n, 0)), 0);
  if (n < kS) return stats;

  const double th2 = options.threshold * options.threshold;
  ransac_internal::Rng rng(options.seed);
  std::vector<int> pool, sample, inliers;
  std::vector<Model> models;
  inliers.reserve(static_cast<size_t>(n));

  bool have_best = false;
  double best_score = std::numeric_limits<double>::infinity();
  int best_inliers = 0;
  int max_inliers = 0;  // most inliers of any model scored (the inlier-ratio estimate for stopping)
  int lo_inliers = -1;  // inlier count and score of the best model when LO last ran
  double lo_score = std::numeric_limits<double>::infinity();
  int64_t needed = options.max_iterations;

  auto consider = [&](const Model& m, double score, int num_inl) {
    max_inliers = std::max(max_inliers, num_inl);
    if (!(score < best_score)) return false;
    *best_model = m;
    best_score = score;
    best_inliers = num_inl;
    have_best = true;
    return true;
  };
  // A refit only counts as progress with more inliers or a clearly lower
  // score (rounding-level gains on exact data must not loop).
  auto clearly_better = [&](double score, int num_inl, double ref_score, int ref_inl) {
    return num_inl > ref_inl || score < ref_score * (1.0 - 1e-6);
  };
  auto update_needed = [&]() {
    needed = std::min<int64_t>(options.max_iterations,
                               RansacRequiredIterations(static_cast<double>(max_inliers) / n, kS, options.confidence));
  };
  // LO' (Lebeda et al. 2012): refit on the inliers at a threshold shrinking
  // from lo_threshold_multiplier * threshold to threshold; every refit is
  // scored at the threshold and competes for the best model.
  std::vector<int> prev_inliers;
  auto local_optimize = [&](const Model& start) {
    Model cur = start;
    const int rounds = options.lo_iterations;
    const double m = options.lo_threshold_multiplier;
    prev_inliers.clear();
    for (int k = 0; k < rounds; ++k) {
      const double f = rounds > 1 ? m - (m - 1.0) * k / (rounds - 1) : 1.0;
      ransac_internal::CollectInliers(estimator, cur, f * f * th2, &inliers);
      if (static_cast<int>(inliers.size()) < kS) break;
      if (inliers == prev_inliers) continue;  // the same refit again
      prev_inliers = inliers;
      Model refit = cur;
      if (!estimator.Refine(inliers, &refit)) break;
      double refit_score = 0.0;
      const int refit_inl = estimator.Score(refit, th2, &refit_score);
      consider(refit, refit_score, refit_inl);
      cur = refit;
    }
  };

  // One model of a sample, scored: kept if best, LO, the stopping rule.
  auto take = [&](const Model& m, double score, int num_inl) {
    ++stats.num_models;
    const int max_before = max_inliers;
    const bool better = consider(m, score, num_inl);
    if (!better) {
      if (max_inliers > max_before) update_needed();
      return;
    }
    // LO for a new best with more inliers or a score lower by more than
    // 1e-3 of one outlier's cost (not for rounding-level gains).
    if (options.local_optimization && num_inl > kS && (num_inl > lo_inliers || score < lo_score - 1e-3 * th2)) {
      local_optimize(m);
      lo_inliers = std::max(num_inl, best_inliers);
      lo_score = best_score;
    }
    update_needed();
  };

  int it = 0;
  auto may_stop = [&]() { return it >= options.min_iterations && it >= needed; };
  // One sample drawn, solved and its models scored (the loop's body).
  auto one_sample = [&]() {
    ransac_internal::DrawSample(&rng, n, kS, &pool, &sample);
    models.clear();
    estimator.GenerateModels(sample, &models);
    for (const Model& m : models) {
      double score = 0.0;
      const int num_inl = estimator.Score(m, th2, &score);
      take(m, score, num_inl);
    }
  };
  bool batched = false;
  if constexpr (ransac_internal::HasBatch<Estimator>::value) {
    // Several samples per call, drawn in the serial order and taken one by
    // one with the serial loop's stopping test before each: the same samples
    // and the same result as the loop below (to the batch's rounding).
    constexpr int kMaxLanes = 8;
    const int lanes = std::min(estimator.BatchLanes(), kMaxLanes);
    if (lanes > 1) {
      batched = true;
      int batch[kMaxLanes * kS];
      Model bm[kMaxLanes];
      double bs[kMaxLanes];
      int bi[kMaxLanes];
      char bok[kMaxLanes];
      while (it < options.max_iterations && !may_stop()) {
        // Every call fills all lanes (it costs the same with fewer): samples
        // past the stopping point are drawn and solved but never taken, so
        // the samples taken are the serial loop's.
        const int want = static_cast<int>(
            std::min<int64_t>(lanes, static_cast<int64_t>(options.max_iterations) - it));
        if (want == 1) {  // the last sample max_iterations allows
          ++it;
          one_sample();
          continue;
        }
        for (int b = 0; b < want; ++b) ransac_internal::DrawSample(&rng, n, kS, &pool, batch + b * kS);
        estimator.GenerateAndScoreBatch(batch, want, th2, bm, bs, bi, bok);
        for (int b = 0; b < want; ++b) {
          if (b > 0 && may_stop()) break;
          ++it;
          if (bok[b]) take(bm[b], bs[b], bi[b]);
        }
      }
    }
  }
  if (!batched) {
    for (; it < options.max_iterations; ++it) {
      if (may_stop()) break;
      one_sample();
    }
  }
  stats.iterations = it;
  if (!have_best) return stats;

  if (options.refine) {
    for (int round = 0; round < 3; ++round) {
      ransac_internal::CollectInliers(estimator, *best_model, th2, &inliers);
      if (static_cast<int>(inliers.size()) < kS) break;
      Model refit = *best_model;
      if (!estimator.Refine(inliers, &refit)) break;
      double refit_score = 0.0;
      const int refit_inl = estimator.Score(refit, th2, &refit_score);
      const double prev_score = best_score;
      const int prev_inl = best_inliers;
      if (!consider(refit, refit_score, refit_inl)) break;
      if (!clearly_better(refit_score, refit_inl, prev_score, prev_inl)) break;
    }
  }

  stats.score = best_score;
  int count = 0;
  for (int i = 0; i < n; ++i) {
    const bool in = estimator.IsInlier(*best_model, i, th2);
    stats.inlier_mask[static_cast<size_t>(i)] = in ? 1 : 0;
    count += in ? 1 : 0;
  }
  stats.num_inliers = count;
  stats.inlier_ratio = static_cast<double>(count) / n;
  stats.success = count >= kS;
  return stats;
}

}  // namespace tripose
