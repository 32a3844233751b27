#include "tripose/learn/critic.h"

#include "tripose/core/error.h"
#include "tripose/core/skeleton.h"

namespace tripose {

void CriticOptions::Check() const {
  TRIPOSE_CHECK(hidden() >= 1, "CriticOptions.hidden: expected >= 1, got " << hidden());
  TRIPOSE_CHECK(gru_layers() >= 1, "CriticOptions.gru_layers: expected >= 1, got " << gru_layers());
  TRIPOSE_CHECK(num_joints() >= 1, "CriticOptions.num_joints: expected >= 1, got " << num_joints());
  TRIPOSE_CHECK(!bone_features() || num_joints() == kNumJoints,
                "CriticOptions.bone_features: needs the " << kNumJoints << "-joint H36M skeleton, got "
                                                          << num_joints() << " joints");
}

CriticImpl::CriticImpl(const CriticOptions& options) : options_(options) {
  options_.Check();
  gru = register_module("gru", torch::nn::GRU(torch::nn::GRUOptions(input_size(), options_.hidden())
                                                  .num_layers(options_.gru_layers())
                                                  .batch_first(true)));
  out = register_module("out", torch::nn::Linear(options_.hidden(), 1));
  if (options_.bone_features()) {
    std::vector<int64_t> parent, child;
    for (int j = 1; j < options_.num_joints(); ++j) {
      child.push_back(j);
      parent.push_back(H36mParents()[j]);
    }
    child_ = torch::tensor(child, torch::kLong);
    parent_ = torch::tensor(parent, torch::kLong);
  }
}

int64_t CriticImpl::input_size() const {
  const int64_t J = options_.num_joints();
  return options_.bone_features() ? 3 * J + 4 * (J - 1) : 3 * J;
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
  if (options_.bone_features()) {
    const int64_t B = poses.size(0), T = poses.size(1), J = options_.num_joints();
    torch::Tensor p = poses.view({B, T, J, 3});
    if (child_.device() != poses.device()) {
      child_ = child_.to(poses.device());
      parent_ = parent_.to(poses.device());
    }
    torch::Tensor bones = p.index_select(2, child_) - p.index_select(2, parent_);  // (B,T,J-1,3)
    torch::Tensor lengths = (bones * bones).sum(-1).clamp_min(1e-12).sqrt();                 // (B,T,J-1)
    poses = torch::cat({poses, bones.reshape({B, T, 3 * (J - 1)}), lengths}, 2);
  }
  torch::Tensor h_n = std::get<1>(gru->forward(poses));  // (layers, B, hidden)
  return out->forward(h_n[options_.gru_layers() - 1]).squeeze(1);
}

void CriticImpl::ClipWeights(double c) {
  TRIPOSE_CHECK(c > 0.0, "Critic::ClipWeights: expected c > 0, got " << c);
  torch::NoGradGuard no_grad;
  for (auto& p : parameters()) p.clamp_(-c, c);
}

}  // namespace tripose
