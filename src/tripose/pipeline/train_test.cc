// Tests of `tripose train` and `tripose infer` (RunTrainImpl, RunInferImpl,
// the command-line contract, and a real SIGINT to a training process).
#ifdef TRIPOSE_HAVE_TORCH

#include "tripose/cli/commands.h"
#include "tripose/pipeline/train.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cmath>
#include <filesystem>
#include <thread>

#include <torch/torch.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/npy.h"
#include "tripose/learn/tiny_capture_testing.h"
#include "tripose/learn/trainer.h"
#include "tripose/io/calibration_toml.h"
#include "tripose/core/output_folder.h"
#include "tripose/io/capture.h"
#include "tripose/io/motion.h"
#include "tripose/pipeline/import.h"
#include "tripose/pipeline/infer.h"
#include "tripose/io/cameras_file.h"
#include "tripose/learn/dataset.h"
#include "tripose/learn/losses.h"
#include "tripose/pipeline/eval.h"
#include "tripose/pipeline/synth.h"
#include "tripose/pipeline/synthetic_capture_testing.h"
#include "tripose/pipeline/triangulate.h"

namespace tripose {
namespace {

namespace fs = std::filesystem;

class TrainCommandTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = "/tmp/tripose_train_cmd_test_" + std::to_string(::getpid());
    fs::remove_all(root_);
    paths_ = testing::WriteTinyCapture(JoinPath(root_, "data"));
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }

  static TrainCommandOptions Tiny(const std::string& out, const std::string& mode = "mv") {
    TrainCommandOptions o;
    o.capture = paths_.capture;
    o.triangulation = paths_.triangulation;
    o.train_seqs = {"s0", "s1"};
    o.val_seqs = {"s2"};
    o.handle_signals = false;
    TrainOptions& t = o.train;
    t.mode = ParseTrainMode(mode);
    t.model.window = 9;
    t.model.hidden = 32;
    t.model.num_blocks = 1;
    t.epochs = 2;
    t.batch = 32;
    t.seed = 3;
    t.threads = 1;
    t.out_dir = JoinPath(root_, out);
    t.progress.style = ProgressOptions::Style::kSilent;
    return o;
  }

  static int RunRegistered(const std::string& name, std::vector<std::string> args) {
    args.insert(args.begin(), name);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    const int argc = static_cast<int>(argv.size());
    return name == "train" ? RunTrainCommand(argc, argv.data()) : RunInferCommand(argc, argv.data());
  }

  static std::string root_;
  static testing::TinyCapturePaths paths_;
};

std::string TrainCommandTest::root_;
testing::TinyCapturePaths TrainCommandTest::paths_;

