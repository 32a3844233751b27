#include "tripose/pipeline/export.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <sstream>

#include "tripose/core/error.h"
#include "tripose/core/output_folder.h"
#include "tripose/core/fs.h"
#include "tripose/core/joint_array.h"
#include "tripose/core/json.h"
#include "tripose/core/progress.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/calibration_toml.h"
#include "tripose/io/capture.h"
#include "tripose/io/keypoint_formats.h"

namespace tripose {

namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

}  // namespace

std::string ExportFormatOf(const std::string& path, const std::string& forced) {
  static const std::vector<std::string> kFormats = {"csv", "json", "trc", "c3d", "bvh", "toml"};
  std::string f = Lower(forced);
  if (f.empty()) {
    const std::string base = BaseName(path);
    const size_t dot = base.find_last_of('.');
    TRIPOSE_CHECK(dot != std::string::npos && dot + 1 < base.size(),
                  path << ": output has no extension; use .csv, .json, .trc, .bvh or .toml (or --format)");
    f = Lower(base.substr(dot + 1));
  }
  TRIPOSE_CHECK(std::find(kFormats.begin(), kFormats.end(), f) != kFormats.end(),
                path << ": unknown export format '" << f << "'; expected csv, json, trc, c3d, bvh or toml");
  return f;
}

void ExportOptions::Check() const {
  TRIPOSE_CHECK(!outs.empty(), "export: give at least one --out file");
  bool need_poses = false, need_cameras = false;
  for (const std::string& o : outs) {
    const std::string f = ExportFormatOf(o, format);
    (f == "toml" ? need_cameras : need_poses) = true;
  }
  TRIPOSE_CHECK(!need_poses || !poses.empty(), "export: a .csv/.json/.trc/.c3d/.bvh output needs the poses (.npy) argument");
  TRIPOSE_CHECK(!need_cameras || !cameras.empty(), "export: a .toml output needs --cameras CAMERAS.json");
  TRIPOSE_CHECK(csv_layout == "long" || csv_layout == "wide",
                "export: --csv-layout must be long or wide, got '" << csv_layout << "'");
  TRIPOSE_CHECK(fps >= 0 && std::isfinite(fps), "export: --fps must be >= 0, got " << fps);
  TRIPOSE_CHECK(bvh_units_per_metre > 0, "export: --bvh-units-per-metre must be > 0");
  if (!keypoints.empty()) {
    KeypointFormatFromName(keypoints, "export: --keypoints");
    TRIPOSE_CHECK(up != UpAxis::kAuto, "export: --keypoints needs the up axis given (z, y or -y), not auto");
    for (const std::string& o : outs) {
      const std::string f = ExportFormatOf(o, format);
      TRIPOSE_CHECK(f == "trc" || f == "c3d" || f == "csv" || f == "toml",
                    o << ": a detector's keypoints (--keypoints) go to .trc, .c3d or .csv; .json and .bvh take the "
                         "H36M-17 poses");
    }
  }
}

std::string ExportResult::BriefReport() const {
  std::ostringstream os;
  if (frames > 0) os << frames << " frames at " << fps << " fps, " << frames_with_missing << " with missing joints\n";
  for (const auto& [path, format] : written) os << "  " << format << ": " << path << '\n';
  if (has_bvh) os << "  " << bvh.BriefReport() << '\n';
  for (const std::string& n : notes) os << "  note: " << n << '\n';
  return os.str();
}

