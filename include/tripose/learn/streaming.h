// Live lifting: one step of work per frame for a GRU lifter trained with
// causal windows (--causal) and a per-frame input (--input-norm frame or
// width).
//
// The offline path (LiftSequence) runs the GRU over the whole window of
// every frame: T sequential steps per frame. A window of frames f-T+1..f
// starts from the zero state at frame f-T+1, so consecutive windows share no
// state; but each is advanced by the same new frame. StreamingLifter keeps
// the T windows that are open (those ending at frames t..t+T-1) as one batch
// of T GRU states with their running max and sum of the top layer, and per
// pushed frame t:
//   x_t = the frame's network input (the per-frame normalisation needs no
//         other frame), layer 0's input projection computed once for all T;
//   every open window advances one step (a batch-T GRU step per layer);
//   the window ending at t is complete: the head on [max, sum / T] gives
//         frame t's pose, and its slot starts the window ending at t+T.
// At the first frame the windows are opened as the offline path pads them
// (the first frame repeated): window f (f < T) has consumed T - f copies of
// it. The outputs equal LiftSequence's on the same frames up to float
// rounding (test learn/streaming).
#pragma once

#include <cstdint>
#include <memory>

#include <torch/torch.h>

#include "tripose/learn/models.h"
#include "tripose/learn/trainer.h"

namespace tripose {

class StreamingLifter {
 public:
  // Throws Error unless the model is a GRU kind with a causal, per-frame
  // input spec (the message says what to retrain with).
  StreamingLifter(std::shared_ptr<LifterImpl> model, const LifterSpec& spec, int width, int height);
  StreamingLifter(const LoadedLifter& lifter, int width, int height)
      : StreamingLifter(lifter.model, lifter.options.model, width, height) {}

  // One frame of pixel keypoints, 17 x (x, y, confidence), NaN or
  // confidence 0 where missing. Writes the frame's root-relative 3D pose in
  // the camera frame, metres, 17 x 3 (NaN when the frame has no 2D joint).
  void Push(const float* kp17x3, float* pose17x3);
  int64_t frames() const { return frames_; }
  void Reset();

 private:
  torch::Tensor FrameInput(const float* kp) const;  // (1, J*C) network input, and present_
  void Step(const torch::Tensor& x, const torch::Tensor& active);

  std::shared_ptr<LifterImpl> holder_;
  GruLifterImpl* gru_ = nullptr;
  LifterSpec spec_;
  int width_, height_;
  int64_t T_ = 1, H_ = 0, layers_ = 2;
  std::vector<torch::Tensor> w_ih_, w_hh_, b_ih_, b_hh_;  // per layer
  std::vector<torch::Tensor> h_;                          // per layer: (T, H) state of every open window
  torch::Tensor max_, sum_;                               // (T, H) running pooling of the top layer
  int64_t frames_ = 0;
  mutable bool any_2d_ = false;
};

}  // namespace tripose
