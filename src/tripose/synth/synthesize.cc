#include "tripose/synth/synthesize.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <random>
#include <set>
#include <sstream>

#include "tripose/core/error.h"
#include "tripose/core/skeleton.h"
#include "tripose/io/capture.h"
#include "tripose/io/people_tracking.h"
#include "tripose/synth/rig.h"

namespace tripose {

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr double kNearPlaneM = 0.05;

void SetMissing(float* p) {
  p[0] = p[1] = kNaN;
  p[2] = 0.f;
}

std::array<int, kNumJoints> Partners() {
  std::array<int, kNumJoints> p;
  p.fill(-1);
  for (auto [l, r] : H36mLeftRightPairs()) {
    p[l] = r;
    p[r] = l;
  }
  return p;
}

}  // namespace

void SynthesizeOptions::Check() const {
  TRIPOSE_CHECK(fps >= 0 && std::isfinite(fps) && fps <= kMaxFps,
                "synth: fps must be in [0, " << kMaxFps << "] Hz (0 keeps the motion's rate), got " << fps);
  TRIPOSE_CHECK(max_frames >= 0, "synth: max_frames must be >= 0, got " << max_frames);
  TRIPOSE_CHECK(std::isfinite(speed) && speed >= 0.1 && speed <= 10,
                "synth: the playback speed must be in [0.1, 10], got " << speed);
  TRIPOSE_CHECK(noise_px >= 0 && std::isfinite(noise_px), "synth: noise must be >= 0 px, got " << noise_px);
  TRIPOSE_CHECK(outlier_fraction >= 0 && outlier_fraction <= 1,
                "synth: outlier fraction must be in [0,1], got " << outlier_fraction);
  TRIPOSE_CHECK(outlier_swap_share >= 0 && outlier_swap_share <= 1,
                "synth: outlier swap share must be in [0,1], got " << outlier_swap_share);
  TRIPOSE_CHECK(dropout_fraction >= 0 && dropout_fraction <= 0.9,
                "synth: dropout fraction must be in [0,0.9], got " << dropout_fraction);
  TRIPOSE_CHECK(dropout_min_s > 0 && dropout_max_s >= dropout_min_s,
                "synth: dropout run lengths need 0 < min <= max (s), got " << dropout_min_s << ".." << dropout_max_s);
  TRIPOSE_CHECK(dropout_missing_share >= 0 && dropout_missing_share <= 1,
                "synth: dropout missing share must be in [0,1], got " << dropout_missing_share);
}

double SynthStats::CleanNoiseStdPx() const {
  return clean > 0 ? std::sqrt(clean_error_sq_sum / (2.0 * static_cast<double>(clean))) : 0.0;
}

void SynthStats::Add(const SynthStats& o) {
  observations += o.observations;
  behind += o.behind;
  outside += o.outside;
  dropout_missing += o.dropout_missing;
  dropout_degraded += o.dropout_degraded;
  outliers_swap += o.outliers_swap;
  outliers_uniform += o.outliers_uniform;
  clean += o.clean;
  clean_error_sq_sum += o.clean_error_sq_sum;
  occluded += o.occluded;
}

std::string SynthStats::BriefReport() const {
  std::ostringstream os;
  const double n = std::max<int64_t>(1, observations);
  os << std::fixed << std::setprecision(1) << observations << " observations: " << 100.0 * clean / n
     << "% clean (noise " << std::setprecision(2) << CleanNoiseStdPx() << " px), " << std::setprecision(1)
     << 100.0 * (outliers_swap + outliers_uniform) / n << "% outliers (" << outliers_swap << " swap, "
     << outliers_uniform << " uniform), " << 100.0 * (dropout_missing + dropout_degraded) / n << "% occluded ("
     << dropout_missing << " missing, " << dropout_degraded << " low confidence), " << 100.0 * (behind + outside) / n
     << "% out of view";
  if (occluded) os << ", " << std::setprecision(1) << 100.0 * occluded / n << "% behind another person";
  return os.str();
}

