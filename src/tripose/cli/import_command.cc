#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <iostream>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/split.h"
#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"
#include "tripose/pipeline/import.h"

namespace tripose {
namespace {

// `import video VIDEO...`: the same as `detect VIDEO...` with the flags both
// share; runs tripose-learn (beside this program), which has the detector.
[[noreturn]] void RunDetectInstead(const CLI::App& app, const ImportOptions& o, const std::string& camera_names,
                                   bool main_only, bool quiet) {
  for (const char* f : {"--format", "--continuity", "--max-gap", "--track-gap", "--track-gate", "--no-detector-ids",
                        "--image-size"})
    TRIPOSE_CHECK(app.count(f) == 0, "import video: " << f << " is not used with videos (tripose detect --help)");
  std::vector<std::string> args = {"", "detect"};
  args.insert(args.end(), o.inputs.begin(), o.inputs.end());
  auto add = [&](const char* flag, const std::string& value) {
    args.push_back(flag);
    args.push_back(value);
  };
  add("--out", o.out);
  if (!o.calib.empty()) add("--calib", o.calib);
  if (app.count("--calib-metres-per-unit")) add("--calib-metres-per-unit", std::to_string(o.calib_metres_per_unit));
  if (app.count("--focal")) add("--focal", std::to_string(o.focal_px));
  if (app.count("--fov")) add("--fov", std::to_string(o.fov_deg));
  if (app.count("--fps")) add("--fps", std::to_string(o.fps));
  if (!o.sequence.empty()) add("--sequence", o.sequence);
  if (!camera_names.empty()) add("--cameras", camera_names);
  if (app.count("--min-confidence")) add("--min-confidence", std::to_string(o.select.min_confidence));
  if (app.count("--max-people")) add("--max-people", std::to_string(o.tracking.max_people));
  if (main_only) args.push_back("--main-only");
  if (o.append) args.push_back("--append");
  if (o.replace) args.push_back("--replace");
  if (quiet) args.push_back("--quiet");
  args[0] = JoinPath(ExecutableDir(), "tripose-learn");
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::cerr << "import video: running tripose detect (the built-in MoveNet Thunder; docs/detect.md)\n";
  ::execv(argv[0], argv.data());
  TRIPOSE_FAIL("import video: cannot run " << args[0] << " (" << std::strerror(errno)
                                           << "): the detector lives in tripose-learn, built with LibTorch");
}

}  // namespace

int RunImport(int argc, char** argv) {
  CLI::App app{
      "Import 2D detector output into a capture: OpenPose JSON folders (BODY_25 / BODY_25B), AlphaPose "
      "results (COCO-17 / HALPE-26), COCO-style keypoint results, MMPose/RTMPose predictions (COCO-17, "
      "HALPE-26, the body of COCO-WholeBody) or DeepLabCut CSVs (single or multi-animal, body parts with COCO-17 "
      "names), one input per camera, every person tracked, mapped to the "
      "H36M-17 skeleton (docs/skeletons.md). Intrinsics come from a Pose2Sim/anipose TOML (--calib), or "
      "from --image-size with --focal or --fov. See docs/import.md.",
      "import"};
  ImportOptions o;
  std::string image_size, camera_names;
  app.add_option("detector", o.detector,
                 "openpose | alphapose | coco | mmpose | deeplabcut | video (videos: runs `tripose detect` with the "
                 "built-in MoveNet and the flags both share)")
      ->required()
      ->check(CLI::IsMember({"openpose", "alphapose", "coco", "mmpose", "deeplabcut", "video"}));
  app.add_option("inputs", o.inputs,
                 "one input per camera: a folder of per-frame JSON (openpose; mmpose --pred-out-dir) or a results "
                 "JSON (alphapose, coco; mmpose --save-predictions or a video's prediction list), a .csv (deeplabcut), "
                 "a video (video), in the order of the calibration's cameras")
      ->required();
  app.add_option("--out", o.out, "capture directory to write")->required();
  app.add_option("--calib", o.calib,
                 "Pose2Sim/anipose calibration TOML (intrinsics; extrinsics go to "
                 "reference_cameras.json)");
  app.add_option("--calib-metres-per-unit", o.calib_metres_per_unit,
                 "metres per translation unit of the TOML (Pose2Sim: 1; anipose in mm: 0.001)")
      ->capture_default_str();
  app.add_option("--format", o.format,
                 "detector skeleton: auto, body25, body25b, blazepose (openpose; MediaPipe BlazePose's 33 landmarks as Pose2Sim's converter writes them); auto, coco17, halpe26, coco133 (alphapose, mmpose; coco133 = COCO-WholeBody); auto, "
                 "coco17 (coco, deeplabcut)")
      ->capture_default_str();
  app.add_option("--fps", o.fps,
                 "frame rate; 0: [project] frame_rate of a Pose2Sim Config.toml at or above the inputs, else 30")
      ->capture_default_str();
  app.add_option("--sequence", o.sequence, "sequence name (default: the folder holding the inputs, skipping pose*)");
  app.add_option("--camera-names", camera_names,
                 "comma-separated camera names (default: the calibration's names, else the input names)");
  app.add_option("--image-size", image_size, "WxH in pixels, required without --calib");
  app.add_option("--focal", o.focal_px, "focal length in pixels without --calib (0: from --fov)")
      ->capture_default_str();
  app.add_option("--fov", o.fov_deg,
                 "horizontal field of view in degrees without --calib (0: 60 unless --focal is given)")
      ->capture_default_str();
  app.add_option("--min-confidence", o.select.min_confidence,
                 "keypoints with a confidence at or below this are missing")
      ->capture_default_str();
  app.add_option("--continuity", o.select.continuity,
                 "main person: weight of the overlap with the previous pick (0: largest box x confidence only)")
      ->capture_default_str();
  app.add_option("--max-gap", o.select.max_gap, "main person: frames after which the previous pick is forgotten")
      ->capture_default_str();
  bool main_only = false;
  app.add_flag("--main-only", main_only,
               "write only the main person per camera (capture version 1); by default every person is tracked and "
               "kept (version 2: calibrate matches the people across cameras, triangulate writes each)");
  app.add_option("--max-people", o.tracking.max_people,
                 "everyone: detections kept per frame and camera (the largest x most confident); the rest are "
                 "counted as dropped")
      ->capture_default_str();
  app.add_option("--track-gap", o.tracking.max_gap,
                 "everyone: frames a person may go undetected and keep their track")
      ->capture_default_str();
  app.add_option("--track-gate", o.tracking.gate,
                 "everyone: the most a detection may move from its track's prediction, as a share of the person's "
                 "size (mean joint distance / box diagonal)")
      ->capture_default_str();
  app.add_flag("--no-detector-ids", [&](int64_t) { o.tracking.use_source_ids = false; },
               "everyone: ignore the detector's own track ids (AlphaPose idx, OpenPose person_id)");
  bool quiet = false;
  app.add_flag("--quiet", quiet, "no progress bars on stderr while the detector files are read");
  app.add_flag("--append", o.append,
               "--out already holds a capture: add this import as another sequence (a session of several trials; "
               "same cameras, intrinsics and fps), e.g. the static trial beside the balancing one");
  app.add_flag("--replace", o.replace, "--out already holds a capture: overwrite it");
  return RunCommand(app, argc, argv, [&] {
    if (o.detector == "video") RunDetectInstead(app, o, camera_names, main_only, quiet);
    o.progress = !quiet;
    o.people = !main_only;
    ParseImageSizeFlag(image_size, "import", &o.image_width, &o.image_height);
    o.camera_names = SplitComma(camera_names);
    o.config_toml = ResolvedConfig(app);
    const ImportSummary s = RunImportImpl(o);
    std::cout << s.BriefReport();
  });
}

int RunImportCommand(int argc, char** argv) { return RunImport(argc, argv); }

}  // namespace tripose
