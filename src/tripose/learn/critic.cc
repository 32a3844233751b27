#include "tripose/learn/critic.h"

#include "tripose/core/error.h"

namespace tripose {

void CriticOptions::Check() const {
  TRIPOSE_CHECK(hidden() >= 1, "CriticOptions.hidden: expected >= 1, got " << hidden());
  TRIPOSE_CHECK(gru_layers() >= 1, "CriticOptions.gru_layers: expected >= 1, got " << gru_layers());
  TRIPOSE_CHECK(num_joints() >= 1, "CriticOptions.num_joints: expected >= 1, got " << num_joints());
}

CriticImpl::CriticImpl(const CriticOptions& options) : options_(options) {
  options_.Check();
  gru = register_module("gru", torch::nn::GRU(torch::nn::GRUOptions(3 * options_.num_joints(), options_.hidden())
                                                  .num_layers(options_.gru_layers())
                                                  .batch_first(true)));
  out = register_module("out", torch::nn::Linear(options_.hidden(), 1));
}

torch::Tensor CriticImpl::forward(torch::Tensor poses) {
  const int64_t in = 3 * options_.num_joints();
  if (poses.dim() == 4) {
    TRIPOSE_CHECK(poses.size(2) == options_.num_joints() && poses.size(3) == 3,
                  "Critic: expected poses (B, T, " << options_.num_joints() << ", 3), got " << poses.sizes());
    poses = poses.reshape({poses.size(0), poses.size(1), in});
  }
  TRIPOSE_CHECK(poses.dim() == 3 && poses.size(2) == in && poses.size(1) >= 1,
                "Critic: expected poses (B, T, " << options_.num_joints() << ", 3) or (B, T, " << in << "), got "
                                                 << poses.sizes());
  torch::Tensor h_n = std::get<1>(gru->forward(poses));  // (layers, B, hidden)
  return out->forward(h_n[options_.gru_layers() - 1]).squeeze(1);
}

void CriticImpl::ClipWeights(double c) {
  TRIPOSE_CHECK(c > 0.0, "Critic::ClipWeights: expected c > 0, got " << c);
  torch::NoGradGuard no_grad;
  for (auto& p : parameters()) p.clamp_(-c, c);
}

}  // namespace tripose