JointArray ResampleJoints(const JointArray& in, double fps_in, double fps_out) {
  TRIPOSE_CHECK(fps_in > 0 && fps_out > 0,
                "resample: frame rates must be positive (" << fps_in << " -> " << fps_out << ")");
  TRIPOSE_CHECK(in.frames >= 1, "resample: no frames");
  if (fps_in == fps_out) return in;
  const double out_frames_d = std::floor(static_cast<double>(in.frames - 1) * fps_out / fps_in + 1e-9) + 1;
  TRIPOSE_CHECK(std::isfinite(out_frames_d) && out_frames_d <= static_cast<double>(kMaxCaptureFrames),
                "resample: " << in.frames << " frames at " << fps_in << " fps resampled to " << fps_out << " fps give "
                             << out_frames_d << " frames, more than the " << kMaxCaptureFrames
                             << " a sequence may have");
  const int64_t out_frames = static_cast<int64_t>(out_frames_d);
  JointArray out(out_frames, in.joints, in.channels);
  for (int64_t k = 0; k < out_frames; ++k) {
    const double src = static_cast<double>(k) * fps_in / fps_out;
    int64_t i0 = static_cast<int64_t>(std::floor(src));
    i0 = std::clamp<int64_t>(i0, 0, in.frames - 1);
    const int64_t i1 = std::min(i0 + 1, in.frames - 1);
    const double w = std::clamp(src - static_cast<double>(i0), 0.0, 1.0);
    for (int j = 0; j < in.joints; ++j)
      for (int c = 0; c < in.channels; ++c)
        out(k, j, c) = static_cast<float>((1 - w) * in(i0, j, c) + w * in(i1, j, c));
  }
  return out;
}

JointArray ProjectJoints(const Camera& cam, const JointArray& poses) {
  JointArray out(poses.frames, kNumJoints, 3);
  for (int64_t f = 0; f < poses.frames; ++f)
    for (int j = 0; j < kNumJoints; ++j) {
      const float* x = poses.at(f, j);
      float* p = out.at(f, j);
      const Eigen::Vector3d X(x[0], x[1], x[2]);
      if (!X.allFinite() || cam.WorldToCam(X).z() < kNearPlaneM) {
        SetMissing(p);
        continue;
      }
      const Eigen::Vector2d uv = cam.Project(X);
      if (!(uv.x() >= 0 && uv.x() < cam.width && uv.y() >= 0 && uv.y() < cam.height)) {
        SetMissing(p);
        continue;
      }
      p[0] = static_cast<float>(uv.x());
      p[1] = static_cast<float>(uv.y());
      p[2] = 1.f;
    }
  return out;
}

