#include "tripose/learn/trainer.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <random>
#include <sstream>

#include <torch/torch.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/skeleton.h"
#include "tripose/io/cameras_file.h"
#include "tripose/learn/critic.h"
#include "tripose/learn/losses.h"
#include "tripose/learn/tiny_capture_testing.h"

namespace tripose {
namespace {

namespace fs = std::filesystem;

class TrainerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = "/tmp/tripose_trainer_test_" + std::to_string(::getpid());
    fs::remove_all(root_);
    paths_ = testing::WriteTinyCapture(root_);
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }

  static WindowDatasetOptions DataOptions(std::vector<std::string> seqs, int64_t window = 9) {
    WindowDatasetOptions d;
    d.capture_dir = paths_.capture;
    d.sequences = std::move(seqs);
    d.window = window;
    d.triangulation_dir = paths_.triangulation;
    d.cameras_file = paths_.cameras;
    return d;
  }

  // Sequence s0's samples with all 17 joints triangulated, and every third of them.
  static WindowDatasetOptions CompleteTargets() {
    WindowDatasetOptions dopt = DataOptions({"s0"});
    dopt.filter = SampleFilter::kValidTarget;
    dopt.min_valid_joints = 17;
    return dopt;
  }
  static std::vector<int64_t> EveryThird(const WindowDataset& d) {
    std::vector<int64_t> idx;
    for (int64_t k = 0; k < d.size(); k += 3) idx.push_back(k);
    return idx;
  }

  static TrainOptions TinyOptions(const std::string& out, const std::string& mode = "mv") {
    TrainOptions o;
    o.mode = ParseTrainMode(mode);
    o.model.kind = LifterKind::kGru;
    o.model.window = 9;
    o.model.hidden = 32;
    o.model.num_blocks = 1;
    o.epochs = 2;
    o.batch = 32;
    o.seed = 5;
    o.threads = 1;
    o.out_dir = JoinPath(root_, out);
    o.progress.style = ProgressOptions::Style::kSilent;
    o.log_every = 2;
    return o;
  }

  static std::vector<torch::Tensor> Params(const std::string& model_dir, const std::string& which = "last") {
    LoadedLifter l = LoadLifter(model_dir, which);
    std::vector<torch::Tensor> p;
    for (const auto& t : l.model->parameters()) p.push_back(t.detach().clone());
    for (const auto& t : l.model->buffers()) p.push_back(t.detach().clone());
    return p;
  }

  static void ExpectSameParams(const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b) {
    ASSERT_EQ(a.size(), b.size());
    for (size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(torch::equal(a[i], b[i])) << "parameter " << i << " differs";
  }

  static std::string root_;
  static testing::TinyCapturePaths paths_;
};

std::string TrainerTest::root_;
testing::TinyCapturePaths TrainerTest::paths_;

// ---------------------------------------------------------------------------
// Dataset

TEST_F(TrainerTest, NormalisationByImageWidthKeepsAspect) {
  JointArray kp(1);
  for (int j = 0; j < kNumJoints; ++j) {
    kp(0, j, 0) = 320;
    kp(0, j, 1) = 240;
    kp(0, j, 2) = 1;
  }
  kp(0, 1, 0) = 640;
  kp(0, 1, 1) = 480;
  kp(0, 2, 0) = 0;
  kp(0, 2, 1) = 0;
  kp(0, 3, 2) = 0;  // missing
  std::vector<float> xy, mask;
  NormalizeKeypoints(kp, 640, 480, &xy, &mask);
  EXPECT_FLOAT_EQ(xy[0], 0.f);
  EXPECT_FLOAT_EQ(xy[1], 0.f);
  EXPECT_FLOAT_EQ(xy[2], 1.f);
  EXPECT_FLOAT_EQ(xy[3], 0.75f);  // y scaled by the same 2/w: aspect kept
  EXPECT_FLOAT_EQ(xy[4], -1.f);
  EXPECT_FLOAT_EQ(xy[5], -0.75f);
  EXPECT_FLOAT_EQ(xy[6], 0.f);
  EXPECT_FLOAT_EQ(mask[3], 0.f);
  EXPECT_FLOAT_EQ(mask[0], 1.f);
}

TEST_F(TrainerTest, DatasetBatchShapesPaddingTargetsAndRotations) {
  WindowDatasetOptions dopt = DataOptions({"s0", "s1"});
  WindowDataset d(dopt);
  EXPECT_FALSE(d.has_ground_truth());
  EXPECT_TRUE(d.has_rotations());
  EXPECT_EQ(d.num_views(), 3);
  EXPECT_GT(d.size(), 200);
  EXPECT_LE(d.size(), 240);
  // Sample 0 is (s0, cam0, frame 0): the window is edge padded.
  ASSERT_EQ(d.sample(0).frame, 0);
  WindowBatch b = d.Batch({0, 5});
  EXPECT_EQ(b.kp2d.sizes(), (std::vector<int64_t>{2, 9, 17, 2}));
  EXPECT_EQ(b.views2d.sizes(), (std::vector<int64_t>{2, 3, 17, 2}));
  EXPECT_EQ(b.rot_i_to_v.sizes(), (std::vector<int64_t>{2, 3, 3, 3}));
  EXPECT_EQ(b.target3d.sizes(), (std::vector<int64_t>{2, 17, 3}));
  EXPECT_FALSE(b.gt3d.defined());
  for (int t = 0; t < 4; ++t) EXPECT_TRUE(torch::equal(b.kp2d[0][t], b.kp2d[0][4])) << "frame " << t;
  EXPECT_FALSE(torch::equal(b.kp2d[0][5], b.kp2d[0][4]));
  // The centre frame of the window equals the view's centre-frame 2D.
  EXPECT_TRUE(torch::equal(b.kp2d[0][4], b.views2d[0][0]));
  // Root-relative target.
  EXPECT_NEAR(b.target3d[1][0].abs().sum().item<double>(), 0.0, 1e-9);
  // Rotations: R_v R_i^T from the rig, identity for v == i.
  const RigFile rig = ReadCamerasFile(paths_.cameras);
  const Eigen::Matrix3d R01 = rig.cameras[1].cam_from_world_R * rig.cameras[0].cam_from_world_R.transpose();
  for (int a = 0; a < 3; ++a)
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(b.rot_i_to_v[0][1][a][c].item<double>(), R01(a, c), 1e-6);
      EXPECT_NEAR(b.rot_i_to_v[0][0][a][c].item<double>(), a == c ? 1.0 : 0.0, 1e-7);
    }
}

