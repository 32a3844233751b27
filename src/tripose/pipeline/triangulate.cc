#include "tripose/pipeline/triangulate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <iomanip>
#include <iostream>
#include <limits>
#include <map>
#include <sstream>
#include <memory>

#include "tripose/calib/parallel.h"
#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/npy.h"
#include "tripose/core/output_folder.h"
#include "tripose/core/safe_path.h"
#include "tripose/core/progress.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"
#include "tripose/io/keypoint_formats.h"
#include "tripose/calib/sync.h"
#include "tripose/pipeline/calibrate.h"

namespace tripose {

void TriangulateOptions::Check() const {
  TRIPOSE_CHECK(!capture_dir.empty(), "triangulate: the CAPTURE directory is required");
  TRIPOSE_CHECK(PathExists(JoinPath(capture_dir, "capture.json")),
                JoinPath(capture_dir, "capture.json") << ": not found (CAPTURE must be a capture directory)");
  TRIPOSE_CHECK(cameras_path.empty() || PathExists(cameras_path), cameras_path << ": cameras file not found");
  TRIPOSE_CHECK(!(per_frame && calib.method == CalibrationMethod::kPaper),
                "triangulate: --per-frame applies to the default method (the paper method is per frame already)");
  TRIPOSE_CHECK(!(per_frame && !cameras_path.empty()),
                "triangulate: --per-frame estimates the cameras of every frame; do not give --cameras with it");
  TRIPOSE_CHECK(shard_count >= 1 && shard_index >= 0 && shard_index < shard_count,
                "triangulate: --shard must be i/N with 0 <= i < N, got " << shard_index << "/" << shard_count);
  if (shard_count > 1) {
    TRIPOSE_CHECK(!out_dir.empty(), "triangulate --shard: needs --out (the shards write into one TRIANG_DIR)");
    TRIPOSE_CHECK(!cameras_path.empty() || per_frame,
                  "triangulate --shard: needs --cameras CAMERAS.json so that every shard uses the same rig "
                  "(calibrate once with `tripose calibrate`)");
  }
  calib.Check();
  triangulation.Check();
  people.Check();
}

std::vector<int> AssignShards(const std::vector<int64_t>& frames, int count) {
  TRIPOSE_CHECK(count >= 1, "triangulate: shard count must be >= 1, got " << count);
  std::vector<size_t> order(frames.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return frames[a] > frames[b]; });
  std::vector<int64_t> load(static_cast<size_t>(count), 0);
  std::vector<int> shard(frames.size(), 0);
  for (size_t i : order) {
    const size_t best = static_cast<size_t>(std::min_element(load.begin(), load.end()) - load.begin());
    shard[i] = static_cast<int>(best);
    load[best] += frames[i];
  }
  return shard;
}

std::string ShardReportName(int index, int count) {
  return "triangulation.shard-" + std::to_string(index) + "-of-" + std::to_string(count) + ".json";
}

