#include "tripose/learn/dataset.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <set>
#include <sstream>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <torch/torch.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/io/cameras_file.h"

// io/cameras_file.cc calls Matrix3d::determinant() without including
// <Eigen/LU>, leaving the symbol undefined at link time; this explicit
// instantiation provides it until that file includes the header.
template double Eigen::MatrixBase<Eigen::Matrix3d>::determinant() const;

namespace tripose {

namespace {

constexpr int J = kNumJoints;

bool Finite3(const float* p) { return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]); }

std::string SamplerName(SampleFilter f) {
  switch (f) {
    case SampleFilter::kVisible2d:
      return "visible-2d";
    case SampleFilter::kValidTarget:
      return "valid-triangulation";
    case SampleFilter::kValidGroundTruth:
      return "valid-ground-truth";
  }
  return "?";
}

}  // namespace

void WindowDatasetOptions::Check() const {
  TRIPOSE_CHECK(!capture_dir.empty(), "dataset: the capture directory is required");
  TRIPOSE_CHECK(!sequences.empty(), "dataset: at least one sequence is required");
  TRIPOSE_CHECK(window >= 1 && window % 2 == 1, "dataset: window must be odd and >= 1, got " << window);
  TRIPOSE_CHECK(min_visible_joints >= 1 && min_visible_joints <= J,
                "dataset: min_visible_joints must be in [1, 17], got " << min_visible_joints);
  TRIPOSE_CHECK(min_valid_joints >= 1 && min_valid_joints <= J,
                "dataset: min_valid_joints must be in [1, 17], got " << min_valid_joints);
  TRIPOSE_CHECK(min_view_joints >= 1 && min_view_joints <= J,
                "dataset: min_view_joints must be in [1, 17], got " << min_view_joints);
  TRIPOSE_CHECK(filter != SampleFilter::kValidTarget || !triangulation_dir.empty(),
                "dataset: keeping only samples with a triangulated target needs a triangulation directory");
  TRIPOSE_CHECK(filter != SampleFilter::kValidGroundTruth || load_ground_truth,
                "dataset: keeping only samples with ground truth needs load_ground_truth");
  std::set<std::string> seen;
  for (const auto& s : sequences) TRIPOSE_CHECK(seen.insert(s).second, "dataset: sequence '" << s << "' listed twice");
}

void NormalizeKeypoints(const JointArray& kp, int width, int height, std::vector<float>* xy, std::vector<float>* mask,
                        std::vector<float>* conf) {
  TRIPOSE_CHECK(kp.joints == J && kp.channels == 3, "NormalizeKeypoints: expected (F,17,3) keypoints");
  TRIPOSE_CHECK(width > 0 && height > 0,
                "NormalizeKeypoints: image size must be positive, got " << width << "x" << height);
  xy->assign(static_cast<size_t>(kp.frames * J * 2), 0.f);
  mask->assign(static_cast<size_t>(kp.frames * J), 0.f);
  if (conf) conf->assign(static_cast<size_t>(kp.frames * J), 0.f);
  const double sx = 2.0 / width, oy = static_cast<double>(height) / width;
  for (int64_t f = 0; f < kp.frames; ++f)
    for (int j = 0; j < J; ++j) {
      const float* p = kp.at(f, j);
      if (!(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]) && p[2] > 0.f)) continue;
      if (FarOutsideImage(p[0], p[1], width, height)) continue;  // not a detection of anything in view
      const size_t k = static_cast<size_t>(f * J + j);
      (*xy)[2 * k] = static_cast<float>(p[0] * sx - 1.0);
      (*xy)[2 * k + 1] = static_cast<float>(p[1] * sx - oy);
      (*mask)[k] = 1.f;
      if (conf) (*conf)[k] = std::min(p[2], 1.f);
    }
}