TEST_F(TrainerTest, ReprojectionOfTheTrueposeIsSmallWithTheRigRotations) {
  // Checks the rotation convention end to end: the triangulated pose of
  // camera i, rotated with R_{i->v}, matches view v's 2D far better than
  // the same pose with a wrong (transposed) rotation.
  WindowDataset d(CompleteTargets());
  const std::vector<int64_t> idx = EveryThird(d);
  WindowBatch b = d.Batch(idx);
  const double good =
      ReprojectionLoss(b.target3d, b.views2d, b.rot_i_to_v, b.view_present, b.views_mask).item<double>();
  const double wrong =
      ReprojectionLoss(b.target3d, b.views2d, b.rot_i_to_v.transpose(2, 3), b.view_present, b.views_mask)
          .item<double>();
  EXPECT_LT(good, 0.25 * wrong) << "good " << good << " wrong " << wrong;
  EXPECT_LT(good / 3.0, 0.05);  // per view, unit-normalised poses
}

// The augmentation is the same world seen differently: mirroring (with the
// mirrored cameras M R M) and rolling camera i (R_{i->v} Rz^T) leave L_R of
// the triangulated pose unchanged to float precision, and camera i's window
// stays its own centre view. Dropping the rotation update breaks it.
TEST_F(TrainerTest, AugmentationKeepsTheMultiViewGeometry) {
  WindowDataset d(CompleteTargets());
  const std::vector<int64_t> idx = EveryThird(d);
  const WindowBatch b = d.Batch(idx);
  auto lr = [](const WindowBatch& x, const torch::Tensor& rot) {
    return ReprojectionLoss(x.target3d, x.views2d, rot, x.view_present, x.views_mask).item<double>();
  };
  const double before = lr(b, b.rot_i_to_v);
  AugmentOptions a;
  a.flip_prob = 0.5;
  a.rotate_deg = 40;
  WindowBatch aug = d.Batch(idx);
  AugmentBatch(&aug, a, 123);
  const double after = lr(aug, aug.rot_i_to_v);
  EXPECT_NEAR(after, before, 1e-5 + 1e-4 * before) << "before " << before << " after " << after;
  EXPECT_GT(lr(aug, b.rot_i_to_v), before + 0.05) << "the rotations must follow the augmentation";
  // Something changed, consistently: the window's centre frame is camera i's view.
  EXPECT_GT((aug.kp2d - b.kp2d).abs().max().item<double>(), 0.01);
  const int64_t B = b.size(), h = d.window() / 2;
  for (int64_t n = 0; n < B; ++n) {
    const int64_t i = aug.view_index[n].item<int64_t>();
    EXPECT_TRUE(torch::allclose(aug.kp2d[n][h], aug.views2d[n][i], 1e-5, 1e-6)) << "sample " << n;
  }
  // Lengths are kept (a rotation or mirror of the targets), and left/right
  // joints are exchanged under the mirror: some sample is flipped.
  EXPECT_TRUE(torch::allclose(aug.target3d.norm(2, -1).sum(-1), b.target3d.norm(2, -1).sum(-1), 1e-4, 1e-5));
  // Depth (z) is untouched by the roll: each sample's joint depths are the
  // original ones (kept) or those of the other side (mirrored).
  int flipped = 0;
  for (int64_t n = 0; n < B; ++n) {
    EXPECT_NEAR(torch::det(aug.rot_i_to_v[n]).min().item<double>(), 1.0, 1e-5);
    const int64_t i = aug.view_index[n].item<int64_t>();
    EXPECT_TRUE(torch::allclose(aug.rot_i_to_v[n][i], torch::eye(3), 1e-6, 1e-6));
    const torch::Tensor z = aug.target3d[n].select(1, 2), z0 = b.target3d[n].select(1, 2);
    const bool kept = torch::allclose(z, z0, 1e-5, 1e-6);
    bool mirrored = true;
    for (auto [l, r] : H36mLeftRightPairs())
      mirrored = mirrored && std::abs(z[l].item<double>() - z0[r].item<double>()) < 1e-5 &&
                 std::abs(z[r].item<double>() - z0[l].item<double>()) < 1e-5;
    EXPECT_TRUE(kept != mirrored) << "sample " << n;
    flipped += mirrored;
  }
  EXPECT_GT(flipped, 0);
  EXPECT_LT(flipped, B);
  // The same seed draws the same augmentation, and a data-parallel shard
  // (its first sample's place in the batch given) draws that of one process.
  WindowBatch again = d.Batch(idx);
  AugmentBatch(&again, a, 123);
  EXPECT_TRUE(torch::equal(again.kp2d, aug.kp2d));
  const std::vector<int64_t> tail(idx.begin() + 5, idx.end());
  WindowBatch shard = d.Batch(tail);
  AugmentBatch(&shard, a, 123, 5);
  EXPECT_TRUE(torch::equal(shard.kp2d, aug.kp2d.narrow(0, 5, B - 5)));
  EXPECT_TRUE(torch::equal(shard.rot_i_to_v, aug.rot_i_to_v.narrow(0, 5, B - 5)));
}