SynthSequence SynthesizeSequence(const MotionClip& motion, const std::vector<Camera>& rig, const SynthesizeOptions& o,
                                 int sequence_index) {
  o.Check();
  TRIPOSE_CHECK(!rig.empty(), "synth: the rig has no cameras");
  TRIPOSE_CHECK(o.time_offsets_frames.empty() || o.time_offsets_frames.size() == rig.size(),
                "synth: " << o.time_offsets_frames.size() << " time offsets for " << rig.size() << " cameras");
  for (double v : o.time_offsets_frames)
    TRIPOSE_CHECK(std::isfinite(v) && std::abs(v) < 1e6, "synth: time offsets must be finite frames, got " << v);
  TRIPOSE_CHECK(motion.fps > 0, "synth: motion '" << motion.name << "' has no frame rate");
  TRIPOSE_CHECK(motion.poses3d_world.frames >= 1 && motion.poses3d_world.joints == kNumJoints &&
                    motion.poses3d_world.channels == 3,
                "synth: motion '" << motion.name << "' must be (F>=1,17,3)");
  SynthSequence seq;
  seq.name = motion.name;
  seq.source = motion.source;
  if (o.speed != 1.0) {
    std::ostringstream sp;
    sp << " played at " << o.speed << "x speed";
    seq.source += sp.str();
  }
  seq.fps = o.fps > 0 ? o.fps : motion.fps;
  // Playing at speed s: the motion's frames come s times as often.
  JointArray poses = ResampleJoints(motion.poses3d_world, motion.fps * o.speed, seq.fps);
  if (o.max_frames > 0 && poses.frames > o.max_frames) {
    poses.frames = o.max_frames;
    poses.data.resize(static_cast<size_t>(o.max_frames) * kNumJoints * 3);
  }
  if (o.center_in_rig) {
    double mx = 0, my = 0;
    int64_t n = 0;
    for (int64_t f = 0; f < poses.frames; ++f)
      if (std::isfinite(poses(f, kHip, 0)) && std::isfinite(poses(f, kHip, 1))) {
        mx += poses(f, kHip, 0);
        my += poses(f, kHip, 1);
        ++n;
      }
    if (n > 0) {
      const Eigen::Vector3d focus = RigFocusPoint(rig);
      const double dx = focus.x() - mx / n, dy = focus.y() - my / n;
      for (int64_t f = 0; f < poses.frames; ++f)
        for (int j = 0; j < kNumJoints; ++j) {
          poses(f, j, 0) = static_cast<float>(poses(f, j, 0) + dx);
          poses(f, j, 1) = static_cast<float>(poses(f, j, 1) + dy);
        }
    }
  }
  seq.poses3d_world = poses;
  const std::array<int, kNumJoints> partner = Partners();
  const double mean_run_frames = 0.5 * (o.dropout_min_s + o.dropout_max_s) * seq.fps;
  const double p_start =
      o.dropout_fraction > 0 ? o.dropout_fraction / (std::max(1.0, mean_run_frames) * (1 - o.dropout_fraction)) : 0.0;
  const int min_run = std::max(1, static_cast<int>(std::lround(o.dropout_min_s * seq.fps)));
  const int max_run = std::max(min_run, static_cast<int>(std::lround(o.dropout_max_s * seq.fps)));

  for (size_t c = 0; c < rig.size(); ++c) {
    const Camera& cam = rig[c];
    std::seed_seq ss{static_cast<uint32_t>(o.seed), static_cast<uint32_t>(o.seed >> 32),
                     static_cast<uint32_t>(sequence_index), static_cast<uint32_t>(c), 0x5eedu};
    std::mt19937_64 rng(ss);
    std::uniform_real_distribution<double> u01(0, 1);
    std::normal_distribution<double> gauss(0, 1);
    const double offset = c < o.time_offsets_frames.size() ? o.time_offsets_frames[c] : 0.0;
    const JointArray truth = ProjectJoints(cam, offset == 0.0 ? poses : ShiftFrames(poses, -offset));
    JointArray kp = truth;
    SynthStats st;
    // Occlusion runs, per joint.
    std::vector<int> run_left(kNumJoints, 0);
    std::vector<bool> run_missing(kNumJoints, false);
    for (int64_t f = 0; f < poses.frames; ++f) {
      // The person's 2D size in this view, for swap displacements.
      double xmin = 1e30, xmax = -1e30, ymin = 1e30, ymax = -1e30;
      for (int j = 0; j < kNumJoints; ++j)
        if (truth(f, j, 2) > 0) {
          xmin = std::min<double>(xmin, truth(f, j, 0));
          xmax = std::max<double>(xmax, truth(f, j, 0));
          ymin = std::min<double>(ymin, truth(f, j, 1));
          ymax = std::max<double>(ymax, truth(f, j, 1));
        }
      const double size_px = xmax > xmin ? std::max(xmax - xmin, ymax - ymin) : 0.1 * cam.height;
      for (int j = 0; j < kNumJoints; ++j) {
        ++st.observations;
        float* p = kp.at(f, j);
        // Occlusion state advances whether or not the joint is in view.
        if (run_left[j] == 0 && p_start > 0 && u01(rng) < p_start) {
          run_left[j] = std::uniform_int_distribution<int>(min_run, max_run)(rng);
          run_missing[j] = u01(rng) < o.dropout_missing_share;
        }
        const bool occluded = run_left[j] > 0;
        if (occluded) --run_left[j];
        if (truth(f, j, 2) <= 0) {
          const float* x = poses.at(f, j);
          if (cam.WorldToCam(Eigen::Vector3d(x[0], x[1], x[2])).z() < kNearPlaneM)
            ++st.behind;
          else
            ++st.outside;
          continue;
        }
        const double tx = truth(f, j, 0), ty = truth(f, j, 1);
        if (occluded) {
          if (run_missing[j]) {
            SetMissing(p);
            ++st.dropout_missing;
          } else {
            const double s = std::max(2.0, 3.0 * o.noise_px);
            p[0] = static_cast<float>(tx + s * gauss(rng));
            p[1] = static_cast<float>(ty + s * gauss(rng));
            p[2] = static_cast<float>(0.05 + 0.30 * u01(rng));
            ++st.dropout_degraded;
          }
          continue;
        }
        if (o.outlier_fraction > 0 && u01(rng) < o.outlier_fraction) {
          if (u01(rng) < o.outlier_swap_share) {
            const int q = partner[j];
            if (q >= 0 && truth(f, q, 2) > 0) {
              p[0] = static_cast<float>(truth(f, q, 0) + o.noise_px * gauss(rng));
              p[1] = static_cast<float>(truth(f, q, 1) + o.noise_px * gauss(rng));
            } else {
              const double a = 2 * M_PI * u01(rng), r = (0.15 + 0.25 * u01(rng)) * size_px;
              p[0] = static_cast<float>(tx + r * std::cos(a));
              p[1] = static_cast<float>(ty + r * std::sin(a));
            }
            p[2] = static_cast<float>(0.3 + 0.5 * u01(rng));
            ++st.outliers_swap;
          } else {
            p[0] = static_cast<float>(cam.width * u01(rng));
            p[1] = static_cast<float>(cam.height * u01(rng));
            p[2] = static_cast<float>(0.05 + 0.45 * u01(rng));
            ++st.outliers_uniform;
          }
          continue;
        }
        const double ex = o.noise_px * gauss(rng), ey = o.noise_px * gauss(rng);
        p[0] = static_cast<float>(tx + ex);
        p[1] = static_cast<float>(ty + ey);
        const double err = std::sqrt(ex * ex + ey * ey);
        const double penalty = o.noise_px > 0 ? 0.05 * std::min(1.0, err / (3.0 * o.noise_px)) : 0.0;
        p[2] = static_cast<float>(std::clamp(0.90 + 0.10 * u01(rng) - penalty, 0.85, 1.0));
        // Errors measured on the stored (float) values.
        const double sx = p[0] - tx, sy = p[1] - ty;
        st.clean_error_sq_sum += sx * sx + sy * sy;
        ++st.clean;
      }
    }
    seq.kp2d_px.push_back(std::move(kp));
    seq.stats.Add(st);
  }
  return seq;
}

