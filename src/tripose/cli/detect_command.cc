#include <iostream>

#include "tripose/cli/command.h"
#include "tripose/cli/commands.h"
#include "tripose/core/error.h"
#include "tripose/core/split.h"
#include "tripose/pipeline/detect.h"

namespace tripose {

int RunDetectCommand(int argc, char** argv) {
  CLI::App app{
      "Detect 2D poses in the cameras' videos with the built-in MoveNet models (no other tool needed) and "
      "import them into a capture: one video per camera, every frame through the model, the raw detections "
      "kept in chunks (a killed run resumes), then `import coco` of them. Calibrate and triangulate the capture "
      "as any other. See docs/detect.md.",
      "detect"};
  DetectOptions o;
  std::string model = "thunder", frames, cameras;
  app.add_option("videos", o.videos, "one video per camera (anything OpenCV's FFmpeg reads: mp4, avi, mov, ...)")
      ->required();
  app.add_option("--out", o.out, "capture folder to write (required unless --no-import)");
  app.add_option("--detections", o.detections,
                 "folder for the raw detections (COCO-17 results per camera, in chunks; default: OUT.detections; required with "
                 "--no-import and no --out)");
  app.add_option("--cameras", cameras, "comma-separated camera names (default: the videos' file names without extension)");
  app.add_option("--model", model,
                 "lightning (192 px input, fastest), thunder (256 px, more accurate) or multipose (MultiPose Lightning: "
                 "up to 6 people per frame)")
      ->capture_default_str();
  app.add_option("--model-file", o.model.model,
                 "a TensorFlow.js model.json to run instead of the vendored one of --model (same input and output)");
  app.add_option("--threads", o.threads,
                 "threads (0: all cores): cameras run in parallel, and each camera's model gets threads / cameras")
      ->capture_default_str();
  app.add_option("--frames", frames, "A:B detects frames A to B (0-based, inclusive) only; A: from A to the end");
  app.add_option("--chunk-frames", o.chunk_frames,
                 "frames per detections chunk: a rerun reuses the chunks a killed run finished")
      ->capture_default_str();
  app.add_option("--crop-min-score", o.model.crop_min_score,
                 "single-person models: keypoints above this confidence place the next frame's crop")
      ->capture_default_str();
  app.add_option("--multipose-size", o.model.multipose_size,
                 "multipose: the longer side of the model's input in px (a multiple of 32)")
      ->capture_default_str();
  app.add_option("--min-person-score", o.model.min_person_score, "multipose: people below this box score are dropped")
      ->capture_default_str();
  bool no_import = false, main_only = false, quiet = false;
  app.add_flag("--no-import", no_import, "only detect: write the detections folder, no capture");
  ImportOptions& io = o.import_options;
  io.select.min_confidence = kMoveNetMinConfidence;
  app.add_option("--calib", io.calib,
                 "Pose2Sim/anipose calibration TOML for the intrinsics (its extrinsics go to reference_cameras.json); "
                 "without it K comes from the video size and --focal or --fov");
  app.add_option("--calib-metres-per-unit", io.calib_metres_per_unit, "metres per translation unit of the TOML")
      ->capture_default_str();
  app.add_option("--focal", io.focal_px, "focal length in pixels without --calib (0: from --fov)")
      ->capture_default_str();
  app.add_option("--fov", io.fov_deg, "horizontal field of view in degrees without --calib (0: 60 unless --focal)")
      ->capture_default_str();
  app.add_option("--fps", io.fps, "frame rate (0: the first video's)")->capture_default_str();
  app.add_option("--sequence", io.sequence,
                 "sequence name (default: the videos' folder, or the folder above a videos/ folder)");
  app.add_option("--min-confidence", io.select.min_confidence,
                 "import: keypoints at or below this MoveNet confidence are missing")
      ->capture_default_str();
  app.add_flag("--main-only", main_only, "import only the main person per camera (capture version 1)");
  app.add_option("--max-people", io.tracking.max_people, "import: people kept per frame and camera")
      ->capture_default_str();
  app.add_flag("--append", io.append, "--out already holds a capture: add these videos as another sequence");
  app.add_flag("--replace", io.replace, "--out already holds a capture: overwrite it");
  app.add_flag("--quiet", quiet, "no progress bar on stderr");
  return RunCommand(app, argc, argv, [&] {
    o.model.kind = MoveNetKindFromName(model);
    o.import = !no_import;
    o.progress = !quiet;
    io.people = !main_only;
    io.progress = false;
    io.camera_names = SplitComma(cameras);
    o.camera_names = io.camera_names;
    if (!frames.empty()) {
      const size_t colon = frames.find(':');
      TRIPOSE_CHECK(colon != std::string::npos, "detect: --frames must be A:B or A:, not " << frames);
      try {
        o.first_frame = std::stoll(frames.substr(0, colon));
        const std::string b = frames.substr(colon + 1);
        o.last_frame = b.empty() ? -1 : std::stoll(b);
      } catch (const std::exception&) {
        TRIPOSE_FAIL("detect: --frames must be A:B with whole numbers, not " << frames);
      }
    }
    const DetectSummary s = RunDetectImpl(o);
    std::cout << s.BriefReport();
  });
}

}  // namespace tripose
