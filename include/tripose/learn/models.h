// Lifting networks, the camera-correction network and the motion critic.
// LibTorch module pattern: XOptions with TORCH_ARG, XImpl : torch::nn::Module,
// TORCH_MODULE(X). Input 2D windows are (B, T, 17, 2) normalised image
// coordinates (x, y in [-1, 1] by image width, aspect kept); a lifter
// returns (B, 17, 3) root-relative metres in the camera frame for the
// window's centre frame.
//
// The camera-correction net is in learn/camnet.h, the motion critic in
// learn/critic.h, the losses and metrics in learn/losses.h.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

namespace tripose {

// GRUA (the paper's lifter): 2-layer GRU(hidden) over the window, max and
// average pooling over the hidden states concatenated (2*hidden), FC to
// fc_width, then num_blocks residual blocks of two FC(fc_width) + ReLU, then
// a linear layer to 17*3. No batch norm, no dropout.
//
//   h_1..h_T = GRU(x_1..x_T)          top layer, batch_first
//   p = [max_t h_t, mean_t h_t]       (B, 2*hidden)
//   y = ReLU(W_in p + b)              (B, fc_width)
//   y = y + ReLU(W_2 ReLU(W_1 y + b_1) + b_2)   num_blocks times
//   out = W_out y + b_out             (B, 17*3) -> (B, 17, 3)
//
// The GRU is PyTorch's (linear-before-reset):
//   r = s(W_ir x + b_ir + W_hr h + b_hr), z = s(W_iz x + b_iz + W_hz h + b_hz)
//   n = tanh(W_in x + b_in + r * (W_hn h + b_hn)), h' = (1 - z) * n + z * h.
struct GruLifterOptions {
  TORCH_ARG(int64_t, hidden) = 1024;       // GRU hidden size
  TORCH_ARG(int64_t, gru_layers) = 2;      // stacked GRU layers
  TORCH_ARG(int64_t, fc_width) = 1000;     // width of the FC head
  TORCH_ARG(int64_t, num_blocks) = 2;      // residual blocks in the head
  TORCH_ARG(int64_t, num_joints) = 17;     // joints in and out
  TORCH_ARG(int64_t, input_channels) = 2;  // per joint (x, y)
  TORCH_ARG(int64_t, window) = 27;         // frames T the trainer feeds (1: single-frame variant)
 public:
  void Check() const;  // throws Error on a value out of range
};

// Pavllo et al. (VideoPose3D) dilated temporal CNN, filter widths e.g. {3,3,3}
// (receptive field 27), BN + dropout as in VideoPose3D:
//   x = Drop(ReLU(BN(Conv1d_w0(x))))                       expand, no bias
//   for block k = 1..K-1 (dilation d_k = w0*...*w_{k-1}):
//     r = x[:, :, pad_k : T - pad_k],  pad_k = (w_k - 1) d_k / 2
//     x = Drop(ReLU(BN(Conv1d_{w_k, dilation d_k}(x))))
//     x = r + Drop(ReLU(BN(Conv1d_1(x))))
//   out = Conv1d_1(x) (with bias) -> 17*3 per remaining frame.
// BN momentum 0.1, eps 1e-5; convolutions have no bias except the last.
// Receptive field = prod(filter_widths); a window of exactly that many
// frames gives one output frame.
struct TcnLifterOptions {
  TORCH_ARG(std::vector<int64_t>, filter_widths) = std::vector<int64_t>{3, 3, 3};
  TORCH_ARG(int64_t, channels) = 1024;  // conv channels
  TORCH_ARG(double, dropout) = 0.25;    // dropout probability, [0, 1)
  TORCH_ARG(int64_t, num_joints) = 17;
  TORCH_ARG(int64_t, input_channels) = 2;  // per joint (x, y)
 public:
  void Check() const;  // throws Error on a value out of range
};

// Common interface so the trainer handles every lifter the same way.
struct LifterImpl : torch::nn::Module {
  // x: (B, T, 17, 2) -> (B, 17, 3)
  virtual torch::Tensor forward(torch::Tensor x) = 0;
  virtual int64_t window() const = 0;  // T expected (1 for single-frame)
};

class GruLifterImpl : public LifterImpl {
 public:
  explicit GruLifterImpl(const GruLifterOptions& options = {});
  // x: (B, T, J, C) or (B, T, J*C) with any T >= 1 -> (B, J, 3).
  // On the CPU (float32/float64) the GRU runs fused paths (models.cc) that
  // keep both cores on one thread pool: under NoGradGuard/InferenceMode a
  // gate-fused inference loop with running max/mean pooling, with autograd
  // on a custom autograd GRU layer (forward + backpropagation through time).
  // Same parameters (gru's weight_ih_l0, ...) and the same arithmetic as
  // torch::nn::GRU, checked against it in models_test (outputs and every
  // gradient). Other devices and dtypes use ForwardReference.
  torch::Tensor forward(torch::Tensor x) override;
  int64_t window() const override { return options_.window(); }
  const GruLifterOptions& options() const { return options_; }

  // The reference path through torch::nn::GRU regardless of grad mode.
  torch::Tensor ForwardReference(torch::Tensor x);

  torch::nn::GRU gru{nullptr};
  torch::nn::Linear fc_in{nullptr};
  torch::nn::ModuleList blocks{nullptr};  // 2*num_blocks Linear(fc, fc)
  torch::nn::Linear fc_out{nullptr};

  // The FC head on pooled GRU states [max, mean] (B, 2*hidden) -> (B, J, 3).
  torch::Tensor Head(const torch::Tensor& pooled);

