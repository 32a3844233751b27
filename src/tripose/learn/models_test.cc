#include "tripose/learn/models.h"

#include <cmath>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "tripose/core/error.h"
#include "tripose/learn/camnet.h"
#include "tripose/learn/critic.h"
#include "tripose/learn/losses.h"

namespace tripose {
namespace {

GruLifterOptions SmallGru(int64_t window) {
  GruLifterOptions o;
  o.hidden(24).fc_width(20).window(window);
  return o;
}

TEST(GruLifter, OutputShapeAndWindow) {
  torch::manual_seed(0);
  GruLifter net(SmallGru(9));
  EXPECT_EQ(net->window(), 9);
  torch::Tensor y = net->forward(torch::randn({3, 9, 17, 2}));
  EXPECT_EQ(y.sizes(), (std::vector<int64_t>{3, 17, 3}));
  // The flattened input form gives the same answer.
  torch::Tensor x = torch::randn({2, 9, 17, 2});
  EXPECT_LT((net->forward(x) - net->forward(x.reshape({2, 9, 34}))).abs().max().item<double>(), 1e-6);
  EXPECT_THROW(net->forward(torch::randn({2, 9, 16, 2})), Error);
}

TEST(GruLifter, FullSizeParameterCount) {
  // GRU: per layer 3H(in + H + 2); head: 2H*F + F, 4 blocks F*F + F, F*51 + 51.
  auto net = MakeLifter({LifterKind::kGru, 27, 1024, 2, 0.25});
  const int64_t H = 1024, F = 1000, in = 34;
  const int64_t gru = 3 * H * (in + H + 2) + 3 * H * (H + H + 2);
  const int64_t head = (2 * H * F + F) + 4 * (F * F + F) + (F * 51 + 51);
  EXPECT_EQ(CountParameters(*net), gru + head);
  auto* g = dynamic_cast<GruLifterImpl*>(net.get());
  ASSERT_NE(g, nullptr);
  EXPECT_EQ(g->options().fc_width(), 1000);
  // --hidden 256: the FC width follows the GRU width.
  EXPECT_EQ(ResolveGruOptions({LifterKind::kGru, 27, 256}).fc_width(), 256);
}

TEST(GruLifter, FusedInferenceMatchesTorchGru) {
  torch::manual_seed(1);
  for (int64_t threads : {1, 2}) {
    at::set_num_threads(static_cast<int>(threads));
    for (auto dtype : {torch::kFloat, torch::kDouble}) {
      GruLifterOptions o = SmallGru(7);
      o.hidden(40);  // two parts of 20 units with two threads
      GruLifter net(o);
      net->to(dtype);
      torch::Tensor x = torch::randn({5, 7, 17, 2}, dtype);
      torch::Tensor ref = net->ForwardReference(x).detach();
      torch::Tensor fused;
      {
        c10::InferenceMode guard;
        fused = net->forward(x);
      }
      torch::Tensor fused_nograd;
      {
        torch::NoGradGuard guard;
        fused_nograd = net->forward(x);
      }
      const double tol = dtype == torch::kFloat ? 1e-5 : 1e-12;
      EXPECT_LT((fused - ref).abs().max().item<double>(), tol) << "threads " << threads;
      EXPECT_LT((fused_nograd - ref).abs().max().item<double>(), tol) << "threads " << threads;
    }
  }
}

// The training path (custom autograd GRU layer) gives the outputs and the
// gradients of torch::nn::GRU, for every parameter and the input.
TEST(GruLifter, FusedTrainingGradientsMatchTorchGru) {
  torch::manual_seed(11);
  for (int64_t threads : {1, 2}) {
    at::set_num_threads(static_cast<int>(threads));
    for (auto dtype : {torch::kFloat, torch::kDouble}) {
      GruLifterOptions o = SmallGru(6);
      o.hidden(40).gru_layers(3);
      GruLifter net(o);
      net->to(dtype);
      torch::Tensor x = torch::randn({4, 6, 17, 2}, dtype);
      torch::Tensor target = torch::randn({4, 17, 3}, dtype);
      auto grads = [&](bool reference, torch::Tensor* out, torch::Tensor* dx) {
        net->zero_grad();
        torch::Tensor xi = x.clone().requires_grad_(true);
        torch::Tensor y = reference ? net->ForwardReference(xi) : net->forward(xi);
        ((y - target).pow(2).sum() + y.abs().sum()).backward();
        *out = y.detach();
        *dx = xi.grad().clone();
        std::vector<torch::Tensor> g;
        for (auto& p : net->parameters()) g.push_back(p.grad().clone());
        return g;
      };
      torch::Tensor y_ref, y_fused, dx_ref, dx_fused;
      auto g_ref = grads(true, &y_ref, &dx_ref);
      auto g_fused = grads(false, &y_fused, &dx_fused);
      const double tol = dtype == torch::kFloat ? 2e-4 : 1e-10;
      EXPECT_LT((y_fused - y_ref).abs().max().item<double>(), tol);
      EXPECT_LT((dx_fused - dx_ref).abs().max().item<double>(), tol);
      ASSERT_EQ(g_ref.size(), g_fused.size());
      for (size_t i = 0; i < g_ref.size(); ++i) {
        const double scale = std::max(1.0, g_ref[i].abs().max().item<double>());
        EXPECT_LT((g_fused[i] - g_ref[i]).abs().max().item<double>(), tol * scale)
            << "parameter " << i << " threads " << threads << " dtype " << dtype;
      }
    }
  }
}

TEST(SingleFrame, IsGruWithWindowOne) {
  torch::manual_seed(2);
  auto net = MakeLifter({LifterKind::kSingle, 27, 32});
  EXPECT_EQ(net->window(), 1);
  EXPECT_EQ(net->forward(torch::randn({4, 1, 17, 2})).sizes(), (std::vector<int64_t>{4, 17, 3}));
  // Same parameter count as the temporal model of the same width.
  EXPECT_EQ(CountParameters(*net), CountParameters(*MakeLifter({LifterKind::kGru, 27, 32})));
}

TEST(TcnLifter, ReceptiveFieldIs27AndOneFrameOut) {
  torch::manual_seed(3);
  TcnLifterOptions o;
  o.channels(16).dropout(0.0);
  TcnLifter net(o);
  net->eval();
  EXPECT_EQ(net->receptive_field(), 27);
  EXPECT_EQ(net->window(), 27);
  torch::Tensor x = torch::randn({2, 27, 17, 2});
  torch::Tensor y = net->forward(x);
  EXPECT_EQ(y.sizes(), (std::vector<int64_t>{2, 17, 3}));
  // A sequence of 30 frames gives 4 frames; frame k sees inputs k..k+26 only.
  torch::Tensor seq = torch::randn({1, 30, 17, 2});
  torch::Tensor out = net->ForwardSequence(seq);
  EXPECT_EQ(out.sizes(), (std::vector<int64_t>{1, 4, 17, 3}));
  torch::Tensor seq2 = seq.clone();
  seq2.select(1, 29).add_(1.0);  // touches output 3 only
  torch::Tensor out2 = net->ForwardSequence(seq2);
  EXPECT_LT((out2.narrow(1, 0, 3) - out.narrow(1, 0, 3)).abs().max().item<double>(), 1e-6);
  EXPECT_GT((out2.select(1, 3) - out.select(1, 3)).abs().max().item<double>(), 1e-4);
  torch::Tensor seq3 = seq.clone();
  seq3.select(1, 0).add_(1.0);  // first frame: only output 0
  torch::Tensor out3 = net->ForwardSequence(seq3);
  EXPECT_GT((out3.select(1, 0) - out.select(1, 0)).abs().max().item<double>(), 1e-4);
  EXPECT_LT((out3.narrow(1, 1, 3) - out.narrow(1, 1, 3)).abs().max().item<double>(), 1e-6);
  // forward() on the window equals the sequence output at the centre frame.
  EXPECT_LT((net->forward(seq.narrow(1, 2, 27)) - out.select(1, 2)).abs().max().item<double>(), 1e-5);
  EXPECT_THROW(net->forward(torch::randn({1, 26, 17, 2})), Error);
}

TEST(TcnLifter, FactoryWidthsAndBatchNormMomentum) {
  auto o = ResolveTcnOptions({LifterKind::kTcn, 81, 64});
  EXPECT_EQ(o.filter_widths(), (std::vector<int64_t>{3, 3, 3, 3}));
  EXPECT_THROW(ResolveTcnOptions({LifterKind::kTcn, 25, 64}), Error);
  EXPECT_THROW(ParseLifterKind("lstm", "test"), Error);
  EXPECT_EQ(ParseLifterKind(LifterKindName(LifterKind::kSingle), "test"), LifterKind::kSingle);
  auto net = MakeLifter({LifterKind::kTcn, 27, 32});
  EXPECT_EQ(net->window(), 27);
  auto* tcn = dynamic_cast<TcnLifterImpl*>(net.get());
  ASSERT_NE(tcn, nullptr);
  EXPECT_DOUBLE_EQ(tcn->expand_bn->options.momentum().value(), 0.1);
  EXPECT_EQ(tcn->convs->size(), 4u);  // 2 blocks x (dilated, 1x1)
  EXPECT_EQ(tcn->convs[0]->as<torch::nn::Conv1d>()->options.dilation()->at(0), 3);
  EXPECT_EQ(tcn->convs[2]->as<torch::nn::Conv1d>()->options.dilation()->at(0), 9);
  // Train mode (BN batch stats, dropout) runs and gives the same shape.
  net->train();
  EXPECT_EQ(net->forward(torch::randn({4, 27, 17, 2})).sizes(), (std::vector<int64_t>{4, 17, 3}));
}

// A tiny GRUA fits 16 random samples: MPJPE falls below 2 cm in 300 Adam steps
// (from about 70 cm at the start).
TEST(GruLifter, OverfitsTinySet) {
  torch::manual_seed(4);
  at::set_num_threads(1);
  GruLifterOptions o;
  o.hidden(32).fc_width(64).window(5);
  GruLifter net(o);
  torch::Tensor x = torch::randn({16, 5, 17, 2});
  torch::Tensor y = 0.3 * torch::randn({16, 17, 3});
  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(3e-3));
  double first = 0, last = 0;
  for (int step = 0; step < 300; ++step) {
    opt.zero_grad();
    torch::Tensor loss = TriangulationLoss(net->forward(x), y);
    loss.backward();
    opt.step();
    if (step == 0) first = loss.item<double>();
    last = loss.item<double>();
  }
  EXPECT_GT(first, 0.2);
  EXPECT_LT(last, 0.02) << "first " << first;
}

TEST(TcnLifter, OverfitsTinySet) {
  torch::manual_seed(5);
  at::set_num_threads(1);
  TcnLifterOptions o;
  o.filter_widths({3, 3}).channels(32).dropout(0.0);
  TcnLifter net(o);
  torch::Tensor x = torch::randn({16, 9, 17, 2});
  torch::Tensor y = 0.3 * torch::randn({16, 17, 3});
  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(3e-3));
  double first = 0, last = 0;
  for (int step = 0; step < 300; ++step) {
    opt.zero_grad();
    torch::Tensor loss = TriangulationLoss(net->forward(x), y);
    loss.backward();
    opt.step();
    if (step == 0) first = loss.item<double>();
    last = loss.item<double>();
  }
  net->eval();  // with running BN statistics, still close
  const double eval_loss = TriangulationLoss(net->forward(x), y).item<double>();
  EXPECT_GT(first, 0.2);
  EXPECT_LT(last, 0.02) << "first " << first;
  EXPECT_LT(eval_loss, 0.1);
}

