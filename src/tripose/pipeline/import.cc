#include "tripose/pipeline/import.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <memory>
#include <optional>
#include <set>
#include <sstream>

#include <toml.hpp>

#include "tripose/core/error.h"
#include "tripose/core/progress.h"
#include "tripose/core/fs.h"
#include "tripose/core/output_folder.h"
#include "tripose/core/safe_path.h"
#include "tripose/core/utf8.h"
#include "tripose/io/alphapose.h"
#include "tripose/io/calibration_toml.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"
#include "tripose/io/coco.h"
#include "tripose/io/deeplabcut.h"
#include "tripose/io/mmpose.h"
#include "tripose/io/openpose.h"

namespace tripose {

namespace {

namespace fs = std::filesystem;

constexpr int64_t kMaxFrames = 10000000;

std::string ParentDir(const std::string& path) {
  fs::path p(path);
  while (!p.empty() && p.filename().empty()) p = p.parent_path();
  return p.parent_path().string();
}

bool StartsWithPose(const std::string& s) {
  std::string l = s;
  std::transform(l.begin(), l.end(), l.begin(), [](unsigned char c) { return std::tolower(c); });
  return l.rfind("pose", 0) == 0;
}

// The folder that holds the inputs, skipping one named pose* (Pose2Sim's
// pose/, pose-associated/).
std::string DefaultSequenceName(const std::string& first_input) {
  std::string dir = ParentDir(fs::absolute(first_input).lexically_normal().string());
  std::string name = BaseName(dir);
  if (StartsWithPose(name)) name = BaseName(ParentDir(dir));
  return MakeSafeName(name, "sequence");
}

std::vector<std::string> DefaultCameraNames(const std::vector<std::string>& inputs, bool folders) {
  std::vector<std::string> names;
  for (const std::string& in : inputs) {
    std::string n = BaseName(in);
    if (folders) {
      if (n.size() > 5 && n.compare(n.size() - 5, 5, "_json") == 0) n = n.substr(0, n.size() - 5);
    } else {
      n = fs::path(n).stem().string();
    }
    names.push_back(n);
  }
  std::set<std::string> unique(names.begin(), names.end());
  if (!folders && unique.size() != names.size()) {  // alphapose-results.json in per-camera folders
    for (size_t i = 0; i < inputs.size(); ++i) names[i] = BaseName(ParentDir(fs::absolute(inputs[i]).string()));
    unique = std::set<std::string>(names.begin(), names.end());
  }
  if (unique.size() != names.size())
    for (size_t i = 0; i < names.size(); ++i) names[i] = names[i] + "_" + std::to_string(i + 1);
  return names;
}

// Rows where the main pick (keypoints `main`, one row per frame) comes from
// another track than at the previous picked row.
int64_t MainTrackChanges(const JointArray& main, const std::vector<PersonTrack>& tracks) {
  int64_t changes = 0;
  int previous = -1;
  for (int64_t r = 0; r < main.frames; ++r) {
    int joint = -1;
    for (int j = 0; j < kNumJoints && joint < 0; ++j)
      if (main(r, j, 2) > 0.f) joint = j;
    if (joint < 0) continue;
    int which = -1;
    for (size_t k = 0; k < tracks.size() && which < 0; ++k) {
      const PersonTrack& t = tracks[k];
      if (r < t.first_row || r >= t.end_row()) continue;
      const float* p = t.kp2d_px.at(r - t.first_row, joint);
      if (p[2] > 0.f && p[0] == main(r, joint, 0) && p[1] == main(r, joint, 1)) which = static_cast<int>(k);
    }
    if (which < 0) continue;
    if (previous >= 0 && which != previous) ++changes;
    previous = which;
  }
  return changes;
}

std::string Fixed(double x, int digits) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(digits) << x;
  return os.str();
}

}  // namespace