ExportResult RunExportImpl(const ExportOptions& o) {
  o.Check();
  for (const std::string& out : o.outs) RemoveStaleTempSiblings(out);  // temp files of killed exports
  ExportResult r;
  const UpAxis up = o.up;
  r.fps = o.fps;
  if (r.fps == 0) r.fps = o.capture.empty() ? 50.0 : ReadCapture(o.capture).fps;

  JointArray poses;
  bool loaded = false;
  auto load = [&] {
    if (loaded) return;
    if (o.keypoints.empty()) {
      poses = ReadJointArray(o.poses, 3);
    } else {
      const KeypointFormat kf = KeypointFormatFromName(o.keypoints, "export: --keypoints");
      poses = ReadKeypointArray(o.poses, KeypointCount(kf), 3);
      r.markers = Pose2SimMarkerNames(kf);
    }
    TRIPOSE_CHECK(poses.frames > 0, o.poses << ": no frames");
    r.frames = poses.frames;
    if (o.filter.cutoff_hz > 0 || o.filter.fill_gaps > 0) {
      PoseFilterOptions fo = o.filter;
      fo.fps = r.fps;
      poses = FilterPoses(poses, fo, &r.filter);
      r.filtered = true;
      r.notes.push_back("filtered: " + fo.Describe() + "; " + r.filter.BriefReport());
    }
    for (int64_t f = 0; f < poses.frames; ++f) {
      bool missing = false;
      for (int j = 0; j < poses.joints && !missing; ++j)
        for (int c = 0; c < 3; ++c) missing = missing || !std::isfinite(poses(f, j, c));
      r.frames_with_missing += missing;
    }
    loaded = true;
  };

  ProgressOptions po;
  if (!o.progress) po.style = ProgressOptions::Style::kSilent;
  ProgressBar bar("export", static_cast<int64_t>(o.outs.size()), po);
  for (const std::string& out : o.outs) {
    const std::string f = ExportFormatOf(out, o.format);
    bar.Update(static_cast<int64_t>(r.written.size()), f + " " + BaseName(out));
    if (f == "toml") {
      const RigFile rig = ReadCamerasFile(o.cameras);
      TomlCalibration calib;
      calib.cameras = rig.cameras;
      calib.has_metadata = true;
      // [metadata] error: the calibration's own reprojection median (px),
      // as Pose2Sim writes its board calibration's error; 0 when the
      // cameras file does not say (a board rig imported as it is).
      if (rig.summary.is_object() && rig.summary.contains("reprojection_px") &&
          rig.summary["reprojection_px"].is_object() && rig.summary["reprojection_px"].contains("median") &&
          rig.summary["reprojection_px"]["median"].is_number())
        calib.error_px = rig.summary["reprojection_px"]["median"].get<double>();
      else
        r.notes.push_back("the cameras file has no reprojection error: the TOML's [metadata] error is 0");
      WriteCalibrationToml(out, calib);
      if (!rig.world.empty()) r.notes.push_back("the TOML's world frame is the rig's: " + rig.world);
    } else {
      load();
      if (f == "csv") {
        WriteFileAtomic(out, PosesToCsv(poses, r.fps, o.csv_layout == "wide" ? CsvLayout::kWide : CsvLayout::kLong, r.markers));
      } else if (f == "json") {
        const std::string frame = o.frame_label.empty() ? "input, " + UpAxisName(up) + " up" : o.frame_label;
        WriteFileAtomic(out, PosesToJson(poses, r.fps, frame).dump() + "\n");
      } else if (f == "trc") {
        TrcOptions t;
        t.fps = r.fps;
        t.input_up = up;
        t.file_name = BaseName(out);
        t.marker_names = r.markers;
        WriteFileAtomic(out, PosesToTrc(poses, t));
      } else if (f == "c3d") {
        C3dExportOptions c;
        c.fps = r.fps;
        c.input_up = up;
        c.marker_names = r.markers;
        WriteFileAtomic(out, PosesToC3d(poses, c));
      } else if (f == "bvh") {
        BvhExportOptions b;
        b.fps = r.fps;
        b.input_up = up;
        b.units_per_metre = o.bvh_units_per_metre;
        BvhExport e = PosesToBvh(poses, b);
        WriteFileAtomic(out, e.text);
        r.has_bvh = true;
        r.bvh = e.summary;
      }
    }
    r.written.emplace_back(out, f);
    bar.Update(static_cast<int64_t>(r.written.size()), f + " " + BaseName(out));
  }
  bar.Finish();
  return r;
}

}  // namespace tripose