// Playback-speed augmentation: window frame t shows sequence frame
// centre + speed (t - h), interpolated between frames and clamped; the
// centre frame and its targets stay; speed 1 is the plain batch.
TEST_F(TrainerTest, PlaybackSpeedReplaysTheWindowAroundItsCentre) {
  WindowDataset d(DataOptions({"s0"}));
  const int64_t T = d.window(), h = T / 2;
  // Camera 0's samples by frame, to read the 2D of any frame (a sample's
  // centre-frame window row is that frame's 2D).
  std::map<int64_t, int64_t> by_frame;
  int64_t frames = 0;
  for (int64_t k = 0; k < d.size(); ++k)
    if (d.sample(k).camera == 0) {
      by_frame[d.sample(k).frame] = k;
      frames = std::max(frames, d.sample(k).frame + 1);
    }
  ASSERT_GE(frames, 30);
  auto frame2d = [&](int64_t f) {
    const WindowBatch one = d.Batch({by_frame.at(f)});
    return std::make_pair(one.kp2d[0][h], one.kp2d_mask[0][h]);
  };
  const int64_t centre = frames / 2, k = by_frame.at(centre);
  const WindowBatch plain = d.Batch({k});
  const WindowBatch one = d.Batch({k}, {1.0});
  EXPECT_TRUE(torch::equal(one.kp2d, plain.kp2d));
  EXPECT_TRUE(torch::equal(one.kp2d_mask, plain.kp2d_mask));
  EXPECT_TRUE(torch::equal(one.kp2d_conf, plain.kp2d_conf));
  // Twice as fast: every other frame, exactly.
  const WindowBatch fast = d.Batch({k}, {2.0});
  for (int64_t t = 0; t < T; ++t) {
    const auto [xy, m] = frame2d(centre + 2 * (t - h));
    EXPECT_TRUE(torch::equal(fast.kp2d[0][t], xy)) << "t " << t;
    EXPECT_TRUE(torch::equal(fast.kp2d_mask[0][t], m)) << "t " << t;
  }
  EXPECT_FALSE(torch::equal(fast.kp2d, plain.kp2d));
  // 1.5x: window frame h+1 is half-way between frames centre+1 and centre+2
  // (where both have the joint), h+2 is frame centre+3.
  const WindowBatch mid = d.Batch({k}, {1.5});
  const auto [a, ma] = frame2d(centre + 1);
  const auto [c, mc] = frame2d(centre + 2);
  const torch::Tensor both = (ma * mc).unsqueeze(-1);
  ASSERT_GT(both.sum().item<double>(), 10);
  EXPECT_TRUE(torch::allclose(mid.kp2d[0][h + 1] * both, 0.5 * (a + c) * both, 1e-6, 1e-7));
  EXPECT_TRUE(torch::equal(mid.kp2d[0][h + 2], frame2d(centre + 3).first));
  // The centre frame, the targets, the views and the rotations are the plain batch's.
  for (const WindowBatch* x : {&fast, &mid}) {
    EXPECT_TRUE(torch::equal(x->kp2d[0][h], plain.kp2d[0][h]));
    EXPECT_TRUE(torch::equal(x->target3d, plain.target3d));
    EXPECT_TRUE(torch::equal(x->views2d, plain.views2d));
    EXPECT_TRUE(torch::equal(x->rot_i_to_v, plain.rot_i_to_v));
  }
  // Slowed down near the start: clamped to frame 0.
  const WindowBatch slow = d.Batch({by_frame.at(1)}, {0.5});
  EXPECT_TRUE(torch::equal(slow.kp2d[0][0], frame2d(0).first));  // 1 - 0.5 * 4 < 0
  EXPECT_TRUE(torch::equal(slow.kp2d[0][h + 2], frame2d(2).first));
  // Refused: a speed outside (0, 10], or not one per sample.
  EXPECT_THROW(d.Batch({k}, {0.0}), Error);
  EXPECT_THROW(d.Batch({k}, {11.0}), Error);
  EXPECT_THROW(d.Batch({k, k}, {1.5}), Error);

  // The draws: off at 1; log-uniform in [1/s, s]; deterministic; a shard
  // draws what its slice of the whole batch would.
  AugmentOptions o;
  EXPECT_TRUE(PlaybackSpeeds(o, 7, 64).empty());
  o.speed = 1.5;
  const std::vector<double> s = PlaybackSpeeds(o, 7, 2000);
  ASSERT_EQ(s.size(), 2000u);
  int below = 0;
  for (double v : s) {
    EXPECT_GE(v, 1 / 1.5 - 1e-12);
    EXPECT_LE(v, 1.5 + 1e-12);
    below += v < 1;
  }
  EXPECT_NEAR(below, 1000, 120);  // log-uniform: as many slower as faster
  EXPECT_LT(*std::min_element(s.begin(), s.end()), 1 / 1.5 * 1.02);
  EXPECT_GT(*std::max_element(s.begin(), s.end()), 1.5 / 1.02);
  EXPECT_EQ(PlaybackSpeeds(o, 7, 2000), s);
  const std::vector<double> shard = PlaybackSpeeds(o, 7, 10, 5);
  EXPECT_TRUE(std::equal(shard.begin(), shard.end(), s.begin() + 5));
  o.speed = 0.9;
  EXPECT_THROW(PlaybackSpeeds(o, 7, 4), Error);
}

