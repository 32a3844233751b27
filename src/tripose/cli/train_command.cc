// `tripose train` (pipeline/train.h). Built only with LibTorch.
#ifdef TRIPOSE_HAVE_TORCH

#include <cstdlib>
#include <iostream>
#include <functional>
#include <map>
#include <memory>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/split.h"
#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"
#include "tripose/pipeline/train.h"

namespace tripose {

namespace {

// Every TrainOptions field with a flag (learn/train_options.h's table), in
// the table's order; the defaults shown are those of `t`. Named choices (mode,
// model, progress) are kept as given and parsed once by the returned
// function, inside the command's body, so that a bad name is an error exit
// with the valid names like any other bad input.
std::function<void()> AddTrainOptionFlags(CLI::App* app, TrainOptions* t) {
  using Type = TrainOptionField::Type;
  auto names = std::make_shared<std::map<std::string, std::string>>();
  for (const TrainOptionField& f : TrainOptionFields()) {
    if (f.flag.empty()) continue;
    if (f.type == Type::kChoice) {
      std::string& given = (*names)[f.key];
      given = f.get_name(*t);
      app->add_option(f.flag, given, f.help)->capture_default_str();
      continue;
    }
    void* m = f.member(*t);
    CLI::Option* opt = nullptr;
    switch (f.type) {
      case Type::kInt:
        opt = app->add_option(f.flag, *static_cast<int*>(m), f.help);
        break;
      case Type::kInt64:
        opt = app->add_option(f.flag, *static_cast<int64_t*>(m), f.help);
        break;
      case Type::kUInt64:
        opt = app->add_option(f.flag, *static_cast<uint64_t*>(m), f.help);
        break;
      case Type::kDouble:
        opt = app->add_option(f.flag, *static_cast<double*>(m), f.help);
        break;
      case Type::kString:
        opt = app->add_option(f.flag, *static_cast<std::string*>(m), f.help);
        break;
      case Type::kBool:
        app->add_flag(f.flag, *static_cast<bool*>(m), f.help);
        continue;
      case Type::kChoice:
        continue;
    }
    if (f.key == "out_dir") {
      opt->required();
    } else {
      opt->capture_default_str();
    }
  }
  return [names, t] {
    for (const TrainOptionField& f : TrainOptionFields())
      if (f.type == TrainOptionField::Type::kChoice && !f.flag.empty())
        f.set_name(*t, names->at(f.key), "train " + f.flag);
  };
}

}  // namespace

int RunTrainCommand(int argc, char** argv) {
  CLI::App app{
      "Train a 2D-to-3D lifter (GRUA, VideoPose3D TCN or single-frame) on a capture: supervised, "
      "weakly supervised by multi-view triangulation and re-projection (mv*), or unpaired (up3d). "
      "Writes MODEL_DIR/{options.json, last.pt, best.pt, metrics.jsonl}; Ctrl-C saves a checkpoint "
      "that --resume continues exactly.",
      "train"};
  TrainCommandOptions o;
  TrainOptions& t = o.train;
  std::string train_seqs, val_seqs, train_cams, unpaired_seqs, unpaired_motion;
  app.add_option("--capture", o.capture, "capture directory (capture.json)")->required();
  app.add_option("--triangulation", o.triangulation,
                 "TRIANG_DIR from `tripose triangulate` (default: the mv modes triangulate first into "
                 "MODEL_DIR/triangulation)");
  app.add_option("--cameras", o.cameras, "CAMERAS.json of the calibrated rig (default: TRIANG_DIR/cameras.json)");
  app.add_option("--train-seqs", train_seqs, "comma-separated training sequences")->required();
  app.add_option("--val-seqs", val_seqs, "comma-separated validation sequences (scored every epoch)");
  app.add_option("--train-cameras", train_cams, "comma-separated cameras giving training samples (default: all)");
  const std::function<void()> parse_named_choices = AddTrainOptionFlags(&app, &t);
  app.add_option("--unpaired-seqs", unpaired_seqs,
                 "up3d: comma-separated sequences of this capture whose ground truth is the unpaired 3D motion "
                 "(not trained or validated on)");
  app.add_option("--unpaired-motion", unpaired_motion,
                 "up3d: comma-separated mocap files (BVH, ASF/AMC, (F,17,3) .npy) of unpaired 3D motion");
  app.add_option("--min-view-joints", o.min_view_joints, "2D joints a view needs in a frame to enter L_R")
      ->capture_default_str();
  app.add_option("--triangulation-method", o.triangulation_method, "when triangulating first: default | paper")
      ->capture_default_str();
  int nproc = 1;
  app.add_option("--nproc", nproc,
                 "data-parallel worker processes on this machine (c10d Gloo on loopback; --batch is the global "
                 "batch, split over them; set --threads per process). Several machines: run one process each "
                 "with RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR, MASTER_PORT set instead")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--dist-backend", o.comm.backend, "data parallel: gloo | nccl | auto (nccl with --device cuda)")
      ->capture_default_str();
  app.add_option("--dist-timeout", o.comm.timeout_s, "data parallel: rendezvous and collective timeout, seconds")
      ->capture_default_str();
  app.add_option("--bucket-mb", o.comm.bucket_mb, "data parallel: gradient all-reduce bucket size, MiB")
      ->capture_default_str();
  bool interrupted = false;
  const int rc = RunCommand(app, argc, argv, [&] {
    const bool launched = std::getenv("TRIPOSE_LAUNCHED") != nullptr;
    o.dist = DistributedEnv::FromEnvironment();
    if (nproc > 1 && !launched) {
      // The launcher: N workers of this program with the same flags.
      interrupted = LaunchTrainWorkers(nproc, std::vector<std::string>(argv, argv + argc), o.dist);
      if (interrupted) std::cerr << "train: interrupted; continue with --resume\n";
      return;
    }
    if (launched)
      TRIPOSE_CHECK(o.dist.world_size == nproc,
                    "train: launched as " << o.dist.BriefReport() << " but --nproc " << nproc);
    o.train_seqs = SplitComma(train_seqs);
    o.val_seqs = SplitComma(val_seqs);
    o.train_cameras = SplitComma(train_cams);
    o.unpaired_seqs = SplitComma(unpaired_seqs);
    o.unpaired_motion = SplitComma(unpaired_motion);
    parse_named_choices();
    o.config_toml = ResolvedConfig(app);
    const TrainResult r = RunTrainImpl(o);
    interrupted = r.interrupted;
    if (interrupted && o.dist.rank == 0)
      std::cerr << "train: interrupted; checkpoint written to " << r.last_checkpoint << "; continue with --resume\n";
  });
  // 130 = 128 + SIGINT, the usual status of a run stopped by Ctrl-C.
  return rc == 0 && interrupted ? 130 : rc;
}

}  // namespace tripose

#endif  // TRIPOSE_HAVE_TORCH
