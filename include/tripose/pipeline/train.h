// `tripose train`: trains a lifter on a capture (learn/trainer.h).
//
//   tripose train --capture CAPTURE [--triangulation TRIANG_DIR] [--cameras CAMERAS.json]
//                 --train-seqs a,b,c --val-seqs d --mode MODE --model gru|tcn|single
//                 --window 27 --hidden H --epochs E --seed S --threads T --out MODEL_DIR
//                 [--resume] [--batch B] [--lr LR] [--device cpu|cuda]
//                 [--nproc N] [--dist-backend gloo|nccl|auto] [--dist-timeout S] [--bucket-mb MB]
//
// Data:
//   - the training windows come from the train sequences, every camera (or
//     --train-cameras); only supervised mode reads the ground truth for them;
//   - the mv modes need a triangulation and the rig: --triangulation
//     TRIANG_DIR (from `tripose triangulate`) and --cameras CAMERAS.json
//     (default TRIANG_DIR/cameras.json). Without --triangulation they
//     triangulate first (RunTriangulateImpl, self-calibrating when no
//     --cameras is given) into MODEL_DIR/triangulation, reused by --resume;
//   - validation (every epoch) runs on the val sequences against the ground
//     truth when the capture has it (evaluation only), else against the
//     triangulation; options.json and metrics.jsonl say which;
//   - up3d takes its unpaired 3D motion from the ground truth of
//     --unpaired-seqs (checked disjoint from the train and val sequences)
//     and/or mocap files (--unpaired-motion, io/motion.h).
// SIGINT/SIGTERM: the trainer writes a checkpoint and returns (interrupted).
//
// Data parallel (learn/trainer.h, learn/distributed.h): `--nproc N` on one
// machine launches N workers of this binary (pipeline/launch.h) that join
// a c10d group on loopback; on several machines run one `tripose train` per
// process with RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR, MASTER_PORT set
// (core/distributed_env.h). Rank 0 triangulates first when needed (the
// others wait), every rank loads the data, rank 0 alone prints and writes.
#pragma once

#ifdef TRIPOSE_HAVE_TORCH

#include <string>
#include <vector>

#include "tripose/core/distributed_env.h"
#include "tripose/learn/distributed.h"
#include "tripose/learn/trainer.h"

namespace tripose {

struct TrainCommandOptions {
  std::string capture;                           // CAPTURE directory (capture.json)
  std::string triangulation;                     // TRIANG_DIR; empty: triangulate first (modes that need it)
  std::string cameras;                           // CAMERAS.json; empty: TRIANG_DIR/cameras.json
  std::vector<std::string> train_seqs;           // training sequences (non-empty)
  std::vector<std::string> val_seqs;             // validation sequences (may be empty)
  std::vector<std::string> train_cameras;        // cameras giving training samples; empty: every camera
  std::vector<std::string> unpaired_seqs;        // up3d: sequences whose ground truth is the unpaired motion
  std::vector<std::string> unpaired_motion;      // up3d: mocap files (BVH, ASF/AMC, .npy) of unpaired motion
  std::string triangulation_method = "default";  // when triangulating first: default | paper
  int min_view_joints = 8;                       // 2D joints for a view to enter L_R
  TrainOptions train;                            // mode, model, epochs, batch, lr, seed, threads, out_dir, ...
  bool handle_signals = true;                    // install SIGINT/SIGTERM -> checkpoint and stop
  std::string config_toml;                       // written as MODEL_DIR/train_config.toml at the start (empty: none)
  DistributedEnv dist;                           // this process's rank in a data-parallel group (default: alone)
  CommunicatorOptions comm;                      // backend, timeout and gradient bucket size when dist.parallel()
  TrainHooks hooks;                              // callbacks for callers in this process (the demo's time budget)
  void Check() const;
};

TrainResult RunTrainImpl(const TrainCommandOptions& options);

// up3d: adds the mocap file's motion (io/motion.h) to `out`, resampled from
// the file's frame rate to `fps` (the capture's), so that the motion critic
// compares real and lifted motion at one speed. Returns the poses added.
int64_t AddUnpairedMotionFile(const std::string& path, double fps, UnpairedPoses* out);

// `train --nproc N` on one machine: runs N workers of this program with the
// same command line (`command_args`: argv after the program name), each with
// RANK/WORLD_SIZE/LOCAL_RANK/MASTER_ADDR/MASTER_PORT set, and waits for them
// (pipeline/launch.h). Returns true when they were stopped by SIGINT/SIGTERM
// (each wrote its checkpoint); throws Error when one failed or when `env`
// already came from those variables.
bool LaunchTrainWorkers(int nproc, const std::vector<std::string>& command_args, const DistributedEnv& env);

}  // namespace tripose

#endif  // TRIPOSE_HAVE_TORCH
