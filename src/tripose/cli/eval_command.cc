#include <iostream>

#include "tripose/core/fs.h"
#include "tripose/core/split.h"
#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"
#include "tripose/pipeline/eval.h"

namespace tripose {
namespace {

int RunEval(int argc, char** argv) {
  CLI::App app{
      "Score predicted 3D poses (a lifter's PRED_DIR of <seq>.npy, or a TRIANG_DIR of "
      "<seq>/pose3d_world.npy) against a capture's ground truth: MPJPE, N-MPJPE and P-MPJPE in mm "
      "on root-relative poses, per sequence and overall.",
      "eval"};
  EvalOptions o;
  std::string seqs;
  app.add_option("--pred", o.pred, "prediction directory (PRED_DIR or TRIANG_DIR)")->required();
  app.add_option("--gt", o.gt, "capture directory whose capture.json has a ground_truth block")->required();
  app.add_option("--camera", o.camera,
                 "camera whose frame <seq>.npy predictions are in (default: PRED_DIR/prediction.json, else the "
                 "capture's first camera)");
  app.add_option("--cameras", o.cameras, "also score this CAMERAS.json's relative rotations against the truth");
  app.add_option("--seqs", seqs, "comma-separated sequences to score (default: all with a prediction)");
  app.add_option("--json", o.json_out, "write the table as JSON to this file");
  app.add_flag("--quiet", o.quiet, "do not print the table");
  return RunCommand(app, argc, argv, [&] {
    o.seqs = SplitComma(seqs);
    EvalResult r = RunEvalImpl(o);
    if (!o.json_out.empty()) WriteFileAtomic(o.json_out + ".config.toml", ResolvedConfig(app));
    if (!o.quiet) std::cout << r.Table();
  });
}

}  // namespace

int RunEvalCommand(int argc, char** argv) { return RunEval(argc, argv); }

}  // namespace tripose
