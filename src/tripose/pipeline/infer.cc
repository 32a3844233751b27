#include "tripose/pipeline/infer.h"

#ifdef TRIPOSE_HAVE_TORCH

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <limits>
#include <memory>
#include <filesystem>
#include <sstream>

#include <torch/torch.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/output_folder.h"
#include "tripose/core/safe_path.h"
#include "tripose/core/progress.h"
#include "tripose/io/calibration_toml.h"
#include "tripose/io/capture.h"
#include "tripose/learn/dataset.h"
#include "tripose/learn/streaming.h"
#include "tripose/learn/threading.h"
#include "tripose/learn/trainer.h"
#include "tripose/pipeline/import.h"

namespace tripose {

void InferOptions::Check() const {
  TRIPOSE_CHECK(!capture.empty() || !input.empty(), "infer: --capture CAPTURE or --input INPUT is required");
  TRIPOSE_CHECK(capture.empty() || input.empty(), "infer: give --capture or --input, not both");
  TRIPOSE_CHECK(
      input_format == "auto" || input_format == "capture" || input_format == "openpose" ||
          input_format == "alphapose" || input_format == "coco",
      "infer: --input-format must be auto, capture, openpose, alphapose or coco, got '" << input_format << "'");
  TRIPOSE_CHECK(input_format == "auto" || !input.empty(), "infer: --input-format needs --input");
  TRIPOSE_CHECK(!stream || device == "cpu", "infer --stream: the streaming lifter runs on the CPU (--device cpu)");
  TRIPOSE_CHECK(flip_test == "auto" || flip_test == "on" || flip_test == "off",
                "infer: --flip-test must be auto, on or off, got '" << flip_test << "'");
  TRIPOSE_CHECK(!stream || flip_test != "on",
                "infer --stream --flip-test on: the streaming lifter lifts each frame once (no test-time flip); "
                "leave --flip-test at auto or off");
  TRIPOSE_CHECK(image_width >= 0 && image_height >= 0 && (image_width > 0) == (image_height > 0),
                "infer: --image-size must be WxH with both positive");
  TRIPOSE_CHECK(image_width == 0 || calib.empty(), "infer: give --image-size or --calib, not both");
  TRIPOSE_CHECK(!out_dir.empty(), "infer: --out PRED_DIR is required");
  TRIPOSE_CHECK(batch >= 1, "infer: --batch must be >= 1, got " << batch);
  TRIPOSE_CHECK(threads >= 0, "infer: --threads must be >= 0, got " << threads);
  TRIPOSE_CHECK(device == "cpu" || device == "cuda" || device.rfind("cuda:", 0) == 0,
                "infer: --device must be cpu or cuda[:N], got '" << device << "'");
}

namespace {

// What --input holds: a capture directory, an OpenPose folder, or an
// AlphaPose / COCO results file (told apart by AlphaPose's "box"/"idx").
std::string DetectInputFormat(const std::string& input) {
  namespace fs = std::filesystem;
  std::error_code ec;
  TRIPOSE_CHECK(fs::exists(input, ec), "infer: --input " << input << ": no such file or directory");
  if (fs::is_directory(input, ec)) return PathExists(JoinPath(input, "capture.json")) ? "capture" : "openpose";
  const Json j = ReadJsonFile(input);
  TRIPOSE_CHECK(j.is_array(), "infer: --input " << input
                                                << ": a JSON file that is not a list of detections (AlphaPose or "
                                                   "COCO results); give --input-format");
  if (j.empty()) return "coco";  // either reader then says that it holds no detection
  const Json& e = j.front();
  if (e.is_object() && (e.contains("box") || e.contains("idx"))) return "alphapose";
  return "coco";
}

// Imports one camera's detector output into PRED_DIR/capture (kept), and
// points the options at it.
void ImportDetectorInput(const std::string& format, const std::string& write_dir, InferOptions* o) {
  ImportOptions im;
  im.detector = format;
  im.inputs = {o->input};
  im.out = JoinPath(write_dir, "capture");
  im.sequence = o->sequence;
  if (!o->camera.empty()) im.camera_names = {o->camera};
  if (!o->calib.empty()) {
    const TomlCalibration calib = ReadCalibrationToml(o->calib);
    const Camera* cam = nullptr;
    std::string names;
    for (const Camera& c : calib.cameras) {
      names += (names.empty() ? "" : ", ") + c.name;
      if (c.name == o->camera) cam = &c;
    }
    if (cam == nullptr && o->camera.empty() && calib.cameras.size() == 1) cam = &calib.cameras[0];
    TRIPOSE_CHECK(cam != nullptr, "infer: --calib " << o->calib << " has cameras " << names << "; "
                                                    << (o->camera.empty() ? "name one with --camera"
                                                                          : "none is named '" + o->camera + "'"));
    im.image_width = cam->width;
    im.image_height = cam->height;
    im.focal_px = cam->MeanFocal();
    // The capture's camera gets the TOML camera's name made safe ("cam 2" -> "cam_2").
    o->camera = MakeSafeName(cam->name, "cam1");
    im.camera_names = {o->camera};
  } else {
    TRIPOSE_CHECK(o->image_width > 0, "infer: --input "
                                          << o->input << " is " << format
                                          << " output, which has no image size: give --image-size WxH (the 2D is "
                                             "normalised by the image width) or --calib TOML");
    im.image_width = o->image_width;
    im.image_height = o->image_height;
    im.fov_deg = kImportDefaultFovDeg;  // the focal length does not enter the lifter's input
  }
  const ImportSummary summary = RunImportImpl(im);
  if (o->progress)
    for (const auto& w : summary.warnings) std::cerr << "infer: import: " << w << "\n";
  o->capture = im.out;
  if (o->camera.empty()) o->camera = summary.cameras.at(0).name;
}

}  // namespace

Json InferResult::ToJson() const {
  Json j;
  j["capture"] = capture;
  j["camera"] = camera;
  j["frames"] = frames;
  j["seconds"] = seconds;
  j["frames_per_s"] = frames_per_s;
  j["flip_test"] = flip_test;
  j["warnings"] = warnings;
  if (stream) {
    j["stream"] = true;
    j["ms_per_frame"] = frames > 0 ? 1000 * seconds / frames : 0.0;
    j["max_ms_per_frame"] = max_ms_per_frame;
  }
  j["sequences"] = Json::array();
  for (const auto& s : sequences)
    j["sequences"].push_back(
        {{"name", s.name}, {"frames", s.frames}, {"frames_without_2d", s.frames_without_2d}, {"path", s.path}});
  return j;
}

std::string InferResult::BriefReport() const {
  std::ostringstream ss;
  ss << sequences.size() << " sequence(s), " << frames << " frames in " << seconds << " s (" << frames_per_s
     << " frames/s)" << (flip_test ? ", each window also lifted mirrored (test-time flip)" : "");
  if (stream && frames > 0)
    ss << "; streamed frame by frame: " << 1000 * seconds / frames << " ms per frame on average, "
       << max_ms_per_frame << " ms at most";
  return ss.str();
}

InferResult RunInferImpl(const InferOptions& options) {
  options.Check();
  InferOptions o = options;
  // PRED_DIR is written as a whole (core/output_folder.h), by one process at
  // a time; the reports name the final folder.
  StagedFolder staged(o.out_dir, "infer", "prediction.json");
  const std::string out_dir = staged.path();
  std::string capture_reported = o.capture;
  std::string input_format;
  if (!o.input.empty()) {
    input_format = o.input_format == "auto" ? DetectInputFormat(o.input) : o.input_format;
    if (input_format == "capture") {
      TRIPOSE_CHECK(o.image_width == 0 && o.calib.empty() && o.sequence.empty(),
                    "infer: --image-size, --calib and --sequence are for detector input; a capture has its own");
      o.capture = o.input;
      capture_reported = o.capture;
    } else {
      TRIPOSE_CHECK(o.seqs.empty(),
                    "infer: --seqs is for a capture; detector input is one sequence (--sequence "
                    "names it)");
      ImportDetectorInput(input_format, out_dir, &o);
      capture_reported = JoinPath(o.out_dir, "capture");
    }
  }
  torch::Device device(torch::kCPU);
  if (o.device != "cpu") {
    TRIPOSE_CHECK(torch::cuda::is_available(), "infer --device " << o.device
                                                                 << ": no CUDA device (this LibTorch build has no "
                                                                    "CUDA or no GPU is visible)");
    device = torch::Device(o.device);
  }
  if (o.threads > 0) SetComputeThreads(o.threads);
  std::string model = o.model_dir;
  if (model.empty()) {
    model = DefaultLifterModel();
    if (o.progress)
      std::cerr << "infer: no --model: the default lifter " << model
                << " (trained on synthetic captures of CMU mocap; its errors: docs/training.md)\n";
  }
  LoadedLifter lifter = LoadLifter(model, o.checkpoint);
  lifter.model->to(device);
  lifter.model->eval();

  const Capture cap = ReadCapture(o.capture);
  if (o.camera.empty()) {
    std::string names;
    for (const Camera& c : cap.cameras) names += (names.empty() ? "" : ", ") + c.name;
    TRIPOSE_CHECK(cap.cameras.size() == 1, JoinPath(o.capture, "capture.json")
                                               << " has cameras " << names << ": name one with --camera");
    o.camera = cap.cameras[0].name;
  }
  const int ci = cap.CameraIndex(o.camera);
  TRIPOSE_CHECK(ci >= 0, JoinPath(o.capture, "capture.json") << ": no camera '" << o.camera << "'");
  const Camera& cam = cap.cameras[ci];
  std::vector<int> seqs;
  if (o.seqs.empty()) {
    for (size_t s = 0; s < cap.sequences.size(); ++s)
      if (cap.sequences[s].keypoint_files.count(o.camera)) seqs.push_back(static_cast<int>(s));
    TRIPOSE_CHECK(!seqs.empty(), JoinPath(o.capture, "capture.json")
                                     << ": no sequence has keypoints of camera '" << o.camera << "'");
  } else {
    for (const auto& name : o.seqs) {
      const int s = cap.SequenceIndex(name);
      TRIPOSE_CHECK(s >= 0, JoinPath(o.capture, "capture.json") << ": no sequence '" << name << "'");
      TRIPOSE_CHECK(cap.sequences[s].keypoint_files.count(o.camera),
                    JoinPath(o.capture, "capture.json")
                        << ": sequence '" << name << "' has no keypoints of camera '" << o.camera << "'");
      seqs.push_back(s);
    }
  }
  int64_t total = 0;
  for (int s : seqs) total += cap.sequences[s].frames;

  InferResult r;
  r.stream = o.stream;
  const bool mirror_trained = lifter.options.augment.flip_prob > 0;
  r.flip_test = !o.stream && (o.flip_test == "on" || (o.flip_test == "auto" && mirror_trained));
  if (r.flip_test && !mirror_trained)
    r.warnings.push_back("--flip-test on: this model was trained without mirror augmentation (flip_prob 0), so its "
                         "lift of the mirrored windows may be poor and pull the averaged poses off; --flip-test auto "
                         "leaves the flip off for such a model");
  r.capture = capture_reported;
  r.camera = o.camera;
  ProgressOptions po;
  po.style = o.progress ? ProgressOptions::Style::kAuto : ProgressOptions::Style::kSilent;
  ProgressBar bar("infer " + o.camera, std::max<int64_t>(total, 1), po);
  for (int s : seqs) {
    const CaptureSequence& seq = cap.sequences[s];
    LiftOptions lo;
    lo.batch = o.batch;
    lo.device = o.device;
    lo.flip_test = r.flip_test;
    const int64_t done_before = r.frames;
    lo.on_frames = [&](int64_t done) { bar.Update(done_before + done); };
    LiftResult lifted;
    if (o.stream) {
      // One frame at a time, as a live feed arrives.
      const JointArray kp = cap.LoadKeypoints(s, ci);
      StreamingLifter live(lifter, cam.width, cam.height);
      lifted.pose3d_cam = JointArray(kp.frames, kNumJoints, 3);
      for (int64_t f = 0; f < kp.frames; ++f) {
        const auto t0 = std::chrono::steady_clock::now();
        live.Push(kp.at(f, 0), lifted.pose3d_cam.at(f, 0));
        const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        lifted.seconds += sec;
        r.max_ms_per_frame = std::max(r.max_ms_per_frame, 1000 * sec);
        if (std::isnan(lifted.pose3d_cam(f, 0, 0))) ++lifted.frames_without_2d;
        if (f % 25 == 0 || f + 1 == kp.frames) bar.Update(done_before + f + 1);
      }
    } else {
      lifted = LiftSequence(lifter, cap.LoadKeypoints(s, ci), cam.width, cam.height, lo);
    }
    r.seconds += lifted.seconds;
    InferSequenceResult sr;
    sr.name = seq.name;
    sr.frames = seq.frames;
    sr.frames_without_2d = lifted.frames_without_2d;
    const JointArray& out = lifted.pose3d_cam;
    const int64_t F = seq.frames;
    sr.path = JoinPath(o.out_dir, seq.name + ".npy");
    WriteJointArray(OutputPath(out_dir, {seq.name + ".npy"}), out);
    r.frames += F;
    r.sequences.push_back(sr);
  }
  bar.Finish();
  r.frames_per_s = r.seconds > 0 ? r.frames / r.seconds : 0;
  Json meta = r.ToJson();
  meta["format"] = "tripose-prediction";
  meta["version"] = 1;
  meta["camera"] = o.camera;
  meta["frame"] = "camera '" + o.camera + "', root-relative (joint 0 at the origin), metres";
  meta["model"] = model;
  meta["checkpoint"] = lifter.checkpoint.path;
  meta["checkpoint_epoch"] = lifter.checkpoint.epoch;
  meta["lifter"] = lifter.options.ToJson()["model"];
  meta["train_mode"] = TrainModeName(lifter.options.mode);
  meta["capture"] = capture_reported;
  if (!o.input.empty()) {
    meta["input"] = o.input;
    meta["input_format"] = input_format;
  }
  if (!o.config_toml.empty()) WriteFileAtomic(JoinPath(out_dir, "infer_config.toml"), o.config_toml);
  WriteJsonFile(JoinPath(out_dir, "prediction.json"), meta);
  staged.Commit();
  return r;
}

}  // namespace tripose

#endif  // TRIPOSE_HAVE_TORCH
