#include <iostream>

#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"
#include "tripose/core/fs.h"
#include "tripose/pipeline/filter.h"

namespace tripose {
namespace {

int RunFilter(int argc, char** argv) {
  CLI::App app{
      "Fill short gaps and low-pass a 3D pose sequence ((F,J,3) .npy, NaN = missing) with a zero-lag Butterworth "
      "filter, as Pose2Sim's filtering step. Writes OUT.npy and OUT.npy.filter.json (the filter and its counts). "
      "Example: tripose filter TRIANG/walk/pose3d_world.npy --capture CAPTURE --cutoff 6 --fill-gaps 10 "
      "--out walk.filtered.npy; then tripose export walk.filtered.npy ...",
      "filter"};
  FilterOptions o;
  std::string interpolation = GapInterpolationName(o.filter.interpolation);
  app.add_option("poses", o.poses, "(F,J,3) .npy of 3D poses (NaN = missing), e.g. TRIANG/<seq>/pose3d_world.npy")
      ->required();
  app.add_option("--out,-o", o.out, "the filtered .npy (not the input)")->required();
  app.add_option("--fps", o.filter.fps, "frames per second of the poses (0: the fps of --capture)")
      ->capture_default_str();
  app.add_option("--capture", o.capture, "capture directory to take the fps from");
  app.add_option("--cutoff", o.filter.cutoff_hz,
                 "Butterworth cutoff in Hz, below fps/2 (0: no low-pass, gap filling only); applied forward and "
                 "backward, so -6 dB at the cutoff and no lag")
      ->capture_default_str();
  app.add_option("--order", o.filter.order, "Butterworth order, 1-8 (each pass; the zero-lag result has twice the roll-off)")
      ->capture_default_str();
  app.add_option("--fill-gaps", o.filter.fill_gaps,
                 "fill gaps of at most this many frames between two present samples of a joint (0: none); longer, "
                 "leading and trailing gaps stay missing")
      ->capture_default_str();
  app.add_option("--interpolation", interpolation,
                 "how gaps are filled: linear between the filtered samples each side, or cubic (a natural cubic spline through the joint's filtered samples; it overshoots next to noisy samples)")
      ->capture_default_str();
  return RunCommand(app, argc, argv, [&] {
    o.filter.interpolation = ParseGapInterpolation(interpolation, "filter: --interpolation");
    const FilterResult r = RunFilterImpl(o);
    WriteFileAtomic(o.out + ".config.toml", ResolvedConfig(app));
    std::cout << r.BriefReport() << "  wrote " << o.out << "\n";
  });
}

}  // namespace

int RunFilterCommand(int argc, char** argv) { return RunFilter(argc, argv); }

}  // namespace tripose