void WriteSyntheticCapture(const std::string& dir, const std::vector<Camera>& rig,
                           const std::vector<SynthSequence>& seqs) {
  TRIPOSE_CHECK(!seqs.empty(), "synth: no sequences to write");
  Capture cap;
  cap.fps = seqs.front().fps;
  std::set<std::string> cam_names;
  for (const Camera& c : rig) {
    TRIPOSE_CHECK(cam_names.insert(c.name).second, "synth: duplicated camera name '" << c.name << "'");
    Camera intr = c;
    intr.cam_from_world_R.setIdentity();
    intr.cam_from_world_t.setZero();
    intr.time_offset_frames = 0.0;  // the truth's only (ground_truth.cameras)
    cap.cameras.push_back(intr);
  }
  GroundTruth gt;
  for (const Camera& c : rig) gt.cameras[c.name] = c;
  std::vector<std::vector<JointArray>> keypoints;
  std::set<std::string> names;
  for (const SynthSequence& s : seqs) {
    TRIPOSE_CHECK(s.fps == cap.fps, "synth: sequence '" << s.name << "' is at " << s.fps << " fps but '"
                                                        << seqs.front().name << "' at " << cap.fps
                                                        << " (a capture has one frame rate; set --fps)");
    TRIPOSE_CHECK(names.insert(s.name).second, "synth: duplicated sequence name '" << s.name << "'");
    TRIPOSE_CHECK(s.kp2d_px.size() == rig.size(), "synth: sequence '" << s.name << "' has keypoints for "
                                                                      << s.kp2d_px.size() << " cameras, rig has "
                                                                      << rig.size());
    CaptureSequence cs;
    cs.name = s.name;
    cs.frames = s.poses3d_world.frames;
    cap.sequences.push_back(cs);
    keypoints.push_back(s.kp2d_px);
    gt.poses3d_world[s.name] = s.poses3d_world;
  }
  bool any_people = false;
  for (const SynthSequence& s : seqs) any_people = any_people || !s.tracks.empty();
  CapturePeople people;
  if (any_people) {
    for (const SynthSequence& s : seqs) {
      people.push_back(s.tracks.empty() ? std::vector<std::vector<PersonTrack>>(rig.size()) : s.tracks);
      if (s.tracks.empty()) continue;
      gt.people3d_world[s.name] = s.people3d_world;
      for (size_t c = 0; c < rig.size(); ++c) gt.track_people[s.name][rig[c].name] = s.track_people[c];
    }
  }
  WriteCapture(dir, cap, keypoints, &gt, any_people ? &people : nullptr);
}