torch::Tensor MakeWindows(const std::vector<float>& xy, int64_t frames, int64_t begin, int64_t end, int64_t window,
                          bool causal) {
  TRIPOSE_CHECK(frames >= 1 && static_cast<int64_t>(xy.size()) == frames * J * 2,
                "MakeWindows: xy must hold frames*17*2 values");
  TRIPOSE_CHECK(0 <= begin && begin <= end && end <= frames,
                "MakeWindows: bad frame range [" << begin << ", " << end << ")");
  TRIPOSE_CHECK(window >= 1 && window % 2 == 1, "MakeWindows: window must be odd, got " << window);
  const int64_t h = causal ? window - 1 : window / 2;
  torch::Tensor out = torch::empty({end - begin, window, J, 2}, torch::kFloat32);
  float* o = out.data_ptr<float>();
  for (int64_t f = begin; f < end; ++f)
    for (int64_t t = 0; t < window; ++t) {
      const int64_t src = std::clamp<int64_t>(f - h + t, 0, frames - 1);
      std::memcpy(o, xy.data() + src * J * 2, sizeof(float) * J * 2);
      o += J * 2;
    }
  return out;
}

torch::Tensor MakeJointWindows(const std::vector<float>& values, int64_t frames, int64_t begin, int64_t end,
                               int64_t window, bool causal) {
  TRIPOSE_CHECK(frames >= 1 && static_cast<int64_t>(values.size()) == frames * J,
                "MakeJointWindows: values must hold frames*17 values");
  TRIPOSE_CHECK(0 <= begin && begin <= end && end <= frames,
                "MakeJointWindows: bad frame range [" << begin << ", " << end << ")");
  TRIPOSE_CHECK(window >= 1 && window % 2 == 1, "MakeJointWindows: window must be odd, got " << window);
  const int64_t h = causal ? window - 1 : window / 2;
  torch::Tensor out = torch::empty({end - begin, window, J}, torch::kFloat32);
  float* o = out.data_ptr<float>();
  for (int64_t f = begin; f < end; ++f)
    for (int64_t t = 0; t < window; ++t) {
      const int64_t src = std::clamp<int64_t>(f - h + t, 0, frames - 1);
      std::memcpy(o, values.data() + src * J, sizeof(float) * J);
      o += J;
    }
  return out;
}

void RootRelativeWithMask(const JointArray& pose, std::vector<float>* rel, std::vector<float>* mask) {
  TRIPOSE_CHECK(pose.joints == J && pose.channels == 3, "RootRelativeWithMask: expected (F,17,3) poses");
  rel->assign(static_cast<size_t>(pose.frames * J * 3), 0.f);
  mask->assign(static_cast<size_t>(pose.frames * J), 0.f);
  for (int64_t f = 0; f < pose.frames; ++f) {
    const float* root = pose.at(f, 0);
    if (!Finite3(root)) continue;
    for (int j = 0; j < J; ++j) {
      const float* p = pose.at(f, j);
      if (!Finite3(p)) continue;
      const size_t k = static_cast<size_t>(f * J + j);
      for (int c = 0; c < 3; ++c) (*rel)[3 * k + c] = p[c] - root[c];
      (*mask)[k] = 1.f;
    }
  }
}