// ---------------------------------------------------------------- camnet

Eigen::Matrix3d ToEigen(const torch::Tensor& R) {
  auto a = R.to(torch::kDouble).contiguous();
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = a[r][c].item<double>();
  return m;
}

TEST(AxisAngleToMatrix, OrthonormalAndMatchesRodrigues) {
  torch::manual_seed(6);
  torch::Tensor w = torch::randn({64, 3}, torch::kDouble) * 1.5;
  w[0] = torch::zeros({3}, torch::kDouble);
  w[1] = torch::tensor({1e-5, -2e-5, 3e-6}, torch::kDouble);  // series branch
  w[2] = torch::tensor({0.0, 0.0, M_PI - 1e-3}, torch::kDouble);
  torch::Tensor R = AxisAngleToMatrix(w);
  ASSERT_EQ(R.sizes(), (std::vector<int64_t>{64, 3, 3}));
  torch::Tensor I = torch::eye(3, torch::kDouble).expand({64, 3, 3});
  EXPECT_LT((torch::bmm(R.transpose(1, 2), R) - I).abs().max().item<double>(), 1e-12);
  EXPECT_LT((at::linalg_det(R) - 1.0).abs().max().item<double>(), 1e-12);
  for (int b = 0; b < 64; ++b) {
    Eigen::Vector3d v(w[b][0].item<double>(), w[b][1].item<double>(), w[b][2].item<double>());
    Eigen::Matrix3d ref =
        v.norm() > 0 ? Eigen::AngleAxisd(v.norm(), v.normalized()).toRotationMatrix() : Eigen::Matrix3d::Identity();
    EXPECT_LT((ToEigen(R[b]) - ref).cwiseAbs().maxCoeff(), 1e-12) << "b " << b;
  }
  // float works too
  torch::Tensor Rf = AxisAngleToMatrix(w.to(torch::kFloat));
  EXPECT_LT((Rf.to(torch::kDouble) - R).abs().max().item<double>(), 1e-6);
}

