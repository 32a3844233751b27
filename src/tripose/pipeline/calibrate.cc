#include "tripose/pipeline/calibrate.h"

#include <iostream>
#include <sstream>

#include "tripose/core/error.h"
#include "tripose/core/output_folder.h"
#include "tripose/core/fs.h"

namespace tripose {

void CalibrateOptions::Check() const {
  TRIPOSE_CHECK(!capture_dir.empty(), "calibrate: the CAPTURE directory is required");
  TRIPOSE_CHECK(PathExists(JoinPath(capture_dir, "capture.json")),
                JoinPath(capture_dir, "capture.json") << ": not found (CAPTURE must be a capture directory)");
  calib.Check();
}

std::vector<MultiViewSequence> LoadMultiViewSequences(const Capture& capture) {
  std::vector<MultiViewSequence> out;
  for (size_t s = 0; s < capture.sequences.size(); ++s) {
    MultiViewSequence m;
    m.name = capture.sequences[s].name;
    for (size_t c = 0; c < capture.cameras.size(); ++c)
      m.kp2d_px.push_back(capture.LoadKeypoints(static_cast<int>(s), static_cast<int>(c)));
    out.push_back(std::move(m));
  }
  return out;
}

RigFile RigFileFromCalibration(const SelfCalibrationResult& result) {
  RigFile rig;
  rig.world = "camera 0";
  rig.cameras = result.cameras;
  rig.scale_source = result.scale_source;
  rig.summary = result.Summary();
  return rig;
}

CalibrateResult RunCalibrateImpl(const CalibrateOptions& options) {
  options.Check();
  if (!options.out_path.empty()) RemoveStaleTempSiblings(options.out_path);  // temp files of killed runs
  const Capture capture = ReadCapture(options.capture_dir);
  const std::vector<MultiViewSequence> seqs = LoadMultiViewSequences(capture);
  SelfCalibrationOptions co = options.calib;
  if (options.progress && !co.log)
    co.log = [](const std::string& line) { std::cerr << "[calibrate] " << line << "\n"; };
  if (options.progress) {
    int64_t frames = 0;
    for (const auto& s : seqs) frames += s.frames();
    std::cerr << "[calibrate] " << capture.cameras.size() << " cameras, " << seqs.size() << " sequences, " << frames
              << " frames; method " << CalibrationMethodName(co.method) << "\n";
  }
  CalibrateResult r;
  r.calib = SelfCalibrate(capture.cameras, seqs, co);
  r.rig = RigFileFromCalibration(r.calib);
  r.rig.summary["capture"] = options.capture_dir;
  if (!options.out_path.empty()) WriteCamerasFile(options.out_path, r.rig);
  if (options.progress) {
    std::cerr << "[calibrate] " << r.calib.BriefReport() << "\n";
    std::istringstream table(r.calib.QualityTable());
    for (std::string line; std::getline(table, line);) std::cerr << "[calibrate]   " << line << "\n";
    if (!options.out_path.empty()) std::cerr << "[calibrate] wrote " << options.out_path << "\n";
  }
  for (const std::string& w : r.calib.warnings) std::cerr << "calibrate: warning: " << w << "\n";
  TRIPOSE_CHECK(!options.strict || r.calib.warnings.empty(),
                "--strict: " << r.calib.warnings.size() << " warning(s) above"
                             << (options.out_path.empty() ? "" : " (the cameras file was written)"));
  return r;
}

}  // namespace tripose
