#include "tripose/pipeline/session.h"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/output_folder.h"
#include "tripose/core/statistics.h"
#include "tripose/calib/world_frame.h"
#include "tripose/geometry/camera.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"
#include "tripose/pipeline/calibrate.h"
#include "tripose/pipeline/export.h"
#include "tripose/pipeline/import.h"
#include "tripose/pipeline/triangulate.h"

namespace tripose {

namespace fs = std::filesystem;

namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// The modification time of a file, or nullopt when it is not there.
std::optional<fs::file_time_type> MTime(const std::string& p) {
  std::error_code ec;
  const auto t = fs::last_write_time(p, ec);
  if (ec) return std::nullopt;
  return t;
}

// Whether `out` must be made again from `in` (missing, or older).
bool Stale(const std::string& out, const std::string& in) {
  const auto o = MTime(out), i = MTime(in);
  return !o || (i && *o < *i);
}

std::string FindCalibToml(const std::string& dir) {
  std::vector<std::string> found;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_directory() || Lower(e.path().filename().string()).find("calib") == std::string::npos) continue;
    for (const auto& f : fs::directory_iterator(e.path())) {
      const std::string n = f.path().filename().string();
      if (f.is_regular_file() && Lower(n).rfind("calib", 0) == 0 && EndsWith(Lower(n), ".toml"))
        found.push_back(f.path().string());
    }
  }
  std::sort(found.begin(), found.end());
  TRIPOSE_CHECK(!found.empty(), "session: no Calib*.toml in a calibration folder of "
                                    << dir << " (give --calib FILE: its intrinsics and image sizes are used)");
  return found.front();
}

struct Entry {
  std::string sequence;
  int person = -1;
  std::string pose3d;  // absolute path
  std::string full, full_format;  // the detector's own keypoints (keypoints_full.npy), when triangulated
  double coverage = 0;
  int64_t frames = 0;
};

// Every triangulated person of triangulation.json.
std::vector<Entry> TriangulatedEntries(const std::string& tri_dir) {
  const Json t = ParseJson(ReadFile(JoinPath(tri_dir, "triangulation.json")), "triangulation.json");
  std::vector<Entry> out;
  for (const Json& s : t.at("sequences")) {
    Entry e;
    e.person = s.value("person", -1);
    e.sequence = s.contains("sequence") ? s["sequence"].get<std::string>() : s.at("name").get<std::string>();
    e.frames = s.value("frames", int64_t{0});
    e.coverage = e.frames > 0 ? static_cast<double>(s.value("frames_complete", int64_t{0})) / e.frames : 0.0;
    const Json& files = s.at("files");
    e.pose3d = JoinPath(tri_dir, files.at("pose3d_world").get<std::string>());
    if (files.contains("keypoints_full")) {
      e.full = JoinPath(tri_dir, files["keypoints_full"].at("file").get<std::string>());
      e.full_format = files["keypoints_full"].at("format").get<std::string>();
    }
    out.push_back(e);
  }
  return out;
}

}  // namespace

void SessionOptions::Check() const {
  TRIPOSE_CHECK(!dir.empty() && fs::is_directory(dir), "session: " << dir << " is not a folder");
  TRIPOSE_CHECK(!out.empty(), "session: give --out OUT");
  TRIPOSE_CHECK(!pose_folder.empty() && pose_folder.find('/') == std::string::npos,
                "session: --pose-folder is a folder name, got '" << pose_folder << "'");
  TRIPOSE_CHECK(std::isfinite(fps) && fps >= 0, "session: --fps must be >= 0");
  TRIPOSE_CHECK(threads >= 1 && threads <= 256, "session: --threads must be in [1, 256]");
  TRIPOSE_CHECK(filter.fill_gaps >= 0, "session: --fill-gaps must be >= 0");
  ParseWorldSpec(world, "session: --world");
  TRIPOSE_CHECK(detect_model == "lightning" || detect_model == "thunder" || detect_model == "multipose",
                "session: --detect-model must be lightning, thunder or multipose, not " << detect_model);
  TRIPOSE_CHECK(std::isfinite(filter.cutoff_hz) && filter.cutoff_hz >= 0, "session: --filter-cutoff must be >= 0");
}