TEST(AxisAngleToMatrix, GradientMatchesFiniteDifferences) {
  torch::manual_seed(7);
  torch::Tensor w0 = torch::randn({4, 3}, torch::kDouble) * 0.8;
  w0[0] = torch::zeros({3}, torch::kDouble);                   // gradient at the identity
  w0[1] = torch::tensor({3e-4, 1e-4, -2e-4}, torch::kDouble);  // inside the series branch
  torch::Tensor coeff = torch::randn({4, 3, 3}, torch::kDouble);
  torch::Tensor w = w0.clone().requires_grad_(true);
  (AxisAngleToMatrix(w) * coeff).sum().backward();
  torch::Tensor g = w.grad();
  const double h = 1e-6;
  double worst = 0;
  for (int b = 0; b < 4; ++b)
    for (int k = 0; k < 3; ++k) {
      torch::Tensor wp = w0.clone(), wm = w0.clone();
      wp[b][k] += h;
      wm[b][k] -= h;
      const double fd = ((AxisAngleToMatrix(wp) * coeff).sum().item<double>() -
                         (AxisAngleToMatrix(wm) * coeff).sum().item<double>()) /
                        (2 * h);
      worst = std::max(worst, std::abs(fd - g[b][k].item<double>()));
    }
  EXPECT_LT(worst, 1e-7);
  EXPECT_TRUE(torch::isfinite(g).all().item<bool>());
}

