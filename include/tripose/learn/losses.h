// Training losses and validation metrics, free functions over tensors.
// Poses are (B, 17, 3) in metres in one camera's frame; joint 0 is the root.
// Every function works for float and double, on any device, and returns a
// 0-dim tensor that backpropagates (the metrics are meant for validation,
// but differentiate too except P-MPJPE, which is computed without grad).
#pragma once

#include <torch/types.h>

namespace tripose {

// A loss as a ratio: a sum over the batch over a count (valid joints,
// counted samples), value = sum / max(count, min_count). Data-parallel
// training reduces the counts over the ranks before dividing, which keeps
// the gradient exactly that of one process on the whole batch
// (learn/distributed.h).
struct LossParts {
  torch::Tensor sum;     // 0-dim, differentiable
  torch::Tensor count;   // 0-dim, no gradient
  double min_count = 1;  // lower clamp of the count
  torch::Tensor Value() const { return sum / count.clamp_min(min_count); }
};

// L_T: MPJPE of the prediction to the triangulated pose, both made
// root-relative here (joint 0 subtracted), averaged over the valid joints:
//   L_T = sum_{b,k} m_bk ||(p_bk - p_b0) - (t_bk - t_b0)|| / sum_{b,k} m_bk.
// valid: (B, 17) per joint or (B) per pose, bool or 0/1 float (weights are
// allowed); undefined = every joint. A joint counts only if the root is
// valid too (m_bk = valid_bk * valid_b0 for per-joint masks). No valid
// joint at all gives 0 (still attached to pred's graph).
torch::Tensor TriangulationLoss(const torch::Tensor& pred, const torch::Tensor& target,
                                const torch::Tensor& valid = {});
// Its parts: sum_{b,k} m_bk ||...||, sum_{b,k} m_bk, min_count 1e-12.
LossParts TriangulationLossParts(const torch::Tensor& pred, const torch::Tensor& target,
                                 const torch::Tensor& valid = {});

// L_R: the multi-view weak-perspective re-projection loss for poses
// predicted in camera i's frame.
//   pred_cam_i: (B, 17, 3) pose in camera i (root-relative or not: the
//               root-centring below removes any translation).
//   kp2d:       (B, V, 17, 2) normalised 2D of every view v of the sample.
//   R_i_to_v:   (B, V, 3, 3) rotation from camera i to camera v
//               (R_v R_i^T; identity for v == i).
//   view_mask:  (B, V) 1 where view v is present (its 2D is usable).
//   joint_conf: (B, V, 17) optional joint weights (0 = missing); undefined
//               = all 1.
// For each sample b and view v:
//   q_k   = [I 0] R_i_to_v p_k                 weak-perspective projection
//   q~_k  = q_k - q_0,   u~_k = u_k - u_0       root-centred (joint 0)
//   q^    = q~ / ||q~||_c,  u^ = u~ / ||u~||_c  ||a||_c = sqrt(sum_k c_k |a_k|^2)
//   e_bv  = sum_k c_k ||q^_k - u^_k|| / sum_k c_k
// so the scale, image translation and depth of the 2D do not matter (the
// normalisation uses the same joint weights c on both sides). A view counts
// when view_mask > 0, it has weight on some joint, and its root has c_0 > 0.
// The loss sums over the views of each sample and averages over the samples
// with at least one view counted (B' of them; 0 when there is none):
//   L_R = (1/B') sum_b sum_{v counted} e_bv.
// "All pairs (i, j)": each sample holds one predictor view i (the camera
// whose window was lifted) and is compared with every present view j,
// itself included (R = I); the trainer's batch draws samples from every
// camera i, so averaging over the batch averages over source views.
//
// ViewReduction::kMean instead averages each sample's counted views,
//   L_R = (1/B') sum_b (sum_{v counted} e_bv / #counted_b),
// so the loss does not grow with the camera count; the trainer's "others"
// (--reproj-views) also leaves the predicting view out of view_mask.
enum class ViewReduction { kSum, kMean };
torch::Tensor ReprojectionLoss(const torch::Tensor& pred_cam_i, const torch::Tensor& kp2d,
                               const torch::Tensor& R_i_to_v, const torch::Tensor& view_mask,
                               const torch::Tensor& joint_conf = {}, ViewReduction reduction = ViewReduction::kSum);
// Its parts: sum_b sum_v e_bv (kMean: the per-sample means), B', min_count 1.
LossParts ReprojectionLossParts(const torch::Tensor& pred_cam_i, const torch::Tensor& kp2d,
                                const torch::Tensor& R_i_to_v, const torch::Tensor& view_mask,
                                const torch::Tensor& joint_conf = {}, ViewReduction reduction = ViewReduction::kSum);

// WGAN (Arjovsky et al. 2017) with critic scores D (B) or (B, 1):
//   critic:    mean(D(fake)) - mean(D(real))   (minimised by the critic)
//   generator: -mean(D(fake))                  (minimised by the lifter)
torch::Tensor WganCriticLoss(const torch::Tensor& d_real, const torch::Tensor& d_fake);
torch::Tensor WganGeneratorLoss(const torch::Tensor& d_fake);

// Validation metrics over (B, 17, 3) poses (metres), means over samples and
// joints. Both poses are made root-relative first.
//   MPJPE:   mean_k ||p_k - t_k||
//   N-MPJPE: MPJPE after scaling p by s = <p, t> / <p, p> per sample
//            (Rhodin et al. 2018; the optimal least-squares scale)
//   P-MPJPE: MPJPE after the optimal similarity transform (rotation, scale,
//            translation; Procrustes/Umeyama, proper rotation: det R = +1)
//            per sample. Batched SVD; no gradient.
torch::Tensor Mpjpe(const torch::Tensor& pred, const torch::Tensor& target);
torch::Tensor NMpjpe(const torch::Tensor& pred, const torch::Tensor& target);
torch::Tensor PMpjpe(const torch::Tensor& pred, const torch::Tensor& target);

// Per-sample versions (B) of the three metrics.
torch::Tensor MpjpePerSample(const torch::Tensor& pred, const torch::Tensor& target);
torch::Tensor NMpjpePerSample(const torch::Tensor& pred, const torch::Tensor& target);
torch::Tensor PMpjpePerSample(const torch::Tensor& pred, const torch::Tensor& target);

// The similarity-aligned prediction used by P-MPJPE: s R p + t per sample.
torch::Tensor ProcrustesAlign(const torch::Tensor& pred, const torch::Tensor& target);

}  // namespace tripose