std::vector<SessionTrial> FindSessionTrials(const std::string& dir, const std::string& pose_folder) {
  std::vector<SessionTrial> trials;
  std::map<std::string, SessionTrial> by_folder;
  const fs::path root(dir);
  for (auto it = fs::recursive_directory_iterator(root, fs::directory_options::skip_permission_denied);
       it != fs::recursive_directory_iterator(); ++it) {
    if (it.depth() > 3) {
      it.disable_recursion_pending();
      continue;
    }
    if (!it->is_directory()) continue;
    const std::string fname = it->path().filename().string();
    const bool is_pose = fname == pose_folder, is_videos = Lower(fname) == "videos";
    if (!is_pose && !is_videos) continue;
    it.disable_recursion_pending();
    SessionTrial& t = by_folder[it->path().parent_path().string()];
    t.folder = it->path().parent_path().string();
    t.name = it->path().parent_path().filename().string();
    for (const auto& c : fs::directory_iterator(it->path())) {
      const std::string n = c.path().filename().string();
      if (is_pose && c.is_directory() && EndsWith(n, "_json")) t.camera_folders.push_back(c.path().string());
      const std::string ext = Lower(c.path().extension().string());
      if (is_videos && c.is_regular_file() && (ext == ".mp4" || ext == ".avi" || ext == ".mov" || ext == ".mkv"))
        t.videos.push_back(c.path().string());
    }
    std::sort(t.camera_folders.begin(), t.camera_folders.end());
    std::sort(t.videos.begin(), t.videos.end());
  }
  for (auto& [folder, t] : by_folder) {
    if (!t.camera_folders.empty()) t.videos.clear();  // detections there: the videos are not detected again
    if (!t.camera_folders.empty() || !t.videos.empty()) trials.push_back(std::move(t));
  }
  std::sort(trials.begin(), trials.end(), [](const SessionTrial& a, const SessionTrial& b) { return a.folder < b.folder; });
  TRIPOSE_CHECK(!trials.empty(), "session: no trial under " << dir << " (a folder holding '" << pose_folder
                                                           << "/' with <camera>_json folders, or 'videos/')");
  std::set<std::string> names;
  for (const SessionTrial& t : trials)
    TRIPOSE_CHECK(names.insert(t.name).second, "session: two trials are named '" << t.name << "' (" << t.folder << ")");
  return trials;
}

namespace {

// Runs `argv` (argv[0] the program) and waits; throws with its exit status.
void RunProgram(const std::vector<std::string>& argv, const std::string& what) {
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  const pid_t pid = ::fork();
  TRIPOSE_CHECK(pid >= 0, what << ": cannot start " << argv[0] << ": " << std::strerror(errno));
  if (pid == 0) {
    ::execv(args[0], args.data());
    std::fprintf(stderr, "%s: cannot run %s: %s\n", what.c_str(), args[0], std::strerror(errno));
    ::_exit(127);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    TRIPOSE_CHECK(errno == EINTR, what << ": waiting for " << argv[0] << ": " << std::strerror(errno));
  }
  TRIPOSE_CHECK(WIFEXITED(status) && WEXITSTATUS(status) == 0,
                what << ": " << argv[0] << " failed (" << (WIFEXITED(status) ? "exit status " + std::to_string(WEXITSTATUS(status))
                                                                            : std::string("killed by a signal"))
                     << "); its messages are above");
}

std::string DetectProgram(const SessionOptions& o) {
  if (!o.detect_program.empty()) return o.detect_program;
  return JoinPath(ExecutableDir(), "tripose-learn");
}

}  // namespace