 private:
  torch::Tensor HeadFused(const torch::Tensor& pooled);  // inference path
  torch::Tensor PooledFused(const torch::Tensor& x);     // (B,T,in) -> (B, 2*hidden), inference path
  GruLifterOptions options_;
};
TORCH_MODULE(GruLifter);

class TcnLifterImpl : public LifterImpl {
 public:
  explicit TcnLifterImpl(const TcnLifterOptions& options = {});
  // x: (B, T, J, C) with T == receptive_field() -> (B, J, 3).
  torch::Tensor forward(torch::Tensor x) override;
  // Whole sequences at once: x (B, T, J, C), T >= receptive_field() ->
  // (B, T - receptive_field() + 1, J, 3); output frame k is the centre of
  // input frames k .. k + receptive_field() - 1.
  torch::Tensor ForwardSequence(torch::Tensor x);
  int64_t window() const override { return receptive_field_; }
  int64_t receptive_field() const { return receptive_field_; }
  const TcnLifterOptions& options() const { return options_; }

  torch::nn::Conv1d expand_conv{nullptr};
  torch::nn::BatchNorm1d expand_bn{nullptr};
  torch::nn::ModuleList convs{nullptr};  // per block: dilated conv, 1x1 conv
  torch::nn::ModuleList bns{nullptr};    // per block: two BatchNorm1d
  torch::nn::Conv1d shrink{nullptr};
  torch::nn::Dropout drop{nullptr};

 private:
  TcnLifterOptions options_;
  std::vector<int64_t> pads_;  // per block k >= 1
  int64_t receptive_field_ = 1;
};
TORCH_MODULE(TcnLifter);

// Factory from a kind name: "gru" (GRUA), "tcn" (VideoPose3D), "single"
// (the single-frame variant, see below). `hidden` sets GRU width and FC
// width together (hidden 1024 -> fc 1000 for the full size; otherwise fc =
// hidden); for "tcn" it is the channel count and the window must be a power
// of 3 (>= 3): filter widths 3,3,...,3 (27 -> 3,3,3). Throws Error on an
// unknown kind or a bad window.
//
// Single-frame variant ("single", or "gru" with window 1): the GRUA itself
// with T = 1 - one GRU step, so max and mean pooling both equal h_1, then
// the same FC head. Choosing the same network (rather than an FC-only head)
// keeps the ablation about temporal context alone: the parameter count and
// the head are those of the 27-frame model. spec.window is ignored (1).
// gru: the GRUA lifter; single: GRUA on one frame (window 1); tcn: the
// VideoPose3D dilated temporal CNN.
enum class LifterKind { kGru, kSingle, kTcn };
// "gru", "single", "tcn".
std::string LifterKindName(LifterKind kind);
// Throws Error("<where>: ... expected gru, tcn or single ...").
LifterKind ParseLifterKind(const std::string& name, const std::string& where);

// How the 2D window is presented to a lifter (LifterInput below).
//   kWidth: the dataset's normalisation as it is (u' = 2u/w - 1,
//           v' = 2v/w - h/w): the absolute image position and size of the
//           person reach the network (the models of earlier versions).
//   kRoot:  each frame root-centred (joint 0, the pelvis; where it is missing,
//           the mean of the frame's detected joints) and the whole window
//           divided by one scale, the RMS distance of its detected joints
//           from their frame's root: position and size in the image no
//           longer matter, the aspect is kept.
//   kFrame: as kRoot, but each frame divided by its own scale: a frame's
//           input does not depend on the rest of the window, so a stream
//           normalises each frame once (learn/streaming.h).
enum class LifterInputNorm { kWidth, kRoot, kFrame };
std::string LifterInputNormName(LifterInputNorm n);  // "width", "root", "frame"
LifterInputNorm ParseLifterInputNorm(const std::string& name, const std::string& where);

struct LifterSpec {
  LifterKind kind = LifterKind::kGru;
  int64_t window = 27;
  int64_t hidden = 1024;
  int64_t num_blocks = 2;
  double dropout = 0.25;  // TCN only
  // GRU kinds: the FC head's width; 0: as before (1000 at hidden 1024, else
  // = hidden). The paper's head is 1000 wide whatever the GRU.
  int64_t fc_width = 0;
  LifterInputNorm input = LifterInputNorm::kRoot;
  // A third input channel per joint: the detector's confidence in [0, 1]
  // (0 where missing), so the network can tell a missing joint from one at
  // the root.
  bool confidence = false;
  // The window ends at the predicted frame (frames f-T+1..f, past only)
  // instead of being centred on it: no look-ahead, what a live stream needs
  // (learn/streaming.h).
  bool causal = false;
  int64_t input_channels() const { return confidence ? 3 : 2; }
};

// The network input of a batch of windows: xy (B,T,17,2) as the dataset
// gives them (0 where missing), conf (B,T,17) in [0, 1] (0 = missing) ->
// (B,T,17,spec.input_channels()). Missing joints stay 0 (after centring).
torch::Tensor LifterInput(const torch::Tensor& xy, const torch::Tensor& conf, const LifterSpec& spec);
std::shared_ptr<LifterImpl> MakeLifter(const LifterSpec& spec);

// The options MakeLifter resolves for a GRU kind ("gru"/"single").
GruLifterOptions ResolveGruOptions(const LifterSpec& spec);
// The options MakeLifter resolves for "tcn".
TcnLifterOptions ResolveTcnOptions(const LifterSpec& spec);

// Number of scalar parameters of a module.
int64_t CountParameters(const torch::nn::Module& module);

}  // namespace tripose