void ImportOptions::Check() const {
  TRIPOSE_CHECK(!(append && replace), "import: give --append or --replace, not both");
  TRIPOSE_CHECK(detector == "openpose" || detector == "alphapose" || detector == "coco" || detector == "mmpose" ||
                    detector == "deeplabcut",
                "import: the detector must be openpose, alphapose, coco, mmpose or deeplabcut, got '" << detector
                                                                                                   << "'");
  TRIPOSE_CHECK(!inputs.empty(),
                "import: give one input per camera (a folder of JSON for openpose, a results file "
                "for alphapose/coco)");
  TRIPOSE_CHECK(!out.empty(), "import: --out CAPTURE is required");
  TRIPOSE_CHECK(std::isfinite(calib_metres_per_unit) && calib_metres_per_unit > 0,
                "import: --calib-metres-per-unit must be positive, got " << calib_metres_per_unit);
  TRIPOSE_CHECK(std::isfinite(fps) && fps >= 0, "import: --fps must be positive (or 0 for auto), got " << fps);
  if (!sequence.empty()) CheckSafeName(sequence, "import --sequence", "sequence name");
  TRIPOSE_CHECK(camera_names.empty() || camera_names.size() == inputs.size(),
                "import: --camera-names has " << camera_names.size() << " names for " << inputs.size() << " inputs");
  for (const std::string& n : camera_names) CheckSafeName(n, "import --camera-names", "camera name");
  TRIPOSE_CHECK(image_width >= 0 && image_height >= 0 && (image_width > 0) == (image_height > 0),
                "import: --image-size must be WxH with both positive");
  TRIPOSE_CHECK(std::isfinite(focal_px) && focal_px >= 0, "import: --focal must be positive, got " << focal_px);
  TRIPOSE_CHECK(std::isfinite(fov_deg) && fov_deg >= 0 && fov_deg < 180,
                "import: --fov must be in (0, 180) degrees, got " << fov_deg);
  TRIPOSE_CHECK(!(focal_px > 0 && fov_deg > 0), "import: give --focal or --fov, not both");
  if (calib.empty()) {
    TRIPOSE_CHECK(image_width > 0,
                  "import: without --calib, --image-size WxH is required (detector JSON has no "
                  "image size)");
  } else {
    TRIPOSE_CHECK(focal_px == 0 && fov_deg == 0,
                  "import: --focal/--fov cannot be combined with --calib (the "
                  "calibration gives K)");
  }
  if (detector == "openpose")
    TRIPOSE_CHECK(format == "auto" || format == "body25" || format == "body25b",
                  "import openpose: --format must be auto, body25 or body25b, got '" << format << "'");
  if (detector == "alphapose")
    TRIPOSE_CHECK(format == "auto" || format == "coco17" || format == "halpe26",
                  "import alphapose: --format must be auto, coco17 or halpe26, got '" << format << "'");
  if (detector == "coco")
    TRIPOSE_CHECK(format == "auto" || format == "coco17",
                  "import coco: --format must be auto or coco17, got '" << format << "'");
  if (detector == "deeplabcut")
    TRIPOSE_CHECK(format == "auto" || format == "coco17",
                  "import deeplabcut: --format must be auto or coco17, got '" << format << "'");
  if (detector == "mmpose")
    TRIPOSE_CHECK(format == "auto" || format == "coco17" || format == "halpe26",
                  "import mmpose: --format must be auto, coco17 or halpe26, got '" << format << "'");
  select.Check();
  tracking.Check();
}

double FocalFromHorizontalFov(int image_width, double fov_deg) {
  TRIPOSE_CHECK(image_width > 0 && fov_deg > 0 && fov_deg < 180,
                "focal from FoV: need a positive width and a FoV in (0, 180) degrees");
  return 0.5 * image_width / std::tan(0.5 * fov_deg * M_PI / 180.0);
}

double FindPose2SimFrameRate(const std::string& dir, int levels, std::string* source) {
  fs::path p = fs::absolute(dir).lexically_normal();
  for (int i = 0; i < levels && !p.empty(); ++i) {
    const fs::path config = p / "Config.toml";
    std::error_code ec;
    if (fs::is_regular_file(config, ec)) {
      try {
        // toml11 overreads on invalid UTF-8 (docs/robustness.md): such a file gives no frame rate.
        TRIPOSE_CHECK(FindInvalidUtf8(ReadFile(config.string())) < 0, config.string() << ": not UTF-8");
        const toml::value data = toml::parse(config.string());
        if (data.is_table() && data.contains("project")) {
          const toml::value& project = data.at("project");
          if (project.is_table() && project.contains("frame_rate")) {
            const toml::value& fr = project.at("frame_rate");
            const double v = fr.is_integer()    ? static_cast<double>(fr.as_integer())
                             : fr.is_floating() ? fr.as_floating()
                                                : 0.0;
            if (v > 0 && std::isfinite(v)) {
              if (source) *source = config.string();
              return v;
            }
          }
        }
      } catch (const std::exception&) {
        // Not ours to validate: a broken Config.toml just gives no frame rate.
      }
    }
    if (p == p.root_path()) break;
    p = p.parent_path();
  }
  return 0.0;
}