SessionResult RunSessionImpl(const SessionOptions& o) {
  o.Check();
  const std::string out = o.out;
  MakeDirs(out);
  FolderLock lock(out, "session");
  SessionResult r;
  r.trials = FindSessionTrials(o.dir, o.pose_folder);
  const std::string calib = o.calib.empty() ? FindCalibToml(o.dir) : o.calib;
  const std::string capture_dir = JoinPath(out, "capture");
  const std::string capture_json = JoinPath(capture_dir, "capture.json");
  const std::string cameras = JoinPath(out, "cameras.json");
  const std::string tri_dir = JoinPath(out, "triangulation");
  const std::string tri_json = JoinPath(tri_dir, "triangulation.json");
  auto say = [&](const std::string& s) {
    if (o.progress) std::cerr << "[session] " << s << "\n";
  };
  say(std::to_string(r.trials.size()) + " trial(s), calibration TOML " + calib);

  // 1. import: the trials the capture lacks (all of them with --force).
  std::set<std::string> have;
  if (!o.force && PathExists(capture_json))
    for (const CaptureSequence& s : ReadCapture(capture_dir).sequences) have.insert(s.name);
  bool imported = false;
  for (const SessionTrial& t : r.trials) {
    if (have.count(t.name)) {
      r.steps_skipped.push_back("import " + t.name);
      continue;
    }
    ImportOptions io;
    io.detector = "openpose";
    io.inputs = t.camera_folders;
    if (!t.videos.empty()) {
      // Videos only: MoveNet first (tripose detect; it resumes by chunks),
      // then its COCO-17 results are imported like any detector's.
      const std::string program = DetectProgram(o);
      TRIPOSE_CHECK(PathExists(program), "session: trial " << t.name << " has videos and no detections; detecting them needs "
                                                           << program << " (a build with LibTorch), or run a 2D detector "
                                                           << "and put its <camera>_json folders in " << o.pose_folder << "/");
      const std::string det = JoinPath(JoinPath(out, "detections"), t.name);
      std::vector<std::string> argv = {program, "detect"};
      argv.insert(argv.end(), t.videos.begin(), t.videos.end());
      argv.insert(argv.end(), {"--detections", det, "--no-import", "--model", o.detect_model, "--threads",
                               std::to_string(o.threads)});
      if (!o.progress) argv.push_back("--quiet");
      say("detect " + t.name + " (" + std::to_string(t.videos.size()) + " videos, MoveNet " + o.detect_model + ")");
      RunProgram(argv, "session: detect " + t.name);
      io.detector = "coco";
      io.format = "coco17";
      io.select.min_confidence = kMoveNetMinConfidence;  // as `tripose detect`
      io.inputs.clear();
      std::vector<std::string> names;
      for (const std::string& v : t.videos) {
        std::string stem = BaseName(v);
        stem = stem.substr(0, stem.rfind('.'));
        io.inputs.push_back(JoinPath(det, stem + ".json"));
        names.push_back(stem);
      }
      if (calib.empty()) io.camera_names = names;
      r.steps_run.push_back("detect " + t.name);
    }
    io.out = capture_dir;
    io.calib = calib;
    io.fps = o.fps;
    io.sequence = t.name;
    io.progress = o.progress;
    const bool first = !imported && (o.force || !PathExists(capture_json));
    io.replace = first && PathExists(capture_json);
    io.append = !first;
    say("import " + t.name + " (" + std::to_string(io.inputs.size()) + " cameras)");
    RunImportImpl(io);
    imported = true;
    r.steps_run.push_back("import " + t.name);
  }
  const Capture capture = ReadCapture(capture_dir);

  // 2. calibrate from every trial pooled (again when the world asked for
  // is not the one the cameras file was made with).
  bool world_changed = false;
  if (PathExists(cameras)) {
    const Json s = ReadCamerasFile(cameras).summary;
    world_changed = !s.is_object() || s.value("world_spec", std::string()) != o.world ||
                    s.value("ankle_height_m_given", 0.0) != o.ankle_height_m;
  }
  if (o.force || imported || world_changed || Stale(cameras, capture_json)) {
    CalibrateOptions co;
    co.capture_dir = capture_dir;
    co.out_path = cameras;
    co.calib.threads = o.threads;
    co.progress = o.progress;
    co.world = o.world;
    co.ankle_height_m = o.ankle_height_m;
    say("calibrate from " + std::to_string(capture.sequences.size()) + " trial(s) pooled");
    RunCalibrateImpl(co);
    r.steps_run.push_back("calibrate");
  } else {
    r.steps_skipped.push_back("calibrate");
  }

  // 3. triangulate every trial and person.
  if (o.force || Stale(tri_json, cameras)) {
    TriangulateOptions to;
    to.capture_dir = capture_dir;
    to.cameras_path = cameras;
    to.out_dir = tri_dir;
    to.calib.threads = o.threads;
    to.progress = o.progress;
    say("triangulate");
    RunTriangulateImpl(to);
    r.steps_run.push_back("triangulate");
  } else {
    r.steps_skipped.push_back("triangulate");
  }

  // 4. filter and export per trial and person; the cameras as a TOML.
  const RigFile rig = ReadCamerasFile(cameras);
  const bool gravity = rig.summary.is_object() && rig.summary.contains("world") &&
                       rig.summary["world"].value("aligned", false);
  const std::vector<Entry> entries = TriangulatedEntries(tri_dir);
  Json trials = Json::array();
  std::map<std::string, Json> per_trial;
  for (const Entry& e : entries) {
    const std::string dir = JoinPath(out, e.sequence);
    // The main person (-1 in a one-person capture, 0 with every person) keeps the trial's name.
    const std::string stem = e.sequence + (e.person >= 1 ? "_p" + std::to_string(e.person) : "");
    // The detector's every keypoint with Pose2Sim's marker names is the
    // trial's TRC/C3D (what OpenSim's IK setups read); the H36M-17 joints
    // go beside it as <stem>_h36m.* . Without them, the H36M-17 joints are
    // the trial's files.
    std::vector<ExportOptions> jobs;
    ExportOptions xo;
    xo.capture = capture_dir;
    xo.up = gravity ? UpAxis::kZ : UpAxis::kAuto;
    xo.filter = o.filter;
    const bool full = !e.full.empty() && gravity;
    xo.poses = e.pose3d;
    xo.outs = {JoinPath(dir, stem + (full ? "_h36m" : "") + ".trc"), JoinPath(dir, stem + (full ? "_h36m" : "") + ".c3d")};
    jobs.push_back(xo);
    if (full) {
      xo.poses = e.full;
      xo.keypoints = e.full_format;
      xo.outs = {JoinPath(dir, stem + ".trc"), JoinPath(dir, stem + ".c3d")};
      jobs.push_back(xo);
    }
    MakeDirs(dir);
    Json files = Json::array();
    for (const ExportOptions& job : jobs) {
      for (const std::string& f : job.outs) files.push_back(f);
      if (o.force || Stale(job.outs[0], tri_json) || Stale(job.outs[1], tri_json)) {
        RunExportImpl(job);
        r.steps_run.push_back("export " + BaseName(job.outs[0]));
      } else {
        r.steps_skipped.push_back("export " + BaseName(job.outs[0]));
      }
    }
    Json& pt = per_trial[e.sequence];
    if (pt.is_null()) pt = {{"trial", e.sequence}, {"people", 0}, {"files", Json::array()}};
    pt["people"] = pt["people"].get<int>() + 1;
    if (e.person <= 0) {
      pt["frames"] = e.frames;
      pt["coverage"] = e.coverage;
    }
    for (const Json& f : files) pt["files"].push_back(f);
  }
  const std::string toml = JoinPath(out, "Calib_tripose.toml");
  if (o.force || Stale(toml, cameras)) {
    ExportOptions xo;
    xo.cameras = cameras;
    xo.outs = {toml};
    RunExportImpl(xo);
    r.steps_run.push_back("export cameras");
  } else {
    r.steps_skipped.push_back("export cameras");
  }

  // 5. the summary.
  PoseFilterOptions filter_said = o.filter;
  filter_said.fps = capture.fps;
  Json calj = {{"cameras", cameras}, {"toml", toml}, {"trials_pooled", capture.sequences.size()}};
  if (rig.summary.is_object() && rig.summary.contains("reprojection_px")) calj["reprojection_px"] = rig.summary["reprojection_px"];
  std::ostringstream tab;
  tab << std::fixed;
  const std::string ref_path = JoinPath(capture_dir, "reference_cameras.json");
  if (PathExists(ref_path)) {
    std::vector<double> err = RelativeRotationErrorsDeg(rig.cameras, ReadCamerasFile(ref_path).cameras);
    if (!err.empty()) {
      const double med = Median(err), worst = *std::max_element(err.begin(), err.end());
      calj["rotation_vs_toml_deg"] = {{"median", med}, {"max", worst}, {"pairs", err.size()}};
      tab << "calibration: relative rotations against the TOML's extrinsics: median " << std::setprecision(2) << med
          << ", max " << worst << " deg over " << err.size() << " pairs\n";
    }
  }
  if (calj.contains("reprojection_px") && calj["reprojection_px"].contains("median"))
    tab << "calibration: reprojection median " << std::setprecision(2)
        << calj["reprojection_px"]["median"].get<double>() << " px, " << capture.sequences.size()
        << " trial(s) pooled\n";
  tab << std::left << std::setw(34) << "trial" << std::right << std::setw(8) << "frames" << std::setw(8) << "people"
      << std::setw(10) << "coverage" << "  files\n";
  for (const SessionTrial& t : r.trials) {
    const auto it = per_trial.find(t.name);
    if (it == per_trial.end()) continue;
    const Json& pt = it->second;
    trials.push_back(pt);
    tab << std::left << std::setw(34) << t.name << std::right << std::setw(8) << pt.value("frames", int64_t{0})
        << std::setw(8) << pt["people"].get<int>() << std::setw(9) << std::setprecision(1)
        << 100.0 * pt.value("coverage", 0.0) << "%  " << pt["files"].size() << " in " << JoinPath(out, t.name) << "\n";
  }
  if (gravity) {
    const Json& wj = rig.summary["world"];
    calj["world"] = wj;
    tab << "world: " << rig.world << "; vertical from " << wj.value("source", std::string()) << "\n";
    for (const Json& w : wj.value("warnings", Json::array())) r.warnings.push_back("world: " + w.get<std::string>());
    if (wj.value("floor_from", std::string()).rfind("feet", 0) != 0) {
      std::ostringstream fl;
      fl << std::setprecision(3) << "the floor is the still ankles less an ankle height of "
         << wj.value("ankle_height_m", 0.0)
         << " m (" << (o.ankle_height_m > 0 ? "given" : "0.12 of the leg, the median of CMU mocap takes")
         << "): the detections have no heel or toe, so the floor is good to a few cm (give --ankle-height)";
      r.warnings.push_back(fl.str());
    } else {
      tab << "world: floor at the lowest heel/toe keypoint of the still feet (" << wj.value("floor_samples", 0)
          << " samples)\n";
    }
  } else {
    r.warnings.push_back(
        "--world camera0: the TRC/C3D vertical is levelled from each person's posture (mean hip-to-neck "
        "direction, export --up auto), not measured: for a person who leans it can be tens of degrees off (21 deg "
        "on the Pose2Sim balancing trial against the board), and the floor is not at 0; the world of cameras.json "
        "and triangulation/ is camera 0's frame");
  }
  for (const std::string& w : r.warnings) tab << "warning: " << w << "\n";
  r.table = tab.str();
  r.summary = {{"format", "tripose-session"},
               {"version", 1},
               {"dir", o.dir},
               {"calibration_toml", calib},
               {"capture", capture_dir},
               {"triangulation", tri_dir},
               {"filter", o.filter.cutoff_hz > 0 || o.filter.fill_gaps > 0 ? filter_said.Describe() : "none"},
               {"calibration", calj},
               {"trials", trials},
               {"warnings", r.warnings},
               {"steps_run", r.steps_run},
               {"steps_skipped", r.steps_skipped}};
  WriteJsonFile(JoinPath(out, "session.json"), r.summary);
  return r;
}

}  // namespace tripose