SynthSequence SynthesizeScene(const std::vector<MotionClip>& people, const std::vector<Camera>& rig,
                              const SynthesizeOptions& options, int sequence_index) {
  TRIPOSE_CHECK(!people.empty(), "synth: a scene needs at least one person");
  const int n = static_cast<int>(people.size());
  const Eigen::Vector3d focus = RigFocusPoint(rig);
  SynthesizeOptions o = options;
  o.center_in_rig = false;
  std::vector<SynthSequence> each;
  for (int k = 0; k < n; ++k) {
    MotionClip clip = people[k];
    JointArray& p = clip.poses3d_world;
    double mx = 0, my = 0;
    int64_t cnt = 0;
    for (int64_t f = 0; f < p.frames; ++f)
      if (std::isfinite(p(f, kHip, 0)) && std::isfinite(p(f, kHip, 1))) {
        mx += p(f, kHip, 0);
        my += p(f, kHip, 1);
        ++cnt;
      }
    if (cnt > 0) {
      mx /= cnt;
      my /= cnt;
    }
    const double angle = 2.0 * M_PI * k / (n + 1), ca = std::cos(angle), sa = std::sin(angle);
    const double side = 0.8 * (k - 0.5 * (n - 1));
    for (int64_t f = 0; f < p.frames; ++f)
      for (int j = 0; j < kNumJoints; ++j) {
        const double x = p(f, j, 0) - mx + side, y = p(f, j, 1) - my;
        p(f, j, 0) = static_cast<float>(focus.x() + ca * x - sa * y);
        p(f, j, 1) = static_cast<float>(focus.y() + sa * x + ca * y);
      }
    each.push_back(SynthesizeSequence(clip, rig, o, sequence_index * 64 + k));
  }
  int64_t frames = each[0].poses3d_world.frames;
  for (const SynthSequence& e : each) {
    TRIPOSE_CHECK(e.fps == each[0].fps, "synth: the people of a scene must share one frame rate (set --fps)");
    frames = std::min(frames, e.poses3d_world.frames);
  }
  auto cut = [&](JointArray a) {
    a.frames = frames;
    a.data.resize(static_cast<size_t>(frames) * a.joints * a.channels);
    return a;
  };
  SynthSequence out;
  out.name = each[0].name;
  out.fps = each[0].fps;
  for (const SynthSequence& e : each) {
    out.source += (out.source.empty() ? "" : " + ") + e.source;
    out.people3d_world.push_back(cut(e.poses3d_world));
    out.stats.Add(e.stats);
  }
  out.poses3d_world = out.people3d_world[0];
  const size_t nc = rig.size();
  out.tracks.resize(nc);
  out.track_people.resize(nc);
  for (size_t c = 0; c < nc; ++c) {
    const Camera& cam = rig[c];
    std::vector<JointArray> kp;
    for (const SynthSequence& e : each) kp.push_back(cut(e.kp2d_px[c]));
    std::seed_seq ss{static_cast<uint32_t>(options.seed), static_cast<uint32_t>(sequence_index),
                     static_cast<uint32_t>(c), 0x9e0u};
    std::mt19937_64 rng(ss);
    std::vector<TrackerFrame> tf;
    // Per frame: who is detected and what of them (after occlusion).
    std::vector<std::vector<int>> present_people(static_cast<size_t>(frames));
    for (int64_t f = 0; f < frames; ++f) {
      std::vector<double> depth(n, std::numeric_limits<double>::infinity());
      struct Box { double x0, y0, x1, y1; bool valid; };
      std::vector<Box> box(n, Box{0, 0, 0, 0, false});
      for (int k = 0; k < n; ++k) {
        const float* h = out.people3d_world[k].at(f, kHip);
        const Eigen::Vector3d pc = cam.WorldToCam({h[0], h[1], h[2]});
        if (pc.allFinite() && pc.z() > 0.05) depth[k] = pc.z();
        Box b{1e30, 1e30, -1e30, -1e30, false};
        for (int j = 0; j < kNumJoints; ++j) {
          const float* q = kp[k].at(f, j);
          if (!(q[2] > 0.f)) continue;
          b = {std::min(b.x0, double(q[0])), std::min(b.y0, double(q[1])), std::max(b.x1, double(q[0])),
               std::max(b.y1, double(q[1])), true};
        }
        if (b.valid) {
          const double sx = 0.15 * (b.x1 - b.x0) / 2, sy = 0.15 * (b.y1 - b.y0) / 2;
          b = {b.x0 + sx, b.y0 + sy, b.x1 - sx, b.y1 - sy, true};
        }
        box[k] = b;
      }
      TrackerFrame frame;
      frame.row = f;
      for (int k = 0; k < n; ++k) {
        float* row = kp[k].at(f, 0);
        for (int j = 0; j < kNumJoints; ++j) {
          float* q = row + 3 * j;
          if (!(q[2] > 0.f)) continue;
          const float* w = out.people3d_world[k].at(f, j);
          const double zj = cam.WorldToCam({w[0], w[1], w[2]}).z();
          for (int m = 0; m < n; ++m) {
            if (m == k || !box[m].valid || !(zj > depth[m] + 0.2)) continue;
            if (q[0] >= box[m].x0 && q[0] <= box[m].x1 && q[1] >= box[m].y0 && q[1] <= box[m].y1) {
              q[0] = q[1] = std::numeric_limits<float>::quiet_NaN();
              q[2] = 0.f;
              ++out.stats.occluded;
              break;
            }
          }
        }
        int visible = 0;
        for (int j = 0; j < kNumJoints; ++j) visible += row[3 * j + 2] > 0.f ? 1 : 0;
        if (visible < 5) {
          for (int j = 0; j < kNumJoints; ++j) {
            row[3 * j] = row[3 * j + 1] = std::numeric_limits<float>::quiet_NaN();
            row[3 * j + 2] = 0.f;
          }
          continue;
        }
        TrackerDetection d;
        d.kp.assign(row, row + 3 * kNumJoints);
        frame.people.push_back(std::move(d));
        present_people[f].push_back(k);
      }
      std::shuffle(frame.people.begin(), frame.people.end(), rng);
      tf.push_back(std::move(frame));
    }
    out.kp2d_px.push_back(kp[0]);
    TrackingOptions to;
    to.use_source_ids = false;
    out.tracks[c] = TrackPeople(tf, frames, to).tracks;
    // The true person of every track row: the detection it copied.
    for (const PersonTrack& t : out.tracks[c]) {
      int previous = -1;
      for (int64_t r = 0; r < t.kp2d_px.frames; ++r) {
        const int64_t f = t.first_row + r;
        int who = -1;
        for (int k : present_people[f]) {
          bool same = true, any = false;
          for (int j = 0; j < kNumJoints && same; ++j) {
            const float a = t.kp2d_px(r, j, 2), b = kp[k](f, j, 2);
            if ((a > 0.f) != (b > 0.f)) same = false;
            if (a > 0.f && b > 0.f) {
              any = true;
              same = t.kp2d_px(r, j, 0) == kp[k](f, j, 0) && t.kp2d_px(r, j, 1) == kp[k](f, j, 1);
            }
          }
          if (same && any) who = k;
        }
        out.track_people[c].push_back(who);
        if (who >= 0) {
          if (previous >= 0 && who != previous) ++out.track_switches;
          previous = who;
        }
      }
    }
  }
  return out;
}

}  // namespace tripose
