#include "tripose/learn/camnet.h"

#include "tripose/core/error.h"

namespace tripose {

void CamNetOptions::Check() const {
  TRIPOSE_CHECK(hidden() >= 1, "CamNetOptions.hidden: expected >= 1, got " << hidden());
  TRIPOSE_CHECK(gru_layers() >= 1, "CamNetOptions.gru_layers: expected >= 1, got " << gru_layers());
  TRIPOSE_CHECK(fc_width() >= 1, "CamNetOptions.fc_width: expected >= 1, got " << fc_width());
  TRIPOSE_CHECK(num_blocks() >= 0, "CamNetOptions.num_blocks: expected >= 0, got " << num_blocks());
  TRIPOSE_CHECK(num_joints() >= 1, "CamNetOptions.num_joints: expected >= 1, got " << num_joints());
}

torch::Tensor AxisAngleToMatrix(torch::Tensor w) {
  TRIPOSE_CHECK(w.dim() == 2 && w.size(1) == 3, "AxisAngleToMatrix: expected (B, 3), got " << w.sizes());
  TRIPOSE_CHECK(w.is_floating_point(), "AxisAngleToMatrix: expected a floating tensor, got " << w.scalar_type());
  const int64_t B = w.size(0);
  torch::Tensor t2 = (w * w).sum(1, /*keepdim=*/true);  // (B, 1)
  // Below t = 1e-2 the series (error < t^6/5040) replaces the closed forms,
  // whose 0/0 would poison the gradient; where() needs both branches finite.
  torch::Tensor small = t2 < 1e-4;
  torch::Tensor t2_safe = torch::where(small, torch::ones_like(t2), t2);
  torch::Tensor t = torch::sqrt(t2_safe);
  torch::Tensor half_sin = torch::sin(0.5 * t);
  torch::Tensor a_exact = torch::sin(t) / t;
  torch::Tensor b_exact = 2.0 * half_sin * half_sin / t2_safe;  // (1 - cos t) / t^2
  torch::Tensor t4 = t2 * t2;
  torch::Tensor a_series = 1.0 - t2 / 6.0 + t4 / 120.0;
  torch::Tensor b_series = 0.5 - t2 / 24.0 + t4 / 720.0;
  torch::Tensor a = torch::where(small, a_series, a_exact).view({B, 1, 1});
  torch::Tensor b = torch::where(small, b_series, b_exact).view({B, 1, 1});
  torch::Tensor x = w.select(1, 0), y = w.select(1, 1), z = w.select(1, 2);
  torch::Tensor o = torch::zeros_like(x);
  torch::Tensor K = torch::stack({o, -z, y, z, o, -x, -y, x, o}, 1).view({B, 3, 3});
  torch::Tensor I = torch::eye(3, w.options()).expand({B, 3, 3});
  return I + a * K + b * torch::bmm(K, K);
}

CamNetImpl::CamNetImpl(const CamNetOptions& options) : options_(options) {
  options_.Check();
  GruLifterOptions g;
  g.hidden(options_.hidden())
      .gru_layers(options_.gru_layers())
      .fc_width(options_.fc_width())
      .num_blocks(options_.num_blocks())
      .num_joints(1)
      .input_channels(4 * options_.num_joints())
      .window(1);
  body = register_module("body", GruLifter(g));
  torch::NoGradGuard no_grad;
  body->fc_out->weight.zero_();
  body->fc_out->bias.zero_();
}

torch::Tensor CamNetImpl::ConcatViews(const torch::Tensor& window_i, const torch::Tensor& window_j) {
  TRIPOSE_CHECK(window_i.dim() == 4 && window_i.size(3) == 2 && window_i.sizes() == window_j.sizes(),
                "CamNet::ConcatViews: expected two (B, T, J, 2) windows of the same size, got "
                    << window_i.sizes() << " and " << window_j.sizes());
  return torch::cat({window_i, window_j}, 3);
}

torch::Tensor CamNetImpl::AxisAngle(torch::Tensor x) {
  const int64_t in = 4 * options_.num_joints();
  if (x.dim() == 4) {
    TRIPOSE_CHECK(x.size(2) == options_.num_joints() && x.size(3) == 4,
                  "CamNet: expected input (B, T, " << options_.num_joints() << ", 4), got " << x.sizes());
    x = x.reshape({x.size(0), x.size(1), in});
  }
  TRIPOSE_CHECK(x.dim() == 3 && x.size(2) == in, "CamNet: expected input (B, T, "
                                                     << options_.num_joints() << ", 4) or (B, T, " << in << "), got "
                                                     << x.sizes());
  return body->forward(x).view({x.size(0), 3});
}

torch::Tensor CamNetImpl::forward(torch::Tensor x) { return AxisAngleToMatrix(AxisAngle(std::move(x))); }

}  // namespace tripose