WindowDataset::WindowDataset(const WindowDatasetOptions& options) : options_(options) {
  options_.Check();
  capture_ = ReadCapture(options_.capture_dir);
  const int V = static_cast<int>(capture_.cameras.size());
  const std::string cap_json = JoinPath(options_.capture_dir, "capture.json");

  // Cameras giving samples.
  std::vector<char> sample_camera(V, options_.cameras.empty() ? 1 : 0);
  for (const auto& name : options_.cameras) {
    const int c = capture_.CameraIndex(name);
    TRIPOSE_CHECK(c >= 0, cap_json << ": no camera '" << name << "' (asked for by the dataset)");
    sample_camera[c] = 1;
  }

  // Relative rotations from the calibrated rig.
  rotations_.assign(V, Eigen::Matrix3d::Identity());
  offsets_.assign(V, 0.0);
  if (!options_.cameras_file.empty()) {
    const RigFile rig = ReadCamerasFile(options_.cameras_file);
    for (int c = 0; c < V; ++c) {
      const std::string& name = capture_.cameras[c].name;
      auto it = std::find_if(rig.cameras.begin(), rig.cameras.end(), [&](const Camera& k) { return k.name == name; });
      TRIPOSE_CHECK(it != rig.cameras.end(),
                    options_.cameras_file << ": has no camera '" << name << "' of capture " << options_.capture_dir);
      rotations_[c] = it->cam_from_world_R;
      offsets_[c] = it->time_offset_frames;
    }
    has_rotations_ = true;
  }

  // The time offsets the triangulation applied (triangulation.json), which
  // its targets are aligned with; else the cameras file's.
  if (!options_.triangulation_dir.empty()) {
    const std::string tj = JoinPath(options_.triangulation_dir, "triangulation.json");
    if (PathExists(tj)) {
      const Json t = ReadJsonFile(tj);
      if (t.contains("time_offset_frames") && t["time_offset_frames"].is_object())
        for (int c = 0; c < V; ++c) {
          const std::string& name = capture_.cameras[c].name;
          const Json& o = t["time_offset_frames"];
          offsets_[c] = o.contains(name) && o[name].is_number() && std::isfinite(o[name].get<double>())
                            ? o[name].get<double>()
                            : 0.0;
        }
    }
  }

  GroundTruth gt;
  if (options_.load_ground_truth) {
    TRIPOSE_CHECK(capture_.has_ground_truth, cap_json << ": has no ground_truth block (needed for supervised "
                                                         "training or evaluation)");
    gt = ReadGroundTruth(capture_);
  }

  // Entries: each sequence asked for, then its further people (p1, p2, ...)
  // when the triangulation has them.
  struct Entry {
    std::string name, rel;  // rel: folder in the triangulation
    int si = 0;
    bool person = false;    // a further person: no ground truth
  };
  std::vector<Entry> entries;
  for (const std::string& name : options_.sequences) {
    const int si = capture_.SequenceIndex(name);
    TRIPOSE_CHECK(si >= 0, cap_json << ": no sequence '" << name << "'");
    entries.push_back({name, name, si, false});
  }
  // (Ground truth, for supervised training and evaluation, is the main
  // person's only: a dataset that loads it has no further people.)
  if (options_.people && !options_.load_ground_truth && !options_.triangulation_dir.empty() && capture_.HasPeople()) {
    const size_t n = entries.size();
    for (size_t e = 0; e < n; ++e)
      for (int k = 1;; ++k) {
        const std::string rel = entries[e].name + "/p" + std::to_string(k);
        if (!PathExists(JoinPath(options_.triangulation_dir, rel + "/" + capture_.cameras[0].name + ".kp2d.npy")))
          break;
        entries.push_back({entries[e].name + "/p" + std::to_string(k), rel, entries[e].si, true});
      }
  }
  const size_t S = entries.size();
  views_.resize(S * V);
  for (size_t s = 0; s < S; ++s) {
    const std::string& name = entries[s].rel;
    const int si = entries[s].si;
    entry_names_.push_back(entries[s].name);
    seq_index_.push_back(si);
    const CaptureSequence& seq = capture_.sequences[si];
    const int64_t F = seq.frames;
    seq_frames_.push_back(F);
    const JointArray* gt_world = nullptr;
    if (options_.load_ground_truth && !entries[s].person) {
      auto it = gt.poses3d_world.find(name);
      TRIPOSE_CHECK(it != gt.poses3d_world.end(),
                    cap_json << ": ground_truth has no poses for sequence '" << name << "'");
      gt_world = &it->second;
    }
    for (int c = 0; c < V; ++c) {
      View& v = views_[s * V + c];
      const Camera& cam = capture_.cameras[c];
      // The 2D: the person's matched keypoints when the triangulation has
      // them (a capture with every person), else the capture's.
      const std::string kp2d =
          options_.triangulation_dir.empty() ? "" : JoinPath(options_.triangulation_dir, name + "/" + cam.name + ".kp2d.npy");
      const bool matched = !kp2d.empty() && capture_.HasPeople() && PathExists(kp2d);
      v.present = matched || (!entries[s].person && seq.keypoint_files.count(cam.name) > 0);
      if (!v.present) continue;
      // Unsynchronised cameras: the triangulation is on the rig's timeline
      // (camera 0's), this camera's frame g shows rig frame g - offset.
      const double offset = matched ? 0.0 : offsets_[c];
      v.shift = std::llround(offset);
      if (matched) {
        const JointArray k = ReadJointArray(kp2d, 3);
        TRIPOSE_CHECK(k.frames == F, kp2d << ": has " << k.frames << " frames, sequence '" << entries[s].name << "' has "
                                          << F);
        NormalizeKeypoints(k, cam.width, cam.height, &v.xy, &v.mask, &v.conf);
      } else {
        NormalizeKeypoints(capture_.LoadKeypoints(si, c), cam.width, cam.height, &v.xy, &v.mask, &v.conf);
      }
      v.centre_present.assign(F, 0);
      for (int64_t f = 0; f < F; ++f) {
        int n = 0;
        for (int j = 0; j < J; ++j) n += v.mask[f * J + j] > 0;
        v.centre_present[f] = n >= options_.min_view_joints;
      }
      if (!options_.triangulation_dir.empty()) {
        const std::string p = JoinPath(options_.triangulation_dir, name + "/" + cam.name + ".pose3d_cam.npy");
        TRIPOSE_CHECK(PathExists(p), p << ": missing (the triangulation of sequence '" << name << "' in camera '"
                                       << cam.name << "'; run `tripose triangulate` on this capture)");
        const JointArray tri = ReadJointArray(p, 3);
        TRIPOSE_CHECK(tri.frames == F, p << ": has " << tri.frames << " frames, sequence '" << name << "' has " << F);
        RootRelativeWithMask(offset != 0.0 ? ShiftFrames(tri, -offset) : tri, &v.target, &v.target_mask);
      }
      if (gt_world) {
        auto cit = gt.cameras.find(cam.name);
        TRIPOSE_CHECK(cit != gt.cameras.end(),
                      cap_json << ": ground_truth has no extrinsics for camera '" << cam.name << "'");
        // The true instant of each frame: this camera's true offset (the
        // rig's, camera 0's, for 2D already on the rig's timeline).
        const auto tit = matched ? gt.cameras.find(capture_.cameras[0].name) : cit;
        const double gt_offset = tit != gt.cameras.end() ? tit->second.time_offset_frames : 0.0;
        JointArray in_cam = gt_offset != 0.0 ? ShiftFrames(*gt_world, -gt_offset) : *gt_world;
        for (int64_t f = 0; f < F; ++f)
          for (int j = 0; j < J; ++j) {
            float* p = in_cam.at(f, j);
            const Eigen::Vector3d q = cit->second.WorldToCam(Eigen::Vector3d(p[0], p[1], p[2]));
            for (int k = 0; k < 3; ++k) p[k] = static_cast<float>(q[k]);
          }
        RootRelativeWithMask(in_cam, &v.gt, &v.gt_mask);
      }
    }
  }

  // Samples: sequence-major, then camera, then frame.
  for (size_t s = 0; s < S; ++s)
    for (int c = 0; c < V; ++c) {
      const View& v = views_[s * V + c];
      if (!v.present || !sample_camera[c]) continue;
      for (int64_t f = 0; f < seq_frames_[s]; ++f) {
        int n2d = 0, ntri = 0, ngt = 0;
        for (int j = 0; j < J; ++j) {
          n2d += v.mask[f * J + j] > 0;
          if (!v.target_mask.empty()) ntri += v.target_mask[f * J + j] > 0;
          if (!v.gt_mask.empty()) ngt += v.gt_mask[f * J + j] > 0;
        }
        bool keep = n2d >= options_.min_visible_joints;
        if (options_.filter == SampleFilter::kValidTarget) keep = keep && ntri >= options_.min_valid_joints;
        if (options_.filter == SampleFilter::kValidGroundTruth) keep = keep && ngt == J;
        if (keep)
          samples_.push_back({static_cast<int32_t>(s), static_cast<int32_t>(c), f});
        else
          ++dropped_;
      }
    }
  TRIPOSE_CHECK(!samples_.empty(), "dataset: no usable samples in capture "
                                       << options_.capture_dir << " for the sequences asked for (filter "
                                       << SamplerName(options_.filter) << ", " << dropped_ << " frames dropped)");
}

