#include "tripose/calib/paper_method.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <thread>

#include "tripose/calib/fast_triangulation.h"
#include "tripose/calib/scale.h"
#include "tripose/calib/parallel.h"
#include "tripose/core/digest.h"
#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/statistics.h"
#include "tripose/geometry/epipolar.h"
#include "tripose/geometry/epipolar_estimator.h"
#include "tripose/geometry/ransac.h"
#include "tripose/geometry/rotation.h"
#include "tripose/geometry/triangulation.h"

namespace tripose {

void PaperOptions::Check() const {
  view_filter.Check();
  TRIPOSE_CHECK(std::isfinite(ransac_threshold_px) && ransac_threshold_px > 0,
                "PaperOptions.ransac_threshold_px: expected a positive value, got " << ransac_threshold_px);
  TRIPOSE_CHECK(ransac_confidence > 0 && ransac_confidence < 1,
                "PaperOptions.ransac_confidence: expected a value in (0, 1), got " << ransac_confidence);
  TRIPOSE_CHECK(ransac_max_iterations >= 1,
                "PaperOptions.ransac_max_iterations: expected >= 1, got " << ransac_max_iterations);
  TRIPOSE_CHECK(min_inliers >= 8 && min_inliers <= kNumJoints,
                "PaperOptions.min_inliers: expected 8.." << kNumJoints << ", got " << min_inliers);
  TRIPOSE_CHECK(
      bone_lengths_m.empty() || bone_lengths_m.size() == H36mBones().size(),
      "PaperOptions.bone_lengths_m: expected " << H36mBones().size() << " values, got " << bone_lengths_m.size());
}

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// F from at most 17 normalised correspondences: minimal 8-point samples,
// unweighted, no refit inside RANSAC (one refit after it, below, as OpenCV's
// findFundamentalMat does after its RANSAC loop).
EpipolarEstimatorOptions PaperEstimatorOptions(bool batch) {
  EpipolarEstimatorOptions o;
  o.essential = false;
  o.refit = EpipolarRefit::kLinear;
  o.batch = batch;
  return o;
}

}  // namespace

bool SolvePaperPair(const Eigen::Vector2d* xa, const Eigen::Vector2d* xb, const int* joint_ids, int n, double threshold,
                    const PaperOptions& options, const std::vector<double>& prior, uint64_t seed, PaperPair* pair) {
  pair->valid = false;
  pair->num_inliers = 0;
  pair->iterations = 0;
  pair->scale = 0;
  pair->pose3d_a.setConstant(kNaN);
  if (n < 8) return false;

  // 1. F by RANSAC (normalised coordinates).
  RansacOptions ro;
  ro.threshold = threshold;
  ro.confidence = options.ransac_confidence;
  ro.min_iterations = 1;
  ro.max_iterations = options.ransac_max_iterations;
  ro.seed = seed;
  ro.refine = false;  // one refit below, as OpenCV's findFundamentalMat
  ro.local_optimization = false;
  const EpipolarEstimator<8> est(xa, xb, nullptr, n, PaperEstimatorOptions(options.ransac_batch));
  Eigen::Matrix3d F;
  RansacStats stats = Ransac(est, ro, &F);
  pair->iterations = stats.iterations;
  if (!stats.success) return false;
  {
    int inl[kNumJoints];
    int m = 0;
    for (int i = 0; i < n; ++i)
      if (stats.inlier_mask[i]) inl[m++] = i;
    Eigen::Matrix3d Fr;
    if (m > 8 && EightPointSolve(xa, xb, nullptr, inl, m, false, &Fr)) {
      const double th2 = threshold * threshold;
      double score_old = 0, score_new = 0;
      est.Score(F, th2, &score_old);
      est.Score(Fr, th2, &score_new);
      if (score_new <= score_old) {
        F = Fr;
        for (int i = 0; i < n; ++i) stats.inlier_mask[i] = est.IsInlier(F, i, th2);
      }
    }
  }
  int num_inliers = 0;
  for (int i = 0; i < n; ++i) num_inliers += stats.inlier_mask[i];
  pair->num_inliers = num_inliers;
  if (num_inliers < options.min_inliers) return false;

  // 2. E: on normalised coordinates F is E up to the projection onto the
  // essential manifold, E = U diag(s, s, 0) V^T with F's own U and V. The
  // four (R, t) below depend only on U and V, so they are decomposed from F
  // directly, with one SVD instead of two.
  // 3. Four solutions, cheirality on the inliers (false for a non-finite F).
  RelativePose pose;
  if (!RecoverPoseFromEssential(F, xa, xb, n, stats.inlier_mask.data(), &pose)) return false;
  const Eigen::Matrix3d& R = pose.R;
  const Eigen::Vector3d& t = pose.t;

  // 4. Hartley-Sturm triangulation of every joint (inliers and not: the
  // frame's pose needs all of them), unit baseline, camera a's frame.
  Eigen::Matrix<double, 3, kNumJoints> X;
  X.setConstant(kNaN);
  const FastOptimalTriangulator tri(R, t);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d p;
    tri.Triangulate(xa[i], xb[i], &p);
    X.col(joint_ids[i]) = p;
  }

  // 5. Scale to the bone-length prior.
  const double s = SkeletonScaleToPrior(X.data(), prior);
  if (!(s > 0) || !std::isfinite(s)) return false;
  pair->b_from_a_R = R;
  pair->b_from_a_t = s * t;
  pair->scale = s;
  pair->pose3d_a = s * X;
  pair->valid = true;
  return true;
}