bool MergeTriangulationShards(const std::string& out_dir, int count) {
  // The fields that differ between the shards of one run.
  static const std::vector<std::string> per_shard = {"sequences", "overall",  "seconds",   "shard",
                                                     "merged",    "warnings", "per_camera"};
  std::vector<Json> reports;
  for (int i = 0; i < count; ++i) {
    const std::string path = JoinPath(out_dir, ShardReportName(i, count));
    if (!PathExists(path)) return false;
    reports.push_back(ReadJsonFile(path));
  }
  auto common = [&](Json j) {
    for (const auto& k : per_shard) j.erase(k);
    return j;
  };
  const Json run = common(reports[0]);
  for (const Json& r : reports)
    if (common(r) != run || !r.contains("shard") ||
        r["shard"].value("sequence_order", Json()) != reports[0]["shard"].value("sequence_order", Json()))
      return false;  // a shard report of another run (stale): leave it to a rerun of that shard
  std::map<std::string, Json> by_name;
  int64_t frames = 0, complete = 0;
  double seconds = 0;
  for (const Json& r : reports) {
    for (const Json& s : r.at("sequences")) by_name[s.at("name").get<std::string>()] = s;
    frames += r.at("overall").at("frames").get<int64_t>();
    complete += r.at("overall").at("frames_complete").get<int64_t>();
    seconds = std::max(seconds, r.value("seconds", 0.0));
  }
  Json merged = run;
  Json seqs = Json::array();
  for (const Json& name : reports[0]["shard"]["sequence_order"]) {
    auto it = by_name.find(name.get<std::string>());
    if (it == by_name.end()) return false;
    seqs.push_back(it->second);
  }
  merged["sequences"] = seqs;
  merged["overall"] = {{"frames", frames},
                       {"frames_complete", complete},
                       {"coverage", frames ? static_cast<double>(complete) / frames : 0.0}};
  merged["seconds"] = seconds;
  merged["shards"] = count;
  // Per camera: the shards' counts summed.
  if (reports[0].contains("per_camera")) {
    Json pc = reports[0]["per_camera"];
    for (auto it = pc.begin(); it != pc.end(); ++it) {
      int64_t offered = 0, used = 0;
      for (const Json& r : reports) {
        const Json& c = r.at("per_camera").at(it.key());
        offered += c.at("offered").get<int64_t>();
        used += c.at("used").get<int64_t>();
      }
      it.value()["offered"] = offered;
      it.value()["used"] = used;
      it.value()["rejected_share"] = offered > 0 ? 1.0 - static_cast<double>(used) / offered : 0.0;
    }
    merged["per_camera"] = pc;
  }
  // Each shard's warnings (about its sequences), once each, in shard order.
  Json warnings = Json::array();
  for (const Json& r : reports)
    if (r.contains("warnings"))
      for (const Json& w : r["warnings"])
        if (std::find(warnings.begin(), warnings.end(), w) == warnings.end()) warnings.push_back(w);
  if (!warnings.empty()) merged["warnings"] = warnings;
  WriteJsonFile(JoinPath(out_dir, "triangulation.json"), merged);
  return true;
}

namespace {

// The rig of a cameras file in the capture's camera order.
std::vector<Camera> MatchRig(const RigFile& rig, const Capture& capture, const std::string& path) {
  std::vector<Camera> out;
  for (const Camera& c : capture.cameras) {
    const Camera* found = nullptr;
    for (const Camera& r : rig.cameras)
      if (r.name == c.name) found = &r;
    TRIPOSE_CHECK(found, path << ": has no camera '" << c.name << "' of capture " << capture.dir);
    out.push_back(*found);
  }
  return out;
}

// A camera's tracks on the rig's timeline (time offset in frames, calib/sync.h
// convention), cropped to their detected rows. A track that no longer has
// any keeps one missing row so that track indices stay.
std::vector<PersonTrack> ShiftTracks(const std::vector<PersonTrack>& tracks, double offset, int64_t rows) {
  if (offset == 0.0) return tracks;
  std::vector<PersonTrack> out;
  for (const PersonTrack& t : tracks) {
    MultiViewSequence m;
    m.kp2d_px.push_back(TrackOnSequence(t, rows));
    const JointArray shifted = ShiftSequences({m}, {offset})[0].kp2d_px[0];
    PersonTrack n;
    n.id = t.id;
    int64_t lo = rows, hi = -1;
    for (int64_t r = 0; r < rows; ++r)
      for (int j = 0; j < kNumJoints; ++j)
        if (shifted(r, j, 2) > 0.f) {
          lo = std::min(lo, r);
          hi = std::max(hi, r);
        }
    if (hi < 0) {
      n.first_row = 0;
      n.kp2d_px = JointArray(1, kNumJoints, 3, std::numeric_limits<float>::quiet_NaN());
      for (int j = 0; j < kNumJoints; ++j) n.kp2d_px(0, j, 2) = 0.f;
    } else {
      n.first_row = lo;
      n.kp2d_px = JointArray(hi - lo + 1);
      std::copy(shifted.at(lo, 0), shifted.at(hi + 1, 0), n.kp2d_px.data.begin());
    }
    out.push_back(std::move(n));
  }
  return out;
}

JointArray PerJoint(const std::vector<float>& v, int64_t frames) {
  JointArray a(frames, kNumJoints, 1);
  a.data = v;
  return a;
}

}  // namespace