TEST(CamNet, StartsAtIdentityAndLearns) {
  torch::manual_seed(8);
  CamNetOptions o;
  o.hidden(16).fc_width(16);
  CamNet net(o);
  torch::Tensor wi = torch::randn({3, 9, 17, 2}), wj = torch::randn({3, 9, 17, 2});
  torch::Tensor x = CamNetImpl::ConcatViews(wi, wj);
  EXPECT_EQ(x.sizes(), (std::vector<int64_t>{3, 9, 17, 4}));
  torch::Tensor dR = net->forward(x);
  ASSERT_EQ(dR.sizes(), (std::vector<int64_t>{3, 3, 3}));
  EXPECT_LT((dR - torch::eye(3).expand({3, 3, 3})).abs().max().item<double>(), 1e-7);
  // Gradient reaches the zero-initialised last layer, so training moves dR.
  torch::Tensor target = AxisAngleToMatrix(torch::tensor({{0.05, -0.02, 0.03}}).expand({3, 3}));
  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(1e-2));
  double first = 0, last = 0;
  for (int s = 0; s < 60; ++s) {
    opt.zero_grad();
    torch::Tensor loss = (net->forward(x) - target).pow(2).sum();
    loss.backward();
    opt.step();
    if (s == 0) first = loss.item<double>();
    last = loss.item<double>();
  }
  EXPECT_GT(first, 1e-3);
  EXPECT_LT(last, 0.05 * first);
  // Any output is a rotation.
  torch::Tensor R = net->forward(torch::randn({5, 9, 68}) * 10);
  EXPECT_LT((torch::bmm(R.transpose(1, 2), R) - torch::eye(3).expand({5, 3, 3})).abs().max().item<double>(), 1e-5);
}

// ---------------------------------------------------------------- critic

TEST(Critic, ShapeAndWeightClipping) {
  torch::manual_seed(9);
  CriticOptions o;
  o.hidden(16);
  Critic critic(o);
  torch::Tensor s = critic->forward(torch::randn({6, 27, 17, 3}));
  EXPECT_EQ(s.sizes(), (std::vector<int64_t>{6}));
  EXPECT_EQ(critic->forward(torch::randn({6, 27, 51})).sizes(), (std::vector<int64_t>{6}));
  {
    torch::NoGradGuard g;
    for (auto& p : critic->parameters()) p.normal_(0.0, 1.0);
  }
  double before = 0;
  for (auto& p : critic->parameters()) before = std::max(before, p.abs().max().item<double>());
  ASSERT_GT(before, 0.5);
  critic->ClipWeights(0.01);
  double after = 0;
  for (auto& p : critic->parameters()) after = std::max(after, p.abs().max().item<double>());
  EXPECT_LE(after, 0.01 + 1e-9);
  EXPECT_GE(after, 0.01 - 1e-9);  // the clamp bites (values were larger)
  EXPECT_THROW(critic->ClipWeights(0.0), Error);
}

