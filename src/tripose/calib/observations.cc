#include "tripose/calib/observations.h"

#include <algorithm>
#include <cmath>

#include "tripose/calib/parallel.h"
#include "tripose/core/error.h"

namespace tripose {

std::vector<NormalizedSequence> NormalizeSequences(const std::vector<Camera>& cameras,
                                                   const std::vector<MultiViewSequence>& sequences, InputStats* stats,
                                                   int threads) {
  const int C = static_cast<int>(cameras.size());
  TRIPOSE_CHECK(C >= 1, "calibration input: no cameras");
  InputStats local;
  InputStats& st = stats ? *stats : local;
  st = InputStats();
  st.present_per_camera.assign(C, 0);
  std::vector<NormalizedSequence> out;
  out.reserve(sequences.size());
  for (const MultiViewSequence& seq : sequences) {
    TRIPOSE_CHECK(static_cast<int>(seq.kp2d_px.size()) == C, "sequence '" << seq.name << "': has keypoints for "
                                                                          << seq.kp2d_px.size() << " cameras, expected "
                                                                          << C);
    const int64_t F = seq.frames();
    for (int c = 0; c < C; ++c) {
      const JointArray& a = seq.kp2d_px[c];
      TRIPOSE_CHECK(a.joints == kNumJoints && a.channels == 3,
                    "sequence '" << seq.name << "' camera '" << cameras[c].name << "': keypoints must be (F,"
                                 << kNumJoints << ",3), got (" << a.frames << "," << a.joints << "," << a.channels
                                 << ")");
      TRIPOSE_CHECK(a.frames == F, "sequence '" << seq.name << "' camera '" << cameras[c].name << "': has " << a.frames
                                                << " frames, camera '" << cameras[0].name << "' has " << F);
      TRIPOSE_CHECK(static_cast<int64_t>(a.data.size()) == a.frames * a.joints * a.channels,
                    "sequence '" << seq.name << "' camera '" << cameras[c].name << "': data size does not match shape");
    }
    NormalizedSequence ns;
    ns.name = seq.name;
    ns.frames = F;
    ns.num_cameras = C;
    {
      // Unwritten: the chunks below write every element, a missing one as
      // NormalizedObs() (w = 0).
      const UnwrittenResize unwritten;
      ns.obs.resize(static_cast<size_t>(F) * kNumJoints * C);
    }
    // Frame chunks (at least 1024 frames, at most 64 chunks) taken by the
    // threads as they come, each with its own counts (summed in order
    // below); within a chunk the output is written in its own order
    // (frame, joint, camera), once.
    const int T = static_cast<int>(std::max<int64_t>(1, std::min<int64_t>(64, F / 1024)));
    std::vector<InputStats> part(T);
    ParallelFor(T, threads, [&](int64_t k) {
      InputStats& ps = part[k];
      ps.present_per_camera.assign(C, 0);
      const int64_t f0 = F * k / T, f1 = F * (k + 1) / T;
      for (int64_t f = f0; f < f1; ++f)
        for (int j = 0; j < kNumJoints; ++j)
          for (int c = 0; c < C; ++c) {
            const Camera& cam = cameras[c];
            const float* p = seq.kp2d_px[c].at(f, j);
            NormalizedObs& o = ns.at(f, j, c);
            o = NormalizedObs();
            ++ps.observations;
            const bool finite = std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
            if (!finite) {
              // NaN, NaN, 0 is the documented "missing"; anything else non-finite is counted.
              if (!(std::isnan(p[0]) && std::isnan(p[1]) && p[2] == 0.f)) ++ps.non_finite;
              continue;
            }
            double w = p[2];
            if (w < 0 || w > 1) {
              ++ps.clamped_confidence;
              w = w < 0 ? 0 : 1;
            }
            if (w <= 0) continue;
            if (FarOutsideImage(p[0], p[1], cam.width, cam.height)) {
              ++ps.outside_image;
              continue;
            }
            const Eigen::Vector2d n = cam.PixelToNormalized(Eigen::Vector2d(p[0], p[1]));
            if (!n.allFinite()) {
              ++ps.non_finite;
              continue;
            }
            o.x = n.x();
            o.y = n.y();
            o.w = w;
            ++ps.present;
            ++ps.present_per_camera[c];
          }
    });
    for (const InputStats& ps : part) {
      st.observations += ps.observations;
      st.present += ps.present;
      st.non_finite += ps.non_finite;
      st.clamped_confidence += ps.clamped_confidence;
      st.outside_image += ps.outside_image;
      for (int c = 0; c < C; ++c) st.present_per_camera[c] += ps.present_per_camera[c];
    }
    out.push_back(std::move(ns));
  }
  return out;
}

}  // namespace tripose
