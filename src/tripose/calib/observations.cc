#include "tripose/calib/observations.h"

#include <cmath>

#include "tripose/core/error.h"

namespace tripose {

std::vector<NormalizedSequence> NormalizeSequences(const std::vector<Camera>& cameras,
                                                   const std::vector<MultiViewSequence>& sequences, InputStats* stats) {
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
    ns.obs.assign(static_cast<size_t>(F) * kNumJoints * C, NormalizedObs());
    for (int c = 0; c < C; ++c) {
      const Camera& cam = cameras[c];
      const JointArray& a = seq.kp2d_px[c];
      for (int64_t f = 0; f < F; ++f)
        for (int j = 0; j < kNumJoints; ++j) {
          const float* p = a.at(f, j);
          ++st.observations;
          const bool finite = std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
          if (!finite) {
            // NaN, NaN, 0 is the documented "missing"; anything else non-finite is counted.
            if (!(std::isnan(p[0]) && std::isnan(p[1]) && p[2] == 0.f)) ++st.non_finite;
            continue;
          }
          double w = p[2];
          if (w < 0 || w > 1) {
            ++st.clamped_confidence;
            w = w < 0 ? 0 : 1;
          }
          if (w <= 0) continue;
          if (FarOutsideImage(p[0], p[1], cam.width, cam.height)) {
            ++st.outside_image;
            continue;
          }
          const Eigen::Vector2d n = cam.PixelToNormalized(Eigen::Vector2d(p[0], p[1]));
          if (!n.allFinite()) {
            ++st.non_finite;
            continue;
          }
          NormalizedObs& o = ns.at(f, j, c);
          o.x = n.x();
          o.y = n.y();
          o.w = w;
          ++st.present;
          ++st.present_per_camera[c];
        }
    }
    out.push_back(std::move(ns));
  }
  return out;
}

}  // namespace tripose
