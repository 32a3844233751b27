#include "tripose/pipeline/filter.h"

#include <cmath>
#include <filesystem>
#include <sstream>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/joint_array.h"
#include "tripose/core/json.h"
#include "tripose/core/output_folder.h"
#include "tripose/io/capture.h"

namespace tripose {

void FilterOptions::Check() const {
  TRIPOSE_CHECK(!poses.empty(), "filter: give the poses (.npy)");
  TRIPOSE_CHECK(!out.empty(), "filter: give --out OUT.npy");
  std::error_code ec1, ec2;
  TRIPOSE_CHECK(std::filesystem::weakly_canonical(out, ec1) != std::filesystem::weakly_canonical(poses, ec2),
                "filter: --out must not be the input (" << out << "); the input stays as it is");
  TRIPOSE_CHECK(filter.fps > 0 || !capture.empty(), "filter: give --fps or --capture (the frame rate the cutoff is in)");
}

std::string FilterResult::BriefReport() const {
  std::ostringstream os;
  os << frames << " frames x " << joints << " joints: " << description << "\n  " << stats.BriefReport() << "\n";
  return os.str();
}

FilterResult RunFilterImpl(const FilterOptions& o) {
  o.Check();
  PoseFilterOptions f = o.filter;
  if (f.fps <= 0) f.fps = ReadCapture(o.capture).fps;
  f.Check();
  const JointArray poses = ReadJointArray(o.poses, 3);
  TRIPOSE_CHECK(poses.frames > 0, o.poses << ": no frames");
  FilterResult r;
  r.frames = poses.frames;
  r.joints = poses.joints;
  r.description = f.Describe();
  const JointArray out = FilterPoses(poses, f, &r.stats);
  RemoveStaleTempSiblings(o.out);
  WriteJointArray(o.out, out);
  Json rep = {{"format", "tripose-filter"},
              {"version", 1},
              {"input", o.poses},
              {"filter", r.description},
              {"fps", f.fps},
              {"order", f.order},
              {"cutoff_hz", f.cutoff_hz},
              {"fill_gaps", f.fill_gaps},
              {"interpolation", GapInterpolationName(f.interpolation)},
              {"frames", r.frames},
              {"samples_present", r.stats.samples_present},
              {"samples_filled", r.stats.samples_filled},
              {"gaps_filled", r.stats.gaps_filled},
              {"gaps_left", r.stats.gaps_left},
              {"runs_filtered", r.stats.runs_filtered},
              {"runs_too_short", r.stats.runs_too_short}};
  WriteJsonFile(o.out + ".filter.json", rep);
  return r;
}

}  // namespace tripose
