// The GRU motion critic for the up3d mode (WGAN with weight clipping):
// scores a window of root-relative 3D poses, higher = more like real motion.
//   h_1..h_T = GRU(x_1..x_T)  (gru_layers layers, batch_first)
//   x_t      = pose_t (3J values), and with bone_features also the J-1 bone
//              vectors (child - parent, H36mParents) and their lengths
//   score    = W h_T + b            (the last hidden state of the top layer)
// Losses in learn/losses.h (WganCriticLoss, WganGeneratorLoss).
#pragma once

#include <torch/torch.h>

namespace tripose {

struct CriticOptions {
  TORCH_ARG(int64_t, hidden) = 256;     // GRU hidden size
  TORCH_ARG(int64_t, gru_layers) = 2;   // stacked GRU layers
  TORCH_ARG(int64_t, num_joints) = 17;  // joints per pose (3 coordinates each)
  // Bone vectors and lengths as inputs too (num_joints must be 17, the H36M
  // tree). A clipped critic (|w| <= 0.01) cannot build a length from
  // coordinates with few units; given the lengths it sees at once that a
  // pose's depth makes its bones stretch from frame to frame.
  TORCH_ARG(bool, bone_features) = false;
 public:
  void Check() const;  // throws Error on a value out of range
};

class CriticImpl : public torch::nn::Module {
 public:
  explicit CriticImpl(const CriticOptions& options = {});
  // poses: (B, T, 17, 3) or (B, T, 51) -> (B) scores.
  // The GRU's input width: 3J, or 3J + 4(J-1) with bone_features.
  int64_t input_size() const;
  torch::Tensor forward(torch::Tensor poses);
  // Clamps every parameter to [-c, c] in place (WGAN weight clipping, c > 0).
  void ClipWeights(double c);
  const CriticOptions& options() const { return options_; }

  torch::nn::GRU gru{nullptr};
  torch::nn::Linear out{nullptr};

 private:
  CriticOptions options_;
  torch::Tensor child_, parent_;  // bone_features: the bones' joint indices (not parameters)
};
TORCH_MODULE(Critic);

}  // namespace tripose