// Options files of earlier versions (without the input, L_R and augmentation
// keys) load as they were trained, and resume only with those values.
TEST_F(TrainerTest, OptionsOfEarlierVersionsLoadAsTheyWereTrained) {
  TrainOptions o = TinyOptions("legacy");
  Json old = o.ToJson();
  old["model"].erase("fc_width");
  old["model"].erase("input");
  old["model"].erase("confidence");
  old.erase("reproj_views");
  old.erase("reproj_joint_weights");
  old.erase("augment");
  const TrainOptions back = TrainOptions::FromJson(old, "old options.json");
  EXPECT_EQ(back.model.input, LifterInputNorm::kWidth);
  EXPECT_EQ(back.model.fc_width, 0);
  EXPECT_FALSE(back.model.confidence);
  EXPECT_EQ(back.reproj_views, ReprojViews::kAll);
  EXPECT_EQ(back.reproj_joint_weights, ReprojJointWeights::kBinary);
  EXPECT_EQ(back.augment.flip_prob, 0.0);
  EXPECT_EQ(back.augment.rotate_deg, 0.0);
  EXPECT_EQ(back.augment.speed, 1.0);
  EXPECT_EQ(ResumeMismatch(old, back), "");
  // A run from before the playback-speed augmentation (augment without speed).
  Json before_speed = o.ToJson();
  before_speed["augment"].erase("speed");
  const TrainOptions no_speed = TrainOptions::FromJson(before_speed, "options.json");
  EXPECT_EQ(no_speed.augment.speed, 1.0);
  EXPECT_EQ(no_speed.augment.rotate_deg, o.augment.rotate_deg);
  EXPECT_EQ(ResumeMismatch(before_speed, no_speed), "");
  EXPECT_NE(ResumeMismatch(old, o), "");  // today's defaults are another run
  // New runs default to the root-centred input, L_R over the other views, augmentation.
  EXPECT_EQ(o.model.input, LifterInputNorm::kRoot);
  EXPECT_EQ(o.reproj_views, ReprojViews::kOthers);
  EXPECT_GT(o.augment.flip_prob, 0.0);
}

TEST_F(TrainerTest, FiltersAndGroundTruthOnlyWhenAsked) {
  WindowDatasetOptions dopt = DataOptions({"s2"});
  dopt.load_ground_truth = true;
  dopt.filter = SampleFilter::kValidGroundTruth;
  WindowDataset d(dopt);
  EXPECT_TRUE(d.has_ground_truth());
  WindowBatch b = d.Batch({0});
  ASSERT_TRUE(b.gt3d.defined());
  EXPECT_EQ(b.gt_mask.sum().item<double>(), 17.0);
  // The triangulation is the truth plus ~5 mm noise per coordinate.
  const double err = ((b.gt3d - b.target3d) * b.target_mask.unsqueeze(-1)).norm(2, -1).sum().item<double>() /
                     b.target_mask.sum().item<double>();
  EXPECT_LT(err, 0.03);
  float ref[kNumJoints * 3];
  d.ReferencePose(0, ref);
  EXPECT_FLOAT_EQ(ref[3], b.gt3d[0][1][0].item<float>());

  WindowDatasetOptions bad = DataOptions({"nope"});
  try {
    WindowDataset x(bad);
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no sequence 'nope'"), std::string::npos) << e.what();
  }
}

TEST(DataOrder, DeterministicPermutationsPerEpoch) {
  DataOrder a(3, 100), b(3, 100), c(4, 100);
  const auto e0 = a.Epoch(0);
  EXPECT_EQ(e0, b.Epoch(0));
  EXPECT_NE(e0, a.Epoch(1));
  EXPECT_NE(e0, c.Epoch(0));
  std::vector<int64_t> sorted = e0;
  std::sort(sorted.begin(), sorted.end());
  for (int64_t i = 0; i < 100; ++i) EXPECT_EQ(sorted[i], i);
}

// ---------------------------------------------------------------------------
// Training

TEST_F(TrainerTest, TwoRunsAreIdentical) {
  WindowDataset train(DataOptions({"s0", "s1"}));
  WindowDatasetOptions vopt = DataOptions({"s2"});
  vopt.load_ground_truth = true;
  vopt.filter = SampleFilter::kValidGroundTruth;
  WindowDataset val(vopt);
  TrainInputs in{&train, &val, nullptr, Json::object()};
  TrainResult a = Train(TinyOptions("det_a"), in);
  TrainResult b = Train(TinyOptions("det_b"), in);
  ASSERT_EQ(a.step_losses.size(), b.step_losses.size());
  ASSERT_GT(a.step_losses.size(), 10u);
  for (size_t i = 0; i < a.step_losses.size(); ++i) EXPECT_EQ(a.step_losses[i], b.step_losses[i]) << "step " << i;
  ExpectSameParams(Params(JoinPath(root_, "det_a")), Params(JoinPath(root_, "det_b")));
  EXPECT_EQ(a.val_reference, "ground_truth");
  EXPECT_TRUE(std::isfinite(a.best_val_mpjpe_mm));
  EXPECT_GT(a.best_val_mpjpe_mm, 0);
  // A different seed gives a different run.
  TrainOptions o = TinyOptions("det_c");
  o.seed = 6;
  TrainResult c = Train(o, in);
  EXPECT_NE(a.step_losses[0], c.step_losses[0]);
  // The model directory holds what it should.
  for (const char* f : {"options.json", "last.pt", "best.pt", "metrics.jsonl", "last.prev.pt"})
    EXPECT_TRUE(PathExists(JoinPath(JoinPath(root_, "det_a"), f))) << f;
  const Json opts = ReadJsonFile(JoinPath(JoinPath(root_, "det_a"), "options.json"));
  EXPECT_EQ(opts["train"]["model"]["hidden"], 32);
  EXPECT_EQ(opts["val_reference"], "ground_truth");
  std::ifstream metrics(JoinPath(JoinPath(root_, "det_a"), "metrics.jsonl"));
  int epochs = 0, steps = 0;
  std::string line;
  while (std::getline(metrics, line)) {
    const Json j = Json::parse(line);
    if (j["kind"] == "epoch") {
      ++epochs;
      EXPECT_EQ(j["val"]["reference"], "ground_truth");
      EXPECT_GT(j["val"]["p_mpjpe_mm"].get<double>(), 0);
    } else {
      ++steps;
    }
  }
  EXPECT_EQ(epochs, 2);
  EXPECT_EQ(steps, static_cast<int>(a.global_step / 2));
}