TriangulateResult RunTriangulateImpl(const TriangulateOptions& options) {
  options.Check();
  const auto t0 = std::chrono::steady_clock::now();
  // The output folder: one writer at a time, and written as a whole (a
  // staging folder swapped into place at the end), so that a killed re-run
  // leaves the old complete triangulation. Shards write one folder together:
  // they share its lock (a plain run is kept out) and write in place; the
  // merged triangulation.json comes last.
  std::unique_ptr<StagedFolder> staged;
  std::unique_ptr<FolderLock> shard_lock;
  std::string out_dir;
  if (!options.out_dir.empty() && options.shard_count > 1) {
    shard_lock = std::make_unique<FolderLock>(options.out_dir, "triangulate --shard", FolderLock::Mode::kShared);
    out_dir = options.out_dir;
  } else if (!options.out_dir.empty()) {
    staged = std::make_unique<StagedFolder>(options.out_dir, "triangulate", "triangulation.json");
    out_dir = staged->path();
  }
  const Capture capture = ReadCapture(options.capture_dir);
  std::vector<MultiViewSequence> seqs =
      LoadMultiViewSequences(capture, std::max({1, options.calib.threads, options.triangulation.threads}));
  TriangulateResult result;
  SelfCalibrationOptions co = options.calib;
  ResolveSync(options.sync, capture, &co);
  if (options.progress && !co.log)
    co.log = [](const std::string& line) { std::cerr << "[triangulate] " << line << "\n"; };
  RigTriangulationOptions to = options.triangulation;
  to.threads = std::max(to.threads, co.threads);
  Json calibration_summary;
  std::vector<std::string> calibration_warnings;
  std::string cameras_source;
  // Paper method: per-frame solutions made by the calibration (this run's,
  // or the file `calibrate` wrote beside --cameras), reused per sequence
  // when its key matches.
  PaperFrameCache paper_cache;
  std::string paper_cache_source;
  int paper_reused = 0, paper_solved = 0;
  std::string world = "camera 0";

  if (options.per_frame) {
    result.cameras = capture.cameras;  // intrinsics; extrinsics change per frame
    cameras_source = "per frame (moving cameras)";
  } else if (!options.cameras_path.empty()) {
    const RigFile rig = ReadCamerasFile(options.cameras_path);
    if (co.method == CalibrationMethod::kPaper) {
      const std::string cache_path = PaperFrameCache::CachePath(options.cameras_path);
      std::string why;
      if (paper_cache.Read(cache_path, static_cast<int>(capture.cameras.size()), &why)) {
        paper_cache_source = cache_path;
      } else if (PathExists(cache_path)) {
        std::cerr << "[triangulate] warning: ignoring " << cache_path << ": " << why
                  << "; every frame is solved again\n";
      }
    }
    result.cameras = MatchRig(rig, capture, options.cameras_path);
    cameras_source = options.cameras_path;
    world = rig.world;
  } else {
    if (options.progress)
      std::cerr << "[triangulate] no --cameras: self-calibrating (method " << CalibrationMethodName(co.method) << ")\n";
    CalibrationPeople cal_people;
    const std::vector<MultiViewSequence> cal_seqs = LoadCalibrationSequences(capture, options.people, &cal_people, co.threads);
    SelfCalibrationResult cal = SelfCalibrate(capture.cameras, cal_seqs, co);
    for (const std::string& w : cal_people.warnings) cal.warnings.push_back("people: " + w);
    result.cameras = cal.cameras;
    result.calibrated = true;
    calibration_summary = cal.Summary();
    for (const std::string& w : cal.warnings) calibration_warnings.push_back("calibration: " + w);
    cameras_source = "self-calibrated (" + std::string(CalibrationMethodName(co.method)) + ")";
    if (cal.paper_frames.size() > 0) {
      paper_cache = cal.paper_frames;
      paper_cache_source = "this run's calibration";
    }
    if (options.progress) std::cerr << "[triangulate] " << cal.BriefReport() << "\n";
    if (!out_dir.empty()) {
      RigFile rig = RigFileFromCalibration(cal);
      rig.summary["capture"] = options.capture_dir;
      WriteCamerasFile(JoinPath(out_dir, "cameras.json"), rig);
    }
  }

  // Time offsets: the rig's (from its calibration) unless --sync says
  // otherwise; the self-calibration above applied its own. Per frame
  // (moving cameras) nothing estimates them: --sync FILE gives them,
  // otherwise the capture's own (capture.json), none with --sync none.
  {
    const bool given_rig = !options.cameras_path.empty() || options.per_frame;
    if (given_rig && co.sync_mode == SyncMode::kNone)
      for (Camera& c : result.cameras) c.time_offset_frames = 0.0;
    if (given_rig && co.sync_mode == SyncMode::kGiven)
      for (size_t c = 0; c < result.cameras.size(); ++c)
        result.cameras[c].time_offset_frames = co.sync_offsets_frames[c];
    if (AnyTimeOffset(result.cameras)) {
      seqs = OnRigTimeline(result.cameras, std::move(seqs));
      if (options.progress) {
        std::ostringstream os;
        os << "[triangulate] time offsets applied (frames):";
        for (const Camera& c : result.cameras) os << " " << c.name << " " << c.time_offset_frames;
        std::cerr << os.str() << "\n";
      }
    }
  }
  // Every person (version 2): matched across the cameras with the rig,
  // frame by frame. Person 0 takes the place of the main-person keypoints;
  // the others are further entries.
  std::vector<int> entry_seq, entry_person;
  std::vector<std::string> entry_name;
  for (size_t s = 0; s < seqs.size(); ++s) {
    entry_seq.push_back(static_cast<int>(s));
    entry_person.push_back(-1);
    entry_name.push_back(seqs[s].name);
  }
  Json people_report = Json::object();
  std::vector<std::string> people_warnings;
  std::vector<Json> entry_extra(seqs.size(), Json::object());
  if (!options.per_frame && capture.HasPeople()) {
    const int nc = static_cast<int>(capture.cameras.size());
    const size_t n_main = seqs.size();
    for (size_t s = 0; s < n_main; ++s) {
      const CaptureSequence& cs = capture.sequences[s];
      if (cs.people_files.empty()) continue;
      std::vector<std::vector<PersonTrack>> tracks(nc);
      for (int c = 0; c < nc; ++c)
        tracks[c] = ShiftTracks(capture.LoadPeople(static_cast<int>(s), c), result.cameras[c].time_offset_frames,
                                cs.frames);
      const PeopleMatchingResult m = MatchPeople(result.cameras, tracks, cs.frames, /*calibrated=*/true, options.people);
      Json mj = m.ToJson(result.cameras);
      mj["report"] = m.BriefReport();
      people_report[cs.name] = mj;
      for (const std::string& w : m.warnings) people_warnings.push_back("sequence " + cs.name + ": " + w);
      if (options.progress) std::cerr << "[triangulate] people in " << cs.name << ": " << m.BriefReport() << "\n";
      for (size_t k = 0; k < m.people.size(); ++k) {
        const MatchedPerson& p = m.people[k];
        if (p.cameras < 2) continue;
        MultiViewSequence ps;
        ps.name = cs.name;
        ps.kp2d_px = PersonKeypoints(p, tracks, cs.frames);
        const Json extra = {{"person", static_cast<int>(k)},
                            {"person_rows", {p.first_row, p.end_row}},
                            {"person_cameras", p.cameras},
                            {"person_rows_two_views", p.rows_two_views}};
        if (k == 0) {
          seqs[s] = std::move(ps);
          entry_person[s] = 0;
          entry_extra[s] = extra;
        } else {
          seqs.push_back(std::move(ps));
          entry_seq.push_back(static_cast<int>(s));
          entry_person.push_back(static_cast<int>(k));
          entry_name.push_back(cs.name + "/p" + std::to_string(k));
          entry_extra.push_back(extra);
        }
      }
    }
  }
  InputStats input;
  const std::vector<NormalizedSequence> norm = NormalizeSequences(result.cameras, seqs, &input, co.threads);
  // Sharding: this process's sequences.
  std::vector<bool> mine(norm.size(), true);
  if (options.shard_count > 1) {
    std::vector<int64_t> frames;
    for (const auto& s : norm) frames.push_back(s.frames);
    const std::vector<int> shard = AssignShards(frames, options.shard_count);
    for (size_t s = 0; s < norm.size(); ++s) mine[s] = shard[s] == options.shard_index;
  }
  int64_t total_frames = 0;
  for (size_t s = 0; s < norm.size(); ++s)
    if (mine[s]) total_frames += norm[s].frames;
  ProgressOptions po;
  if (!options.progress) po.style = ProgressOptions::Style::kSilent;
  ProgressBar bar("triangulate", std::max<int64_t>(1, total_frames), po);
  int64_t done = 0;
  Json seq_reports = Json::array();
  int64_t frames_complete = 0, frames_all = 0;
  std::vector<int64_t> cam_offered(result.cameras.size(), 0), cam_used(result.cameras.size(), 0);
  for (size_t s = 0; s < norm.size(); ++s) {
    if (!mine[s]) continue;
    RigTriangulation tri;
    if (options.per_frame) {
      tri = PerFrameTriangulation(result.cameras, norm[s], co, to);
    } else if (co.method == CalibrationMethod::kPaper) {
      bool reused = false;
      const std::vector<PaperFrame> frames =
          SolveOrReusePaperFrames(result.cameras, norm[s], co.paper, co.threads, &paper_cache, &reused);
      paper_reused += reused ? 1 : 0;
      paper_solved += reused ? 0 : 1;
      tri = PaperTriangulation(result.cameras, frames, norm[s]);
    } else {
      tri = TriangulateWithRig(result.cameras, norm[s], to);
    }
    TriangulatedSequence ts;
    ts.name = norm[s].name;
    ts.person = entry_person[s];
    ts.pose3d_world = std::move(tri.pose3d_world);
    ts.quality_px = PerJoint(tri.quality_px, norm[s].frames);
    std::vector<float> views(tri.views_used.begin(), tri.views_used.end());
    ts.views_used = PerJoint(views, norm[s].frames);
    ts.stats = tri.stats;
    if (ts.person <= 0) {  // the overall figures are the main person's
      frames_complete += ts.stats.frames_complete;
      frames_all += ts.stats.frames;
    }
    for (size_t c = 0; c < ts.stats.camera_offered.size() && c < cam_offered.size(); ++c) {
      cam_offered[c] += ts.stats.camera_offered[c];
      cam_used[c] += ts.stats.camera_used[c];
    }

    Json sj = ts.stats.ToJson();
    sj["name"] = entry_name[s];
    for (auto it = entry_extra[s].begin(); it != entry_extra[s].end(); ++it) sj[it.key()] = it.value();
    if (ts.person >= 1) sj["sequence"] = ts.name;
    if (!out_dir.empty()) {
      // The folders of this entry: <seq>/ for the main person, <seq>/p<k>/
      // for person k (person 0 both).
      std::vector<std::vector<std::string>> places;
      if (ts.person <= 0) places.push_back({ts.name});
      if (ts.person >= 0) places.push_back({ts.name, "p" + std::to_string(ts.person)});
      for (size_t pl = 0; pl < places.size(); ++pl) {
        const std::string dir = places[pl].size() == 1 ? OutputPath(out_dir, {places[pl][0]})
                                                       : OutputPath(out_dir, {places[pl][0], places[pl][1]});
        std::string rel = places[pl][0];
        for (size_t i = 1; i < places[pl].size(); ++i) rel += "/" + places[pl][i];
        MakeDirs(dir);
        // The files of this place are written on the threads (each one's
        // page-cache work is the kernel's, per file); a failure throws the
        // error of the first failing file in the order listed.
        std::vector<std::function<void()>> writes;
        writes.emplace_back([&] { WriteJointArray(JoinPath(dir, "pose3d_world.npy"), ts.pose3d_world); });
        writes.emplace_back([&] {
          WriteNpyF32(JoinPath(dir, "quality.npy"), {ts.quality_px.frames, kNumJoints}, ts.quality_px.data);
        });
        writes.emplace_back([&] {
          WriteNpyF32(JoinPath(dir, "views_used.npy"), {ts.views_used.frames, kNumJoints}, ts.views_used.data);
        });
        Json files = {{"pose3d_world", rel + "/pose3d_world.npy"},
                      {"quality", rel + "/quality.npy"},
                      {"views_used", rel + "/views_used.npy"}};
        if (options.write_camera_frames) {
          Json cams = Json::object();
          for (size_t c = 0; c < result.cameras.size(); ++c) {
            // Per frame, only camera 0's frame (the world of each frame) is known.
            if (options.per_frame && c > 0) break;
            const Camera& cam = result.cameras[c];
            const std::string name = cam.name + ".pose3d_cam.npy";
            writes.emplace_back([&, name] {
              WriteJointArray(OutputPath(dir, {name}),
                              options.per_frame ? ts.pose3d_world : WorldToCamPoses(ts.pose3d_world, cam));
            });
            cams[cam.name] = rel + "/" + name;
          }
          files["pose3d_cam"] = cams;
        }
        if (ts.person >= 0) {
          // The person's 2D per camera as triangulated (the matched tracks,
          // on the rig's timeline): the lifter's input for this person.
          Json kp = Json::object();
          for (size_t c = 0; c < result.cameras.size(); ++c) {
            const std::string name = result.cameras[c].name + ".kp2d.npy";
            writes.emplace_back([&, name, c] { WriteJointArray(OutputPath(dir, {name}), seqs[s].kp2d_px[c]); });
            kp[result.cameras[c].name] = rel + "/" + name;
          }
          files["kp2d"] = kp;
        }
        ParallelForAll(static_cast<int64_t>(writes.size()), to.threads,
                       [&](int64_t i) { writes[static_cast<size_t>(i)](); });
        // The detector's own keypoints (heels, toes, eyes...; capture
        // keypoints_full, the importer's main pick) triangulated with the
        // rig, for exports with every marker.
        const int cs = entry_seq[s];
        if (pl == 0 && ts.person <= 0 && !options.per_frame && co.method != CalibrationMethod::kPaper && cs >= 0 &&
            cs < static_cast<int>(capture.sequences.size()) && !capture.sequences[cs].full_format.empty()) {
          std::vector<JointArray> full;
          for (size_t c = 0; c < result.cameras.size(); ++c)
            full.push_back(capture.LoadFullKeypoints(cs, static_cast<int>(c)));
          const JointArray full3d = TriangulateKeypoints(result.cameras, full, to);
          WriteJointArray(JoinPath(dir, "keypoints_full.npy"), full3d);
          const KeypointFormat kf = KeypointFormatFromName(capture.sequences[cs].full_format);
          int64_t present = 0;
          for (int64_t f = 0; f < full3d.frames; ++f)
            for (int j = 0; j < full3d.joints; ++j) present += std::isfinite(full3d(f, j, 0)) ? 1 : 0;
          files["keypoints_full"] = {
              {"file", rel + "/keypoints_full.npy"},
              {"format", KeypointFormatName(kf)},
              {"markers", Pose2SimMarkerNames(kf)},
              {"coverage", full3d.frames > 0 ? static_cast<double>(present) / (full3d.frames * full3d.joints) : 0.0}};
        }
        sj[pl == 0 ? "files" : "person_files"] = files;
      }
    }
    seq_reports.push_back(sj);
    done += norm[s].frames;
    bar.Update(done, ts.name);
    result.sequences.push_back(std::move(ts));
  }
  bar.Finish();
  if (options.progress && co.method == CalibrationMethod::kPaper && !options.per_frame)
    std::cerr << "[triangulate] paper method: " << paper_reused << " sequence(s) reused the per-frame solutions of "
              << (paper_cache_source.empty() ? "no calibration" : paper_cache_source) << ", " << paper_solved
              << " solved\n";

  Json& rep = result.report;
  rep["format"] = "tripose-triangulation";
  rep["version"] = 1;
  rep["method"] = options.per_frame ? "default (per frame)" : CalibrationMethodName(co.method);
  rep["world"] = options.per_frame ? "camera 0 of each frame" : world;
  {
    Json off = Json::object();
    for (const Camera& c : result.cameras) off[c.name] = c.time_offset_frames;
    rep["time_offset_frames"] = off;  // applied before triangulating (calib/sync.h convention)
  }
  rep["cameras_source"] = cameras_source;
  if (co.method == CalibrationMethod::kPaper && !options.per_frame)
    rep["paper_frames"] = {{"sequences_reused", paper_reused},
                           {"sequences_solved", paper_solved},
                           {"from", paper_cache_source.empty() ? Json(nullptr) : Json(paper_cache_source)}};
  Json names = Json::array();
  for (const Camera& c : result.cameras) names.push_back(c.name);
  rep["cameras"] = names;
  rep["capture"] = options.capture_dir;
  rep["triangulation"] = {{"min_confidence", to.min_confidence},
                          {"min_views", to.triangulation.min_views},
                          {"refine", to.triangulation.refine},
                          {"ransac_over_views", to.triangulation.ransac_over_views},
                          {"view_outlier", to.auto_view_outlier ? "auto" : "fixed"},
                          {"view_outlier_px", to.triangulation.view_outlier_px},
                          {"view_outlier_sigmas", to.view_outlier_sigmas},
                          {"min_angle_deg", to.triangulation.min_angle_deg}};
  rep["input"] = {{"observations", input.observations},
                  {"present", input.present},
                  {"non_finite", input.non_finite},
                  {"clamped_confidence", input.clamped_confidence},
                  {"outside_image", input.outside_image}};
  // Keypoints dropped for lying far outside the image are said, not only counted.
  std::vector<std::string> warnings = calibration_warnings;
  if (input.outside_image > 0) {
    std::ostringstream w;
    w << input.outside_image << " keypoints more than " << 100 * kOutsideImageMargin
      << "% of the image size outside the image were treated as missing (a detector or image-size problem?)";
    warnings.push_back(w.str());
  }
  {
    std::vector<std::string> cam_names;
    for (const Camera& c : result.cameras) cam_names.push_back(c.name);
    for (std::string& w : TriangulationWarnings(cam_names, cam_offered, cam_used, frames_all, frames_complete))
      warnings.push_back(std::move(w));
  }
  {
    // Per camera: keypoints offered (confidence above the minimum, at joints
    // seen twice), used, the share rejected as view outliers, the time
    // offset applied.
    Json pc = Json::object();
    std::ostringstream table;
    table << "[triangulate]   " << std::left << std::setw(20) << "camera" << std::right << std::setw(12) << "offered"
          << std::setw(12) << "used" << std::setw(12) << "rejected" << std::setw(16) << "offset frames\n";
    for (size_t c = 0; c < result.cameras.size(); ++c) {
      const int64_t off = c < cam_offered.size() ? cam_offered[c] : 0, used = c < cam_used.size() ? cam_used[c] : 0;
      const double rejected = off > 0 ? 1.0 - static_cast<double>(used) / off : 0.0;
      pc[result.cameras[c].name] = {{"offered", off},
                                    {"used", used},
                                    {"rejected_share", rejected},
                                    {"time_offset_frames", result.cameras[c].time_offset_frames}};
      table << "[triangulate]   " << std::left << std::setw(20) << result.cameras[c].name << std::right
            << std::setw(12) << off << std::setw(12) << used << std::setw(11) << std::fixed << std::setprecision(1)
            << 100 * rejected << "%" << std::setw(15) << std::setprecision(2) << result.cameras[c].time_offset_frames
            << "\n";
    }
    rep["per_camera"] = pc;
    if (options.progress && !options.per_frame) std::cerr << table.str();
  }
  for (const std::string& w : people_warnings) warnings.push_back("people: " + w);
  if (!people_report.empty()) rep["people"] = people_report;
  if (!warnings.empty()) rep["warnings"] = warnings;
  for (const std::string& w : warnings) std::cerr << "[triangulate] warning: " << w << "\n";
  result.warnings = warnings;
  rep["sequences"] = seq_reports;
  rep["overall"] = {{"frames", frames_all},
                    {"frames_complete", frames_complete},
                    {"coverage", frames_all ? static_cast<double>(frames_complete) / frames_all : 0.0}};
  if (result.calibrated) rep["calibration"] = calibration_summary;
  rep["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (options.shard_count > 1) {
    Json order = Json::array(), names = Json::array();
    for (size_t s = 0; s < norm.size(); ++s) {
      order.push_back(entry_name[s]);
      if (mine[s]) names.push_back(entry_name[s]);
    }
    rep["shard"] = {{"index", options.shard_index},
                    {"count", options.shard_count},
                    {"sequences", names},
                    {"sequence_order", order}};
    MakeDirs(out_dir);
    WriteJsonFile(JoinPath(out_dir, ShardReportName(options.shard_index, options.shard_count)), rep);
    // The last shard to finish finds every report and merges (two shards
    // finishing together both write the same file, atomically).
    rep["merged"] = MergeTriangulationShards(out_dir, options.shard_count);
    if (!options.config_toml.empty())
      WriteFileAtomic(JoinPath(out_dir, "triangulate_config.toml"), options.config_toml);
  } else if (staged) {
    if (staged->stale_removed() > 0) rep["stale_removed"] = staged->stale_removed();
    if (!options.config_toml.empty())
      WriteFileAtomic(JoinPath(out_dir, "triangulate_config.toml"), options.config_toml);
    WriteJsonFile(JoinPath(out_dir, "triangulation.json"), rep);
    staged->Commit();
  }
  if (options.progress) {
    for (const TriangulatedSequence& ts : result.sequences)
      std::cerr << "[triangulate] " << ts.name << (ts.person >= 1 ? " person " + std::to_string(ts.person) : "")
                << ": " << ts.stats.BriefReport() << "\n";
    std::cerr << "[triangulate] done in " << rep["seconds"].get<double>() << " s";
    if (!options.out_dir.empty()) std::cerr << ", wrote " << options.out_dir;
    if (options.shard_count > 1)
      std::cerr << " (shard " << options.shard_index << "/" << options.shard_count << ", " << result.sequences.size()
                << " sequence(s)"
                << (rep["merged"].get<bool>() ? ", merged triangulation.json" : ", other shards pending") << ")";
    std::cerr << "\n";
  }
  TRIPOSE_CHECK(!options.strict || result.warnings.empty(),
                "--strict: " << result.warnings.size() << " warning(s) above (the outputs were written)");
  return result;
}

}  // namespace tripose