PaperFrameSolver::PaperFrameSolver(const std::vector<Camera>& cameras, const PaperOptions& options)
    : options_(options) {
  options_.Check();
  for (const Camera& c : cameras) focal_px_.push_back(c.MeanFocal());
  prior_ = options_.bone_lengths_m.empty() ? H36mMeanBoneLengths() : options_.bone_lengths_m;
}

void PaperFrameSolver::Solve(const NormalizedObs* frame, uint64_t frame_seed, PaperFrame* out) const {
  const int C = num_cameras();
  out->view_passes.assign(C, 0);
  out->pairs.clear();
  out->reference_camera = -1;
  out->pairs_used = 0;
  out->pose3d_ref.setConstant(kNaN);
  for (int c = 0; c < C; ++c) {
    if (options_.use_view_filter) {
      out->view_passes[c] = PassesViewFilter(frame, c, C, options_.view_filter);
    } else {
      int present = 0;
      for (int j = 0; j < kNumJoints; ++j) present += frame[j * C + c].w > 0;
      out->view_passes[c] = present >= 8;
    }
  }
  Eigen::Vector2d xa[kNumJoints], xb[kNumJoints];
  int ids[kNumJoints];
  for (int a = 0; a < C; ++a) {
    if (!out->view_passes[a]) continue;
    for (int b = a + 1; b < C; ++b) {
      if (!out->view_passes[b]) continue;
      int n = 0;
      for (int j = 0; j < kNumJoints; ++j) {
        const NormalizedObs& oa = frame[j * C + a];
        const NormalizedObs& ob = frame[j * C + b];
        if (oa.w <= 0 || ob.w <= 0) continue;
        xa[n] = Eigen::Vector2d(oa.x, oa.y);
        xb[n] = Eigen::Vector2d(ob.x, ob.y);
        ids[n++] = j;
      }
      out->pairs.emplace_back();
      PaperPair& p = out->pairs.back();
      p.cam_a = a;
      p.cam_b = b;
      const double threshold = options_.ransac_threshold_px / (focal_px_[a] + focal_px_[b]);
      const uint64_t seed =
          options_.seed ^ (frame_seed * 0x9E3779B97F4A7C15ull) ^ (static_cast<uint64_t>(a * C + b) << 48);
      SolvePaperPair(xa, xb, ids, n, threshold, options_, prior_, seed, &p);
      if (p.valid && out->reference_camera < 0) out->reference_camera = a;
    }
  }
  if (out->reference_camera < 0) return;
  Eigen::Matrix<double, 3, kNumJoints> sum = Eigen::Matrix<double, 3, kNumJoints>::Zero();
  int count[kNumJoints] = {0};
  for (const PaperPair& p : out->pairs) {
    if (!p.valid || p.cam_a != out->reference_camera) continue;
    ++out->pairs_used;
    for (int j = 0; j < kNumJoints; ++j)
      if (p.pose3d_a.col(j).allFinite()) {
        sum.col(j) += p.pose3d_a.col(j);
        ++count[j];
      }
  }
  for (int j = 0; j < kNumJoints; ++j)
    if (count[j] > 0) out->pose3d_ref.col(j) = sum.col(j) / count[j];
}

