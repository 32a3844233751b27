// Lifting networks, the camera-correction network and the motion critic.
// LibTorch module pattern: XOptions with TORCH_ARG, XImpl : torch::nn::Module,
// TORCH_MODULE(X). Input 2D windows are (B, T, 17, 2) normalised image
// coordinates (x, y in [-1, 1] by image width, aspect kept); a lifter
// returns (B, 17, 3) root-relative metres in the camera frame for the
// window's centre frame.
#pragma once

#include <memory>
#include <string>

#include <torch/torch.h>

namespace tripose {

// GRUA (the paper's lifter): 2-layer GRU(hidden) over the window, max and
// average pooling over the hidden states concatenated (2*hidden), FC to
// fc_width, then num_blocks residual blocks of two FC(fc_width) + ReLU, then
// a linear layer to 17*3. No batch norm, no dropout.
struct GruLifterOptions {
  TORCH_ARG(int64_t, hidden) = 1024;
  TORCH_ARG(int64_t, gru_layers) = 2;
  TORCH_ARG(int64_t, fc_width) = 1000;
  TORCH_ARG(int64_t, num_blocks) = 2;
  TORCH_ARG(int64_t, num_joints) = 17;
  TORCH_ARG(int64_t, input_channels) = 2;  // per joint (x, y)
};

// Pavllo et al. (VideoPose3D) dilated temporal CNN, filter widths e.g. {3,3,3}
// (receptive field 27), BN + dropout as in VideoPose3D.
struct TcnLifterOptions {
  TORCH_ARG(std::vector<int64_t>, filter_widths) = std::vector<int64_t>{3, 3, 3};
  TORCH_ARG(int64_t, channels) = 1024;
  TORCH_ARG(double, dropout) = 0.25;
  TORCH_ARG(int64_t, num_joints) = 17;
};

// Common interface so the trainer handles every lifter the same way.
struct LifterImpl : torch::nn::Module {
  // x: (B, T, 17, 2) -> (B, 17, 3)
  virtual torch::Tensor forward(torch::Tensor x) = 0;
  virtual int64_t window() const = 0;   // T expected (1 for single-frame)
};

// Factory from a kind name: "gru" (GRUA), "tcn" (VideoPose3D), "single"
// (the GRUA head on one frame: window 1). `hidden` sets GRU width and FC
// width together (hidden 1024 -> fc 1000 for the full size; otherwise fc =
// hidden). Throws Error on an unknown kind.
struct LifterSpec {
  std::string kind = "gru";
  int64_t window = 27;
  int64_t hidden = 1024;
  int64_t num_blocks = 2;
  double dropout = 0.25;  // TCN only
};
std::shared_ptr<LifterImpl> MakeLifter(const LifterSpec& spec);

}  // namespace tripose