std::string WindowDataset::BriefReport() const {
  // The cameras that give samples: fewer than the capture's in a merged
  // capture (tripose merge), where each sequence is seen by its own rig.
  std::vector<char> giving(static_cast<size_t>(num_views()), 0);
  for (const SampleRef& r : samples_) giving[static_cast<size_t>(r.camera)] = 1;
  const int64_t cams = std::count(giving.begin(), giving.end(), 1);
  std::ostringstream ss;
  ss << size() << " samples from " << options_.sequences.size() << " sequence(s)"
     << (entry_names_.size() > options_.sequences.size()
             ? " and " + std::to_string(entry_names_.size() - options_.sequences.size()) + " further people"
             : std::string())
     << ", "
     << (cams < num_views() ? std::to_string(cams) + " of " + std::to_string(num_views()) : std::to_string(cams))
     << " camera(s), window " << options_.window << ", filter " << SamplerName(options_.filter) << " (" << dropped_
     << " dropped)" << (has_triangulation() ? ", triangulated targets" : "")
     << (has_rotations() ? ", rig rotations" : "") << (has_ground_truth() ? ", ground truth" : "");
  double max_offset = 0;
  for (double o : offsets_) max_offset = std::max(max_offset, std::abs(o));
  if (max_offset > 0)
    ss << ", unsynchronised cameras aligned to the rig's timeline (time offsets up to " << max_offset
       << " frames; views to the nearest frame)";
  return ss.str();
}