TEST_F(TrainCommandTest, TrainThenInferWritesRootRelativeSequencesInTheCameraFrame) {
  const TrainCommandOptions o = Tiny("model_mv");
  const TrainResult r = RunTrainImpl(o);
  EXPECT_EQ(r.epochs_completed, 2);
  EXPECT_EQ(r.val_reference, "triangulation");  // a weak mode: never selected by the ground truth
  const Json opts = ReadJsonFile(JoinPath(o.train.out_dir, "options.json"));
  EXPECT_EQ(opts["data"]["cameras"], JoinPath(paths_.triangulation, "cameras.json"));
  EXPECT_EQ(opts["val_reference"], "triangulation");
  EXPECT_GT(opts["eval_samples"].get<int64_t>(), 0);  // the ground truth is scored, as evaluation

  InferOptions io;
  io.model_dir = o.train.out_dir;
  io.capture = paths_.capture;
  io.camera = "cam1";
  io.seqs = {"s2"};
  io.out_dir = JoinPath(root_, "pred_mv");
  io.batch = 7;  // several batches, the last one partial
  io.progress = false;
  io.flip_test = "off";  // compared with the model's own outputs below
  const InferResult ir = RunInferImpl(io);
  ASSERT_EQ(ir.sequences.size(), 1u);
  EXPECT_EQ(ir.frames, 30);
  const NpyArray a = ReadNpy(JoinPath(io.out_dir, "s2.npy"));
  EXPECT_EQ(a.dtype, DType::kFloat32);
  EXPECT_EQ(a.shape, (std::vector<int64_t>{30, 17, 3}));
  for (int64_t f = 0; f < 30; ++f)
    for (int c = 0; c < 3; ++c) EXPECT_EQ(a.f32[f * 51 + c], 0.f) << "root of frame " << f;
  double extent = 0;
  for (float v : a.f32) {
    ASSERT_TRUE(std::isfinite(v));
    extent = std::max(extent, std::abs(static_cast<double>(v)));
  }
  EXPECT_GT(extent, 0.05);  // a pose, not zeros
  EXPECT_LT(extent, 3.0);   // metres
  const Json meta = ReadJsonFile(JoinPath(io.out_dir, "prediction.json"));
  EXPECT_EQ(meta["camera"], "cam1");
  EXPECT_EQ(meta["format"], "tripose-prediction");

  // Inference windows are the training windows: the prediction of frame 0
  // (edge padded) and of an inner frame equal the model on dataset windows.
  LoadedLifter l = LoadLifter(o.train.out_dir);
  WindowDatasetOptions d;
  d.capture_dir = paths_.capture;
  d.sequences = {"s2"};
  d.cameras = {"cam1"};
  d.window = 9;
  WindowDataset ds(d);
  ASSERT_EQ(ds.sample(0).frame, 0);
  torch::NoGradGuard ng;
  for (int64_t k : {int64_t{0}, int64_t{12}}) {
    const int64_t f = ds.sample(k).frame;
    torch::Tensor conf;
    torch::Tensor xy = ds.Windows({k}, &conf);
    torch::Tensor p = l.model->forward(LifterInput(xy, conf, l.options.model))[0];
    p = p - p[0];
    for (int j = 0; j < 17; ++j)
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(a.f32[(f * 17 + j) * 3 + c], p[j][c].item<float>(), 1e-5);
  }

  // Every sequence seen by the camera when --seqs is not given.
  io.seqs.clear();
  io.out_dir = JoinPath(root_, "pred_all");
  EXPECT_EQ(RunInferImpl(io).sequences.size(), 3u);
  for (const char* s : {"s0.npy", "s1.npy", "s2.npy"}) EXPECT_TRUE(PathExists(JoinPath(io.out_dir, s))) << s;

  // A packed model (weights and options, no optimiser state) is smaller,
  // infers the same, and is what infer finds as the default lifter.
  const std::string packed = JoinPath(root_, "packed/lifter/default.pt");
  MakeDirs(JoinPath(root_, "packed/lifter"));
  const int64_t bytes = PackLifter(o.train.out_dir, "best", packed, "a test model");
  EXPECT_LT(bytes, 0.6 * static_cast<double>(std::filesystem::file_size(JoinPath(o.train.out_dir, "best.pt"))));
  EXPECT_EQ(LoadLifter(packed).checkpoint.options["out_dir"], "");
  setenv("TRIPOSE_MODELS_DIR", JoinPath(root_, "packed").c_str(), 1);
  EXPECT_EQ(DefaultLifterModel(), JoinPath(JoinPath(root_, "packed"), "lifter/default.pt"));
  InferOptions dflt = io;
  dflt.model_dir.clear();  // the default lifter
  dflt.seqs = {"s2"};
  dflt.out_dir = JoinPath(root_, "pred_default");
  dflt.progress = false;
  RunInferImpl(dflt);
  unsetenv("TRIPOSE_MODELS_DIR");
  const NpyArray by_default = ReadNpy(JoinPath(dflt.out_dir, "s2.npy"));
  ASSERT_EQ(by_default.f32.size(), a.f32.size());
  for (size_t k = 0; k < a.f32.size(); ++k) ASSERT_EQ(by_default.f32[k], a.f32[k]) << k;
  EXPECT_EQ(ReadJsonFile(JoinPath(dflt.out_dir, "prediction.json"))["model"], packed);
  // --resume cannot continue from weights alone.
  const std::string only = JoinPath(root_, "packed_only");
  MakeDirs(only);
  std::filesystem::copy_file(packed, JoinPath(only, "last.pt"));
  TrainCommandOptions again = Tiny("packed_only");
  again.train.resume = true;
  try {
    RunTrainImpl(again);
    ADD_FAILURE() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'optimizer'"), std::string::npos) << e.what();
  }
}

