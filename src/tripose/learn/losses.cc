#include "tripose/learn/losses.h"

#include <ATen/ATen.h>
#include <torch/types.h>

#include "tripose/core/error.h"

namespace tripose {
namespace {

void CheckPoses(const torch::Tensor& pred, const torch::Tensor& target, const char* who) {
  TRIPOSE_CHECK(pred.defined() && pred.dim() == 3 && pred.size(2) == 3 && pred.size(1) >= 1,
                who << ": expected pred (B, J, 3), got " << (pred.defined() ? pred.sizes() : at::IntArrayRef{}));
  TRIPOSE_CHECK(target.defined() && target.sizes() == pred.sizes(),
                who << ": expected target " << pred.sizes() << ", got "
                    << (target.defined() ? target.sizes() : at::IntArrayRef{}));
  TRIPOSE_CHECK(pred.is_floating_point(), who << ": expected floating poses, got " << pred.scalar_type());
}

torch::Tensor RootRelative(const torch::Tensor& x) { return x - x.narrow(1, 0, 1); }

// Euclidean norm over the last dimension; its gradient at 0 is 0 (not NaN).
torch::Tensor Norm(const torch::Tensor& x) { return at::linalg_vector_norm(x, 2, {-1}); }

}  // namespace

torch::Tensor TriangulationLoss(const torch::Tensor& pred, const torch::Tensor& target, const torch::Tensor& valid) {
  return TriangulationLossParts(pred, target, valid).Value();
}

LossParts TriangulationLossParts(const torch::Tensor& pred, const torch::Tensor& target, const torch::Tensor& valid) {
  CheckPoses(pred, target, "TriangulationLoss");
  const int64_t B = pred.size(0), J = pred.size(1);
  torch::Tensor m;
  if (!valid.defined()) {
    m = torch::ones({B, J}, pred.options());
  } else if (valid.dim() == 1) {
    TRIPOSE_CHECK(valid.size(0) == B, "TriangulationLoss: expected valid (B) = (" << B << "), got " << valid.sizes());
    m = valid.to(pred.options()).view({B, 1}).expand({B, J});
  } else {
    TRIPOSE_CHECK(valid.dim() == 2 && valid.size(0) == B && valid.size(1) == J,
                  "TriangulationLoss: expected valid (B, J) = (" << B << ", " << J << "), got " << valid.sizes());
    m = valid.to(pred.options());
  }
  // Non-finite target joints (NaN = not triangulated) are invalid.
  torch::Tensor finite = torch::isfinite(target).all(-1).to(pred.options());
  m = m * finite;
  m = m * m.narrow(1, 0, 1);  // the root must be valid to root-centre
  torch::Tensor t = RootRelative(torch::nan_to_num(target, 0.0, 0.0, 0.0));
  torch::Tensor d = Norm(RootRelative(pred) - t);  // (B, J)
  return {(m * d).sum(), m.sum(), 1e-12};
}

torch::Tensor ReprojectionLoss(const torch::Tensor& pred_cam_i, const torch::Tensor& kp2d,
                               const torch::Tensor& R_i_to_v, const torch::Tensor& view_mask,
                               const torch::Tensor& joint_conf, ViewReduction reduction) {
  return ReprojectionLossParts(pred_cam_i, kp2d, R_i_to_v, view_mask, joint_conf, reduction).Value();
}

LossParts ReprojectionLossParts(const torch::Tensor& pred_cam_i, const torch::Tensor& kp2d,
                                const torch::Tensor& R_i_to_v, const torch::Tensor& view_mask,
                                const torch::Tensor& joint_conf, ViewReduction reduction) {
  const auto& p = pred_cam_i;
  TRIPOSE_CHECK(p.defined() && p.dim() == 3 && p.size(2) == 3 && p.is_floating_point(),
                "ReprojectionLoss: expected pred_cam_i (B, J, 3) floating, got "
                    << (p.defined() ? p.sizes() : at::IntArrayRef{}));
  const int64_t B = p.size(0), J = p.size(1);
  TRIPOSE_CHECK(kp2d.defined() && kp2d.dim() == 4 && kp2d.size(0) == B && kp2d.size(2) == J && kp2d.size(3) == 2,
                "ReprojectionLoss: expected kp2d (B, V, " << J << ", 2) with B = " << B << ", got "
                                                          << (kp2d.defined() ? kp2d.sizes() : at::IntArrayRef{}));
  const int64_t V = kp2d.size(1);
  TRIPOSE_CHECK(R_i_to_v.defined() && R_i_to_v.dim() == 4 && R_i_to_v.size(0) == B && R_i_to_v.size(1) == V &&
                    R_i_to_v.size(2) == 3 && R_i_to_v.size(3) == 3,
                "ReprojectionLoss: expected R_i_to_v (" << B << ", " << V << ", 3, 3), got "
                                                        << (R_i_to_v.defined() ? R_i_to_v.sizes() : at::IntArrayRef{}));
  TRIPOSE_CHECK(view_mask.defined() && view_mask.dim() == 2 && view_mask.size(0) == B && view_mask.size(1) == V,
                "ReprojectionLoss: expected view_mask ("
                    << B << ", " << V << "), got " << (view_mask.defined() ? view_mask.sizes() : at::IntArrayRef{}));
  auto opts = p.options();
  torch::Tensor c;
  if (joint_conf.defined()) {
    TRIPOSE_CHECK(
        joint_conf.dim() == 3 && joint_conf.size(0) == B && joint_conf.size(1) == V && joint_conf.size(2) == J,
        "ReprojectionLoss: expected joint_conf (" << B << ", " << V << ", " << J << "), got " << joint_conf.sizes());
    c = joint_conf.to(opts).clamp_min(0.0);
  } else {
    c = torch::ones({B, V, J}, opts);
  }
  torch::Tensor u = kp2d.to(opts);
  c = c * torch::isfinite(u).all(-1).to(opts);
  u = torch::nan_to_num(u, 0.0, 0.0, 0.0);

  // q = [I 0] R p for every view: (B, V, 2, 3) x (B, 1, 3, J) -> (B, V, J, 2).
  torch::Tensor q = torch::matmul(R_i_to_v.to(opts).narrow(2, 0, 2), p.transpose(1, 2).unsqueeze(1)).transpose(2, 3);
  torch::Tensor qc = q - q.narrow(2, 0, 1);
  torch::Tensor uc = u - u.narrow(2, 0, 1);
  torch::Tensor cw = c.unsqueeze(-1);  // (B, V, J, 1)
  torch::Tensor nq = (cw * qc * qc).sum({2, 3}, /*keepdim=*/true).clamp_min(1e-12).sqrt();
  torch::Tensor nu = (cw * uc * uc).sum({2, 3}, /*keepdim=*/true).clamp_min(1e-12).sqrt();
  torch::Tensor e = Norm(qc / nq - uc / nu);                    // (B, V, J)
  torch::Tensor csum = c.sum(2);                                // (B, V)
  torch::Tensor e_bv = (c * e).sum(2) / csum.clamp_min(1e-12);  // (B, V)
  torch::Tensor w = ((view_mask.to(opts) > 0) & (csum > 0) & (c.select(2, 0) > 0)).to(opts);
  torch::Tensor samples = (w.sum(1) > 0).to(opts).sum();
  if (reduction == ViewReduction::kMean) {
    torch::Tensor per_sample = (w * e_bv).sum(1) / w.sum(1).clamp_min(1.0);
    return {per_sample.sum(), samples, 1.0};
  }
  return {(w * e_bv).sum(), samples, 1.0};
}

torch::Tensor WganCriticLoss(const torch::Tensor& d_real, const torch::Tensor& d_fake) {
  TRIPOSE_CHECK(d_real.defined() && d_fake.defined() && d_real.numel() > 0 && d_fake.numel() > 0,
                "WganCriticLoss: expected non-empty critic scores");
  return d_fake.mean() - d_real.mean();
}

torch::Tensor WganGeneratorLoss(const torch::Tensor& d_fake) {
  TRIPOSE_CHECK(d_fake.defined() && d_fake.numel() > 0, "WganGeneratorLoss: expected non-empty critic scores");
  return -d_fake.mean();
}

torch::Tensor MpjpePerSample(const torch::Tensor& pred, const torch::Tensor& target) {
  CheckPoses(pred, target, "Mpjpe");
  return Norm(RootRelative(pred) - RootRelative(target)).mean(1);
}

torch::Tensor NMpjpePerSample(const torch::Tensor& pred, const torch::Tensor& target) {
  CheckPoses(pred, target, "NMpjpe");
  torch::Tensor p = RootRelative(pred), t = RootRelative(target);
  torch::Tensor s = (p * t).sum({1, 2}, true) / (p * p).sum({1, 2}, true).clamp_min(1e-12);
  return Norm(s * p - t).mean(1);
}

torch::Tensor ProcrustesAlign(const torch::Tensor& pred, const torch::Tensor& target) {
  CheckPoses(pred, target, "ProcrustesAlign");
  torch::NoGradGuard no_grad;
  // Row convention: minimise ||Y - s X R||, X, Y centred (J, 3). With
  // H = X^T Y = U S V^T: R = U D V^T, D = diag(1, 1, sign det(U V^T)) so
  // that det R = +1, and s = tr(D S) / ||X||^2.
  torch::Tensor p = pred.to(torch::kDouble), t = target.to(torch::kDouble);
  torch::Tensor mu_p = p.mean(1, true), mu_t = t.mean(1, true);
  torch::Tensor X = p - mu_p, Y = t - mu_t;
  torch::Tensor H = torch::matmul(X.transpose(1, 2), Y);  // (B, 3, 3)
  auto [U, S, Vh] = at::linalg_svd(H, /*full_matrices=*/false);
  torch::Tensor d = torch::sign(at::linalg_det(torch::matmul(U, Vh)));  // (B)
  d = torch::where(d == 0, torch::ones_like(d), d);
  torch::Tensor D = torch::ones({p.size(0), 3}, p.options());
  D.select(1, 2).copy_(d);
  torch::Tensor R = torch::matmul(U * D.unsqueeze(1), Vh);  // U diag(D) V^T
  torch::Tensor s = (S * D).sum(1) / (X * X).sum({1, 2}).clamp_min(1e-24);
  torch::Tensor aligned = s.view({-1, 1, 1}) * torch::matmul(X, R) + mu_t;
  return aligned.to(pred.scalar_type());
}

torch::Tensor PMpjpePerSample(const torch::Tensor& pred, const torch::Tensor& target) {
  torch::Tensor aligned = ProcrustesAlign(pred, target);
  torch::NoGradGuard no_grad;
  return Norm(aligned - target).mean(1);
}

torch::Tensor Mpjpe(const torch::Tensor& pred, const torch::Tensor& target) {
  return MpjpePerSample(pred, target).mean();
}
torch::Tensor NMpjpe(const torch::Tensor& pred, const torch::Tensor& target) {
  return NMpjpePerSample(pred, target).mean();
}
torch::Tensor PMpjpe(const torch::Tensor& pred, const torch::Tensor& target) {
  return PMpjpePerSample(pred, target).mean();
}

}  // namespace tripose