// The root-centred input does not depend on where the person is in the
// image or how large; the width input does. A missing root falls back to
// the mean of the frame's detected joints; missing joints stay 0; the
// confidence channel is the confidence where detected, else 0.
TEST(LifterInput, RootNormIgnoresImagePositionAndSize) {
  torch::manual_seed(3);
  const int64_t B = 4, T = 5, J = 17;
  torch::Tensor xy = 0.3 * torch::randn({B, T, J, 2});
  torch::Tensor conf = 0.5 + 0.5 * torch::rand({B, T, J});
  conf[0][2][0] = 0;   // root missing in one frame
  conf[1][1][7] = 0;   // a missing joint
  xy = xy * (conf > 0).unsqueeze(-1);
  LifterSpec root, width;
  width.input = LifterInputNorm::kWidth;
  root.confidence = true;
  torch::Tensor moved = (xy * 1.7 + torch::tensor({0.3f, -0.2f})) * (conf > 0).unsqueeze(-1);
  const torch::Tensor a = LifterInput(xy, conf, root), b = LifterInput(moved, conf, root);
  ASSERT_EQ(a.sizes(), (std::vector<int64_t>{B, T, J, 3}));
  EXPECT_TRUE(torch::allclose(a, b, 1e-4, 1e-5)) << (a - b).abs().max().item<double>();
  EXPECT_FALSE(torch::allclose(LifterInput(xy, conf, width), LifterInput(moved, conf, width), 1e-3, 1e-3));
  // Unit RMS size per window, roots at the origin, missing joints at 0.
  const torch::Tensor m = (conf > 0).to(torch::kFloat32);
  for (int64_t n = 0; n < B; ++n) {
    const double rms = std::sqrt((a[n].narrow(2, 0, 2).pow(2).sum() / m[n].sum()).item<double>());
    EXPECT_NEAR(rms, 1.0, 1e-4);
  }
  EXPECT_NEAR(a[1][1][7].abs().sum().item<double>(), 0.0, 1e-7);
  // Per-frame scale: every frame has unit RMS size, and a frame's input does
  // not depend on the other frames of the window.
  LifterSpec per_frame;
  per_frame.input = LifterInputNorm::kFrame;
  const torch::Tensor fa = LifterInput(xy, conf, per_frame);
  EXPECT_TRUE(torch::allclose(fa, LifterInput(moved, conf, per_frame), 1e-4, 1e-5));
  for (int64_t t = 0; t < T; ++t) {
    const double rms = std::sqrt((fa[3][t].pow(2).sum() / m[3][t].sum()).item<double>());
    EXPECT_NEAR(rms, 1.0, 1e-4);
  }
  torch::Tensor other = xy.clone();
  other.narrow(1, 1, T - 1).mul_(3.0);
  EXPECT_TRUE(torch::allclose(LifterInput(other, conf, per_frame)[0][0], fa[0][0], 1e-5, 1e-6));
  EXPECT_FALSE(torch::allclose(LifterInput(other, conf, root)[0][0], a[0][0], 1e-3, 1e-3));
  EXPECT_NEAR(a[0][0][0].narrow(0, 0, 2).abs().sum().item<double>(), 0.0, 1e-6);
  const torch::Tensor frame = a[0][2].narrow(1, 0, 2);  // root missing: centred on the detected joints' mean
  EXPECT_NEAR(frame.narrow(0, 1, J - 1).mean(0).abs().sum().item<double>(), 0.0, 1e-5);
  EXPECT_NEAR(a[1][1][7][2].item<double>(), 0.0, 0.0);
  EXPECT_NEAR(a[2][3][5][2].item<double>(), conf[2][3][5].item<double>(), 1e-7);
  // The FC width is its own option (the paper's 1000 whatever the GRU).
  LifterSpec s;
  s.hidden = 64;
  EXPECT_EQ(ResolveGruOptions(s).fc_width(), 64);
  s.fc_width = 1000;
  EXPECT_EQ(ResolveGruOptions(s).fc_width(), 1000);
  s.confidence = true;
  EXPECT_EQ(ResolveGruOptions(s).input_channels(), 3);
}

}  // namespace
}  // namespace tripose
