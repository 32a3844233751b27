// `tripose train` (pipeline/train.h). Built only with LibTorch.
#ifdef TRIPOSE_HAVE_TORCH

#include <cstdlib>
#include <iostream>
#include <map>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/split.h"
#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"
#include "tripose/pipeline/train.h"

namespace tripose {

int RunTrainCommand(int argc, char** argv) {
  CLI::App app{
      "Train a 2D-to-3D lifter (GRUA, VideoPose3D TCN or single-frame) on a capture: supervised, "
      "weakly supervised by multi-view triangulation and re-projection (mv*), or unpaired (up3d). "
      "Writes MODEL_DIR/{options.json, last.pt, best.pt, metrics.jsonl}; Ctrl-C saves a checkpoint "
      "that --resume continues exactly.",
      "train"};
  TrainCommandOptions o;
  TrainOptions& t = o.train;
  std::string train_seqs, val_seqs, train_cams, unpaired_seqs, unpaired_motion, progress = "auto";
  app.add_option("--capture", o.capture, "capture directory (capture.json)")->required();
  app.add_option("--triangulation", o.triangulation,
                 "TRIANG_DIR from `tripose triangulate` (default: the mv modes triangulate first into "
                 "MODEL_DIR/triangulation)");
  app.add_option("--cameras", o.cameras, "CAMERAS.json of the calibrated rig (default: TRIANG_DIR/cameras.json)");
  app.add_option("--train-seqs", train_seqs, "comma-separated training sequences")->required();
  app.add_option("--val-seqs", val_seqs, "comma-separated validation sequences (scored every epoch)");
  app.add_option("--train-cameras", train_cams, "comma-separated cameras giving training samples (default: all)");
  std::string mode = TrainModeName(t.mode);
  app.add_option("--mode", mode, "supervised | mv-triang | mv-reproj | mv | mv+camnet | up3d")->capture_default_str();
  std::string model_kind = LifterKindName(t.model.kind);
  app.add_option("--model", model_kind, "lifter: gru (GRUA) | tcn (VideoPose3D) | single (GRUA, one frame)")
      ->capture_default_str();
  app.add_option("--window", t.model.window, "frames per window (odd; tcn: a power of 3; single: 1)")
      ->capture_default_str();
  app.add_option("--hidden", t.model.hidden,
                 "GRU width and FC width together (1024 -> FC 1000, the full size; 256: a small CPU model; tcn: "
                 "channels)")
      ->capture_default_str();
  app.add_option("--blocks", t.model.num_blocks, "residual blocks of the FC head")->capture_default_str();
  app.add_option("--dropout", t.model.dropout, "dropout probability (tcn)")->capture_default_str();
  app.add_option("--epochs", t.epochs, "epochs (a resumed run continues up to this many)")->capture_default_str();
  app.add_option("--batch", t.batch, "samples per step")->capture_default_str();
  app.add_option("--lr", t.lr, "Adam learning rate")->capture_default_str();
  app.add_option("--lr-decay", t.lr_decay, "learning-rate factor applied after every epoch")->capture_default_str();
  app.add_option("--seed", t.seed, "seed of the weights, the data order and the unpaired sampling")
      ->capture_default_str();
  app.add_option("--threads", t.threads, "CPU threads (0: LibTorch's default)")->capture_default_str();
  app.add_option("--device", t.device, "cpu | cuda (needs a CUDA LibTorch)")->capture_default_str();
  app.add_option("--w-triang", t.weights.triang, "weight of L_T (and of the supervised MPJPE)")->capture_default_str();
  app.add_option("--w-reproj", t.weights.reproj, "weight of L_R")->capture_default_str();
  app.add_option("--w-adv", t.weights.adversarial, "weight of the WGAN generator loss (up3d)")->capture_default_str();
  app.add_option("--n-critic", t.n_critic, "critic steps per lifter step (up3d)")->capture_default_str();
  app.add_option("--critic-lr", t.critic_lr, "SGD learning rate of the critic (up3d)")->capture_default_str();
  app.add_option("--critic-clip", t.critic_clip, "critic weight clipping bound (up3d)")->capture_default_str();
  app.add_option("--critic-hidden", t.critic_hidden, "GRU width of the motion critic (up3d)")->capture_default_str();
  app.add_option("--critic-window", t.critic_window, "frames of motion the critic scores (odd, up3d)")
      ->capture_default_str();
  app.add_option("--unpaired-seqs", unpaired_seqs,
                 "up3d: comma-separated sequences of this capture whose ground truth is the unpaired 3D motion "
                 "(not trained or validated on)");
  app.add_option("--unpaired-motion", unpaired_motion,
                 "up3d: comma-separated mocap files (BVH, ASF/AMC, (F,17,3) .npy) of unpaired 3D motion");
  app.add_option("--unpaired-pitch-max", t.unpaired.pitch_max_deg,
                 "up3d: largest downward tilt of the virtual camera of the unpaired poses, degrees")
      ->capture_default_str();
  app.add_option("--camnet-hidden", t.camnet_hidden, "width of the camera-correction net (0: --hidden)")
      ->capture_default_str();
  app.add_option("--min-view-joints", o.min_view_joints, "2D joints a view needs in a frame to enter L_R")
      ->capture_default_str();
  app.add_option("--triangulation-method", o.triangulation_method, "when triangulating first: default | paper")
      ->capture_default_str();
  app.add_option("--max-steps", t.max_steps_per_epoch, "steps per epoch at most (0: a full pass)")
      ->capture_default_str();
  app.add_option("--checkpoint-every", t.checkpoint_every, "steps between mid-epoch checkpoints (0: epoch ends)")
      ->capture_default_str();
  app.add_option("--log-every", t.log_every, "steps between step lines in metrics.jsonl")->capture_default_str();
  app.add_option("--val-batch", t.val_batch, "samples per validation forward pass")->capture_default_str();
  app.add_option("--progress", progress,
                 "progress on stderr: auto (redraw on a terminal, else a line every 10%) | terminal | lines | "
                 "silent")
      ->capture_default_str();
  app.add_option("--out", t.out_dir, "MODEL_DIR")->required();
  app.add_flag("--resume", t.resume, "continue the run in MODEL_DIR from its last complete checkpoint");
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
    t.progress.style = ParseProgressStyle(progress, "train --progress");
    t.mode = ParseTrainMode(mode);
    t.model.kind = ParseLifterKind(model_kind, "train --model");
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
