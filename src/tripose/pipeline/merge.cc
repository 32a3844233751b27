#include "tripose/pipeline/merge.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/joint_array.h"
#include "tripose/core/json.h"
#include "tripose/core/output_folder.h"
#include "tripose/core/safe_path.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"

namespace tripose {

void MergeOptions::Check() const {
  TRIPOSE_CHECK(!captures.empty(), "merge: give at least one --capture");
  const size_t n = captures.size();
  TRIPOSE_CHECK(triangulations.empty() || triangulations.size() == n,
                "merge: " << triangulations.size() << " --triangulation for " << n
                          << " --capture (give one per capture, in the same order, or none)");
  TRIPOSE_CHECK(cameras.empty() || cameras.size() == n,
                "merge: " << cameras.size() << " --cameras for " << n
                          << " --capture (give one per capture, in the same order, or none)");
  TRIPOSE_CHECK(names.empty() || names.size() == n,
                "merge: " << names.size() << " --names for " << n << " --capture (one per capture, or none)");
  std::set<std::string> seen;
  for (const std::string& name : names) {
    CheckSafeName(name, "merge --names", "part name");
    TRIPOSE_CHECK(seen.insert(name).second, "merge: --names lists '" << name << "' twice");
  }
  std::set<std::string> dirs;
  for (const std::string& c : captures)
    TRIPOSE_CHECK(dirs.insert(c).second, "merge: --capture lists '" << c << "' twice");
  TRIPOSE_CHECK(!out.empty(), "merge: --out is required");
  for (const std::string& c : captures)
    TRIPOSE_CHECK(NormalOutputFolder(out, "merge --out") != NormalOutputFolder(c, "merge --capture"),
                  "merge: --out is the input capture '" << c << "'");
}

std::string MergeSummary::BriefReport() const {
  std::ostringstream os;
  os << "merge: " << parts << " captures -> " << out << ": " << cameras << " cameras, " << sequences
     << " sequences, " << frames << " frames"
     << (triangulation ? ", triangulation" : "") << (rig ? ", calibrated cameras" : "")
     << (ground_truth ? ", ground truth" : "") << "\n";
  if (triangulation && rig)
    os << "  the triangulations project onto the parts' 2D: worst per-camera median " << worst_median_reprojection_px
       << " px\n";
  for (const std::string& n : notes) os << "  note: " << n << "\n";
  return os.str();
}

namespace {

std::string Prefixed(const std::string& part, const std::string& name, const std::string& what) {
  const std::string merged = part + "_" + name;
  CheckSafeName(merged, "merge", what);
  return merged;
}

}  // namespace

// How far a triangulation's camera-frame poses land from the 2D they were
// made from: the median pixel distance between each joint's projection
// (with the calibrated lens) and its detection, over at most ~2,000 evenly
// spread frames; *count gets the joints compared (both finite, in front).
// The poses are on the rig's timeline: an unsynchronised camera's frame
// f + time_offset_frames (rounded) shows rig frame f.
double MedianReprojectionPx(const Camera& cam, const JointArray& pose3d_cam, const JointArray& kp2d, int64_t* count) {
  std::vector<double> d;
  const int64_t shift = std::llround(cam.time_offset_frames);
  const int64_t frames = pose3d_cam.frames;
  const int64_t step = std::max<int64_t>(1, frames / 2000);
  for (int64_t f = 0; f < frames; f += step) {
    const int64_t g = f + shift;
    if (g < 0 || g >= kp2d.frames) continue;
    for (int j = 0; j < pose3d_cam.joints && j < kp2d.joints; ++j) {
      const double X = pose3d_cam(f, j, 0), Y = pose3d_cam(f, j, 1), Z = pose3d_cam(f, j, 2);
      const double u = kp2d(g, j, 0), v = kp2d(g, j, 1);
      if (!(std::isfinite(X) && std::isfinite(Y) && Z > 0 && std::isfinite(Z) && std::isfinite(u) && std::isfinite(v)))
        continue;
      const Eigen::Vector2d px = cam.NormalizedToPixel(Eigen::Vector2d(X / Z, Y / Z));
      d.push_back(std::hypot(px.x() - u, px.y() - v));
    }
  }
  *count = static_cast<int64_t>(d.size());
  if (d.empty()) return 0.0;
  std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
  return d[d.size() / 2];
}

MergeSummary RunMergeImpl(const MergeOptions& o) {
  o.Check();
  const size_t n = o.captures.size();
  std::vector<std::string> names = o.names;
  if (names.empty())
    for (size_t k = 0; k < n; ++k) names.push_back("p" + std::to_string(k));

  MergeSummary summary;
  summary.out = o.out;
  summary.parts = static_cast<int>(n);
  std::vector<Capture> parts;
  for (size_t k = 0; k < n; ++k) {
    parts.push_back(ReadCapture(o.captures[k]));
    const Capture& c = parts.back();
    TRIPOSE_CHECK(!c.HasPeople(), "merge: " << o.captures[k]
                                            << " lists every person (capture version 2); merge takes captures of "
                                               "one person per sequence");
    TRIPOSE_CHECK(c.skeleton == parts[0].skeleton, "merge: " << o.captures[k] << " has skeleton '" << c.skeleton
                                                             << "', " << o.captures[0] << " '" << parts[0].skeleton
                                                             << "'");
    TRIPOSE_CHECK(std::abs(c.fps - parts[0].fps) <= 1e-9 * parts[0].fps,
                  "merge: " << o.captures[k] << " runs at " << c.fps << " fps, " << o.captures[0] << " at "
                            << parts[0].fps << " (windows count frames: resample to one frame rate first)");
    bool full = false;
    for (const CaptureSequence& s : c.sequences) full = full || !s.full_format.empty();
    if (full)
      summary.notes.push_back(o.captures[k] + ": the detector's full keypoints are not copied (the 17 joints are)");
  }

  // Rigs: every part's CAMERAS.json, or none.
  std::vector<std::string> rig_files(n);
  for (size_t k = 0; k < n; ++k) {
    if (!o.cameras.empty())
      rig_files[k] = o.cameras[k];
    else if (!o.triangulations.empty() && PathExists(JoinPath(o.triangulations[k], "cameras.json")))
      rig_files[k] = JoinPath(o.triangulations[k], "cameras.json");
  }
  size_t with_rig = 0;
  for (const std::string& f : rig_files) with_rig += !f.empty();
  TRIPOSE_CHECK(with_rig == 0 || with_rig == n,
                "merge: " << with_rig << " of " << n
                          << " parts have calibrated cameras (TRIANG_DIR/cameras.json or --cameras): give every part's "
                             "or none");
  const bool has_rig = with_rig == n;
  if (!has_rig)
    summary.notes.push_back("no calibrated cameras (give --cameras, or triangulations that hold cameras.json): the "
                            "modes that need the rig (mv, mv-reproj, mv+camnet) cannot train on the merged capture, "
                            "and the triangulations were not checked against the 2D");
  bool all_gt = true, any_gt = false;
  for (const Capture& c : parts) {
    all_gt = all_gt && c.has_ground_truth;
    any_gt = any_gt || c.has_ground_truth;
  }
  if (any_gt && !all_gt) summary.notes.push_back("not every capture has a ground truth: none is written");

  Capture merged;
  merged.fps = parts[0].fps;
  merged.skeleton = parts[0].skeleton;
  std::vector<std::vector<JointArray>> keypoints;
  GroundTruth gt;
  RigFile rig;
  Json part_list = Json::array();
  Json triang_sequences = Json::array();
  // [merged sequence] -> (part, sequence index in the part)
  std::vector<std::pair<size_t, int>> origin;
  std::set<std::string> camera_names, sequence_names;
  std::vector<size_t> camera_base;  // first merged camera of each part
  std::vector<std::vector<Camera>> part_rig(n);  // each part's calibrated cameras, in its capture's order
  for (size_t k = 0; k < n; ++k) {
    camera_base.push_back(merged.cameras.size());
    for (const Camera& c : parts[k].cameras) {
      Camera m = c;
      m.name = Prefixed(names[k], c.name, "camera name");
      TRIPOSE_CHECK(camera_names.insert(m.name).second, "merge: two parts give camera '" << m.name << "'");
      merged.cameras.push_back(m);
    }
  }
  for (size_t k = 0; k < n; ++k) {
    const Capture& part = parts[k];
    for (size_t s = 0; s < part.sequences.size(); ++s) {
      const CaptureSequence& src = part.sequences[s];
      CaptureSequence seq;
      seq.name = Prefixed(names[k], src.name, "sequence name");
      TRIPOSE_CHECK(sequence_names.insert(seq.name).second, "merge: two parts give sequence '" << seq.name << "'");
      seq.frames = src.frames;
      merged.sequences.push_back(seq);
      origin.push_back({k, static_cast<int>(s)});
      std::vector<JointArray> row(merged.cameras.size());  // no frames: the camera does not see it
      for (size_t c = 0; c < part.cameras.size(); ++c)
        if (src.keypoint_files.count(part.cameras[c].name))
          row[camera_base[k] + c] = part.LoadKeypoints(static_cast<int>(s), static_cast<int>(c));
      keypoints.push_back(std::move(row));
      summary.frames += src.frames;
    }
    if (all_gt) {
      const GroundTruth g = ReadGroundTruth(part);
      for (const auto& [name, cam] : g.cameras) {
        Camera m = cam;
        m.name = Prefixed(names[k], name, "camera name");
        gt.cameras[m.name] = m;
      }
      for (const auto& [name, poses] : g.poses3d_world)
        gt.poses3d_world[Prefixed(names[k], name, "sequence name")] = poses;
    }
    if (has_rig) {
      const RigFile r = ReadCamerasFile(rig_files[k]);
      std::map<std::string, const Camera*> by_name;
      for (const Camera& c : r.cameras) by_name[c.name] = &c;
      for (const Camera& c : part.cameras) {
        auto it = by_name.find(c.name);
        TRIPOSE_CHECK(it != by_name.end(),
                      "merge: " << rig_files[k] << " has no camera '" << c.name << "' of " << o.captures[k]);
        Camera m = *it->second;
        // A cameras file of another capture would give rotations that look
        // normal but belong to other cameras: its lenses must be these.
        TRIPOSE_CHECK(m.width == c.width && m.height == c.height && (m.K - c.K).norm() <= 1e-6 * c.K.norm(),
                      "merge: camera '" << c.name << "' of " << rig_files[k] << " has image " << m.width << "x"
                                        << m.height << " and fx " << m.K(0, 0) << ", but " << o.captures[k]
                                        << " says " << c.width << "x" << c.height << " and fx " << c.K(0, 0)
                                        << " (is it the calibration of this capture?)");
        part_rig[k].push_back(m);
        m.name = Prefixed(names[k], c.name, "camera name");
        rig.cameras.push_back(m);
      }
      if (!r.scale_source.empty())
        rig.scale_source += (rig.scale_source.empty() ? "" : "; ") + names[k] + ": " + r.scale_source;
    }
    Json pj = {{"name", names[k]}, {"capture", o.captures[k]}, {"cameras", rig_files[k]}};
    if (!o.triangulations.empty()) pj["triangulation"] = o.triangulations[k];
    part_list.push_back(pj);
  }
  // The bound ReadCapture puts on frames x cameras counts every camera for
  // every sequence (commands that read a capture load each camera's
  // keypoints, missing or not): refuse a merge it could not read back.
  const int64_t view_frames = summary.frames * static_cast<int64_t>(merged.cameras.size());
  TRIPOSE_CHECK(view_frames <= kMaxCaptureViewFrames,
                "merge: the merged capture would hold " << summary.frames << " frames x " << merged.cameras.size()
                                                        << " cameras = " << view_frames << ", more than the "
                                                        << kMaxCaptureViewFrames
                                                        << " a capture may have; merge fewer or shorter parts");
  summary.cameras = static_cast<int>(merged.cameras.size());
  summary.sequences = static_cast<int>(merged.sequences.size());
  summary.ground_truth = all_gt;
  summary.rig = has_rig;
  summary.triangulation = !o.triangulations.empty();

  StagedFolder staged(o.out, "merge", "capture.json");
  const std::string dir = staged.path();
  WriteCapture(dir, merged, keypoints, all_gt ? &gt : nullptr);
  if (has_rig) {
    rig.world = "per part: each part keeps the world frame of its own calibration (relative rotations are "
                "meaningful only between cameras of one part)";
    rig.summary = {{"merged_from", part_list}};
    WriteCamerasFile(JoinPath(dir, "cameras.json"), rig);
  }
  if (!o.triangulations.empty()) {
    const std::string tdir = JoinPath(dir, "triangulation");
    MakeDirs(tdir);
    // The time offsets each triangulation applied (its targets are on its
    // rig's timeline): carried over renamed, and used by the check below.
    Json offsets = Json::object();
    std::vector<std::vector<double>> applied(n);
    for (size_t k = 0; k < n; ++k) {
      applied[k].assign(parts[k].cameras.size(), 0.0);
      for (size_t c = 0; c < parts[k].cameras.size(); ++c)
        if (has_rig) applied[k][c] = part_rig[k][c].time_offset_frames;
      const std::string tj = JoinPath(o.triangulations[k], "triangulation.json");
      if (!PathExists(tj)) continue;
      const Json t = ReadJsonFile(tj);
      const Json* src = nullptr;
      if (t.contains("time_offset_frames") && t["time_offset_frames"].is_object()) src = &t["time_offset_frames"];
      for (size_t c = 0; c < parts[k].cameras.size(); ++c) {
        const std::string& cn = parts[k].cameras[c].name;
        if (src && src->contains(cn) && (*src)[cn].is_number() && std::isfinite((*src)[cn].get<double>()))
          applied[k][c] = (*src)[cn].get<double>();
        if (applied[k][c] != 0.0) offsets[merged.cameras[camera_base[k] + c].name] = applied[k][c];
      }
    }
    for (size_t m = 0; m < merged.sequences.size(); ++m) {
      const auto [k, s] = origin[m];
      const Capture& part = parts[k];
      const CaptureSequence& src = part.sequences[static_cast<size_t>(s)];
      Json files = Json::object();
      for (size_t c = 0; c < part.cameras.size(); ++c) {
        if (!src.keypoint_files.count(part.cameras[c].name)) continue;
        const std::string in = JoinPath(o.triangulations[k], src.name + "/" + part.cameras[c].name + ".pose3d_cam.npy");
        TRIPOSE_CHECK(PathExists(in), "merge: " << in << " is missing (the triangulation of sequence '" << src.name
                                                << "' in camera '" << part.cameras[c].name << "'; is "
                                                << o.triangulations[k] << " the triangulation of " << o.captures[k]
                                                << "?)");
        const JointArray a = ReadJointArray(in, 3);
        TRIPOSE_CHECK(a.frames == src.frames, "merge: " << in << " has " << a.frames << " frames, sequence '"
                                                        << src.name << "' has " << src.frames);
        // Names and frame counts match for any capture of the same takes
        // (another rig, another noise): the poses must also land on this
        // capture's 2D through its calibrated lens.
        if (has_rig) {
          Camera cam = part_rig[k][c];
          cam.time_offset_frames = applied[k][c];
          int64_t compared = 0;
          const double median = MedianReprojectionPx(cam, a, keypoints[m][camera_base[k] + c], &compared);
          const double limit = std::max(kMaxMergeReprojectionPx, kMaxMergeReprojectionShare * std::hypot(cam.width, cam.height));
          TRIPOSE_CHECK(compared == 0 || median <= limit,
                        "merge: " << in << " does not project onto the 2D of camera '" << part.cameras[c].name
                                  << "' of " << o.captures[k] << ": median " << median << " px over " << compared
                                  << " joints, more than " << limit << " px (is " << o.triangulations[k]
                                  << " the triangulation of this capture, made with " << rig_files[k] << "?)");
          summary.worst_median_reprojection_px = std::max(summary.worst_median_reprojection_px, median);
        }
        const std::string cam = merged.cameras[camera_base[k] + c].name;
        WriteJointArray(OutputPath(tdir, {merged.sequences[m].name, cam + ".pose3d_cam.npy"}), a);
        files[cam] = merged.sequences[m].name + "/" + cam + ".pose3d_cam.npy";
      }
      triang_sequences.push_back({{"name", merged.sequences[m].name}, {"files", {{"pose3d_cam", files}}}});
    }
    if (has_rig) WriteCamerasFile(JoinPath(tdir, "cameras.json"), rig);
    Json tj = {{"format", "tripose-merged-triangulation"},
               {"parts", part_list},
               {"sequences", triang_sequences},
               {"time_offset_frames", offsets},
               {"note", "the per-camera poses of each part's triangulation, renamed; world-frame files are not "
                        "copied (the parts have no common world)"}};
    WriteJsonFile(JoinPath(tdir, "triangulation.json"), tj);
  }
  WriteJsonFile(JoinPath(dir, "merge.json"), {{"format", "tripose-merge"}, {"parts", part_list}});
  staged.Commit();
  return summary;
}

}  // namespace tripose
