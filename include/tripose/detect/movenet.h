// MoveNet (Google; Apache-2.0) 2D pose models on the TensorFlow.js loader:
// COCO-17 keypoints with confidences, in the frame's pixels.
//
// - lightning (192 px input) and thunder (256 px): one person. Each frame is
//   cropped to a square around the person found in the previous frame
//   (MoveNet's published tracking scheme): the crop is centred on the hips,
//   its half-side the larger of 1.9x the torso's extent and 1.2x the body's
//   (keypoints above `crop_min_score`), kept within reach of the image; with
//   no torso visible, or a crop larger than the image, the whole frame padded
//   to a square. The crop is sampled bilinearly into the model's input
//   (outside the frame: black).
// - multipose (MultiPose Lightning): up to 6 people with boxes; the frame is
//   resized so that its longer side is `multipose_size` (a multiple of 32)
//   and padded to multiples of 32.
// Keypoints are written in pixel-index coordinates (the centre of the
// top-left pixel is (0, 0)), as the detector readers of io/ expect.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "tripose/detect/tfjs_graph.h"
#include "tripose/io/detections.h"

namespace tripose {

enum class MoveNetKind { kLightning, kThunder, kMultiPose };

// "lightning", "thunder", "multipose" (case-insensitive); throws Error.
MoveNetKind MoveNetKindFromName(const std::string& name);
const char* MoveNetKindName(MoveNetKind k);

// The vendored model.json of a kind: $TRIPOSE_MODELS_DIR/movenet/<kind>/,
// else <tripose's folder>/../share/tripose/models/movenet/<kind>/, else the
// source tree's third_party/models/movenet/<kind>/ (scripts/vendor_models.sh).
// Throws Error, saying how to vendor them, when none exists.
std::string DefaultMoveNetModel(MoveNetKind k);

struct MoveNetOptions {
  MoveNetKind kind = MoveNetKind::kLightning;
  std::string model;              // model.json; empty: DefaultMoveNetModel(kind)
  float crop_min_score = 0.2f;    // single person: keypoints used for the next crop (MoveNet's 0.2)
  int multipose_size = 256;       // multipose: the longer side of the model's input, px (multiple of 32)
  float min_person_score = 0.2f;  // multipose: people below this box score are dropped
  void Check() const;
};

// The crop of a single-person model: a square in frame pixels
// (continuous coordinates, the frame spanning [0, W] x [0, H]).
struct MoveNetCrop {
  double cx = 0, cy = 0, side = 0;
  bool valid = false;
};

class MoveNet {
 public:
  explicit MoveNet(const MoveNetOptions& options, const torch::Device& device = torch::kCPU);

  MoveNetKind Kind() const { return options_.kind; }
  int InputSize() const;  // single person: the square input; multipose: the longer side
  const std::string& ModelPath() const { return model_path_; }

  // One frame (BGR, 8-bit, 3 channels). Single person: `crop` is the state
  // carried between frames of one camera (start with an invalid one: the
  // whole frame); one detection is returned, whatever its confidence.
  // Multipose: `crop` is ignored; the people above min_person_score.
  std::vector<PersonDetection> Detect(const cv::Mat& bgr, MoveNetCrop* crop) const;

  // The model's input tensor for a frame (int32 1xHxWx3 RGB) and the map
  // back: frame_px = offset + model_normalised * scale, per axis (x, y).
  struct Prepared {
    torch::Tensor input;
    double ox = 0, oy = 0, sx = 1, sy = 1;
  };
  Prepared Prepare(const cv::Mat& bgr, const MoveNetCrop& crop) const;
  std::vector<PersonDetection> Decode(const torch::Tensor& output, const Prepared& p) const;

  // The crop the next frame uses, from this frame's detection.
  MoveNetCrop NextCrop(const PersonDetection& d, int width, int height) const;
  static MoveNetCrop FullFrameCrop(int width, int height);

  const tfjs::GraphModel& Graph() const { return graph_; }

 private:
  MoveNetOptions options_;
  std::string model_path_;
  tfjs::GraphModel graph_;
};

}  // namespace tripose