std::string ImportSummary::BriefReport() const {
  std::ostringstream os;
  os << "import: " << cameras.size() << " cameras x " << frames << " frames (first frame " << first_frame << ") at "
     << fps << " fps (" << fps_source << "), sequence '" << sequence << "'\n"
     << "  intrinsics: " << intrinsics_source << "\n";
  for (const ImportCameraSummary& c : cameras) {
    os << "  " << c.name << " [" << c.format << "] " << c.source << "\n"
       << "    main person: " << c.stats.BriefReport() << ", inside image " << Fixed(100.0 * c.inside_image, 1)
       << "%\n";
    if (c.tracking.frames > 0) {
      os << "    everyone: " << c.tracking.BriefReport();
      if (c.main_track_changes > 0) os << "; the main pick changes track " << c.main_track_changes << " times";
      os << "\n";
    }
  }
  os << "  wrote " << JoinPath(capture_dir, "capture.json");
  if (wrote_reference_cameras) os << " and " << JoinPath(capture_dir, "reference_cameras.json");
  if (appended_to >= 0) os << " (sequence '" << sequence << "' added to the " << appended_to << " already there)";
  os << "\n";
  for (const std::string& w : warnings) os << "  warning: " << w << "\n";
  return os.str();
}

Json ImportSummary::ToJson() const {
  Json j;
  j["sequence"] = sequence;
  j["frames"] = frames;
  j["first_frame"] = first_frame;
  j["fps"] = fps;
  j["fps_source"] = fps_source;
  j["intrinsics_source"] = intrinsics_source;
  j["reference_cameras"] = wrote_reference_cameras ? Json("reference_cameras.json") : Json(nullptr);
  if (appended_to >= 0) j["appended_to_sequences"] = appended_to;
  j["cameras"] = Json::array();
  for (const ImportCameraSummary& c : cameras) {
    Json cj;
    cj["name"] = c.name;
    cj["source"] = c.source;
    cj["format"] = c.format;
    cj["rows_read"] = c.rows_read;
    cj["first_frame"] = c.first_frame;
    cj["last_frame"] = c.last_frame;
    cj["frames_with_person"] = c.stats.frames_with_person;
    cj["multi_person_frames"] = c.stats.multi_person_frames;
    cj["jumps"] = c.stats.jumps;
    cj["joints_present"] = c.stats.joints_present;
    cj["mean_confidence"] = c.stats.mean_confidence;
    cj["inside_image"] = c.inside_image;
    if (c.tracking.frames > 0) {
      const TrackingStats& t = c.tracking;
      cj["people"] = {{"tracks", t.tracks},
                      {"single_frame_tracks", t.single_frame_tracks},
                      {"detections", t.detections},
                      {"detections_dropped", t.detections_dropped},
                      {"empty_detections", t.empty_detections},
                      {"max_people_in_frame", t.max_people_in_frame},
                      {"frames_with_several", t.frames_with_several},
                      {"frames_without_people", t.frames_without_people},
                      {"source_ids_used", t.source_ids_used},
                      {"source_id_jumps", t.source_id_jumps},
                      {"main_track_changes", c.main_track_changes}};
    }
    j["cameras"].push_back(cj);
  }
  j["warnings"] = warnings;
  return j;
}