void WindowDataset::FillWindow(const View& v, int64_t frames, int64_t centre, float* xy, float* mask, float* conf,
                               double speed) const {
  const int64_t T = options_.window, h = options_.causal ? T - 1 : T / 2;
  for (int64_t t = 0; t < T; ++t) {
    if (speed == 1.0) {
      const int64_t src = std::clamp<int64_t>(centre - h + t, 0, frames - 1);
      std::memcpy(xy + t * J * 2, v.xy.data() + src * J * 2, sizeof(float) * J * 2);
      std::memcpy(mask + t * J, v.mask.data() + src * J, sizeof(float) * J);
      if (conf) std::memcpy(conf + t * J, v.conf.data() + src * J, sizeof(float) * J);
      continue;
    }
    // Playback speed: the fractional frame this window frame shows.
    const double pos = std::clamp(static_cast<double>(centre) + speed * static_cast<double>(t - h), 0.0,
                                  static_cast<double>(frames - 1));
    const int64_t f0 = std::min(static_cast<int64_t>(std::floor(pos)), frames - 1), f1 = std::min(f0 + 1, frames - 1);
    const float w1 = static_cast<float>(pos - static_cast<double>(f0)), w0 = 1.f - w1;
    const int64_t near = w1 > 0.5f ? f1 : f0;
    for (int j = 0; j < J; ++j) {
      const bool both = v.mask[f0 * J + j] > 0 && v.mask[f1 * J + j] > 0;
      if (both) {
        for (int c = 0; c < 2; ++c)
          xy[(t * J + j) * 2 + c] = w0 * v.xy[(f0 * J + j) * 2 + c] + w1 * v.xy[(f1 * J + j) * 2 + c];
        mask[t * J + j] = 1.f;
        if (conf) conf[t * J + j] = w0 * v.conf[f0 * J + j] + w1 * v.conf[f1 * J + j];
      } else {
        for (int c = 0; c < 2; ++c) xy[(t * J + j) * 2 + c] = v.xy[(near * J + j) * 2 + c];
        mask[t * J + j] = v.mask[near * J + j];
        if (conf) conf[t * J + j] = v.conf[near * J + j];
      }
    }
  }
}

