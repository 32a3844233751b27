// The camera-correction network: refines the relative rotation R_{i->j}
// between two views that the self-calibration produced.
//
// Input: the windows of the two views concatenated per frame and joint,
//   x = cat({window_i, window_j}, -1)      (B, T, 17, 4): (x_i, y_i, x_j, y_j)
// (or already flattened, (B, T, 17*4)), normalised image coordinates as for
// the lifters. Same frames, same joints, both views.
//
// Network: the GRUA shape (learn/models.h) with a 3-vector output: 2-layer
// GRU(hidden), max and mean pooling, FC(fc_width) + ReLU, num_blocks residual
// blocks, linear to 3. Output: a rotation correction dR (B, 3, 3); the
// corrected relative rotation is
//   R'_{i->j} = dR * R_{i->j}
// (dR acts in camera j's frame, after the triangulated rotation).
//
// Parameterisation (the choice): axis-angle w in R^3, dR = exp([w]_x) by
// Rodrigues' formula. Every w gives a proper rotation, the map is smooth, and
// w = 0 is the identity. The last linear layer is zero-initialised (weight
// and bias), so at the start of training w = 0 exactly and dR = I: the net
// starts from the self-calibrated rig and learns only a correction. (6D
// would need a non-zero initial output to represent I and a Gram-Schmidt step;
// axis-angle's one weak spot, |w| near pi, is far from the small corrections
// wanted here.)
#pragma once

#include <torch/torch.h>

#include "tripose/learn/models.h"

namespace tripose {

struct CamNetOptions {
  TORCH_ARG(int64_t, hidden) = 1024;    // GRU hidden size
  TORCH_ARG(int64_t, gru_layers) = 2;   // stacked GRU layers
  TORCH_ARG(int64_t, fc_width) = 1000;  // width of the FC head
  TORCH_ARG(int64_t, num_blocks) = 2;   // residual blocks in the head
  TORCH_ARG(int64_t, num_joints) = 17;  // joints per view
 public:
  void Check() const;  // throws Error on a value out of range
};

// Rodrigues: w (B, 3) axis-angle, angle |w| in radians -> (B, 3, 3)
//   R = I + (sin t / t) K + ((1 - cos t) / t^2) K^2,  t = |w|, K = [w]_x.
// Differentiable everywhere, including w = 0 (a Taylor series for t < 1e-2).
// Any floating dtype and device.
torch::Tensor AxisAngleToMatrix(torch::Tensor w);

class CamNetImpl : public torch::nn::Module {
 public:
  explicit CamNetImpl(const CamNetOptions& options = {});
  // x: (B, T, 17, 4) or (B, T, 68) -> dR (B, 3, 3).
  torch::Tensor forward(torch::Tensor x);
  // x as in forward -> w (B, 3), the axis-angle before Rodrigues.
  torch::Tensor AxisAngle(torch::Tensor x);
  // cat({window_i, window_j}, -1) with size checks: two (B, T, 17, 2) -> (B, T, 17, 4).
  static torch::Tensor ConcatViews(const torch::Tensor& window_i, const torch::Tensor& window_j);
  const CamNetOptions& options() const { return options_; }

  // The GRUA body with one "joint" of 4*num_joints input channels and a
  // 3-vector output (its fc_out is zero-initialised).
  GruLifter body{nullptr};

 private:
  CamNetOptions options_;
};
TORCH_MODULE(CamNet);

}  // namespace tripose