ImportSummary RunImportImpl(const ImportOptions& o) {
  o.Check();
  // The capture is written as a whole (core/output_folder.h): a re-import
  // killed half-way leaves the old capture, and one writer at a time.
  StagedFolder staged(o.out, "import", "capture.json");
  // An existing capture: appended to, replaced on request, else an error.
  std::optional<Capture> existing;
  if (PathExists(JoinPath(o.out, "capture.json"))) {
    if (o.append) {
      existing = ReadCapture(o.out);
      TRIPOSE_CHECK(!existing->has_ground_truth,
                    "import --append: " << o.out << " is a synthetic capture with ground truth; append to an imported one");
    } else {
      TRIPOSE_CHECK(o.replace, "import: " << o.out << " already holds a capture (sequences: "
                                          << [&] {
                                               std::string names;
                                               for (const CaptureSequence& q : ReadCapture(o.out).sequences)
                                                 names += (names.empty() ? "" : ", ") + q.name;
                                               return names;
                                             }()
                                          << "): --append adds this import as another sequence, --replace "
                                             "overwrites it");
    }
  }
  const std::string out = staged.path();
  ImportSummary summary;
  summary.capture_dir = o.out;
  const size_t n = o.inputs.size();

  // Cameras: intrinsics (and extrinsics for the reference file).
  std::vector<Camera> cameras(n);
  TomlCalibration calib;
  if (!o.calib.empty()) {
    calib = ReadCalibrationToml(o.calib, o.calib_metres_per_unit);
    TRIPOSE_CHECK(calib.cameras.size() == n, o.calib << ": has " << calib.cameras.size() << " cameras but " << n
                                                     << " inputs were given (matched in order)");
    cameras = calib.cameras;
    summary.intrinsics_source = o.calib;
    if (o.image_width > 0)
      for (const Camera& c : cameras)
        if (c.width != o.image_width || c.height != o.image_height)
          summary.warnings.push_back("--image-size " + std::to_string(o.image_width) + "x" +
                                     std::to_string(o.image_height) + " differs from the calibration's " +
                                     std::to_string(c.width) + "x" + std::to_string(c.height) + " for " + c.name +
                                     " (the calibration is used)");
    for (const Camera& c : cameras)
      if (c.cam_from_world_t.norm() > 100.0)
        summary.warnings.push_back("camera " + c.name + " is " + Fixed(c.cam_from_world_t.norm(), 0) +
                                   " units from the origin: are the translations in mm? (--calib-metres-per-unit)");
  } else {
    double focal = o.focal_px;
    if (focal > 0) {
      summary.intrinsics_source = "--focal " + Fixed(focal, 2) + " px";
    } else {
      const double fov = o.fov_deg > 0 ? o.fov_deg : kImportDefaultFovDeg;
      focal = FocalFromHorizontalFov(o.image_width, fov);
      summary.intrinsics_source = "horizontal FoV " + Fixed(fov, 1) + " deg -> focal " + Fixed(focal, 2) + " px";
      if (o.fov_deg <= 0)
        summary.warnings.push_back("no --calib, --focal or --fov: assumed a horizontal field of view of " +
                                   Fixed(kImportDefaultFovDeg, 0) + " degrees");
    }
    const bool guess = o.focal_px <= 0;  // from a field of view, not a measured focal
    for (Camera& c : cameras) {
      c.width = o.image_width;
      c.height = o.image_height;
      c.K << focal, 0, 0.5 * o.image_width, 0, focal, 0.5 * o.image_height, 0, 0, 1;
      c.focal_is_guess = guess;
    }
  }
  std::vector<std::string> names = o.camera_names;
  if (names.empty()) {
    if (!o.calib.empty()) {
      for (const Camera& c : cameras) names.push_back(c.name);
    } else {
      names = DefaultCameraNames(o.inputs, o.detector == "openpose" ||
                                               (o.detector == "mmpose" && fs::is_directory(o.inputs[0])));
    }
    for (size_t i = 0; i < names.size(); ++i) names[i] = MakeSafeName(names[i], "cam" + std::to_string(i + 1));
  }
  for (size_t i = 0; i < n; ++i)
    for (size_t k = 0; k < i; ++k) {
      TRIPOSE_CHECK(names[i] != names[k], "import: camera name '" << names[i] << "' is given twice (cameras " << k + 1
                                                                  << " and " << i + 1 << "); names must be unique");
      std::error_code ec;
      const bool same = fs::equivalent(o.inputs[i], o.inputs[k], ec) && !ec;
      TRIPOSE_CHECK(!same, "import: inputs " << k + 1 << " and " << i + 1 << " are the same "
                                             << (o.detector == "openpose" ? "folder" : "file") << " (" << o.inputs[i]
                                             << "): one camera given twice");
    }
  for (size_t i = 0; i < n; ++i) {
    CheckSafeName(names[i], "import: camera " + std::to_string(i + 1), "camera name");
    cameras[i].name = names[i];
  }

  // Read every camera.
  std::vector<KeypointTrack> tracks;
  for (size_t i = 0; i < n; ++i) {
    if (o.detector == "openpose") {
      OpenPoseOptions op;
      op.format = o.format;
      op.select = o.select;
      std::unique_ptr<ProgressBar> bar;
      if (o.progress)
        op.progress = [&](int64_t done, int64_t total) {
          if (!bar) bar = std::make_unique<ProgressBar>("import " + names[i], std::max<int64_t>(1, total));
          bar->Update(done);
        };
      tracks.push_back(ReadOpenPose(o.inputs[i], op));
      if (bar) bar->Finish();
    } else {
      KeypointResultsOptions ro;
      ro.format = o.format;
      ro.select = o.select;
      tracks.push_back(o.detector == "alphapose"    ? ReadAlphaPose(o.inputs[i], ro)
                       : o.detector == "mmpose"     ? ReadMmpose(o.inputs[i], ro)
                       : o.detector == "deeplabcut" ? ReadDeepLabCut(o.inputs[i], ro)
                                                    : ReadCocoResults(o.inputs[i], ro));
    }
  }

  // Align by frame number.
  int64_t first = std::numeric_limits<int64_t>::max(), last = std::numeric_limits<int64_t>::min();
  for (const KeypointTrack& t : tracks) {
    TRIPOSE_CHECK(!t.frame_numbers.empty(), t.source << ": no frames");
    first = std::min(first, t.frame_numbers.front());
    last = std::max(last, t.frame_numbers.back());
  }
  const int64_t frames = last - first + 1;
  TRIPOSE_CHECK(frames <= kMaxFrames, "import: frame numbers span " << first << ".." << last << " (" << frames
                                                                    << " frames), more than " << kMaxFrames);
  summary.frames = frames;
  summary.first_frame = first;
  std::vector<JointArray> keypoints;
  // The main pick in the detector's own layout, per camera, when every
  // camera has one format (capture "keypoints_full").
  std::vector<JointArray> full_keypoints;
  bool keep_full = !tracks.empty();
  for (const KeypointTrack& t : tracks)
    keep_full = keep_full && t.format == tracks[0].format && t.kp_full_px.frames == static_cast<int64_t>(t.frame_numbers.size()) &&
                t.kp_full_px.joints == KeypointCount(t.format);
  std::vector<std::vector<PersonTrack>> people;  // per camera (options.people)
  std::set<int64_t> row_counts;
  for (size_t i = 0; i < n; ++i) {
    const KeypointTrack& t = tracks[i];
    row_counts.insert(static_cast<int64_t>(t.frame_numbers.size()));
    JointArray a(frames, kNumJoints, 3, std::numeric_limits<float>::quiet_NaN());
    for (int64_t f = 0; f < frames; ++f)
      for (int j = 0; j < kNumJoints; ++j) a(f, j, 2) = 0.f;
    int64_t present = 0, inside = 0;
    for (size_t r = 0; r < t.frame_numbers.size(); ++r) {
      const int64_t row = t.frame_numbers[r] - first;
      std::copy(t.kp2d_px.at(static_cast<int64_t>(r), 0), t.kp2d_px.at(static_cast<int64_t>(r), 0) + 3 * kNumJoints,
                a.at(row, 0));
      for (int j = 0; j < kNumJoints; ++j) {
        const float* p = a.at(row, j);
        if (p[2] <= 0.f) continue;
        ++present;
        if (p[0] >= 0 && p[1] >= 0 && p[0] < cameras[i].width && p[1] < cameras[i].height) ++inside;
      }
    }
    if (keep_full) {
      const int k = t.kp_full_px.joints;
      JointArray fa(frames, k, 3, std::numeric_limits<float>::quiet_NaN());
      for (int64_t f = 0; f < frames; ++f)
        for (int j = 0; j < k; ++j) fa(f, j, 2) = 0.f;
      for (size_t r = 0; r < t.frame_numbers.size(); ++r)
        std::copy(t.kp_full_px.at(static_cast<int64_t>(r), 0), t.kp_full_px.at(static_cast<int64_t>(r), 0) + 3 * k,
                  fa.at(t.frame_numbers[r] - first, 0));
      full_keypoints.push_back(std::move(fa));
    }
    ImportCameraSummary cs;
    if (o.people) {
      // Everyone this camera saw, tracked over the capture's rows.
      std::vector<TrackerFrame> tf;
      for (const DetectionFrame& d : t.detections) {
        TrackerFrame f;
        f.row = d.frame_number - first;
        for (const PersonDetection& p : d.people)
          f.people.push_back({MapToH36m(t.format, p.kp, o.select.min_confidence), p.source_id});
        tf.push_back(std::move(f));
      }
      TrackingOptions to = o.tracking;
      to.min_confidence = o.select.min_confidence;
      PeopleTracks pt = TrackPeople(tf, frames, to);
      cs.tracking = pt.stats;
      cs.main_track_changes = MainTrackChanges(a, pt.tracks);
      people.push_back(std::move(pt.tracks));
    }
    cs.name = cameras[i].name;
    cs.source = t.source;
    cs.format = KeypointFormatName(t.format);
    cs.rows_read = static_cast<int64_t>(t.frame_numbers.size());
    cs.first_frame = t.frame_numbers.front();
    cs.last_frame = t.frame_numbers.back();
    cs.stats = t.stats;
    cs.inside_image = present ? static_cast<double>(inside) / static_cast<double>(present) : 0.0;
    if (cs.rows_read < frames)
      summary.warnings.push_back("camera " + cs.name + ": " + std::to_string(frames - cs.rows_read) + " of " +
                                 std::to_string(frames) + " frames have no input (padded with missing frames)");
    if (present > 0 && cs.inside_image < 0.5)
      summary.warnings.push_back("camera " + cs.name + ": only " + Fixed(100.0 * cs.inside_image, 1) +
                                 "% of the keypoints fall inside the " + std::to_string(cameras[i].width) + "x" +
                                 std::to_string(cameras[i].height) + " image: check the image size / calibration");
    if (cs.stats.frames_with_person == 0)
      summary.warnings.push_back("camera " + cs.name + ": no person detected in any frame");
    summary.cameras.push_back(cs);
    keypoints.push_back(std::move(a));
  }
  // The same detections under two names (a copied folder or file): the
  // capture is written, but calibration refuses the pair (no baseline).
  for (size_t i = 0; i < n; ++i)
    for (size_t k = 0; k < i; ++k)
      if (keypoints[i].frames == keypoints[k].frames &&
          std::equal(keypoints[i].data.begin(), keypoints[i].data.end(), keypoints[k].data.begin(),
                     [](float a, float b) { return a == b || (std::isnan(a) && std::isnan(b)); }) &&
          summary.cameras[i].stats.frames_with_person > 0)
        summary.warnings.push_back("cameras " + cameras[k].name + " and " + cameras[i].name +
                                   " have identical detections: the same camera twice? (calibration will refuse "
                                   "the pair)");
  if (row_counts.size() > 1) {
    std::string counts;
    for (size_t i = 0; i < n; ++i) counts += (i ? ", " : "") + std::to_string(summary.cameras[i].rows_read);
    summary.warnings.push_back("the cameras have different frame counts (" + counts +
                               "): the shorter are padded with missing frames");
  }

  // Frame rate.
  if (o.fps > 0) {
    summary.fps = o.fps;
    summary.fps_source = "--fps";
  } else {
    std::string source;
    const std::string start = o.detector == "openpose" ? o.inputs[0] : ParentDir(fs::absolute(o.inputs[0]).string());
    const double fr = FindPose2SimFrameRate(start, 5, &source);
    if (fr > 0) {
      summary.fps = fr;
      summary.fps_source = source;
    } else {
      summary.fps = kImportDefaultFps;
      summary.fps_source = "default";
      summary.warnings.push_back("no --fps and no Pose2Sim Config.toml frame_rate: assumed " +
                                 Fixed(kImportDefaultFps, 0) + " fps");
    }
  }

  summary.sequence = o.sequence.empty() ? DefaultSequenceName(o.inputs[0]) : o.sequence;

  Capture cap;
  cap.fps = summary.fps;
  cap.cameras = cameras;
  std::vector<std::vector<JointArray>> all_keypoints, all_full;
  CapturePeople all_people;
  if (existing) {
    // The session's cameras and frame rate are the capture's: this import
    // must see the same ones.
    TRIPOSE_CHECK(existing->cameras.size() == cameras.size(),
                  "import --append: " << o.out << " has " << existing->cameras.size() << " cameras, this import "
                                      << cameras.size());
    for (size_t c = 0; c < cameras.size(); ++c) {
      const Camera& a = existing->cameras[c];
      const Camera& b = cameras[c];
      TRIPOSE_CHECK(a.name == b.name, "import --append: camera " << c + 1 << " is '" << a.name << "' in " << o.out
                                                                 << ", '" << b.name << "' here (same names, same order)");
      TRIPOSE_CHECK(a.width == b.width && a.height == b.height && (a.K - b.K).norm() <= 1e-6 * a.K.norm() &&
                        a.dist == b.dist,
                    "import --append: camera '" << a.name << "' has other intrinsics than in " << o.out
                                                << " (image size, K or distortion): one capture holds one rig");
    }
    TRIPOSE_CHECK(std::abs(existing->fps - summary.fps) <= 1e-9 * existing->fps,
                  "import --append: " << o.out << " is at " << existing->fps << " fps, this import at " << summary.fps
                                      << " (" << summary.fps_source << "); give --fps " << existing->fps);
    TRIPOSE_CHECK(existing->SequenceIndex(summary.sequence) < 0,
                  "import --append: " << o.out << " already has a sequence '" << summary.sequence
                                      << "'; name this one with --sequence");
    cap.cameras = existing->cameras;
    for (size_t q = 0; q < existing->sequences.size(); ++q) {
      cap.sequences.push_back(existing->sequences[q]);
      std::vector<JointArray> kq, fq;
      std::vector<std::vector<PersonTrack>> pq;
      for (size_t c = 0; c < cap.cameras.size(); ++c) {
        kq.push_back(existing->LoadKeypoints(static_cast<int>(q), static_cast<int>(c)));
        pq.push_back(existing->LoadPeople(static_cast<int>(q), static_cast<int>(c)));
        if (!existing->sequences[q].full_format.empty())
          fq.push_back(existing->LoadFullKeypoints(static_cast<int>(q), static_cast<int>(c)));
      }
      all_full.push_back(std::move(fq));
      all_keypoints.push_back(std::move(kq));
      all_people.push_back(std::move(pq));
    }
    summary.appended_to = static_cast<int>(existing->sequences.size());
  }
  CaptureSequence seq;
  seq.name = summary.sequence;
  seq.frames = frames;
  if (keep_full) seq.full_format = KeypointFormatName(tracks[0].format);
  cap.sequences.push_back(seq);
  all_keypoints.push_back(keypoints);
  all_full.push_back(keep_full ? full_keypoints : std::vector<JointArray>());
  const bool any_people = o.people || (existing && existing->HasPeople());
  if (!o.people) people.assign(cameras.size(), {});
  all_people.push_back(std::move(people));
  WriteCapture(out, cap, all_keypoints, nullptr, any_people ? &all_people : nullptr, &all_full);
  if (existing && o.calib.empty() && PathExists(JoinPath(o.out, "reference_cameras.json"))) {
    WriteCamerasFile(JoinPath(out, "reference_cameras.json"), ReadCamerasFile(JoinPath(o.out, "reference_cameras.json")));
    summary.wrote_reference_cameras = true;
  }

  if (!o.calib.empty()) {
    RigFile rig;
    rig.world = "calibration file";
    rig.cameras = cameras;
    rig.scale_source = "calibration file (metres)";
    rig.summary = Json::object();
    rig.summary["source"] = fs::absolute(o.calib).lexically_normal().string();
    rig.summary["kind"] = "reference calibration from a Pose2Sim/anipose TOML (not ground truth)";
    rig.summary["metres_per_unit"] = o.calib_metres_per_unit;
    if (calib.has_metadata) rig.summary["toml_error_px"] = calib.error_px;
    WriteCamerasFile(JoinPath(out, "reference_cameras.json"), rig);
    summary.wrote_reference_cameras = true;
  }

  Json record = summary.ToJson();
  record["format"] = "tripose-import";
  record["detector"] = o.detector;
  record["inputs"] = o.inputs;
  record["calib"] = o.calib;
  if (existing && PathExists(JoinPath(o.out, "import.json"))) {
    // The earlier imports of the session, oldest first.
    Json before = ReadJsonFile(JoinPath(o.out, "import.json"));
    Json earlier = before.contains("earlier") && before["earlier"].is_array() ? before["earlier"] : Json::array();
    before.erase("earlier");
    earlier.push_back(before);
    record["earlier"] = earlier;
  }
  WriteJsonFile(JoinPath(out, "import.json"), record);
  if (!o.config_toml.empty()) WriteFileAtomic(JoinPath(out, "import_config.toml"), o.config_toml);
  staged.Commit();
  return summary;
}

}  // namespace tripose
