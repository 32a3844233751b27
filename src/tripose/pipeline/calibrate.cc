#include <cstdio>
#include "tripose/pipeline/calibrate.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <sstream>

#include "tripose/calib/parallel.h"
#include "tripose/core/error.h"
#include "tripose/core/output_folder.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/calib/rig_triangulation.h"
#include "tripose/calib/sync.h"
#include "tripose/io/keypoint_formats.h"

namespace tripose {

void CalibrateOptions::Check() const {
  TRIPOSE_CHECK(!capture_dir.empty(), "calibrate: the CAPTURE directory is required");
  TRIPOSE_CHECK(PathExists(JoinPath(capture_dir, "capture.json")),
                JoinPath(capture_dir, "capture.json") << ": not found (CAPTURE must be a capture directory)");
  calib.Check();
  people.Check();
  ParseWorldSpec(world, "--world");
  TRIPOSE_CHECK(std::isfinite(ankle_height_m) && ankle_height_m >= 0 && ankle_height_m < 0.5,
                "calibrate: --ankle-height must be in [0, 0.5) m");
}

std::vector<MultiViewSequence> LoadMultiViewSequences(const Capture& capture, int threads) {
  TRIPOSE_CHECK(threads >= 1, "LoadMultiViewSequences: threads must be >= 1, got " << threads);
  const size_t S = capture.sequences.size(), C = capture.cameras.size();
  std::vector<MultiViewSequence> out(S);
  for (size_t s = 0; s < S; ++s) {
    out[s].name = capture.sequences[s].name;
    out[s].kp2d_px.resize(C);
  }
  // One file per (sequence, camera) on the threads; the error of the first
  // failing file in capture order is the one thrown, whatever the thread
  // count.
  ParallelForAll(static_cast<int64_t>(S * C), threads, [&](int64_t i) {
    const size_t s = static_cast<size_t>(i) / C, c = static_cast<size_t>(i) % C;
    out[s].kp2d_px[c] = capture.LoadKeypoints(static_cast<int>(s), static_cast<int>(c));
  });
  return out;
}

Json CalibrationPeople::ToJson(const std::vector<Camera>& cameras) const {
  Json j;
  j["sequences"] = Json::array();
  for (size_t i = 0; i < matchings.size(); ++i) {
    Json m = matchings[i].ToJson(cameras);
    m["sequence"] = sequences[i];
    m["report"] = matchings[i].BriefReport();
    j["sequences"].push_back(m);
  }
  j["warnings"] = warnings;
  return j;
}

std::vector<MultiViewSequence> LoadCalibrationSequences(const Capture& capture, const PeopleMatchingOptions& options,
                                                        CalibrationPeople* people, int threads) {
  CalibrationPeople local;
  CalibrationPeople& cp = people ? *people : local;
  cp = CalibrationPeople();
  if (!capture.HasPeople()) return LoadMultiViewSequences(capture, threads);
  cp.used = true;
  std::vector<MultiViewSequence> out;
  const int nc = static_cast<int>(capture.cameras.size());
  for (size_t s = 0; s < capture.sequences.size(); ++s) {
    const CaptureSequence& seq = capture.sequences[s];
    if (seq.people_files.empty()) {  // a version 1 sequence in a version 2 capture: its main person
      MultiViewSequence m;
      m.name = seq.name;
      for (int c = 0; c < nc; ++c) m.kp2d_px.push_back(capture.LoadKeypoints(static_cast<int>(s), c));
      out.push_back(std::move(m));
      continue;
    }
    std::vector<std::vector<PersonTrack>> tracks(nc);
    for (int c = 0; c < nc; ++c) tracks[c] = capture.LoadPeople(static_cast<int>(s), c);
    PeopleMatchingResult r = MatchPeople(capture.cameras, tracks, seq.frames, /*calibrated=*/false, options);
    for (const std::string& w : r.warnings) cp.warnings.push_back("sequence " + seq.name + ": " + w);
    for (size_t k = 0; k < r.people.size(); ++k) {
      if (r.people[k].cameras < 2) continue;
      MultiViewSequence m;
      m.name = seq.name + ".p" + std::to_string(k);
      m.kp2d_px = PersonKeypoints(r.people[k], tracks, seq.frames);
      out.push_back(std::move(m));
    }
    // The importer's main pick per camera (capture version 1 keypoints)
    // against the people matched across the cameras: the picks of every
    // camera should be one person. A camera whose pick is mostly someone
    // else than the other cameras' (the bug of a main-person choice that
    // follows another participant) is said; calibration uses the matched
    // people, not the picks.
    {
      std::vector<std::vector<int>> pick_person(nc);  // [camera][row]: matched person of the pick, -1
      std::vector<int64_t> votes(r.people.size() + 1, 0);
      for (int c = 0; c < nc; ++c) {
        const JointArray main = capture.LoadKeypoints(static_cast<int>(s), c);
        pick_person[c].assign(static_cast<size_t>(main.frames), -1);
        for (int64_t f = 0; f < main.frames; ++f) {
          int joint = -1;
          for (int j = 0; j < kNumJoints && joint < 0; ++j)
            if (main(f, j, 2) > 0.f) joint = j;
          if (joint < 0) continue;
          pick_person[c][f] = static_cast<int>(r.people.size());  // a pick, in no matched person yet
          for (size_t k = 0; k < r.people.size(); ++k) {
            if (r.people[k].cameras < 2) continue;
            const int t = r.people[k].track_at[c][f];
            if (t < 0) continue;
            const PersonTrack& pt = tracks[c][t];
            const float* q = pt.kp2d_px.at(f - pt.first_row, joint);
            if (q[2] > 0.f && q[0] == main(f, joint, 0) && q[1] == main(f, joint, 1)) pick_person[c][f] = static_cast<int>(k);
          }
          ++votes[pick_person[c][f]];
        }
      }
      votes.back() = 0;
      const int majority = static_cast<int>(std::max_element(votes.begin(), votes.end()) - votes.begin());
      // No pick in a person matched across cameras (e.g. a person standing
      // still, not matched before calibration): nothing to compare with;
      // the matching's own warnings say that no track was matched.
      const bool any_matched = votes[static_cast<size_t>(majority)] > 0;
      for (int c = 0; c < nc && any_matched; ++c) {
        int64_t picked = 0, other = 0;
        for (int v : pick_person[c]) {
          if (v < 0) continue;
          ++picked;
          other += v != majority ? 1 : 0;
        }
        if (picked > 0 && other > picked / 10)
          cp.warnings.push_back("sequence " + seq.name + ", camera " + capture.cameras[c].name + ": in " +
                                std::to_string(other) + " of " + std::to_string(picked) +
                                " frames the importer's main pick is another person than the other cameras' "
                                "(matched across the cameras: person " + std::to_string(majority) +
                                "); calibration uses the matched people, single-person tools reading the "
                                "main keypoints would not");
      }
    }
    cp.sequences.push_back(seq.name);
    cp.matchings.push_back(std::move(r));
  }
  TRIPOSE_CHECK(!out.empty(), "calibrate: " << capture.dir
                                            << ": no person is seen by two or more cameras in any sequence "
                                               "(people matching: "
                                            << (cp.matchings.empty() ? std::string("no tracks")
                                                                     : cp.matchings[0].BriefReport())
                                            << ")");
  return out;
}

void ResolveSync(const std::string& sync, const Capture& capture, SelfCalibrationOptions* calib) {
  calib->sync.fps = capture.fps > 0 ? capture.fps : calib->sync.fps;
  calib->sync_offsets_frames.clear();
  if (sync == "auto" || sync == "none") {
    calib->sync_mode = ParseSyncMode(sync, "--sync");
    return;
  }
  TRIPOSE_CHECK(!sync.empty(), "--sync: expected auto, none or a JSON file of time offsets");
  TRIPOSE_CHECK(PathExists(sync), "--sync " << sync << ": not found (expected auto, none or a JSON file)");
  const Json j = ReadJsonFile(sync);
  std::map<std::string, double> given;
  if (j.is_object() && j.contains("cameras") && j["cameras"].is_array()) {  // a cameras file
    for (const Json& c : j["cameras"]) {
      TRIPOSE_CHECK(c.is_object() && c.contains("name") && c["name"].is_string(),
                    sync << ": every entry of cameras needs a name");
      const Json& v = c.contains("time_offset_frames") ? c["time_offset_frames"] : Json(0.0);
      TRIPOSE_CHECK(v.is_number(), sync << ": camera '" << c["name"].get<std::string>()
                                        << "': time_offset_frames must be a number");
      given[c["name"].get<std::string>()] = v.get<double>();
    }
  } else {
    TRIPOSE_CHECK(j.is_object(), sync << ": expected an object {\"camera name\": offset in frames, ...}");
    for (auto it = j.begin(); it != j.end(); ++it) {
      TRIPOSE_CHECK(it.value().is_number() && std::isfinite(it.value().get<double>()),
                    sync << ": camera '" << it.key() << "': the offset must be a number of frames");
      given[it.key()] = it.value().get<double>();
    }
  }
  std::vector<double> off;
  for (const Camera& c : capture.cameras) {
    const auto it = given.find(c.name);
    TRIPOSE_CHECK(it != given.end(), sync << ": no time offset for camera '" << c.name << "'");
    off.push_back(it->second);
  }
  for (const auto& [name, v] : given) {
    bool known = false;
    for (const Camera& c : capture.cameras) known = known || c.name == name;
    TRIPOSE_CHECK(known, sync << ": camera '" << name << "' is not in the capture");
  }
  // Offsets are relative to camera 0.
  const double ref = off.empty() ? 0.0 : off[0];
  for (double& v : off) v -= ref;
  calib->sync_mode = SyncMode::kGiven;
  calib->sync_offsets_frames = off;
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
  CalibrateResult r;
  const std::vector<MultiViewSequence> seqs = LoadCalibrationSequences(capture, options.people, &r.people, options.calib.threads);
  if (options.progress && r.people.used)
    for (size_t i = 0; i < r.people.matchings.size(); ++i)
      std::cerr << "[calibrate] people in " << r.people.sequences[i] << ": " << r.people.matchings[i].BriefReport()
                << "\n";
  // A named static trial must exist before the calibration runs.
  const WorldFrameOptions world_options = ParseWorldSpec(options.world, "--world");
  if (world_options.mode == WorldFrameMode::kStatic && !world_options.static_sequence.empty())
    TRIPOSE_CHECK(capture.SequenceIndex(world_options.static_sequence) >= 0,
                  "--world static:" << world_options.static_sequence << ": " << options.capture_dir
                                    << " has no such sequence");
  SelfCalibrationOptions co = options.calib;
  ResolveSync(options.sync, capture, &co);
  if (options.progress && !co.log)
    co.log = [](const std::string& line) { std::cerr << "[calibrate] " << line << "\n"; };
  if (options.progress) {
    int64_t frames = 0;
    for (const auto& s : seqs) frames += s.frames();
    std::cerr << "[calibrate] " << capture.cameras.size() << " cameras, " << seqs.size() << " sequences, " << frames
              << " frames; method " << CalibrationMethodName(co.method) << "\n";
  }
  r.calib = SelfCalibrate(capture.cameras, seqs, co);
  for (const std::string& w : r.people.warnings) r.calib.warnings.push_back("people: " + w);
  r.rig = RigFileFromCalibration(r.calib);
  WorldFrameOptions wo = ParseWorldSpec(options.world, "--world");
  if (wo.mode != WorldFrameMode::kCamera0) {
    // Every sequence's main person (the importer's pick per camera; a
    // still person is not matched across cameras before calibration, so the
    // calibration's own sequences may lack a static trial), triangulated
    // with the rig, gives the vertical and the floor.
    wo.fps = capture.fps > 0 ? capture.fps : 30.0;
    wo.ankle_height_m = options.ankle_height_m;
    RigTriangulationOptions to;
    to.threads = co.threads;
    std::vector<WorldPoses> poses;
    std::vector<MultiViewSequence> main = OnRigTimeline(r.calib.cameras, LoadMultiViewSequences(capture));
    for (size_t q = 0; q < main.size(); ++q) {
      RigTriangulation t = TriangulateSequence(r.calib.cameras, main[q], to);
      WorldPoses wp;
      wp.name = main[q].name;
      wp.pose3d = std::move(t.pose3d_world);
      // The detector's heels and toes, when imported, put the floor.
      const CaptureSequence& cs = capture.sequences[q];
      if (!cs.full_format.empty()) {
        const KeypointFormat kf = KeypointFormatFromName(cs.full_format);
        std::vector<int> idx;
        for (const char* n : {"RHeel", "RBigToe", "RSmallToe", "LHeel", "LBigToe", "LSmallToe"}) {
          const int i = KeypointIndex(kf, n);
          if (i < 0) continue;
          idx.push_back(i);
          wp.feet_side.push_back(n[0] == 'R' ? 0 : 1);
        }
        if (!idx.empty()) {
          std::vector<JointArray> full;
          for (size_t c = 0; c < capture.cameras.size(); ++c)
            full.push_back(capture.LoadFullKeypoints(static_cast<int>(q), static_cast<int>(c)));
          const JointArray full3d = TriangulateKeypoints(r.calib.cameras, full, to);
          wp.feet = JointArray(full3d.frames, static_cast<int>(idx.size()), 3);
          for (int64_t f = 0; f < full3d.frames; ++f)
            for (size_t k = 0; k < idx.size(); ++k)
              for (int ch = 0; ch < 3; ++ch) wp.feet(f, static_cast<int>(k), ch) = full3d(f, idx[k], ch);
        }
      }
      poses.push_back(std::move(wp));
    }
    // What the poses cannot give (no legs in view, no static trial with
    // --world static) is a warning, not a lost calibration: the cameras
    // stay in camera 0's frame and the file says so.
    try {
      r.world = EstimateWorldFrame(poses, r.calib.cameras, wo);
    } catch (const Error& e) {
      r.world = WorldFrame();
      r.calib.warnings.push_back(std::string("world: not levelled, the cameras stay in camera 0's frame: ") +
                                 e.what());
    }
    r.rig.cameras = CamerasInWorld(r.calib.cameras, r.world);
    r.rig.world = r.world.Describe();
    for (const std::string& w : r.world.warnings) r.calib.warnings.push_back("world: " + w);
    r.rig.summary["warnings"] = r.calib.warnings;
    if (options.progress) std::cerr << "[calibrate] " << r.world.BriefReport() << "\n";
  }
  r.rig.summary["world"] = r.world.ToJson();
  r.rig.summary["world_spec"] = options.world;
  r.rig.summary["ankle_height_m_given"] = options.ankle_height_m;
  r.rig.summary["capture"] = options.capture_dir;
  if (r.people.used) r.rig.summary["people"] = r.people.ToJson(capture.cameras);
  if (!options.out_path.empty()) WriteCamerasFile(options.out_path, r.rig);
  // The paper method's per-frame solutions, for `triangulate --method paper
  // --cameras <this file>`; a stale file of an earlier run is removed.
  std::string cache_path;
  if (!options.out_path.empty()) {
    cache_path = PaperFrameCache::CachePath(options.out_path);
    if (r.calib.paper_frames.size() > 0)
      r.calib.paper_frames.Write(cache_path, static_cast<int>(capture.cameras.size()));
    else if (PathExists(cache_path))
      std::remove(cache_path.c_str());
  }
  if (options.progress) {
    std::cerr << "[calibrate] " << r.calib.BriefReport() << "\n";
    std::istringstream table(r.calib.QualityTable());
    for (std::string line; std::getline(table, line);) std::cerr << "[calibrate]   " << line << "\n";
    if (!options.out_path.empty()) std::cerr << "[calibrate] wrote " << options.out_path << "\n";
    if (r.calib.paper_frames.size() > 0 && !cache_path.empty())
      std::cerr << "[calibrate] wrote " << cache_path << " (the per-frame solutions, for triangulate --method paper)\n";
  }
  for (const std::string& w : r.calib.warnings) std::cerr << "calibrate: warning: " << w << "\n";
  TRIPOSE_CHECK(!options.strict || r.calib.warnings.empty(),
                "--strict: " << r.calib.warnings.size() << " warning(s) above"
                             << (options.out_path.empty() ? "" : " (the cameras file was written)"));
  return r;
}

}  // namespace tripose