TEST_F(TrainerTest, ResumeAtAnEpochBoundaryContinuesExactly) {
  WindowDataset train(DataOptions({"s0", "s1"}));
  WindowDataset val(DataOptions({"s2"}));  // validation against the triangulation
  TrainInputs in{&train, &val, nullptr, Json::object()};
  TrainResult full = Train(TinyOptions("full"), in);
  EXPECT_EQ(full.val_reference, "triangulation");

  TrainOptions first = TinyOptions("split");
  first.epochs = 1;
  TrainResult one = Train(first, in);
  EXPECT_EQ(one.epochs_completed, 1);
  TrainOptions second = TinyOptions("split");
  second.resume = true;
  TrainResult two = Train(second, in);
  EXPECT_TRUE(two.resumed);
  EXPECT_EQ(two.epochs_completed, 2);

  std::vector<double> joined = one.step_losses;
  joined.insert(joined.end(), two.step_losses.begin(), two.step_losses.end());
  ASSERT_EQ(joined.size(), full.step_losses.size());
  for (size_t i = 0; i < joined.size(); ++i) EXPECT_EQ(joined[i], full.step_losses[i]) << "step " << i;
  ExpectSameParams(Params(JoinPath(root_, "full")), Params(JoinPath(root_, "split")));
  EXPECT_EQ(full.best_val_mpjpe_mm, two.best_val_mpjpe_mm);
  EXPECT_EQ(full.best_epoch, two.best_epoch);
}

TEST_F(TrainerTest, StopFlagMidEpochWritesALoadableCheckpointAndResumesExactly) {
  // TCN (dropout draws from the torch generator) and a mid-epoch stop: the
  // resumed run must continue with the same data order and random state.
  WindowDataset train(DataOptions({"s0", "s1"}));
  TrainInputs in{&train, nullptr, nullptr, Json::object()};
  TrainOptions base = TinyOptions("tcn_full", "mv-triang");
  base.model.kind = LifterKind::kTcn;
  base.batch = 24;
  TrainResult full = Train(base, in);

  TrainOptions a = base;
  a.out_dir = JoinPath(root_, "tcn_split");
  TrainHooks hooks;
  hooks.on_step = [](int64_t step, double) {
    return step == 4 ? TrainCallbackReturn::kStop : TrainCallbackReturn::kContinue;
  };
  TrainResult stopped = Train(a, in, hooks);
  EXPECT_TRUE(stopped.interrupted);
  EXPECT_EQ(stopped.global_step, 4);
  const CheckpointInfo info = ReadCheckpointInfo(JoinPath(a.out_dir, "last.pt"));
  EXPECT_EQ(info.global_step, 4);
  EXPECT_EQ(info.epoch, 0);
  EXPECT_EQ(info.step_in_epoch, 4);
  LoadedLifter loaded = LoadLifter(a.out_dir);  // no best.pt: falls back to last.pt
  EXPECT_EQ(loaded.options.model.kind, LifterKind::kTcn);

  TrainOptions b = a;
  b.resume = true;
  TrainResult rest = Train(b, in);
  std::vector<double> joined = stopped.step_losses;
  joined.insert(joined.end(), rest.step_losses.begin(), rest.step_losses.end());
  ASSERT_EQ(joined.size(), full.step_losses.size());
  for (size_t i = 0; i < joined.size(); ++i) EXPECT_EQ(joined[i], full.step_losses[i]) << "step " << i;
  ExpectSameParams(Params(base.out_dir), Params(a.out_dir));
  // The metrics logs match line by line (wall times aside), epoch means included.
  auto lines = [](const std::string& dir) {
    std::vector<Json> out;
    std::ifstream in(JoinPath(dir, "metrics.jsonl"));
    std::string line;
    while (std::getline(in, line)) {
      Json j = Json::parse(line);
      j.erase("seconds");
      out.push_back(j);
    }
    return out;
  };
  const auto la = lines(base.out_dir), lb = lines(a.out_dir);
  ASSERT_EQ(la.size(), lb.size());
  ASSERT_GT(la.size(), 2u);
  for (size_t i = 0; i < la.size(); ++i) EXPECT_EQ(la[i], lb[i]) << "line " << i;
}

TEST_F(TrainerTest, TruncatedCheckpointIsRejectedAndResumeUsesThePreviousOne) {
  WindowDataset train(DataOptions({"s0"}));
  TrainInputs in{&train, nullptr, nullptr, Json::object()};
  TrainOptions o = TinyOptions("trunc", "mv-triang");
  o.epochs = 2;
  Train(o, in);
  const std::string last = JoinPath(o.out_dir, "last.pt");
  const std::string bytes = ReadFile(last);
  ASSERT_GT(bytes.size(), 1000u);
  for (size_t keep : {bytes.size() / 2, bytes.size() - 10, size_t{0}}) {
    WriteFileAtomic(last, bytes.substr(0, keep));
    try {
      ReadCheckpointInfo(last);
      FAIL() << "a checkpoint truncated to " << keep << " bytes was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("not a complete tripose checkpoint"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(last), std::string::npos) << e.what();
    }
  }
  WriteFileAtomic(last, bytes.substr(0, bytes.size() / 3));
  std::vector<std::string> skipped;
  const CheckpointInfo pick = FindResumeCheckpoint(o.out_dir, &skipped);
  EXPECT_EQ(pick.path, JoinPath(o.out_dir, "last.prev.pt"));
  EXPECT_EQ(pick.epoch, 1);
  EXPECT_EQ(skipped.size(), 1u);
  // Resuming from it redoes the second epoch.
  o.resume = true;
  TrainResult r = Train(o, in);
  EXPECT_TRUE(r.resumed);
  EXPECT_EQ(r.resumed_from, pick.path);
  EXPECT_EQ(r.epochs_completed, 2);
  EXPECT_EQ(r.epochs.size(), 1u);
}