std::vector<std::vector<PaperFrame>> SolvePaperFrames(
    const std::vector<Camera>& cameras, const std::vector<NormalizedSequence>& sequences, const PaperOptions& options,
    int threads, const std::function<void(int64_t done, int64_t total)>& progress) {
  options.Check();
  std::vector<std::vector<PaperFrame>> out(sequences.size());
  std::vector<std::pair<int, int64_t>> work;
  for (size_t s = 0; s < sequences.size(); ++s) {
    TRIPOSE_CHECK(sequences[s].num_cameras == static_cast<int>(cameras.size()),
                  "SolvePaperFrames: sequence '" << sequences[s].name << "' has " << sequences[s].num_cameras
                                                 << " cameras, the rig " << cameras.size());
    out[s].resize(static_cast<size_t>(sequences[s].frames));
  }
  int64_t total = 0;
  for (const auto& s : sequences) total += s.frames;
  const int nt = std::max(1, std::min<int>(threads, static_cast<int>(std::max<int64_t>(1, total / 64))));
  // Frame f of a sequence is seeded by f alone, so its solution does not
  // depend on which other sequences are solved with it (PaperFrameCache
  // reuses solutions sequence by sequence).
  std::atomic<int64_t> done{0};
  auto worker = [&](int tid) {
    PaperFrameSolver solver(cameras, options);
    int64_t global = 0, next_report = total / 10;
    for (size_t s = 0; s < sequences.size(); ++s)
      for (int64_t f = 0; f < sequences[s].frames; ++f, ++global) {
        if (global % nt != tid) continue;
        solver.Solve(sequences[s].frame(f), static_cast<uint64_t>(f), &out[s][f]);
        const int64_t d = done.fetch_add(1) + 1;
        if (progress && tid == 0 && d >= next_report && d < total) {
          progress(d, total);
          next_report = d + std::max<int64_t>(1, total / 10);
        }
      }
  };
  // One chunk per thread (the chunks and so the results do not depend on
  // scheduling); an exception in a worker is rethrown here.
  ParallelFor(nt, nt, [&](int64_t tid) { worker(static_cast<int>(tid)); });
  return out;
}

namespace {

constexpr char kCacheMagic[8] = {'T', 'P', 'P', 'F', 'R', 'M', 'S', '1'};

class Writer {
 public:
  template <typename T>
  void Put(const T& v) {
    const char* p = reinterpret_cast<const char*>(&v);
    bytes_.append(p, sizeof(T));
  }
  void PutDoubles(const double* v, size_t n) { bytes_.append(reinterpret_cast<const char*>(v), n * sizeof(double)); }
  std::string& bytes() { return bytes_; }

