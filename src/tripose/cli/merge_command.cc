#include <iostream>

#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"
#include "tripose/pipeline/merge.h"

namespace tripose {
namespace {

int RunMerge(int argc, char** argv) {
  CLI::App app{
      "Merge several captures, each with its own rig (and its own triangulation and calibrated cameras), into one "
      "capture that `tripose train` learns from: cameras become <name>_<camera>, sequences <name>_<sequence>, and a "
      "sequence is seen only by its own part's cameras, so the multi-view losses never mix two rigs. Example: "
      "tripose merge --capture rigA --triangulation triA --capture rigB --triangulation triB --out all; then "
      "tripose train --capture all --triangulation all/triangulation ... See docs/training.md.",
      "merge"};
  MergeOptions o;
  app.add_option("--capture", o.captures, "capture directory of one part (repeatable, in order)")->required();
  app.add_option("--triangulation", o.triangulations,
                 "TRIANG_DIR of each part, in the order of --capture (repeatable; all or none): copied into "
                 "OUT/triangulation, the per-camera poses renamed");
  app.add_option("--cameras", o.cameras,
                 "CAMERAS.json of each part, in the order of --capture (repeatable; default: TRIANG_DIR/cameras.json): "
                 "merged into OUT/cameras.json, each part keeping its own world frame");
  app.add_option("--names", o.names,
                 "one name per part, comma-separated, prefixed to its cameras and sequences (default: p0,p1,...)")
      ->delimiter(',');
  app.add_option("--out", o.out, "the merged capture's folder (written as a whole; not an input)")->required();
  return RunCommand(app, argc, argv, [&] {
    const MergeSummary s = RunMergeImpl(o);
    std::cout << s.BriefReport();
  });
}

}  // namespace

int RunMergeCommand(int argc, char** argv) { return RunMerge(argc, argv); }

}  // namespace tripose