// Deterministic mutation of a real checkpoint (the CI-sized companion of the
// libFuzzer target learn/checkpoint_fuzz.cc): truncations at 97 lengths and
// 400 random edits (byte flips, overwritten runs, inserted and deleted
// bytes). ReadCheckpointInfo either reads the file or throws tripose::Error
// naming it; another exception type fails the test, a crash fails the binary.
// LoadLifter on the same files must behave the same way. The container's
// checksum stops every one of them before LibTorch parses it.
TEST_F(TrainerTest, CorruptedCheckpointsAreRefusedWithAnError) {
  WindowDataset train(DataOptions({"s0"}));
  TrainInputs in{&train, nullptr, nullptr, Json::object()};
  TrainOptions o = TinyOptions("corrupt", "mv-triang");
  o.epochs = 1;
  Train(o, in);
  const std::string last = JoinPath(o.out_dir, "last.pt");
  const std::string good = ReadFile(last);
  ASSERT_GT(good.size(), 1000u);
  const std::string probe = JoinPath(o.out_dir, "probe.pt");
  int errors = 0, loaded = 0;
  auto check = [&](const std::string& bytes, const std::string& what) {
    WriteFileAtomic(probe, bytes);
    try {
      ReadCheckpointInfo(probe);
      ++loaded;
    } catch (const Error& e) {
      ++errors;
      EXPECT_NE(std::string(e.what()).find(probe), std::string::npos) << what << ": " << e.what();
    } catch (const std::exception& e) {
      ADD_FAILURE() << what << ": not a tripose::Error: " << e.what();
    }
    try {
      LoadLifter(o.out_dir, probe);
    } catch (const Error&) {
    } catch (const std::exception& e) {
      ADD_FAILURE() << what << ": LoadLifter: not a tripose::Error: " << e.what();
    }
  };
  for (int k = 0; k < 97; ++k) {
    const size_t keep = good.size() * k / 97;
    check(good.substr(0, keep), "truncated to " + std::to_string(keep));
  }
  std::mt19937_64 rng(17);
  std::uniform_int_distribution<size_t> pos(0, good.size() - 1);
  std::uniform_int_distribution<int> byte(0, 255), kind(0, 3), len(1, 64);
  for (int k = 0; k < 400; ++k) {
    std::string b = good;
    const size_t p = pos(rng);
    switch (kind(rng)) {
      case 0:
        b[p] = static_cast<char>(b[p] ^ (1 << (byte(rng) % 8)));
        break;
      case 1:
        for (int i = 0, n = len(rng); i < n && p + i < b.size(); ++i) b[p + i] = static_cast<char>(byte(rng));
        break;
      case 2:
        b.insert(p, std::string(static_cast<size_t>(len(rng)), static_cast<char>(byte(rng))));
        break;
      default:
        b.erase(p, static_cast<size_t>(len(rng)));
        break;
    }
    check(b, "edit " + std::to_string(k) + " at byte " + std::to_string(p));
  }
  EXPECT_EQ(loaded, 0);
  EXPECT_EQ(errors, 97 + 400);

  // Well-formed archives whose meta record is wrong (the zip's CRCs stop
  // random edits before the meta JSON is read, so these are written here).
  const Json real_meta = [&] {
    torch::serialize::InputArchive ar;
    std::istringstream is(UnframeCheckpoint(good, last));
    ar.load_from(is);
    c10::IValue v;
    EXPECT_TRUE(ar.try_read("meta", v));
    return ParseJson(v.toStringRef(), "meta");
  }();
  auto with_meta = [&](const std::string& meta_text) {
    torch::serialize::OutputArchive ar;
    ar.write("meta", c10::IValue(meta_text));
    std::ostringstream os;
    ar.save_to(os);
    return FrameCheckpoint(os.str());
  };
  {
    torch::serialize::InputArchive ar;
    WriteFileAtomic(probe, UnframeCheckpoint(good, last));  // the bare LibTorch archive
    try {
      ReadCheckpointInfo(probe);
      ADD_FAILURE() << "accepted a bare LibTorch archive";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("a bare LibTorch archive"), std::string::npos) << e.what();
    }
  }
  std::vector<std::pair<std::string, std::string>> bad_metas = {{"[1, 2]", "is not a JSON object"},
                                                                {"{\"format\": 7}", "format ''"}};
  for (const char* key : {"epoch", "global_step", "step_in_epoch"}) {
    Json m = real_meta;
    m[key] = "three";
    bad_metas.push_back({m.dump(), std::string("meta '") + key + "'"});
    m[key] = -1;
    bad_metas.push_back({m.dump(), std::string("meta '") + key + "'"});
  }
  Json m = real_meta;
  m["version"] = "1";
  bad_metas.push_back({m.dump(), "unsupported checkpoint version"});
  m = real_meta;
  m["options"] = 5;
  bad_metas.push_back({m.dump(), "'options'"});
  for (const auto& [text, needle] : bad_metas) {
    WriteFileAtomic(probe, with_meta(text));
    try {
      ReadCheckpointInfo(probe);
      ADD_FAILURE() << "accepted meta " << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << text << ": " << e.what();
    } catch (const std::exception& e) {
      ADD_FAILURE() << text << ": not a tripose::Error: " << e.what();
    }
  }
}