WindowBatch WindowDataset::Batch(const std::vector<int64_t>& indices, const std::vector<double>& speeds) const {
  const int64_t B = static_cast<int64_t>(indices.size());
  const int64_t T = options_.window;
  const int V = num_views();
  TRIPOSE_CHECK(B > 0, "dataset: empty batch");
  TRIPOSE_CHECK(speeds.empty() || static_cast<int64_t>(speeds.size()) == B,
                "dataset: " << speeds.size() << " playback speeds for a batch of " << B);
  for (double s : speeds)
    TRIPOSE_CHECK(std::isfinite(s) && s > 0 && s <= 10, "dataset: playback speed must be in (0, 10], got " << s);
  WindowBatch b;
  b.kp2d = torch::zeros({B, T, J, 2});
  b.kp2d_mask = torch::zeros({B, T, J});
  b.kp2d_conf = torch::zeros({B, T, J});
  b.target3d = torch::zeros({B, J, 3});
  b.target_mask = torch::zeros({B, J});
  b.views2d = torch::zeros({B, V, J, 2});
  b.views_mask = torch::zeros({B, V, J});
  b.views_conf = torch::zeros({B, V, J});
  b.view_present = torch::zeros({B, V});
  b.rot_i_to_v = torch::zeros({B, V, 3, 3});
  b.view_index = torch::zeros({B}, torch::kInt64);
  if (options_.load_view_windows) {
    b.view_windows = torch::zeros({B, V, T, J, 2});
    b.view_windows_mask = torch::zeros({B, V, T, J});
  }
  if (options_.load_ground_truth) {
    b.gt3d = torch::zeros({B, J, 3});
    b.gt_mask = torch::zeros({B, J});
  }
  float* kp = b.kp2d.data_ptr<float>();
  float* kpm = b.kp2d_mask.data_ptr<float>();
  float* tg = b.target3d.data_ptr<float>();
  float* tgm = b.target_mask.data_ptr<float>();
  float* vw = b.views2d.data_ptr<float>();
  float* vwm = b.views_mask.data_ptr<float>();
  float* vp = b.view_present.data_ptr<float>();
  float* rot = b.rot_i_to_v.data_ptr<float>();
  int64_t* vi = b.view_index.data_ptr<int64_t>();
  b.refs.reserve(B);
  for (int64_t n = 0; n < B; ++n) {
    const int64_t k = indices[n];
    TRIPOSE_CHECK(k >= 0 && k < size(), "dataset: sample index " << k << " out of range [0, " << size() << ")");
    const SampleRef& r = samples_[k];
    b.refs.push_back(r);
    const int64_t F = seq_frames_[r.sequence];
    const View& v = view(r.sequence, r.camera);
    const double speed = speeds.empty() ? 1.0 : speeds[n];
    FillWindow(v, F, r.frame, kp + n * T * J * 2, kpm + n * T * J, b.kp2d_conf.data_ptr<float>() + n * T * J, speed);
    if (!v.target.empty()) {
      std::memcpy(tg + n * J * 3, v.target.data() + r.frame * J * 3, sizeof(float) * J * 3);
      std::memcpy(tgm + n * J, v.target_mask.data() + r.frame * J, sizeof(float) * J);
    }
    if (options_.load_ground_truth) {
      std::memcpy(b.gt3d.data_ptr<float>() + n * J * 3, v.gt.data() + r.frame * J * 3, sizeof(float) * J * 3);
      std::memcpy(b.gt_mask.data_ptr<float>() + n * J, v.gt_mask.data() + r.frame * J, sizeof(float) * J);
    }
    vi[n] = r.camera;
    const Eigen::Matrix3d& Ri = rotations_[r.camera];
    for (int w = 0; w < V; ++w) {
      const View& o = view(r.sequence, w);
      // The frame of view w that shows this sample's rig frame.
      const int64_t fw = r.frame - v.shift + o.shift;
      const Eigen::Matrix3d Rij =
          (w == r.camera) ? Eigen::Matrix3d::Identity() : Eigen::Matrix3d(rotations_[w] * Ri.transpose());
      float* R = rot + ((n * V + w) * 9);
      for (int a = 0; a < 3; ++a)
        for (int c = 0; c < 3; ++c) R[a * 3 + c] = static_cast<float>(Rij(a, c));
      if (!o.present || fw < 0 || fw >= F) continue;
      std::memcpy(vw + (n * V + w) * J * 2, o.xy.data() + fw * J * 2, sizeof(float) * J * 2);
      std::memcpy(vwm + (n * V + w) * J, o.mask.data() + fw * J, sizeof(float) * J);
      std::memcpy(b.views_conf.data_ptr<float>() + (n * V + w) * J, o.conf.data() + fw * J, sizeof(float) * J);
      vp[n * V + w] = o.centre_present[fw] ? 1.f : 0.f;
      if (options_.load_view_windows)
        FillWindow(o, F, fw, b.view_windows.data_ptr<float>() + (n * V + w) * T * J * 2,
                   b.view_windows_mask.data_ptr<float>() + (n * V + w) * T * J, nullptr, speed);
    }
  }
  return b;
}