 private:
  std::string bytes_;
};

class Reader {
 public:
  Reader(const std::string& bytes, size_t end) : bytes_(bytes), end_(end) {}
  template <typename T>
  bool Get(T* v) {
    if (pos_ + sizeof(T) > end_) return false;
    std::memcpy(v, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool GetDoubles(double* v, size_t n) {
    if (pos_ + n * sizeof(double) > end_) return false;
    std::memcpy(v, bytes_.data() + pos_, n * sizeof(double));
    pos_ += n * sizeof(double);
    return true;
  }
  bool done() const { return pos_ == end_; }

 private:
  const std::string& bytes_;
  size_t end_;
  size_t pos_ = 0;
};

}  // namespace

uint64_t PaperSequenceKey(const std::vector<Camera>& cameras, const NormalizedSequence& sequence,
                          const PaperOptions& options) {
  Fnv1a64 d;
  d.Value(uint32_t{1});  // key layout version
  d.Value(sequence.frames);
  d.Value(sequence.num_cameras);
  d.Value(static_cast<uint64_t>(cameras.size()));
  for (const Camera& c : cameras) d.Value(c.MeanFocal());
  d.Value(options.use_view_filter);
  d.Value(options.view_filter.min_mean_confidence);
  d.Value(options.view_filter.min_joint_confidence);
  d.Value(options.ransac_threshold_px);
  d.Value(options.ransac_confidence);
  d.Value(options.ransac_max_iterations);
  d.Value(options.min_inliers);
  d.Value(options.seed);
  d.Value(static_cast<uint64_t>(options.bone_lengths_m.size()));
  for (double b : options.bone_lengths_m) d.Value(b);
  d.Bytes(sequence.obs.data(), sequence.obs.size() * sizeof(NormalizedObs));
  return d.value();
}

std::string PaperFrameCache::CachePath(const std::string& cameras_path) {
  std::string stem = cameras_path;
  if (stem.size() > 5 && stem.compare(stem.size() - 5, 5, ".json") == 0) stem.resize(stem.size() - 5);
  return stem + ".paper-frames.bin";
}

void PaperFrameCache::Add(uint64_t key, const std::vector<PaperFrame>& frames) {
  for (auto& e : entries_)
    if (e.first == key) {
      e.second = frames;
      return;
    }
  entries_.emplace_back(key, frames);
}

const std::vector<PaperFrame>* PaperFrameCache::Find(uint64_t key) const {
  for (const auto& e : entries_)
    if (e.first == key) return &e.second;
  return nullptr;
}

// Layout (little-endian as written by this machine; a reader on another
// byte order fails the checksum and recomputes): magic, u32 cameras, u64
// sequences; per sequence u64 key, i64 frames; per frame i8 reference
// camera (-1: none), and when >= 0: i8 pairs used, 51 doubles (the pose), i8
// stored pairs, per pair i8 camera b and 12 doubles (R row-major, t); then a
// u64 checksum of everything before it.
void PaperFrameCache::Write(const std::string& path, int num_cameras) const {
  Writer w;
  w.bytes().append(kCacheMagic, sizeof(kCacheMagic));
  w.Put(static_cast<uint32_t>(num_cameras));
  w.Put(static_cast<uint64_t>(entries_.size()));
  for (const auto& e : entries_) {
    w.Put(e.first);
    w.Put(static_cast<int64_t>(e.second.size()));
    for (const PaperFrame& fr : e.second) {
      w.Put(static_cast<int8_t>(fr.reference_camera));
      if (fr.reference_camera < 0) continue;
      w.Put(static_cast<int8_t>(fr.pairs_used));
      w.PutDoubles(fr.pose3d_ref.data(), 3 * kNumJoints);
      int8_t stored = 0;
      for (const PaperPair& p : fr.pairs) stored += p.valid && p.cam_a == fr.reference_camera;
      w.Put(stored);
      for (const PaperPair& p : fr.pairs) {
        if (!(p.valid && p.cam_a == fr.reference_camera)) continue;
        w.Put(static_cast<int8_t>(p.cam_b));
        const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> R = p.b_from_a_R;
        w.PutDoubles(R.data(), 9);
        w.PutDoubles(p.b_from_a_t.data(), 3);
      }
    }
  }
  w.Put(Fnv1a64Of(w.bytes().data(), w.bytes().size()));
  WriteFileAtomic(path, w.bytes());
}

bool PaperFrameCache::Read(const std::string& path, int num_cameras, std::string* why) {
  entries_.clear();
  auto fail = [&](const std::string& reason) {
    entries_.clear();
    if (why) *why = reason;
    return false;
  };
  if (!PathExists(path)) return fail("no file " + path);
  std::string bytes;
  try {
    bytes = ReadFile(path, int64_t{1} << 34);
  } catch (const Error& e) {
    return fail(e.what());
  }
  if (bytes.size() < sizeof(kCacheMagic) + 4 + 8 + 8 || std::memcmp(bytes.data(), kCacheMagic, 8) != 0)
    return fail(path + " is not a per-frame cache of this version");
  const size_t body = bytes.size() - 8;
  uint64_t stored_sum;
  std::memcpy(&stored_sum, bytes.data() + body, 8);
  if (Fnv1a64Of(bytes.data(), body) != stored_sum) return fail(path + ": checksum mismatch (truncated or corrupt)");
  Reader r(bytes, body);
  char magic[8];
  for (char& c : magic) r.Get(&c);
  uint32_t cams;
  uint64_t nseq;
  if (!r.Get(&cams) || !r.Get(&nseq)) return fail(path + ": truncated header");
  if (static_cast<int>(cams) != num_cameras)
    return fail(path + " has " + std::to_string(cams) + " cameras, the capture " + std::to_string(num_cameras));
  for (uint64_t s = 0; s < nseq; ++s) {
    uint64_t key;
    int64_t frames;
    if (!r.Get(&key) || !r.Get(&frames) || frames < 0 || frames > (int64_t{1} << 32))
      return fail(path + ": bad sequence header");
    std::vector<PaperFrame> out(static_cast<size_t>(frames));
    for (PaperFrame& fr : out) {
      int8_t ref;
      if (!r.Get(&ref) || ref < -1 || ref >= num_cameras) return fail(path + ": bad frame record");
      fr.reference_camera = ref;
      fr.pose3d_ref.setConstant(std::numeric_limits<double>::quiet_NaN());
      if (ref < 0) continue;
      int8_t used, stored;
      if (!r.Get(&used) || !r.GetDoubles(fr.pose3d_ref.data(), 3 * kNumJoints) || !r.Get(&stored) || stored < 0 ||
          stored >= num_cameras)
        return fail(path + ": bad frame record");
      fr.pairs_used = used;
      for (int k = 0; k < stored; ++k) {
        int8_t cam_b;
        Eigen::Matrix<double, 3, 3, Eigen::RowMajor> R;
        PaperPair p;
        p.pose3d_a.setConstant(std::numeric_limits<double>::quiet_NaN());  // not stored
        if (!r.Get(&cam_b) || cam_b <= ref || cam_b >= num_cameras || !r.GetDoubles(R.data(), 9) ||
            !r.GetDoubles(p.b_from_a_t.data(), 3))
          return fail(path + ": bad pair record");
        p.cam_a = ref;
        p.cam_b = cam_b;
        p.valid = true;
        p.b_from_a_R = R;
        fr.pairs.push_back(p);
      }
    }
    entries_.emplace_back(key, std::move(out));
  }
  if (!r.done()) return fail(path + ": trailing bytes");
  return true;
}

std::vector<PaperFrame> SolveOrReusePaperFrames(const std::vector<Camera>& cameras, const NormalizedSequence& sequence,
                                                const PaperOptions& options, int threads,
                                                const PaperFrameCache* cache, bool* reused) {
  if (reused) *reused = false;
  if (cache && cache->size() > 0) {
    const std::vector<PaperFrame>* hit = cache->Find(PaperSequenceKey(cameras, sequence, options));
    if (hit && static_cast<int64_t>(hit->size()) == sequence.frames) {
      if (reused) *reused = true;
      return *hit;
    }
  }
  return SolvePaperFrames(cameras, {sequence}, options, threads)[0];
}

std::vector<PaperPairAggregate> AggregatePaperPairs(int num_cameras,
                                                    const std::vector<std::vector<PaperFrame>>& frames) {
  std::vector<PaperPairAggregate> out;
  std::vector<std::vector<const PaperPair*>> by_pair(num_cameras * num_cameras);
  for (const auto& seq : frames)
    for (const PaperFrame& fr : seq)
      for (const PaperPair& p : fr.pairs)
        if (p.valid) by_pair[p.cam_a * num_cameras + p.cam_b].push_back(&p);
  for (int a = 0; a < num_cameras; ++a)
    for (int b = a + 1; b < num_cameras; ++b) {
      const auto& list = by_pair[a * num_cameras + b];
      PaperPairAggregate agg;
      agg.cam_a = a;
      agg.cam_b = b;
      agg.frames_valid = static_cast<int64_t>(list.size());
      if (!list.empty()) {
        Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
        for (const PaperPair* p : list) sum += p->b_from_a_R;
        Eigen::Matrix3d mean = ProjectToRotation(sum);
        std::vector<double> dev(list.size());
        for (size_t i = 0; i < list.size(); ++i) dev[i] = RotationErrorDeg(mean, list[i]->b_from_a_R);
        const double med = Median(dev);
        const double keep = std::max(2.0, 3.0 * med);
        sum.setZero();
        std::vector<double> tx, ty, tz;
        for (size_t i = 0; i < list.size(); ++i) {
          if (!(dev[i] <= keep)) continue;
          sum += list[i]->b_from_a_R;
          tx.push_back(list[i]->b_from_a_t.x());
          ty.push_back(list[i]->b_from_a_t.y());
          tz.push_back(list[i]->b_from_a_t.z());
        }
        if (!tx.empty()) mean = ProjectToRotation(sum);
        auto median = [](const std::vector<double>& v) { return v.empty() ? 0.0 : Median(v); };
        agg.b_from_a_R = mean;
        agg.b_from_a_t = Eigen::Vector3d(median(tx), median(ty), median(tz));
        for (size_t i = 0; i < list.size(); ++i) dev[i] = RotationErrorDeg(mean, list[i]->b_from_a_R);
        agg.rotation_spread_deg = median(dev);
      }
      out.push_back(agg);
    }
  return out;
}

RigTriangulation PaperTriangulation(const std::vector<Camera>& rig, const std::vector<PaperFrame>& frames,
                                    const NormalizedSequence& sequence) {
  const int C = sequence.num_cameras;
  TRIPOSE_CHECK(static_cast<int>(rig.size()) == C,
                "PaperTriangulation: the rig has " << rig.size() << " cameras, the sequence " << C);
  TRIPOSE_CHECK(static_cast<int64_t>(frames.size()) == sequence.frames,
                "PaperTriangulation: " << frames.size() << " frame results for " << sequence.frames << " frames");
  RigTriangulation out;
  const int64_t F = sequence.frames;
  const float nanf = std::numeric_limits<float>::quiet_NaN();
  out.pose3d_world = JointArray(F, kNumJoints, 3, nanf);
  out.quality_px.assign(static_cast<size_t>(F) * kNumJoints, nanf);
  out.views_used.assign(static_cast<size_t>(F) * kNumJoints, 0);
  int64_t offered = 0;
  for (int64_t f = 0; f < F; ++f) {
    const PaperFrame& fr = frames[f];
    for (int j = 0; j < kNumJoints; ++j)
      for (int c = 0; c < C; ++c) offered += sequence.at(f, j, c).w > 0;
    const int r = fr.reference_camera;
    if (r < 0) continue;
    const Camera& cr = rig[r];
    for (int j = 0; j < kNumJoints; ++j) {
      const Eigen::Vector3d Xr = fr.pose3d_ref.col(j);
      if (!Xr.allFinite()) continue;
      const Eigen::Vector3d Xw = cr.cam_from_world_R.transpose() * (Xr - cr.cam_from_world_t);
      float* p = out.pose3d_world.at(f, j);
      for (int k = 0; k < 3; ++k) p[k] = static_cast<float>(Xw[k]);
      // Reprojection into the reference view and the views of the pairs used,
      // with the frame's own relative poses.
      double err = 0;
      int views = 0;
      auto add = [&](int cam, const Eigen::Vector3d& Xc) {
        const NormalizedObs& o = sequence.at(f, j, cam);
        if (o.w <= 0 || !(Xc.z() > 0)) return;
        const Eigen::Vector2d d(Xc.x() / Xc.z() - o.x, Xc.y() / Xc.z() - o.y);
        err += d.norm() * rig[cam].MeanFocal();
        ++views;
      };
      add(r, Xr);
      for (const PaperPair& pp : fr.pairs)
        if (pp.valid && pp.cam_a == r) add(pp.cam_b, pp.b_from_a_R * Xr + pp.b_from_a_t);
      const size_t idx = static_cast<size_t>(f) * kNumJoints + j;
      out.views_used[idx] = static_cast<uint8_t>(1 + fr.pairs_used);
      out.quality_px[idx] = views > 0 ? static_cast<float>(err / views) : nanf;
    }
  }
  out.stats = ComputeTriangulationStats(out.pose3d_world, out.quality_px, out.views_used, C, offered);
  out.stats.method = "paper";
  return out;
}

}  // namespace tripose