// The input with which libFuzzer crashed LibTorch 1.13 (SEGV in
// torch::jit::ScriptTypeParser::parseClassConstant) when checkpoints were bare
// LibTorch archives: refused before LibTorch reads it.
TEST(Checkpoint, FuzzCrashInputIsRefusedBeforeLibTorchParsesIt) {
  const std::string crash =
      std::string(TRIPOSE_SOURCE_DIR) + "/tests/fixtures/fuzz/checkpoint/crash_parse_class_constant.pt";
  try {
    ReadCheckpointInfo(crash);
    FAIL() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("a bare LibTorch archive, not a tripose checkpoint"), std::string::npos)
        << e.what();
  }
  // The frame round-trips. (A framed copy of this input has a valid
  // checksum and would reach LibTorch, which crashes on it: LibTorch trusts
  // archives, as PyTorch documents; the frame guards against corruption, not
  // against files crafted to pass it.)
  const std::string framed = FrameCheckpoint(ReadFile(crash));
  EXPECT_EQ(framed.size(), ReadFile(crash).size() + 24);
  EXPECT_EQ(UnframeCheckpoint(framed, "framed"), ReadFile(crash));
}

TEST_F(TrainerTest, RefusesToOverwriteOrToResumeWithOtherSettings) {
  WindowDataset train(DataOptions({"s0"}));
  TrainInputs in{&train, nullptr, nullptr, Json::object()};
  TrainOptions o = TinyOptions("guard", "mv-triang");
  o.epochs = 1;
  Train(o, in);
  EXPECT_THROW(Train(o, in), Error);  // no --resume
  TrainOptions other = o;
  other.resume = true;
  other.lr = 5e-4;
  try {
    Train(other, in);
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("lr"), std::string::npos) << e.what();
  }
  TrainOptions empty = TinyOptions("guard_empty", "mv-triang");
  empty.resume = true;
  EXPECT_THROW(Train(empty, in), Error);  // nothing to resume
}

TEST_F(TrainerTest, EveryModeTrainsAndMvLearns) {
  WindowDatasetOptions base = DataOptions({"s0", "s1"});
  WindowDatasetOptions vopt = DataOptions({"s2"});
  vopt.load_ground_truth = true;
  vopt.filter = SampleFilter::kValidGroundTruth;
  WindowDataset val(vopt);
  for (const std::string mode : {"supervised", "mv-triang", "mv-reproj", "mv", "mv+camnet", "up3d"}) {
    SCOPED_TRACE(mode);
    WindowDatasetOptions dopt = base;
    if (mode == "supervised") {
      dopt.load_ground_truth = true;
      dopt.filter = SampleFilter::kValidGroundTruth;
    }
    if (mode == "mv+camnet") dopt.load_view_windows = true;
    WindowDataset train(dopt);
    UnpairedPoses unpaired;
    if (mode == "up3d") unpaired.AddCaptureSequences(train.capture(), {"s2"});
    TrainInputs in{&train, &val, mode == "up3d" ? &unpaired : nullptr, Json::object()};
    std::string dir = "mode_" + mode;
    std::replace(dir.begin(), dir.end(), '+', '_');
    TrainOptions o = TinyOptions(dir, mode);
    o.epochs = mode == "mv" ? 6 : 1;
    o.max_steps_per_epoch = mode == "mv" ? 0 : 3;
    o.n_critic = 2;
    o.critic_window = 3;
    o.critic_hidden = 16;
    TrainResult r = Train(o, in);
    ASSERT_FALSE(r.step_losses.empty());
    for (double l : r.step_losses) EXPECT_TRUE(std::isfinite(l));
    EXPECT_TRUE(std::isfinite(r.epochs.back().val.mpjpe_mm));
    if (mode == "mv") {
      EXPECT_LT(r.epochs.back().train_loss, 0.7 * r.epochs.front().train_loss);
      EXPECT_LT(r.epochs.back().val.mpjpe_mm, r.epochs.front().val.mpjpe_mm);
    }
  }
}

// An up3d critic that does not learn (the old default rate 1e-3) leaves the
// lifter's depth to a random function while the loss looks normal: the run
// says so in TrainResult::warnings and metrics.jsonl. At the default rate the
// critic learns and there is no warning.
TEST_F(TrainerTest, Up3dWarnsWhenTheCriticDoesNotLearn) {
  WindowDataset train(DataOptions({"s0", "s1"}));
  UnpairedPoses unpaired;
  unpaired.AddCaptureSequences(train.capture(), {"s2"});
  TrainInputs in{&train, nullptr, &unpaired, Json::object()};
  std::map<std::string, TrainResult> runs;
  for (const double lr : {1e-3, TrainOptions().critic_lr}) {
    const std::string dir = lr < 0.01 ? "critic_idle" : "critic_default";
    TrainOptions o = TinyOptions(dir, "up3d");
    o.epochs = 1;
    o.max_steps_per_epoch = 12;
    o.critic_window = 3;
    o.critic_lr = lr;
    runs[dir] = Train(o, in);
    std::ifstream f(JoinPath(o.out_dir, "metrics.jsonl"));
    std::string line, text;
    double w = NAN;
    while (std::getline(f, line)) {
      text += line + "\n";
      const Json j = Json::parse(line);
      if (j["kind"] == "epoch") w = j["critic_wasserstein"].get<double>();
    }
    std::printf("[ critic lr %g: mean Wasserstein estimate %.3g ]\n", lr, w);
    const bool warned = text.find("\"kind\":\"warning\"") != std::string::npos;
    EXPECT_EQ(warned, !runs[dir].warnings.empty());
    EXPECT_EQ(w < kCriticMinWasserstein, warned);
  }
  ASSERT_EQ(runs["critic_idle"].warnings.size(), 1u);
  EXPECT_NE(runs["critic_idle"].warnings[0].find("the critic did not learn"), std::string::npos);
  EXPECT_TRUE(runs["critic_default"].warnings.empty());
}

