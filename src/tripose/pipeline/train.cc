#include "tripose/pipeline/train.h"

#include "tripose/core/stop_signal.h"

#ifdef TRIPOSE_HAVE_TORCH

#include <algorithm>
#include <iostream>
#include <memory>
#include <set>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/output_folder.h"
#include "tripose/core/stop_signal.h"
#include "tripose/io/motion.h"
#include "tripose/pipeline/launch.h"
#include "tripose/pipeline/triangulate.h"
#include "tripose/synth/synthesize.h"

namespace tripose {

void TrainCommandOptions::Check() const {
  TRIPOSE_CHECK(!capture.empty(), "train: --capture is required");
  TRIPOSE_CHECK(!train_seqs.empty(), "train: --train-seqs is required (a comma-separated list)");
  std::set<std::string> tr(train_seqs.begin(), train_seqs.end());
  TRIPOSE_CHECK(tr.size() == train_seqs.size(), "train: --train-seqs lists a sequence twice");
  for (const auto& v : val_seqs)
    TRIPOSE_CHECK(!tr.count(v), "train: sequence '" << v << "' is in both --train-seqs and --val-seqs");
  for (const auto& u : unpaired_seqs) {
    TRIPOSE_CHECK(!tr.count(u), "train: --unpaired-seqs must not contain a training sequence ('" << u << "')");
    TRIPOSE_CHECK(std::find(val_seqs.begin(), val_seqs.end(), u) == val_seqs.end(),
                  "train: --unpaired-seqs must not contain a validation sequence ('" << u << "')");
  }
  TRIPOSE_CHECK(triangulation_method == "default" || triangulation_method == "paper",
                "train: --triangulation-method must be default or paper, got '" << triangulation_method << "'");
  TRIPOSE_CHECK(min_view_joints >= 1 && min_view_joints <= kNumJoints,
                "train: --min-view-joints must be in [1, 17], got " << min_view_joints);
  train.Check();
  dist.Check();
  if (dist.parallel()) comm.Check();
  const TrainMode mode = train.mode;
  if (mode == TrainMode::kUp3d)
    TRIPOSE_CHECK(!unpaired_seqs.empty() || !unpaired_motion.empty(),
                  "train --mode up3d: needs unpaired 3D motion: --unpaired-seqs (sequences with ground truth, not "
                  "trained or validated on) or --unpaired-motion FILES");
}

namespace {

Json ListJson(const std::vector<std::string>& v) { return Json(v); }

// Discards what is written to it (the log of the ranks other than 0).
struct NullStream : std::ostream {
  NullStream() : std::ostream(nullptr) {}
};

}  // namespace

bool LaunchTrainWorkers(int nproc, const std::vector<std::string>& command_args, const DistributedEnv& env) {
  TRIPOSE_CHECK(!env.from_environment, "train --nproc "
                                           << nproc << ": RANK/WORLD_SIZE are already set (" << env.BriefReport()
                                           << "); give either --nproc or the environment variables, not both");
  LaunchOptions lo;
  lo.nproc = nproc;
  lo.name = "train --nproc " + std::to_string(nproc);
  std::vector<std::string> args = {SelfExecutable()};
  args.insert(args.end(), command_args.begin(), command_args.end());
  const LaunchResult lr = LaunchWorkers(args, lo);
  TRIPOSE_CHECK(lr.exit_code == 0 || lr.exit_code == 130, lr.failure);
  return lr.exit_code == 130;
}

int64_t AddUnpairedMotionFile(const std::string& path, double fps, UnpairedPoses* out) {
  TRIPOSE_CHECK(fps > 0, "AddUnpairedMotionFile: expected a positive frame rate, got " << fps);
  const MotionClip clip = LoadMotion(path);
  const int64_t before = out->frames();
  out->AddWorldMotion(clip.fps == fps ? clip.poses3d_world : ResampleJoints(clip.poses3d_world, clip.fps, fps));
  return out->frames() - before;
}

TrainResult RunTrainImpl(const TrainCommandOptions& o) {
  o.Check();
  // MODEL_DIR is written in place (checkpoints are what --resume continues
  // from; each is written atomically) by one process at a time: rank 0 holds
  // the folder's lock for the whole run, and temp files of killed runs are
  // removed first.
  std::unique_ptr<FolderLock> lock;
  if (o.dist.rank == 0) {
    lock = std::make_unique<FolderLock>(o.train.out_dir, "train");
    MakeDirs(o.train.out_dir);
    const int64_t stale = RemoveStaleTempFiles(o.train.out_dir);
    if (stale > 0)
      std::cerr << "train: removed " << stale << " temp file(s) of an interrupted run in " << o.train.out_dir << "\n";
    if (!o.config_toml.empty()) WriteFileAtomic(JoinPath(o.train.out_dir, "train_config.toml"), o.config_toml);
  }
  if (o.handle_signals) {
    ClearStopSignal();
    InstallStopSignalHandlers();
  }
  const TrainMode mode = o.train.mode;
  const bool needs_triang = ModeUsesTriangulation(mode);
  const bool needs_rig = ModeUsesRotations(mode);

  // Data parallel: join the group first; rank 0 alone logs.
  TrainOptions train_options = o.train;
  std::unique_ptr<Communicator> comm;
  if (o.dist.parallel()) {
    TRIPOSE_CHECK(HaveC10d(), "train: WORLD_SIZE=" << o.dist.world_size
                                                   << " but this build has no c10d process groups (LibTorch "
                                                      "without distributed support or no libgloo-dev); train "
                                                      "with one process");
    // One GPU per process on a machine: cuda -> cuda:LOCAL_RANK.
    if (train_options.device == "cuda") train_options.device = "cuda:" + std::to_string(o.dist.local_rank);
    const torch::Device device =
        train_options.device == "cpu" ? torch::Device(torch::kCPU) : torch::Device(train_options.device);
    comm = Communicator::Create(o.dist, o.comm, device);
  }
  const bool main_rank = o.dist.rank == 0;
  NullStream null_stream;
  std::ostream& log = main_rank ? static_cast<std::ostream&>(std::cerr) : null_stream;
  auto agreed = [&](const std::string& what, const std::function<void()>& fn) {
    if (comm)
      comm->RunAgreed(what, fn);
    else
      fn();
  };

  // Triangulation and rig.
  std::string triang = o.triangulation, cameras = o.cameras;
  if (triang.empty() && (needs_triang || (needs_rig && cameras.empty()))) {
    triang = JoinPath(o.train.out_dir, "triangulation");
    if (o.train.resume && PathExists(JoinPath(triang, "triangulation.json"))) {
      log << "train: reusing the triangulation in " << triang << "\n";
    } else {
      agreed("triangulating", [&] {
        if (!main_rank) return;  // rank 0 triangulates, the others wait for it here
        TriangulateOptions t;
        t.capture_dir = o.capture;
        t.cameras_path = o.cameras;
        t.out_dir = triang;
        t.calib.method = ParseCalibrationMethod(o.triangulation_method, "train --triangulation-method");
        if (o.train.threads > 0) t.calib.threads = o.train.threads;
        log << "train: no --triangulation given: triangulating " << o.capture << " into " << triang
            << (o.cameras.empty() ? " (self-calibrating first)" : "") << "\n";
        RunTriangulateImpl(t);
      });
    }
  }
  if (cameras.empty() && !triang.empty() && PathExists(JoinPath(triang, "cameras.json")))
    cameras = JoinPath(triang, "cameras.json");
  if (needs_rig)
    TRIPOSE_CHECK(!cameras.empty(), "train --mode " << TrainModeName(o.train.mode)
                                                    << ": needs the calibrated rig: --cameras CAMERAS.json (or a "
                                                       "TRIANG_DIR holding cameras.json)");

  const int64_t window = o.train.model.kind == LifterKind::kSingle ? 1 : o.train.model.window;
  WindowDatasetOptions d;
  d.capture_dir = o.capture;
  d.sequences = o.train_seqs;
  d.cameras = o.train_cameras;
  d.window = window;
  d.causal = o.train.model.causal;
  d.min_view_joints = o.min_view_joints;
  if (needs_triang) d.triangulation_dir = triang;
  if (needs_rig) d.cameras_file = cameras;
  switch (mode) {
    case TrainMode::kSupervised:
      d.load_ground_truth = true;
      d.filter = SampleFilter::kValidGroundTruth;
      break;
    case TrainMode::kMvTriang:
    case TrainMode::kMv:
    case TrainMode::kMvCamnet:
      d.filter = SampleFilter::kValidTarget;
      break;
    case TrainMode::kMvReproj:
    case TrainMode::kUp3d:
      d.filter = SampleFilter::kVisible2d;
      break;
  }
  d.load_view_windows = mode == TrainMode::kMvCamnet;
  std::unique_ptr<WindowDataset> train_data;
  agreed("loading the training data", [&] { train_data = std::make_unique<WindowDataset>(d); });
  const WindowDataset& train = *train_data;
  log << "train: " << train.BriefReport() << "\n";

  // Validation selects best.pt. Supervised: against the ground truth. The
  // weakly supervised modes never see 3D labels: against the triangulation;
  // a ground truth, when the capture has one, is scored too (the "eval"
  // records), never used to choose.
  std::unique_ptr<WindowDataset> val, eval;
  std::string val_reference;
  if (!o.val_seqs.empty()) {
    const bool supervised = mode == TrainMode::kSupervised;
    const bool gt = train.capture().has_ground_truth;
    auto base = [&] {
      WindowDatasetOptions v;
      v.capture_dir = o.capture;
      v.sequences = o.val_seqs;
      v.window = window;
      v.causal = o.train.model.causal;
      v.min_view_joints = o.min_view_joints;
      return v;
    };
    if (supervised) {
      WindowDatasetOptions v = base();
      v.load_ground_truth = true;
      v.filter = SampleFilter::kValidGroundTruth;
      val_reference = "ground_truth";
      agreed("loading the validation data", [&] { val = std::make_unique<WindowDataset>(v); });
    } else {
      TRIPOSE_CHECK(!triang.empty() || gt,
                    "train: the capture has no ground truth, so validation scores against a "
                    "triangulation: give --triangulation TRIANG_DIR");
      if (!triang.empty()) {
        WindowDatasetOptions v = base();
        v.triangulation_dir = triang;
        v.filter = SampleFilter::kValidTarget;
        v.min_valid_joints = kNumJoints;
        val_reference = "triangulation";
        agreed("loading the validation data", [&] { val = std::make_unique<WindowDataset>(v); });
      } else {
        log << "train: no triangulation to validate against (--mode " << TrainModeName(mode)
            << "): no best.pt; infer uses last.pt\n";
      }
      if (gt) {
        WindowDatasetOptions v = base();
        v.load_ground_truth = true;
        v.filter = SampleFilter::kValidGroundTruth;
        agreed("loading the evaluation data", [&] { eval = std::make_unique<WindowDataset>(v); });
        log << "train: evaluation " << eval->BriefReport() << " (ground truth: reported, not used to select)\n";
      }
    }
    if (val) log << "train: validation " << val->BriefReport() << " (scored against " << val_reference << ")\n";
  }

  UnpairedPoses unpaired;
  if (mode == TrainMode::kUp3d) {
    if (!o.unpaired_seqs.empty()) unpaired.AddCaptureSequences(train.capture(), o.unpaired_seqs);
    // The critic scores motion: every file is resampled to the capture's
    // frame rate, so that real and lifted motion move at the same speed.
    const double fps = train.capture().fps;
    for (const auto& f : o.unpaired_motion) AddUnpairedMotionFile(f, fps, &unpaired);
    if (!o.unpaired_motion.empty())
      log << "train: " << o.unpaired_motion.size() << " unpaired motion file(s), resampled to " << fps << " fps\n";
    TRIPOSE_CHECK(unpaired.frames() > 0, "train --mode up3d: the unpaired motion has no complete pose");
    log << "train: " << unpaired.frames() << " unpaired 3D poses\n";
  }

  TrainInputs in;
  in.train = &train;
  in.val = val.get();
  in.eval = eval.get();
  in.unpaired = mode == TrainMode::kUp3d ? &unpaired : nullptr;
  in.data = {{"capture", o.capture},
             {"triangulation", triang},
             {"cameras", cameras},
             {"train_seqs", ListJson(o.train_seqs)},
             {"val_seqs", ListJson(o.val_seqs)},
             {"train_cameras", ListJson(o.train_cameras)},
             {"unpaired_seqs", ListJson(o.unpaired_seqs)},
             {"unpaired_motion", ListJson(o.unpaired_motion)},
             {"window", window},
             {"min_view_joints", o.min_view_joints},
             {"normalisation", "u' = 2u/w - 1, v' = 2v/w - h/w (image width w, height h), then the model's input "
                               "normalisation (train.model.input: root-centred and scaled, or as it is)"},
             {"output", "root-relative metres in the camera frame, (17,3) per centre frame"}};
  in.comm = comm.get();
  if (comm)
    log << "train: data parallel over " << comm->size() << " processes (" << comm->backend() << ", global batch "
        << o.train.batch << ", about " << o.train.batch / comm->size() << " per process)\n";
  // The caller's callback, and SIGINT/SIGTERM when this run handles them:
  // either stops the run after the current step.
  TrainHooks hooks = o.hooks;
  hooks.on_step = [user = o.hooks.on_step, signals = o.handle_signals](int64_t step, double loss) {
    TrainCallbackReturn ret = user ? user(step, loss) : TrainCallbackReturn::kContinue;
    if (signals && StopSignalReceived()) ret = TrainCallbackReturn::kStop;
    return ret;
  };
  TrainResult r = Train(train_options, in, hooks);
  if (o.handle_signals) ClearStopSignal();
  log << "train: " << r.BriefReport() << "\n";
  // Warnings go to stderr on the main rank whatever the progress style.
  if (main_rank)
    for (const std::string& w : r.warnings) std::cerr << "train: warning: " << w << "\n";
  return r;
}

}  // namespace tripose

#endif  // TRIPOSE_HAVE_TORCH
