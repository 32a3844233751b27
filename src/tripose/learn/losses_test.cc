#include "tripose/learn/losses.h"

#include <cmath>
#include <functional>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "tripose/core/error.h"
#include "tripose/learn/camnet.h"

namespace tripose {
namespace {

torch::Tensor RandomPose(int64_t B, torch::Dtype dtype = torch::kDouble) {
  torch::Tensor p = 0.3 * torch::randn({B, 17, 3}, dtype);
  return p - p.narrow(1, 0, 1);
}

// ---------------------------------------------------------------- L_T

TEST(TriangulationLoss, HandCase) {
  torch::Tensor t = torch::zeros({2, 17, 3}, torch::kDouble);
  for (int k = 0; k < 17; ++k) t[0][k][0] = 0.1 * k, t[1][k][1] = -0.05 * k;
  torch::Tensor p = t.clone();
  p[0][3] += torch::tensor({0.03, 0.04, 0.0}, torch::kDouble);  // 5 cm on one joint
  p[1][5] += torch::tensor({0.0, 0.0, 0.12}, torch::kDouble);   // 12 cm
  // All 34 joints valid: (0.05 + 0.12) / 34.
  EXPECT_NEAR(TriangulationLoss(p, t).item<double>(), 0.17 / 34, 1e-12);
  // A global translation of the prediction changes nothing (root-relative).
  EXPECT_NEAR(TriangulationLoss(p + 1.5, t).item<double>(), 0.17 / 34, 1e-12);
  // Per-joint mask without joint 3 of sample 0: 0.12 / 33.
  torch::Tensor m = torch::ones({2, 17});
  m[0][3] = 0;
  EXPECT_NEAR(TriangulationLoss(p, t, m).item<double>(), 0.12 / 33, 1e-12);
  // Per-pose mask: only sample 0: 0.05 / 17.
  torch::Tensor vp = torch::tensor({true, false});
  EXPECT_NEAR(TriangulationLoss(p, t, vp).item<double>(), 0.05 / 17, 1e-12);
  // An invalid root drops the whole pose; NaN targets count as invalid.
  torch::Tensor m2 = torch::ones({2, 17});
  m2[1][0] = 0;
  EXPECT_NEAR(TriangulationLoss(p, t, m2).item<double>(), 0.05 / 17, 1e-12);
  torch::Tensor tn = t.clone();
  tn[1][5][2] = NAN;
  EXPECT_NEAR(TriangulationLoss(p, tn).item<double>(), 0.05 / 33, 1e-12);
  // No valid joint: 0, and the gradient exists (zeros).
  torch::Tensor pg = p.clone().requires_grad_(true);
  torch::Tensor zero = TriangulationLoss(pg, t, torch::zeros({2}));
  EXPECT_EQ(zero.item<double>(), 0.0);
  zero.backward();
  EXPECT_EQ(pg.grad().abs().sum().item<double>(), 0.0);
  EXPECT_THROW(TriangulationLoss(p, t.narrow(1, 0, 16)), Error);
}

// ---------------------------------------------------------------- L_R

// A rig of three cameras looking at the origin from 4-5 m, cam_from_world R_v.
struct Rig {
  std::vector<Eigen::Matrix3d> R;
  std::vector<Eigen::Vector3d> t;
};

Rig MakeRig() {
  Rig rig;
  const double yaw[3] = {0.0, 1.9, -2.1};
  const double pitch[3] = {0.15, -0.1, 0.25};
  const double dist[3] = {4.0, 5.0, 4.5};
  for (int v = 0; v < 3; ++v) {
    Eigen::Matrix3d R =
        (Eigen::AngleAxisd(pitch[v], Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(yaw[v], Eigen::Vector3d::UnitY()))
            .toRotationMatrix();
    rig.R.push_back(R);
    rig.t.push_back(Eigen::Vector3d(0.1 * v, -0.2, dist[v]));
  }
  return rig;
}

torch::Tensor ToTensor(const Eigen::Matrix3d& m) {
  torch::Tensor t = torch::empty({3, 3}, torch::kDouble);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) t[r][c] = m(r, c);
  return t;
}

// The inputs of ReprojectionLoss for B poses in the world, predicted in view
// `i`: the true pose in camera i, R_{i->v} = R_v R_i^T, and the 2D of each
// view, weak-perspective (scale s_v, offset) or perspective (focal 1).
struct ReprojCase {
  torch::Tensor pose_cam_i;  // (B, 17, 3)
  torch::Tensor kp2d;        // (B, V, 17, 2)
  torch::Tensor R;           // (B, V, 3, 3)
  torch::Tensor view_mask;   // (B, V)
};

ReprojCase MakeCase(const torch::Tensor& pose_world, int i, bool perspective) {
  const Rig rig = MakeRig();
  const int64_t B = pose_world.size(0), V = 3;
  ReprojCase c;
  c.kp2d = torch::empty({B, V, 17, 2}, torch::kDouble);
  c.R = torch::empty({B, V, 3, 3}, torch::kDouble);
  c.view_mask = torch::ones({B, V}, torch::kDouble);
  c.pose_cam_i = torch::empty({B, 17, 3}, torch::kDouble);
  auto pw = pose_world.accessor<double, 3>();
  for (int64_t b = 0; b < B; ++b) {
    for (int v = 0; v < V; ++v) {
      c.R[b][v] = ToTensor(rig.R[v] * rig.R[i].transpose());
      for (int k = 0; k < 17; ++k) {
        Eigen::Vector3d X(pw[b][k][0], pw[b][k][1], pw[b][k][2]);
        Eigen::Vector3d Xc = rig.R[v] * X + rig.t[v];
        if (v == i)
          for (int d = 0; d < 3; ++d) c.pose_cam_i[b][k][d] = Xc[d];
        if (perspective) {
          c.kp2d[b][v][k][0] = Xc.x() / Xc.z();
          c.kp2d[b][v][k][1] = Xc.y() / Xc.z();
        } else {  // any scale and image offset
          const double s = 0.3 + 0.1 * v;
          c.kp2d[b][v][k][0] = s * Xc.x() + 0.2;
          c.kp2d[b][v][k][1] = s * Xc.y() - 0.1;
        }
      }
    }
  }
  c.pose_cam_i = c.pose_cam_i - c.pose_cam_i.narrow(1, 0, 1);
  return c;
}

TEST(ReprojectionLoss, ZeroForTruePoseWithWeakPerspective) {
  torch::manual_seed(10);
  torch::Tensor pw = RandomPose(4);
  for (int i = 0; i < 3; ++i) {
    ReprojCase c = MakeCase(pw, i, /*perspective=*/false);
    const double loss = ReprojectionLoss(c.pose_cam_i, c.kp2d, c.R, c.view_mask).item<double>();
    EXPECT_LT(loss, 1e-6) << "view " << i;
    // float too
    const double lf = ReprojectionLoss(c.pose_cam_i.to(torch::kFloat), c.kp2d.to(torch::kFloat), c.R.to(torch::kFloat),
                                       c.view_mask.to(torch::kFloat))
                          .item<double>();
    EXPECT_LT(lf, 1e-5) << "view " << i;
  }
}

TEST(ReprojectionLoss, SmallForTruePoseWithPerspective) {
  torch::manual_seed(11);
  torch::Tensor pw = RandomPose(4);
  ReprojCase c = MakeCase(pw, 0, /*perspective=*/true);
  const double loss = ReprojectionLoss(c.pose_cam_i, c.kp2d, c.R, c.view_mask).item<double>();
  // Depth variation ~0.3 m at 4-5 m: a few per cent per view, summed over 3.
  EXPECT_LT(loss, 0.15);
  // ... and clearly below a random pose's loss.
  torch::Tensor other = RandomPose(4);
  const double wrong = ReprojectionLoss(other, c.kp2d, c.R, c.view_mask).item<double>();
  EXPECT_GT(wrong, 5 * loss);
}

TEST(ReprojectionLoss, GrowsMonotonicallyWithWrongDepth) {
  torch::manual_seed(12);
  torch::Tensor pw = RandomPose(8);
  for (bool perspective : {false, true}) {
    ReprojCase c = MakeCase(pw, 1, perspective);
    // Push the joints along camera i's optical axis: view i's own 2D does not
    // change, the other views see the error.
    torch::Tensor dir = torch::randn({8, 17}, torch::kDouble).sign();
    dir.select(1, 0).zero_();
    double prev = -1;
    for (double dz : {0.0, 0.05, 0.1, 0.2, 0.4, 0.8}) {
      torch::Tensor p = c.pose_cam_i.clone();
      p.select(2, 2).add_(dz * dir);
      const double loss = ReprojectionLoss(p, c.kp2d, c.R, c.view_mask).item<double>();
      EXPECT_GT(loss, prev) << "dz " << dz << " perspective " << perspective;
      prev = loss;
    }
    EXPECT_GT(prev, 0.3);
    // Only the own view present: depth is invisible, the loss stays put.
    torch::Tensor own = torch::zeros({8, 3}, torch::kDouble);
    own.select(1, 1).fill_(1.0);
    torch::Tensor p = c.pose_cam_i.clone();
    p.select(2, 2).add_(0.4 * dir);
    EXPECT_NEAR(ReprojectionLoss(p, c.kp2d, c.R, own).item<double>(),
                ReprojectionLoss(c.pose_cam_i, c.kp2d, c.R, own).item<double>(), 1e-9);
  }
}

TEST(ReprojectionLoss, MasksViewsAndJoints) {
  torch::manual_seed(13);
  torch::Tensor pw = RandomPose(3);
  ReprojCase c = MakeCase(pw, 0, false);
  // Garbage in view 2 that the mask hides.
  torch::Tensor kp = c.kp2d.clone();
  kp.select(1, 2).copy_(torch::randn({3, 17, 2}, torch::kDouble));
  torch::Tensor mask = c.view_mask.clone();
  mask.select(1, 2).zero_();
  EXPECT_LT(ReprojectionLoss(c.pose_cam_i, kp, c.R, mask).item<double>(), 1e-6);
  EXPECT_GT(ReprojectionLoss(c.pose_cam_i, kp, c.R, c.view_mask).item<double>(), 0.1);
  // A missing joint (conf 0, 2D zero or NaN) leaves the true pose at zero loss.
  torch::Tensor conf = torch::ones({3, 3, 17}, torch::kDouble);
  torch::Tensor kp2 = c.kp2d.clone();
  kp2[0][1][7] = torch::tensor({0.0, 0.0}, torch::kDouble);
  kp2[1][2][12][0] = NAN;
  conf[0][1][7] = 0;
  conf[1][2][12] = 0;
  EXPECT_LT(ReprojectionLoss(c.pose_cam_i, kp2, c.R, c.view_mask, conf).item<double>(), 1e-6);
  EXPECT_GT(ReprojectionLoss(c.pose_cam_i, kp2.nan_to_num(0.0), c.R, c.view_mask).item<double>(), 1e-3);
  // Sum over views, mean over samples: one sample with one wrong view.
  torch::Tensor kp3 = c.kp2d.clone();
  kp3[0][1] = kp3[0][1].flip(0);
  const double one = ReprojectionLoss(c.pose_cam_i.narrow(0, 0, 1), kp3.narrow(0, 0, 1), c.R.narrow(0, 0, 1),
                                      c.view_mask.narrow(0, 0, 1))
                         .item<double>();
  const double three = ReprojectionLoss(c.pose_cam_i, kp3, c.R, c.view_mask).item<double>();
  EXPECT_GT(one, 0.1);
  EXPECT_NEAR(three, one / 3, 1e-9);
  // Nothing present: 0.
  EXPECT_EQ(ReprojectionLoss(c.pose_cam_i, kp3, c.R, torch::zeros({3, 3})).item<double>(), 0.0);
}

// ---------------------------------------------------------------- gradients

// Central differences in double against backward() for f(x).
double WorstGradientError(const std::function<torch::Tensor(const torch::Tensor&)>& f, const torch::Tensor& x0) {
  torch::Tensor x = x0.clone().requires_grad_(true);
  f(x).backward();
  torch::Tensor g = x.grad().reshape({-1});
  torch::Tensor flat = x0.reshape({-1});
  const double h = 1e-6;
  double worst = 0;
  for (int64_t k = 0; k < flat.numel(); ++k) {
    torch::Tensor xp = flat.clone(), xm = flat.clone();
    xp[k] += h;
    xm[k] -= h;
    const double fd = (f(xp.view(x0.sizes())).item<double>() - f(xm.view(x0.sizes())).item<double>()) / (2 * h);
    worst = std::max(worst, std::abs(fd - g[k].item<double>()));
  }
  return worst;
}

TEST(LossGradients, MatchFiniteDifferences) {
  torch::manual_seed(14);
  torch::Tensor target = RandomPose(3);
  torch::Tensor pred = target + 0.05 * torch::randn({3, 17, 3}, torch::kDouble);
  torch::Tensor valid = (torch::rand({3, 17}) > 0.2).to(torch::kDouble);
  valid.select(1, 0).fill_(1.0);
  EXPECT_LT(WorstGradientError([&](const torch::Tensor& p) { return TriangulationLoss(p, target, valid); }, pred),
            1e-7);

  ReprojCase c = MakeCase(RandomPose(3), 2, /*perspective=*/true);
  torch::Tensor conf = 0.5 + 0.5 * torch::rand({3, 3, 17}, torch::kDouble);
  torch::Tensor start = c.pose_cam_i + 0.05 * torch::randn({3, 17, 3}, torch::kDouble);
  EXPECT_LT(WorstGradientError(
                [&](const torch::Tensor& p) { return ReprojectionLoss(p, c.kp2d, c.R, c.view_mask, conf); }, start),
            1e-7);
  // Through the rotation as well (the camera-correction net's path).
  torch::Tensor w0 = 0.1 * torch::randn({3, 3}, torch::kDouble);
  auto through_rotation = [&](const torch::Tensor& w) {
    torch::Tensor dR = AxisAngleToMatrix(w.view({3, 3}));  // one correction per sample
    torch::Tensor R = c.R.clone();
    R = torch::cat({R.narrow(1, 0, 1), torch::matmul(dR.unsqueeze(1), R.narrow(1, 1, 2))}, 1);
    return ReprojectionLoss(start, c.kp2d, R, c.view_mask);
  };
  EXPECT_LT(WorstGradientError(through_rotation, w0), 1e-7);

  torch::Tensor d = torch::randn({5}, torch::kDouble);
  EXPECT_LT(WorstGradientError([&](const torch::Tensor& f) { return WganCriticLoss(d, f); },
                               torch::randn({4}, torch::kDouble)),
            1e-8);
  EXPECT_LT(WorstGradientError([&](const torch::Tensor& f) { return WganGeneratorLoss(f); },
                               torch::randn({4}, torch::kDouble)),
            1e-8);
  // Gradient at the exact optimum is finite (zero-length differences).
  torch::Tensor at_opt = target.clone().requires_grad_(true);
  TriangulationLoss(at_opt, target).backward();
  EXPECT_TRUE(torch::isfinite(at_opt.grad()).all().item<bool>());
  ReprojCase w = MakeCase(RandomPose(2), 0, false);
  torch::Tensor wp = w.pose_cam_i.clone().requires_grad_(true);
  ReprojectionLoss(wp, w.kp2d, w.R, w.view_mask).backward();
  EXPECT_TRUE(torch::isfinite(wp.grad()).all().item<bool>());
}

TEST(WganLosses, Values) {
  torch::Tensor real = torch::tensor({1.0, 2.0, 3.0}), fake = torch::tensor({0.5, -0.5});
  EXPECT_NEAR(WganCriticLoss(real, fake).item<double>(), 0.0 - 2.0, 1e-7);
  EXPECT_NEAR(WganGeneratorLoss(fake).item<double>(), 0.0, 1e-7);
  EXPECT_NEAR(WganGeneratorLoss(real).item<double>(), -2.0, 1e-7);
}

// ---------------------------------------------------------------- metrics

TEST(Metrics, MpjpeNmpjpePmpjpe) {
  torch::manual_seed(15);
  torch::Tensor t = RandomPose(6);
  // MPJPE hand case: every joint but the root off by 2 cm.
  torch::Tensor off = torch::zeros({6, 17, 3}, torch::kDouble);
  off.narrow(1, 1, 16).select(2, 1).fill_(0.02);
  EXPECT_NEAR(Mpjpe(t + off, t).item<double>(), 0.02 * 16 / 17, 1e-12);
  // N-MPJPE removes a scale, not a rotation.
  EXPECT_LT(NMpjpe(1.3 * t, t).item<double>(), 1e-12);
  EXPECT_GT(Mpjpe(1.3 * t, t).item<double>(), 0.01);
  // P-MPJPE removes a similarity: rotated, scaled and moved predictions align.
  torch::Tensor R = AxisAngleToMatrix(torch::randn({6, 3}, torch::kDouble));
  torch::Tensor p = 0.8 * torch::matmul(t, R) + torch::randn({6, 1, 3}, torch::kDouble);
  EXPECT_LT(PMpjpe(p, t).item<double>(), 1e-10);
  EXPECT_GT(NMpjpe(p, t).item<double>(), 0.01);
  // A mirror image cannot be aligned by a proper rotation (det fix).
  torch::Tensor mirror = t.clone();
  mirror.select(2, 0).neg_();
  const double pm = PMpjpe(mirror, t).item<double>();
  EXPECT_GT(pm, 0.01);
  // Against Eigen's Umeyama on noisy data, sample by sample.
  torch::Tensor noisy = p + 0.03 * torch::randn({6, 17, 3}, torch::kDouble);
  torch::Tensor per = PMpjpePerSample(noisy, t);
  for (int b = 0; b < 6; ++b) {
    Eigen::Matrix<double, 3, Eigen::Dynamic> src(3, 17), dst(3, 17);
    for (int k = 0; k < 17; ++k)
      for (int d = 0; d < 3; ++d) src(d, k) = noisy[b][k][d].item<double>(), dst(d, k) = t[b][k][d].item<double>();
    Eigen::Matrix4d T = Eigen::umeyama(src, dst, true);
    Eigen::Matrix<double, 3, Eigen::Dynamic> aligned =
        (T.topLeftCorner<3, 3>() * src).colwise() + T.topRightCorner<3, 1>();
    const double ref = (aligned - dst).colwise().norm().mean();
    EXPECT_NEAR(per[b].item<double>(), ref, 1e-9) << "sample " << b;
  }
  // Float input gives float output of the same value.
  EXPECT_NEAR(PMpjpe(noisy.to(torch::kFloat), t.to(torch::kFloat)).item<double>(), per.mean().item<double>(), 1e-5);
  // Order: P <= N <= MPJPE-ish on noisy data.
  EXPECT_LE(PMpjpe(noisy, t).item<double>(), NMpjpe(noisy, t).item<double>() + 1e-12);
}

// kMean averages each sample's counted views: with every view of one
// sample equal to the same error, the mean is the sum over the view count.
TEST(ReprojectionLoss, MeanOverViewsDividesBySampleViewCount) {
  torch::manual_seed(4);
  const int64_t B = 3, V = 4, J = 17;
  torch::Tensor pred = torch::randn({B, J, 3}, torch::kDouble);
  torch::Tensor kp = torch::randn({B, V, J, 2}, torch::kDouble);
  torch::Tensor R = torch::eye(3, torch::kDouble).expand({B, V, 3, 3}).clone();
  torch::Tensor mask = torch::ones({B, V}, torch::kDouble);
  mask[1][3] = 0;
  mask[2][0] = 0;
  mask[2][1] = 0;
  const LossParts sum = ReprojectionLossParts(pred, kp, R, mask, {}, ViewReduction::kSum);
  const LossParts mean = ReprojectionLossParts(pred, kp, R, mask, {}, ViewReduction::kMean);
  EXPECT_EQ(sum.count.item<double>(), 3.0);
  EXPECT_EQ(mean.count.item<double>(), 3.0);
  double want = 0;
  for (int64_t b = 0; b < B; ++b) {
    const LossParts one = ReprojectionLossParts(pred.narrow(0, b, 1), kp.narrow(0, b, 1), R.narrow(0, b, 1),
                                                mask.narrow(0, b, 1), {}, ViewReduction::kSum);
    want += one.sum.item<double>() / mask[b].sum().item<double>();
  }
  EXPECT_NEAR(mean.sum.item<double>(), want, 1e-12);
  EXPECT_GT(sum.sum.item<double>(), 2 * mean.sum.item<double>());
}

}  // namespace
}  // namespace tripose