// A causal model with the per-frame input streams: infer --stream writes the
// poses of the offline path (one Push per frame), and says what it cost; a
// centred model is refused for streaming with what to retrain with.
TEST_F(TrainCommandTest, StreamingInferEqualsTheOfflinePath) {
  TrainCommandOptions o = Tiny("model_causal");
  o.train.model.causal = true;
  o.train.model.input = LifterInputNorm::kFrame;
  o.train.epochs = 1;
  RunTrainImpl(o);
  InferOptions io;
  io.model_dir = o.train.out_dir;
  io.capture = paths_.capture;
  io.camera = "cam2";
  io.seqs = {"s2"};
  io.progress = false;
  io.out_dir = JoinPath(root_, "pred_causal_offline");
  io.flip_test = "off";  // the streaming lifter lifts each frame once
  EXPECT_FALSE(RunInferImpl(io).flip_test);
  io.out_dir = JoinPath(root_, "pred_causal_flip");
  io.flip_test = "auto";  // offline: on
  EXPECT_TRUE(RunInferImpl(io).flip_test);
  EXPECT_EQ(ReadJsonFile(JoinPath(root_, "pred_causal_flip/prediction.json"))["flip_test"], true);
  io.stream = true;
  io.flip_test = "on";
  io.out_dir = JoinPath(root_, "pred_causal_stream");
  EXPECT_THROW(RunInferImpl(io), Error);
  io.flip_test = "auto";  // with --stream: off
  const InferResult r = RunInferImpl(io);
  // A model trained without mirror images: auto leaves the flip off; on
  // flips, and says the poses may suffer (stderr and prediction.json).
  {
    TrainCommandOptions nm = Tiny("model_no_mirror");
    nm.train.epochs = 1;
    nm.train.augment.flip_prob = 0;
    RunTrainImpl(nm);
    InferOptions in = io;
    in.stream = false;
    in.model_dir = nm.train.out_dir;
    in.out_dir = JoinPath(root_, "pred_no_mirror_auto");
    in.flip_test = "auto";
    const InferResult ra = RunInferImpl(in);
    EXPECT_FALSE(ra.flip_test);
    EXPECT_TRUE(ra.warnings.empty());
    in.out_dir = JoinPath(root_, "pred_no_mirror_on");
    in.flip_test = "on";
    const InferResult ro = RunInferImpl(in);
    EXPECT_TRUE(ro.flip_test);
    ASSERT_EQ(ro.warnings.size(), 1u);
    EXPECT_NE(ro.warnings[0].find("without mirror augmentation"), std::string::npos) << ro.warnings[0];
    const Json meta = ReadJsonFile(JoinPath(root_, "pred_no_mirror_on/prediction.json"));
    ASSERT_EQ(meta["warnings"].size(), 1u);
  }
  EXPECT_TRUE(r.stream);
  EXPECT_FALSE(r.flip_test);
  EXPECT_GT(r.max_ms_per_frame, 0.0);
  const NpyArray a = ReadNpy(JoinPath(root_, "pred_causal_offline/s2.npy"));
  const NpyArray b = ReadNpy(JoinPath(root_, "pred_causal_stream/s2.npy"));
  ASSERT_EQ(a.f32.size(), b.f32.size());
  double worst = 0;
  for (size_t k = 0; k < a.f32.size(); ++k) worst = std::max(worst, std::abs(double(a.f32[k]) - b.f32[k]));
  EXPECT_LT(worst, 1e-5);
  EXPECT_EQ(ReadJsonFile(JoinPath(root_, "pred_causal_stream/prediction.json"))["stream"], true);
  // The flipped offline poses are others (the average with the mirror).
  const NpyArray fl = ReadNpy(JoinPath(root_, "pred_causal_flip/s2.npy"));
  ASSERT_EQ(a.f32.size(), fl.f32.size());
  double moved = 0;
  for (size_t k = 0; k < a.f32.size(); ++k)
    if (std::isfinite(a.f32[k])) moved = std::max(moved, std::abs(double(a.f32[k]) - fl.f32[k]));
  EXPECT_GT(moved, 1e-4);
  // The centred model of another run cannot stream.
  TrainCommandOptions c = Tiny("model_centred_for_stream");
  c.train.epochs = 1;
  RunTrainImpl(c);
  io.model_dir = c.train.out_dir;
  io.out_dir = JoinPath(root_, "pred_centred_stream");
  try {
    RunInferImpl(io);
    ADD_FAILURE() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--causal"), std::string::npos) << e.what();
  }
}

