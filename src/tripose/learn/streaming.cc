#include "tripose/learn/streaming.h"

#include <c10/core/InferenceMode.h>

#include <cmath>
#include <limits>
#include <string>

#include "tripose/core/error.h"
#include "tripose/core/joint_array.h"
#include "tripose/learn/dataset.h"

namespace tripose {

namespace {
constexpr int J = kNumJoints;
}

StreamingLifter::StreamingLifter(std::shared_ptr<LifterImpl> model, const LifterSpec& spec, int width, int height)
    : holder_(std::move(model)), spec_(spec), width_(width), height_(height) {
  TRIPOSE_CHECK(holder_, "StreamingLifter: no model");
  gru_ = dynamic_cast<GruLifterImpl*>(holder_.get());
  TRIPOSE_CHECK(gru_ != nullptr, "streaming: needs a GRU lifter (--model gru or single), not the TCN");
  TRIPOSE_CHECK(spec_.causal || holder_->window() == 1,
                "streaming: the model looks " << holder_->window() / 2
                                              << " frames ahead (centred windows); train it with --causal");
  TRIPOSE_CHECK(spec_.input != LifterInputNorm::kRoot || holder_->window() == 1,
                "streaming: the model scales each window by all its frames (--input-norm root); train it with "
                "--input-norm frame (or width)");
  TRIPOSE_CHECK(width > 0 && height > 0, "streaming: image size must be positive, got " << width << "x" << height);
  const GruLifterOptions& o = gru_->options();
  T_ = o.window();
  H_ = o.hidden();
  layers_ = o.gru_layers();
  for (int64_t l = 0; l < layers_; ++l) {
    const std::string k = std::to_string(l);
    auto p = gru_->gru->named_parameters();
    w_ih_.push_back(p["weight_ih_l" + k].detach());
    w_hh_.push_back(p["weight_hh_l" + k].detach());
    b_ih_.push_back(p["bias_ih_l" + k].detach());
    b_hh_.push_back(p["bias_hh_l" + k].detach());
  }
  Reset();
}

void StreamingLifter::Reset() {
  h_.assign(static_cast<size_t>(layers_), torch::zeros({T_, H_}));
  for (auto& h : h_) h = torch::zeros({T_, H_});
  max_ = torch::full({T_, H_}, -std::numeric_limits<float>::infinity());
  sum_ = torch::zeros({T_, H_});
  frames_ = 0;
}

torch::Tensor StreamingLifter::FrameInput(const float* kp) const {
  JointArray a(1, J, 3);
  std::copy(kp, kp + J * 3, a.data.begin());
  std::vector<float> xy, mask, conf;
  NormalizeKeypoints(a, width_, height_, &xy, &mask, &conf);
  any_2d_ = false;
  for (float m : mask) any_2d_ = any_2d_ || m > 0;
  torch::Tensor txy = torch::from_blob(xy.data(), {1, 1, J, 2}, torch::kFloat32).clone();
  torch::Tensor tc = torch::from_blob(conf.data(), {1, 1, J}, torch::kFloat32).clone();
  return LifterInput(txy, tc, spec_).reshape({1, -1});
}

// One GRU step (PyTorch's gate order r, z, n; linear-before-reset) of the
// windows whose `active` (T, 1) is 1; the others keep their state.
void StreamingLifter::Step(const torch::Tensor& x, const torch::Tensor& active) {
  torch::Tensor in = x;  // (1 or T, features)
  for (int64_t l = 0; l < layers_; ++l) {
    torch::Tensor& h = h_[static_cast<size_t>(l)];
    const torch::Tensor gi = torch::addmm(b_ih_[l], in, w_ih_[l].t());  // (1 or T, 3H)
    const torch::Tensor gh = torch::addmm(b_hh_[l], h, w_hh_[l].t());   // (T, 3H)
    const auto gic = gi.chunk(3, 1), ghc = gh.chunk(3, 1);
    const torch::Tensor r = torch::sigmoid(gic[0] + ghc[0]);
    const torch::Tensor z = torch::sigmoid(gic[1] + ghc[1]);
    const torch::Tensor n = torch::tanh(gic[2] + r * ghc[2]);
    const torch::Tensor next = n + z * (h - n);
    h = active.defined() ? torch::where(active > 0, next, h) : next;
    in = h;
  }
  const torch::Tensor& top = h_.back();
  if (active.defined()) {
    max_ = torch::where(active > 0, torch::maximum(max_, top), max_);
    sum_ = sum_ + active * top;
  } else {
    max_ = torch::maximum(max_, top);
    sum_ = sum_ + top;
  }
}

void StreamingLifter::Push(const float* kp, float* pose) {
  c10::InferenceMode guard;
  const torch::Tensor x = FrameInput(kp);
  if (frames_ == 0) {
    // Window f (f < T) holds T - f copies of the first frame.
    torch::Tensor slot = torch::arange(T_, torch::kFloat32).view({T_, 1});
    for (int64_t r = 0; r < T_; ++r) Step(x, (slot < static_cast<float>(T_ - r)).to(torch::kFloat32));
  } else {
    Step(x, torch::Tensor());
  }
  const int64_t s = frames_ % T_;
  torch::Tensor pooled = torch::cat({max_[s], sum_[s] / static_cast<float>(T_)}).view({1, 2 * H_});
  torch::Tensor p = gru_->Head(pooled)[0];
  p = (p - p[0]).contiguous();
  const float* v = p.data_ptr<float>();
  for (int k = 0; k < J * 3; ++k) pose[k] = any_2d_ ? v[k] : std::numeric_limits<float>::quiet_NaN();
  // The slot starts the window ending T frames later.
  for (auto& h : h_) h[s].zero_();
  max_[s].fill_(-std::numeric_limits<float>::infinity());
  sum_[s].zero_();
  ++frames_;
}

}  // namespace tripose
