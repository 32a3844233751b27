// Input of the calibration layer, on plain arrays: the intrinsics of each
// camera and, per sequence, each camera's (F,17,3) keypoints (x px, y px,
// confidence; a missing joint is NaN, NaN, 0, see core/joint_array.h).
// Everything downstream works on undistorted normalised coordinates
// (Camera::PixelToNormalized) with the confidence as weight.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "tripose/core/joint_array.h"
#include "tripose/geometry/camera.h"

namespace tripose {

struct MultiViewSequence {
  std::string name;
  std::vector<JointArray> kp2d_px;  // one (F,17,3) per camera, all with the same F
  int64_t frames() const { return kp2d_px.empty() ? 0 : kp2d_px[0].frames; }
};

// One observation of a joint in a camera: undistorted normalised
// coordinates and the detector confidence (w = 0: missing).
struct NormalizedObs {
  double x = 0, y = 0;
  double w = 0;
};

// A sequence in normalised coordinates, indexed (frame, joint, camera).
// True on this thread inside an UnwrittenResize scope.
inline thread_local bool t_unwritten_resize = false;

// Within its scope, resize() of a NormalizedSequence::obs without a value
// leaves the new elements unwritten, for a caller that then writes every
// one itself (NormalizeSequences, whose threads write each element once and
// touch the pages first, where a zero-fill would be a serial pass over the
// whole buffer: 163 MB at 100,000 frames x 4 cameras). Outside a scope,
// resize() value-initialises as std::vector's does.
class UnwrittenResize {
 public:
  UnwrittenResize() : was_(t_unwritten_resize) { t_unwritten_resize = true; }
  ~UnwrittenResize() { t_unwritten_resize = was_; }
  UnwrittenResize(const UnwrittenResize&) = delete;
  UnwrittenResize& operator=(const UnwrittenResize&) = delete;

 private:
  bool was_;
};

// The allocator of NormalizedSequence::obs: std::allocator, except for the
// UnwrittenResize scope above.
template <typename T>
struct UnwrittenResizeAllocator : std::allocator<T> {
  static_assert(std::is_trivially_copyable_v<T> && std::is_trivially_destructible_v<T>,
                "UnwrittenResizeAllocator: only for plain data");
  UnwrittenResizeAllocator() noexcept = default;
  template <typename U>
  UnwrittenResizeAllocator(const UnwrittenResizeAllocator<U>&) noexcept {}
  template <typename U>
  struct rebind {
    using other = UnwrittenResizeAllocator<U>;
  };
  template <typename U>
  void construct(U* p) noexcept {
    if (!t_unwritten_resize) ::new (static_cast<void*>(p)) U();
  }
  template <typename U, typename... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};

struct NormalizedSequence {
  std::string name;
  int64_t frames = 0;
  int num_cameras = 0;
  // frames * 17 * num_cameras (resize(n) value-initialises, but inside an
  // UnwrittenResize scope).
  std::vector<NormalizedObs, UnwrittenResizeAllocator<NormalizedObs>> obs;
  const NormalizedObs& at(int64_t f, int j, int c) const {
    return obs[(static_cast<size_t>(f) * kNumJoints + j) * num_cameras + c];
  }
  NormalizedObs& at(int64_t f, int j, int c) {
    return obs[(static_cast<size_t>(f) * kNumJoints + j) * num_cameras + c];
  }
  // The 17 x num_cameras block of one frame.
  const NormalizedObs* frame(int64_t f) const { return obs.data() + static_cast<size_t>(f) * kNumJoints * num_cameras; }
};

// Counts of what the input held.
struct InputStats {
  int64_t observations = 0;        // frame x joint x camera slots
  int64_t present = 0;             // with a finite position and confidence > 0
  int64_t non_finite = 0;          // a NaN/inf coordinate or confidence (made missing)
  int64_t clamped_confidence = 0;  // confidence outside [0, 1] (clamped)
  int64_t outside_image = 0;       // farther than kOutsideImageMargin beyond an image edge (made missing)
  std::vector<int64_t> present_per_camera;
};

// Checks the shapes against the cameras (a clear Error naming the sequence
// and camera otherwise) and undistorts every present keypoint. Non-finite
// values become missing; confidences are clamped to [0, 1]. `threads`:
// each sequence's frames go in up to 64 chunks over that many threads (the
// same result for any count).
std::vector<NormalizedSequence> NormalizeSequences(const std::vector<Camera>& cameras,
                                                   const std::vector<MultiViewSequence>& sequences,
                                                   InputStats* stats = nullptr, int threads = 1);

}  // namespace tripose