TEST_F(TrainerTest, ModeRequirementsAreChecked) {
  WindowDatasetOptions dopt = DataOptions({"s0"});
  dopt.cameras_file.clear();
  WindowDataset no_rig(dopt);
  TrainInputs in{&no_rig, nullptr, nullptr, Json::object()};
  try {
    Train(TinyOptions("req_a", "mv"), in);
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--cameras"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Train(TinyOptions("req_b", "supervised"), in), Error);  // no ground truth
  EXPECT_THROW(Train(TinyOptions("req_c", "up3d"), in), Error);        // no unpaired poses
  TrainOptions o = TinyOptions("req_d", "mv-triang");
  o.model.window = 27;  // windows have 9 frames
  EXPECT_THROW(Train(o, in), Error);
  EXPECT_THROW(ParseTrainMode("nonsense"), Error);  // the mode is an enum; names are parsed once
}

TEST_F(TrainerTest, OptionsRoundTripThroughJson) {
  TrainOptions o = TinyOptions("rt", "up3d");
  o.weights.adversarial = 0.25;
  o.unpaired.pitch_max_deg = 12;
  o.critic_window = 5;
  const TrainOptions back = TrainOptions::FromJson(o.ToJson(), "test");
  EXPECT_EQ(back.ToJson(), o.ToJson());
  EXPECT_EQ(back.weights.adversarial, 0.25);
  EXPECT_EQ(back.critic_window, 5);
}

// The critic's learning rate: a critic clipped to +-0.01 has gradients of
// about 1e-3, so SGD at 1e-3 (the value before the up3d schedule) leaves it
// where it started and the lifter follows a random function. At the default
// rate it learns to tell real motion from the same motion with its depth
// stretched (what a depth-free single-view L_R lets through).
double CriticGap(double lr, bool bones, int64_t hidden, int steps) {
  UnpairedPoses u;
  u.AddWorldMotion(testing::TinyMotion(300, 4));
  torch::manual_seed(5);
  CriticOptions co;
  co.hidden(hidden).bone_features(bones);
  Critic critic(co);
  critic->ClipWeights(0.01);
  torch::optim::SGD opt(critic->parameters(), torch::optim::SGDOptions(lr));
  SplitMix64 rng(3);
  auto stretched = [](torch::Tensor real) {
    real = real.clone();
    real.select(-1, 2).mul_(2.5);
    return real;
  };
  for (int k = 0; k < steps; ++k) {
    torch::Tensor real = u.Sample(32, 5, &rng, {});
    torch::Tensor fake = stretched(u.Sample(32, 5, &rng, {}));
    torch::Tensor loss = WganCriticLoss(critic->forward(real), critic->forward(fake));
    opt.zero_grad();
    loss.backward();
    opt.step();
    critic->ClipWeights(0.01);
  }
  torch::NoGradGuard ng;
  torch::Tensor real = u.Sample(256, 5, &rng, {});
  torch::Tensor fake = stretched(u.Sample(256, 5, &rng, {}));
  return (critic->forward(real).mean() - critic->forward(fake).mean()).item<double>();
}

TEST(Critic, LearnsToTellStretchedDepthAtTheDefaultRate) {
  const TrainOptions d;
  const double old_rate = CriticGap(1e-3, false, d.critic_hidden, 150);
  const double now = CriticGap(d.critic_lr, d.critic_bones, d.critic_hidden, 150);
  std::cout << "critic gap after 150 steps: " << now << " at lr " << d.critic_lr << ", " << old_rate
            << " at lr 1e-3\n";
  EXPECT_GT(now, 0.01);
  EXPECT_GT(now, 10 * std::abs(old_rate));
}

TEST(Critic, BoneFeaturesWidenTheInput) {
  CriticOptions co;
  co.hidden(8).bone_features(true);
  Critic c(co);
  EXPECT_EQ(c->input_size(), 51 + 64);
  EXPECT_EQ(c->gru->options.input_size(), 115);
  EXPECT_EQ(c->forward(torch::randn({3, 4, 17, 3})).sizes(), (std::vector<int64_t>{3}));
  co.num_joints(5);  // bone features need the H36M tree
  EXPECT_THROW(Critic{co}, Error);
}

TEST(UnpairedPoses, SamplesRootRelativeRunsInAVirtualCamera) {
  UnpairedPoses u;
  JointArray m = testing::TinyMotion(20, 3);
  for (int k = 0; k < 3; ++k) m(10, 5, k) = NAN;  // splits the motion into runs of 10 and 9
  u.AddWorldMotion(m);
  EXPECT_EQ(u.frames(), 19);
  SplitMix64 rng(1);
  torch::Tensor s = u.Sample(8, 5, &rng, {});
  EXPECT_EQ(s.sizes(), (std::vector<int64_t>{8, 5, 17, 3}));
  EXPECT_NEAR(s.select(2, 0).abs().max().item<double>(), 0.0, 1e-7);
  // Rotations keep bone lengths; the head is above the hip (-y in the camera).
  const double thigh = (s.select(2, kRKnee) - s.select(2, kRHip)).norm(2, -1).mean().item<double>();
  EXPECT_NEAR(thigh, 0.44, 0.08);
  EXPECT_LT(s.select(2, kHead).select(-1, 1).max().item<double>(), 0.0);
  EXPECT_THROW(u.Sample(1, 11, &rng, {}), Error);  // no run of 11 complete frames
  SplitMix64 r1(9), r2(9);
  EXPECT_TRUE(torch::equal(u.Sample(4, 3, &r1, {}), u.Sample(4, 3, &r2, {})));
}

}  // namespace
}  // namespace tripose