torch::Tensor WindowDataset::Windows(const std::vector<int64_t>& indices, torch::Tensor* conf) const {
  const int64_t B = static_cast<int64_t>(indices.size()), T = options_.window;
  TRIPOSE_CHECK(B > 0, "dataset: empty batch");
  torch::Tensor out = torch::empty({B, T, J, 2});
  if (conf) *conf = torch::empty({B, T, J});
  std::vector<float> mask(static_cast<size_t>(T * J));
  for (int64_t n = 0; n < B; ++n) {
    const int64_t k = indices[n];
    TRIPOSE_CHECK(k >= 0 && k < size(), "dataset: sample index " << k << " out of range [0, " << size() << ")");
    const SampleRef& r = samples_[k];
    FillWindow(view(r.sequence, r.camera), seq_frames_[r.sequence], r.frame, out.data_ptr<float>() + n * T * J * 2,
               mask.data(), conf ? conf->data_ptr<float>() + n * T * J : nullptr);
  }
  return out;
}

torch::Tensor WindowDataset::ConsecutiveWindows(const std::vector<int64_t>& indices, int64_t length,
                                               torch::Tensor* conf) const {
  const int64_t B = static_cast<int64_t>(indices.size()), T = options_.window;
  TRIPOSE_CHECK(B > 0, "dataset: empty batch");
  TRIPOSE_CHECK(length >= 1, "dataset: consecutive window count must be >= 1, got " << length);
  torch::Tensor out = torch::empty({B, length, T, J, 2});
  std::vector<float> mask(static_cast<size_t>(T * J));
  float* o = out.data_ptr<float>();
  float* oc = nullptr;
  if (conf) {
    *conf = torch::empty({B, length, T, J});
    oc = conf->data_ptr<float>();
  }
  for (int64_t n = 0; n < B; ++n) {
    const int64_t k = indices[n];
    TRIPOSE_CHECK(k >= 0 && k < size(), "dataset: sample index " << k << " out of range [0, " << size() << ")");
    const SampleRef& r = samples_[k];
    const int64_t F = seq_frames_[r.sequence];
    for (int64_t l = 0; l < length; ++l) {
      const int64_t centre = std::clamp<int64_t>(r.frame - length / 2 + l, 0, F - 1);
      FillWindow(view(r.sequence, r.camera), F, centre, o, mask.data(), oc);
      o += T * J * 2;
      if (oc) oc += T * J;
    }
  }
  return out;
}

void WindowDataset::ReferencePose(int64_t k, float out[kNumJoints * 3]) const {
  TRIPOSE_CHECK(k >= 0 && k < size(), "dataset: sample index " << k << " out of range");
  const SampleRef& r = samples_[k];
  const View& v = view(r.sequence, r.camera);
  const std::vector<float>& p = options_.load_ground_truth ? v.gt : v.target;
  const std::vector<float>& m = options_.load_ground_truth ? v.gt_mask : v.target_mask;
  TRIPOSE_CHECK(!p.empty(), "dataset: no reference poses (neither ground truth nor a triangulation was loaded)");
  for (int j = 0; j < J; ++j)
    for (int c = 0; c < 3; ++c)
      out[j * 3 + c] = m[r.frame * J + j] > 0 ? p[(r.frame * J + j) * 3 + c] : std::numeric_limits<float>::quiet_NaN();
}

// ---------------------------------------------------------------------------

std::vector<int64_t> DataOrder::Epoch(int64_t epoch) const {
  std::vector<int64_t> p(static_cast<size_t>(size_));
  for (int64_t i = 0; i < size_; ++i) p[i] = i;
  SplitMix64 rng(seed_ * 0x2545F4914F6CDD1Dull + static_cast<uint64_t>(epoch) * 0x9E3779B97F4A7C15ull + 1);
  for (int64_t i = size_ - 1; i > 0; --i) std::swap(p[i], p[rng.Below(static_cast<uint64_t>(i + 1))]);
  return p;
}

// ---------------------------------------------------------------------------

void UnpairedPoseOptions::Check() const {
  TRIPOSE_CHECK(pitch_min_deg >= -89 && pitch_max_deg <= 89 && pitch_min_deg <= pitch_max_deg,
                "unpaired poses: need -89 <= pitch_min_deg <= pitch_max_deg <= 89, got " << pitch_min_deg << ", "
                                                                                         << pitch_max_deg);
}