// infer --input: one camera's detector output is imported into
// PRED_DIR/capture and lifted; the result is the same as importing it with
// `tripose import` and running infer --capture on that.
TEST_F(TrainCommandTest, InferTakesDetectorOutputDirectly) {
  const TrainCommandOptions o = Tiny("model_input");
  RunTrainImpl(o);
  const std::string fixtures = std::string(TRIPOSE_SOURCE_DIR) + "/tests/fixtures/import";
  const std::string openpose = fixtures + "/openpose_body25";

  InferOptions io;
  io.model_dir = o.train.out_dir;
  io.input = openpose;
  io.image_width = 640;
  io.image_height = 480;
  io.out_dir = JoinPath(root_, "pred_openpose");
  io.progress = false;
  const InferResult r = RunInferImpl(io);
  EXPECT_EQ(r.capture, JoinPath(io.out_dir, "capture"));
  EXPECT_EQ(r.camera, "openpose_body25");  // the folder's name, as `tripose import` names it
  ASSERT_EQ(r.sequences.size(), 1u);
  const NpyArray a = ReadNpy(r.sequences[0].path);
  ASSERT_EQ(a.shape.size(), 3u);
  EXPECT_EQ(a.shape[0], r.sequences[0].frames);
  EXPECT_GT(a.shape[0], 0);
  EXPECT_EQ(a.shape[1], 17);
  const Json meta = ReadJsonFile(JoinPath(io.out_dir, "prediction.json"));
  EXPECT_EQ(meta["input_format"], "openpose");
  EXPECT_EQ(meta["camera"], "openpose_body25");

  // The same through `tripose import` + infer --capture.
  const std::string cap = JoinPath(root_, "imported_openpose");
  ImportOptions im;
  im.detector = "openpose";
  im.inputs = {openpose};
  im.out = cap;
  im.image_width = 640;
  im.image_height = 480;
  im.fov_deg = 60;
  RunImportImpl(im);
  InferOptions ic;
  ic.model_dir = o.train.out_dir;
  ic.capture = cap;  // one camera: --camera may be left out
  ic.out_dir = JoinPath(root_, "pred_imported");
  ic.progress = false;
  const InferResult rc = RunInferImpl(ic);
  ASSERT_EQ(rc.sequences.size(), 1u);
  EXPECT_EQ(rc.sequences[0].name, r.sequences[0].name);
  const NpyArray b = ReadNpy(rc.sequences[0].path);
  ASSERT_EQ(a.shape, b.shape);
  for (size_t k = 0; k < a.f32.size(); ++k) {
    if (std::isnan(a.f32[k])) {
      EXPECT_TRUE(std::isnan(b.f32[k])) << k;
    } else {
      EXPECT_EQ(a.f32[k], b.f32[k]) << k;
    }
  }

  // AlphaPose and COCO results files, told apart automatically; --sequence
  // and --camera name the outputs.
  for (const auto& [file, format] :
       {std::pair<std::string, std::string>{"alphapose_coco17.json", "alphapose"}, {"coco_results.json", "coco"}}) {
    InferOptions ia = io;
    ia.input = JoinPath(fixtures, file);
    ia.sequence = "take";
    ia.camera = "front";
    ia.out_dir = JoinPath(root_, "pred_" + format);
    const InferResult ra = RunInferImpl(ia);
    EXPECT_EQ(ra.camera, "front");
    ASSERT_EQ(ra.sequences.size(), 1u);
    EXPECT_EQ(ra.sequences[0].name, "take");
    EXPECT_TRUE(PathExists(JoinPath(ia.out_dir, "take.npy")));
    EXPECT_EQ(ReadJsonFile(JoinPath(ia.out_dir, "prediction.json"))["input_format"], format) << file;
  }

  // --calib gives the image size from the named TOML camera.
  {
    InferOptions ik = io;
    ik.image_width = ik.image_height = 0;
    ik.calib = JoinPath(fixtures, "calib_two_cameras.toml");
    const TomlCalibration calib = ReadCalibrationToml(ik.calib);
    ASSERT_GE(calib.cameras.size(), 2u);
    ik.camera = calib.cameras[1].name;
    ik.out_dir = JoinPath(root_, "pred_calib");
    const InferResult rk = RunInferImpl(ik);
    const Capture c = ReadCapture(rk.capture);
    ASSERT_EQ(c.cameras.size(), 1u);
    EXPECT_EQ(calib.cameras[1].name, "cam 2");
    EXPECT_EQ(c.cameras[0].name, "cam_2");  // made a safe file name
    EXPECT_EQ(c.cameras[0].width, calib.cameras[1].width);
    EXPECT_EQ(c.cameras[0].height, calib.cameras[1].height);
  }

  // Clear errors.
  auto expect_error = [&](InferOptions bad, const std::string& needle) {
    bad.out_dir = JoinPath(root_, "pred_bad");
    try {
      RunInferImpl(bad);
      ADD_FAILURE() << "no error; expected: " << needle;
    } catch (const std::exception& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  InferOptions bad = io;
  bad.image_width = bad.image_height = 0;
  expect_error(bad, "give --image-size WxH");
  bad = io;
  bad.capture = paths_.capture;
  expect_error(bad, "give --capture or --input, not both");
  bad = io;
  bad.input = JoinPath(root_, "absent");
  expect_error(bad, "no such file or directory");
  bad = io;
  bad.input = "";
  bad.capture = paths_.capture;  // three cameras
  expect_error(bad, "name one with --camera");
  bad = io;
  bad.calib = JoinPath(fixtures, "calib_two_cameras.toml");
  bad.image_width = bad.image_height = 0;
  expect_error(bad, "name one with --camera");

  // The command-line form.
  EXPECT_EQ(RunRegistered("infer", {"--model", o.train.out_dir, "--input", openpose, "--image-size", "640x480", "--out",
                                    JoinPath(root_, "pred_cli"), "--quiet"}),
            0);
  EXPECT_TRUE(PathExists(JoinPath(root_, "pred_cli/capture/capture.json")));
  EXPECT_EQ(RunRegistered("infer", {"--model", o.train.out_dir, "--input", openpose, "--image-size", "640", "--out",
                                    JoinPath(root_, "pred_cli2"), "--quiet"}),
            1);
}

TEST_F(TrainCommandTest, InferRejectsATruncatedCheckpointClearly) {
  TrainCommandOptions o = Tiny("model_trunc", "mv-triang");
  o.train.epochs = 1;
  RunTrainImpl(o);
  const std::string best = JoinPath(o.train.out_dir, "best.pt");
  const std::string bytes = ReadFile(best);
  WriteFileAtomic(best, bytes.substr(0, bytes.size() / 2));
  InferOptions io;
  io.model_dir = o.train.out_dir;
  io.capture = paths_.capture;
  io.camera = "cam0";
  io.out_dir = JoinPath(root_, "pred_trunc");
  io.progress = false;
  try {
    RunInferImpl(io);
    FAIL() << "a truncated best.pt was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(best + ": not a complete tripose checkpoint"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(PathExists(JoinPath(io.out_dir, "s0.npy")));
  io.checkpoint = "last";
  EXPECT_EQ(RunInferImpl(io).sequences.size(), 3u);
}

// Honest selection: a weakly supervised run chooses its checkpoints the
// same with or without the capture's ground truth (the ground truth is only
// reported); supervised selection uses it.
TEST_F(TrainCommandTest, WeakModesSelectTheSameCheckpointsWithOrWithoutGroundTruth) {
  testing::TinyCaptureSpec spec;
  spec.with_ground_truth = false;
  const auto nogt = testing::WriteTinyCapture(JoinPath(root_, "honest_nogt"), spec);
  for (const char* mode : {"mv-triang", "mv"}) {
    TrainCommandOptions a = Tiny(std::string("honest_gt_") + mode, mode);
    a.train.epochs = 3;
    TrainCommandOptions b = a;
    b.capture = nogt.capture;
    b.triangulation = nogt.triangulation;
    b.train.out_dir = JoinPath(root_, std::string("honest_nogt_") + mode);
    const TrainResult ra = RunTrainImpl(a), rb = RunTrainImpl(b);
    EXPECT_EQ(ra.val_reference, "triangulation") << mode;
    EXPECT_EQ(rb.val_reference, "triangulation") << mode;
    EXPECT_EQ(ra.best_epoch, rb.best_epoch) << mode;
    ASSERT_EQ(ra.epochs.size(), rb.epochs.size());
    for (size_t e = 0; e < ra.epochs.size(); ++e) {
      EXPECT_EQ(ra.epochs[e].val.mpjpe_mm, rb.epochs[e].val.mpjpe_mm) << mode << " epoch " << e;
      EXPECT_EQ(ra.epochs[e].best, rb.epochs[e].best) << mode << " epoch " << e;
      EXPECT_TRUE(std::isfinite(ra.epochs[e].eval.mpjpe_mm)) << mode;  // the ground truth, reported
      EXPECT_FALSE(std::isfinite(rb.epochs[e].eval.mpjpe_mm)) << mode;
    }
    const LoadedLifter la = LoadLifter(a.train.out_dir, "best"), lb = LoadLifter(b.train.out_dir, "best");
    const auto pa = la.model->parameters(), pb = lb.model->parameters();
    ASSERT_EQ(pa.size(), pb.size());
    for (size_t k = 0; k < pa.size(); ++k) EXPECT_TRUE(torch::equal(pa[k], pb[k])) << mode << " parameter " << k;
  }
  TrainCommandOptions s = Tiny("honest_sup", "supervised");
  s.train.epochs = 1;
  EXPECT_EQ(RunTrainImpl(s).val_reference, "ground_truth");
}

TEST_F(TrainCommandTest, ValidationFallsBackToTheTriangulationWithoutGroundTruth) {
  testing::TinyCaptureSpec spec;
  spec.with_ground_truth = false;
  const auto p = testing::WriteTinyCapture(JoinPath(root_, "nogt"), spec);
  TrainCommandOptions o = Tiny("model_nogt", "mv");
  o.capture = p.capture;
  o.triangulation = p.triangulation;
  o.train.epochs = 1;
  const TrainResult r = RunTrainImpl(o);
  EXPECT_EQ(r.val_reference, "triangulation");
  EXPECT_TRUE(std::isfinite(r.best_val_mpjpe_mm));
  o.train.mode = TrainMode::kSupervised;
  o.train.out_dir = JoinPath(root_, "model_nogt_sup");
  EXPECT_THROW(RunTrainImpl(o), Error);  // supervised needs ground truth
}

TEST_F(TrainCommandTest, OptionChecks) {
  TrainCommandOptions o = Tiny("model_checks", "up3d");
  EXPECT_THROW(o.Check(), Error);  // up3d without unpaired motion
  o.unpaired_seqs = {"s0"};
  EXPECT_THROW(o.Check(), Error);  // a training sequence
  o.unpaired_seqs = {"s2"};
  EXPECT_THROW(o.Check(), Error);  // the validation sequence
  o.val_seqs = {"s1"};
  o.train_seqs = {"s0"};
  EXPECT_NO_THROW(o.Check());
  o.train.max_steps_per_epoch = 2;
  o.train.epochs = 1;
  o.train.critic_window = 3;
  const TrainResult r = RunTrainImpl(o);
  EXPECT_EQ(r.global_step, 2);
  TrainCommandOptions both = Tiny("model_checks2");
  both.val_seqs = {"s1"};
  EXPECT_THROW(both.Check(), Error);  // s1 in train and val
}

// up3d's mocap files are resampled to the capture's frame rate (the Bandai
// Namco takes are 30 fps, the captures 50): the motion critic compares real
// and lifted motion at one speed.
TEST(UnpairedMotionFile, IsResampledToTheCaptureFrameRate) {
  const std::string path = std::string(TRIPOSE_SHARED_DIR) + "/data/bandai1/dataset-1_walk_normal_002.bvh";
  if (!PathExists(path)) GTEST_SKIP() << "shared data not found: " << path;
  const MotionClip clip = LoadMotion(path);
  ASSERT_NEAR(clip.fps, 30.0, 1e-6);
  const int64_t F = clip.poses3d_world.frames;
  UnpairedPoses at30, at50;
  EXPECT_EQ(AddUnpairedMotionFile(path, 30.0, &at30), F);
  const int64_t n50 = AddUnpairedMotionFile(path, 50.0, &at50);
  EXPECT_EQ(n50, (F - 1) * 50 / 30 + 1);
  EXPECT_EQ(at50.frames(), n50);
  EXPECT_THROW(AddUnpairedMotionFile(path, 0.0, &at50), Error);
}

TEST_F(TrainCommandTest, CommandLineContract) {
  const std::string out = JoinPath(root_, "model_cli");
  const int rc = RunRegistered("train", {"--capture",
                                         paths_.capture,
                                         "--triangulation",
                                         paths_.triangulation,
                                         "--train-seqs",
                                         "s0,s1",
                                         "--val-seqs",
                                         "s2",
                                         "--mode",
                                         "mv",
                                         "--model",
                                         "gru",
                                         "--window",
                                         "9",
                                         "--hidden",
                                         "32",
                                         "--epochs",
                                         "1",
                                         "--seed",
                                         "1",
                                         "--threads",
                                         "1",
                                         "--out",
                                         out,
                                         "--batch",
                                         "64",
                                         "--lr",
                                         "1e-3",
                                         "--device",
                                         "cpu",
                                         "--progress",
                                         "lines"});
  ASSERT_EQ(rc, 0);
  const Json opts = ReadJsonFile(JoinPath(out, "options.json"));
  EXPECT_EQ(opts["train"]["model"]["hidden"], 32);
  EXPECT_EQ(opts["train"]["batch"], 64);
  // --resume with more epochs continues the run.
  EXPECT_EQ(RunRegistered("train", {"--capture",       paths_.capture,
                                    "--triangulation", paths_.triangulation,
                                    "--train-seqs",    "s0,s1",
                                    "--val-seqs",      "s2",
                                    "--mode",          "mv",
                                    "--model",         "gru",
                                    "--window",        "9",
                                    "--hidden",        "32",
                                    "--epochs",        "2",
                                    "--seed",          "1",
                                    "--threads",       "1",
                                    "--out",           out,
                                    "--batch",         "64",
                                    "--resume",        "--progress",
                                    "silent"}),
            0);
  EXPECT_EQ(ReadCheckpointInfo(JoinPath(out, "last.pt")).epoch, 2);
  // Bad input is an error exit, not a crash.
  EXPECT_EQ(RunRegistered("train", {"--capture", paths_.capture, "--train-seqs", "s0", "--mode", "bogus", "--out",
                                    JoinPath(root_, "model_bad")}),
            1);
  const std::string pred = JoinPath(root_, "pred_cli");
  ASSERT_EQ(RunRegistered("infer", {"--model", out, "--capture", paths_.capture, "--camera", "cam2", "--seqs", "s2",
                                    "--out", pred, "--threads", "1", "--quiet"}),
            0);
  EXPECT_EQ(ReadNpy(JoinPath(pred, "s2.npy")).shape, (std::vector<int64_t>{30, 17, 3}));
}

TEST_F(TrainCommandTest, TriangulatesFirstWithoutATriangulationDir) {
  TrainCommandOptions o = Tiny("model_tri_first", "mv-triang");
  o.triangulation.clear();
  o.cameras = paths_.cameras;
  o.train.epochs = 1;
  o.train.max_steps_per_epoch = 2;
  const TrainResult r = RunTrainImpl(o);
  EXPECT_EQ(r.global_step, 2);
  const std::string tri = JoinPath(o.train.out_dir, "triangulation");
  EXPECT_TRUE(PathExists(JoinPath(tri, "triangulation.json")));
  EXPECT_TRUE(PathExists(JoinPath(tri, "s0/cam0.pose3d_cam.npy")));
  EXPECT_EQ(ReadJsonFile(JoinPath(o.train.out_dir, "options.json"))["data"]["triangulation"], tri);
}

// A real training process, stopped with SIGINT: it writes a checkpoint,
// exits with 130, and --resume continues from it.
TEST_F(TrainCommandTest, SigintSavesACheckpointAndExitsCleanly) {
  const std::string exe = JoinPath(TRIPOSE_BINARY_DIR, "tripose");
  if (!PathExists(exe)) GTEST_SKIP() << "the tripose binary is not built: " << exe;
  const std::string out = JoinPath(root_, "model_sigint");
  std::vector<std::string> args = {exe,
                                   "train",
                                   "--capture",
                                   paths_.capture,
                                   "--triangulation",
                                   paths_.triangulation,
                                   "--train-seqs",
                                   "s0,s1",
                                   "--mode",
                                   "mv",
                                   "--window",
                                   "9",
                                   "--hidden",
                                   "32",
                                   "--blocks",
                                   "1",
                                   "--epochs",
                                   "100000",
                                   "--batch",
                                   "16",
                                   "--threads",
                                   "1",
                                   "--seed",
                                   "2",
                                   "--progress",
                                   "silent",
                                   "--out",
                                   out};
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(exe.c_str(), argv.data());
    ::_exit(127);
  }
  // Wait for the first epoch's checkpoint, then interrupt mid-run.
  const auto t0 = std::chrono::steady_clock::now();
  while (!PathExists(JoinPath(out, "last.pt")) && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_TRUE(PathExists(JoinPath(out, "last.pt"))) << "no checkpoint after 60 s";
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  ::kill(pid, SIGINT);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status)) << "killed by a signal instead of exiting";
  EXPECT_EQ(WEXITSTATUS(status), 130);
  const CheckpointInfo info = ReadCheckpointInfo(JoinPath(out, "last.pt"));
  EXPECT_GE(info.epoch, 1);
  EXPECT_GT(info.global_step, 0);
  // No temp files left behind.
  for (const auto& e : fs::directory_iterator(out))
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
  // Resume for one more epoch from exactly there.
  TrainCommandOptions o = Tiny("model_sigint", "mv");
  o.val_seqs.clear();
  o.train.seed = 2;
  o.train.batch = 16;
  o.train.epochs = info.epoch + 1;
  o.train.resume = true;
  const TrainResult r = RunTrainImpl(o);
  EXPECT_TRUE(r.resumed);
  EXPECT_EQ(r.epochs_completed, info.epoch + 1);
  // It ends exactly at the epoch boundary: (epoch + 1) full passes of batch 16.
  const int64_t n = ReadJsonFile(JoinPath(out, "options.json"))["train_samples"].get<int64_t>();
  const int64_t steps_per_epoch = (n + 15) / 16 - (n % 16 == 1 ? 1 : 0);
  EXPECT_EQ(r.global_step, (info.epoch + 1) * steps_per_epoch);
  EXPECT_EQ(static_cast<int64_t>(r.step_losses.size()), r.global_step - info.global_step);
}

// Issue 11: one writer per MODEL_DIR (two runs used to both exit 0 and mix
// one run's options.json with the other's weights), and the temp files of
// killed runs are removed when the next run starts.
TEST_F(TrainCommandTest, OneWriterPerModelFolderAndStaleTempFilesAreRemoved) {
  TrainCommandOptions o = Tiny("model_lock");
  o.train.epochs = 1;
  o.val_seqs.clear();
  RunTrainImpl(o);
  const std::string out = o.train.out_dir;
  o.train.resume = true;
  o.train.epochs = 2;
  {
    FolderLock other(out, "train");
    std::string error;
    try {
      RunTrainImpl(o);
    } catch (const Error& e) {
      error = e.what();
    }
    EXPECT_NE(error.find("model_lock: another process is writing this folder (tripose train, pid"), std::string::npos)
        << error;
  }
  WriteFileAtomic(JoinPath(out, "last.pt.tmp.999999905"), std::string(1000, 'x'));
  WriteFileAtomic(JoinPath(out, "triangulation/cameras.json.tmp.999999906"), "x");
  const TrainResult r = RunTrainImpl(o);
  EXPECT_TRUE(r.resumed);
  EXPECT_EQ(r.epochs_completed, 2);
  EXPECT_FALSE(PathExists(JoinPath(out, "last.pt.tmp.999999905")));
  EXPECT_FALSE(PathExists(JoinPath(out, "triangulation/cameras.json.tmp.999999906")));
}

// Unsynchronised cameras: camera c's frame g shows rig frame g - o_c. The
// triangulation is on the rig's timeline; a training sample of camera c at
// its frame g must get the pose of the instant that frame shows, and the
// other views of that instant; `eval` must score camera c's predictions
// against that instant's truth.
TEST(UnsynchronisedCameras, TargetsViewsAndEvaluationFollowTheTimeOffsets) {
  const std::string root = testing::FreshTempDir("train", "unsync");
  SynthOptions so;
  so.builtin = {"jog"};
  so.builtin_seconds = 4;
  so.rig = "ring:3";
  so.synth.noise_px = 0;
  so.synth.fps = 25;
  so.synth.seed = 3;
  so.synth.time_offsets_frames = {0, 5, -4};
  so.out = JoinPath(root, "cap");
  RunSynthImpl(so);
  const Capture cap = ReadCapture(so.out);
  const GroundTruth gt = ReadGroundTruth(cap);
  // The truth records the offsets; the capture's cameras do not.
  EXPECT_EQ(gt.cameras.at("cam1").time_offset_frames, 5.0);
  EXPECT_EQ(gt.cameras.at("cam2").time_offset_frames, -4.0);
  EXPECT_EQ(cap.cameras[1].time_offset_frames, 0.0);
  RigFile synced, unsynced;
  for (const Camera& c : cap.cameras) {
    unsynced.cameras.push_back(gt.cameras.at(c.name));
    synced.cameras.push_back(gt.cameras.at(c.name));
    synced.cameras.back().time_offset_frames = 0.0;
  }
  WriteCamerasFile(JoinPath(root, "cameras.json"), unsynced);
  WriteCamerasFile(JoinPath(root, "cameras_no_offsets.json"), synced);
  TriangulateOptions t;
  t.capture_dir = so.out;
  t.cameras_path = JoinPath(root, "cameras.json");
  t.out_dir = JoinPath(root, "tri");
  t.progress = false;
  RunTriangulateImpl(t);

  WindowDatasetOptions d;
  d.capture_dir = so.out;
  d.sequences = {"builtin_jog"};
  d.window = 9;
  d.triangulation_dir = t.out_dir;
  d.cameras_file = JoinPath(root, "cameras.json");
  d.load_ground_truth = true;
  d.filter = SampleFilter::kValidTarget;
  d.min_valid_joints = kNumJoints;
  const WindowDataset ds(d);
  EXPECT_NE(ds.BriefReport().find("unsynchronised cameras aligned"), std::string::npos) << ds.BriefReport();
  std::vector<int64_t> idx;
  for (int64_t k = 0; k < ds.size(); k += 2) idx.push_back(k);
  const WindowBatch b = ds.Batch(idx);
  // Targets: the triangulation at the instant each camera's frame shows
  // equals the truth of that instant (noise 0, the true cameras).
  const torch::Tensor gt_ok = b.gt_mask * b.target_mask;
  ASSERT_GT(gt_ok.sum().item<double>(), 1000);
  const double target_err =
      ((b.target3d - b.gt3d).norm(2, -1) * gt_ok).sum().item<double>() / gt_ok.sum().item<double>() * 1000;
  std::printf("unsynchronised: target vs truth %.3f mm over %lld samples\n", target_err,
              static_cast<long long>(b.size()));
  EXPECT_LT(target_err, 2.0);
  // Views: the true pose of each sample re-projects onto the other views
  // (weak perspective, so not to 0) far better when they are taken at the
  // same instant. The same samples (ground-truth filter, no triangulation),
  // the offsets from the cameras file, or none.
  auto lr = [](const WindowDataset& x) {
    std::vector<int64_t> all;
    for (int64_t k = 0; k < x.size(); ++k) all.push_back(k);
    const WindowBatch y = x.Batch(all);
    return ReprojectionLoss(y.gt3d, y.views2d, y.rot_i_to_v, y.view_present, y.views_mask).item<double>();
  };
  WindowDatasetOptions views = d;
  views.triangulation_dir.clear();
  views.filter = SampleFilter::kValidGroundTruth;
  const WindowDataset with_offsets(views);
  views.cameras_file = JoinPath(root, "cameras_no_offsets.json");
  const WindowDataset without(views);
  ASSERT_EQ(with_offsets.size(), without.size());
  const double aligned = lr(with_offsets), misaligned = lr(without);
  std::printf("unsynchronised: L_R of the truth %.4f with the views aligned, %.4f at the sample's own index\n",
              aligned, misaligned);
  EXPECT_LT(aligned, 0.6 * misaligned);
  EXPECT_LT(aligned / 3.0, 0.05);  // per view, unit-normalised poses (as the synchronised rig)
  // eval: camera 1's poses of its own frames (the triangulation moved to
  // its timeline) score ~0 against the truth; the rig-timeline ones do not.
  const JointArray tri1 = ReadJointArray(JoinPath(t.out_dir, "builtin_jog/cam1.pose3d_cam.npy"));
  MakeDirs(JoinPath(root, "pred_own"));
  MakeDirs(JoinPath(root, "pred_rig"));
  WriteJointArray(JoinPath(root, "pred_own/builtin_jog.npy"), ShiftFrames(tri1, -5.0));
  WriteJointArray(JoinPath(root, "pred_rig/builtin_jog.npy"), tri1);
  EvalOptions eo;
  eo.gt = so.out;
  eo.camera = "cam1";
  eo.quiet = true;
  eo.pred = JoinPath(root, "pred_own");
  const double own = RunEvalImpl(eo).overall.mpjpe_mm;
  eo.pred = JoinPath(root, "pred_rig");
  const double rig = RunEvalImpl(eo).overall.mpjpe_mm;
  std::printf("unsynchronised: eval of camera 1 %.3f mm on its own timeline, %.1f mm on the rig's\n", own, rig);
  EXPECT_LT(own, 2.0);
  EXPECT_GT(rig, 20.0);
  std::filesystem::remove_all(root);
}

}  // namespace
}  // namespace tripose

#endif  // TRIPOSE_HAVE_TORCH