void UnpairedPoses::AddWorldMotion(const JointArray& world) {
  TRIPOSE_CHECK(world.joints == J && world.channels == 3, "unpaired poses: expected (F,17,3) world poses");
  std::vector<float> run;
  auto flush = [&] {
    if (!run.empty()) runs_.push_back(std::move(run));
    run.clear();
  };
  for (int64_t f = 0; f < world.frames; ++f) {
    bool ok = true;
    for (int j = 0; j < J && ok; ++j) ok = Finite3(world.at(f, j));
    if (!ok) {
      flush();
      continue;
    }
    const float* root = world.at(f, 0);
    for (int j = 0; j < J; ++j)
      for (int c = 0; c < 3; ++c) run.push_back(world(f, j, c) - root[c]);
  }
  flush();
}

void UnpairedPoses::AddCaptureSequences(const Capture& capture, const std::vector<std::string>& sequences) {
  const std::string cap_json = JoinPath(capture.dir, "capture.json");
  TRIPOSE_CHECK(capture.has_ground_truth, cap_json << ": has no ground_truth block to take unpaired 3D poses from");
  const GroundTruth gt = ReadGroundTruth(capture);
  for (const auto& s : sequences) {
    auto it = gt.poses3d_world.find(s);
    TRIPOSE_CHECK(it != gt.poses3d_world.end(), cap_json << ": ground_truth has no poses for sequence '" << s << "'");
    AddWorldMotion(it->second);
  }
}

int64_t UnpairedPoses::frames() const {
  int64_t n = 0;
  for (const auto& r : runs_) n += static_cast<int64_t>(r.size()) / (J * 3);
  return n;
}

torch::Tensor UnpairedPoses::Sample(int64_t count, int64_t length, SplitMix64* rng,
                                    const UnpairedPoseOptions& options) const {
  options.Check();
  TRIPOSE_CHECK(count > 0 && length > 0, "unpaired poses: count and length must be positive");
  std::vector<size_t> usable;
  for (size_t i = 0; i < runs_.size(); ++i)
    if (static_cast<int64_t>(runs_[i].size()) / (J * 3) >= length) usable.push_back(i);
  TRIPOSE_CHECK(!usable.empty(), "unpaired poses: no run of " << length << " consecutive complete poses (" << frames()
                                                              << " poses in " << runs_.size() << " runs)");
  // Choose a run with probability proportional to its number of start frames.
  std::vector<int64_t> cum;
  int64_t total = 0;
  for (size_t i : usable) {
    total += static_cast<int64_t>(runs_[i].size()) / (J * 3) - length + 1;
    cum.push_back(total);
  }
  torch::Tensor out = torch::empty({count, length, J, 3});
  float* o = out.data_ptr<float>();
  const double d2r = M_PI / 180.0;
  for (int64_t n = 0; n < count; ++n) {
    int64_t pick = static_cast<int64_t>(rng->Below(static_cast<uint64_t>(total)));
    const size_t u = static_cast<size_t>(std::upper_bound(cum.begin(), cum.end(), pick) - cum.begin());
    const int64_t start = pick - (u == 0 ? 0 : cum[u - 1]);
    const std::vector<float>& run = runs_[usable[u]];
    const double yaw = 2 * M_PI * rng->Uniform01();
    const double pitch =
        (options.pitch_min_deg + (options.pitch_max_deg - options.pitch_min_deg) * rng->Uniform01()) * d2r;
    const Eigen::Vector3d forward(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw), -std::sin(pitch));
    const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
    const Eigen::Vector3d down = forward.cross(right);
    Eigen::Matrix3d R;
    R.row(0) = right.transpose();
    R.row(1) = down.transpose();
    R.row(2) = forward.transpose();
    for (int64_t t = 0; t < length; ++t)
      for (int j = 0; j < J; ++j) {
        const float* p = run.data() + ((start + t) * J + j) * 3;
        const Eigen::Vector3d q = R * Eigen::Vector3d(p[0], p[1], p[2]);
        for (int c = 0; c < 3; ++c) *o++ = static_cast<float>(q[c]);
      }
  }
  return out;
}

}  // namespace tripose
