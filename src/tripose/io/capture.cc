#include "tripose/io/capture.h"

#include <cmath>
#include <limits>
#include <set>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/npy.h"
#include "tripose/core/safe_path.h"
#include "tripose/io/keypoint_formats.h"

namespace tripose {

namespace {

Eigen::Matrix3d Mat3FromJson(const Json& j, const std::string& where) {
  TRIPOSE_CHECK(j.is_array() && j.size() == 3, where << ": expected a 3x3 matrix");
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r) {
    TRIPOSE_CHECK(j[r].is_array() && j[r].size() == 3, where << ": expected a 3x3 matrix (row " << r << ")");
    for (int c = 0; c < 3; ++c) {
      TRIPOSE_CHECK(j[r][c].is_number(), where << ": matrix entries must be numbers");
      m(r, c) = j[r][c].get<double>();
      TRIPOSE_CHECK(std::isfinite(m(r, c)), where << ": matrix entries must be finite");
    }
  }
  return m;
}

Json Mat3ToJson(const Eigen::Matrix3d& m) {
  Json j = Json::array();
  for (int r = 0; r < 3; ++r) j.push_back({m(r, 0), m(r, 1), m(r, 2)});
  return j;
}

// A non-finite coordinate or confidence makes the joint missing (NaN, NaN, 0);
// confidences clamp to [0,1].
void NormaliseMissing(JointArray* a) {
  for (int64_t f = 0; f < a->frames; ++f)
    for (int j = 0; j < a->joints; ++j) {
      float* p = a->at(f, j);
      if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]) || p[2] <= 0.f) {
        p[0] = p[1] = std::numeric_limits<float>::quiet_NaN();
        p[2] = 0.f;
      } else if (p[2] > 1.f) {
        p[2] = 1.f;
      }
    }
}

// F frames of `joints` keypoints, every one missing (NaN, NaN, 0).
JointArray AllMissing(int64_t frames, int joints) {
  JointArray a(frames, joints, 3, std::numeric_limits<float>::quiet_NaN());
  for (int64_t f = 0; f < frames; ++f)
    for (int j = 0; j < joints; ++j) a(f, j, 2) = 0.f;
  return a;
}

// The most tracks one camera of one sequence may list.
constexpr size_t kMaxTracksPerCamera = 1000000;

}  // namespace

Json CameraIntrinsicsToJson(const Camera& c) {
  Json j;
  j["name"] = c.name;
  j["image_size"] = {c.width, c.height};
  j["K"] = Mat3ToJson(c.K);
  j["dist"] = {c.dist[0], c.dist[1], c.dist[2], c.dist[3], c.dist[4]};
  if (c.focal_is_guess) j["focal_is_guess"] = true;
  if (c.focal_estimated) j["focal_estimated"] = true;
  if (c.time_offset_frames != 0.0) j["time_offset_frames"] = c.time_offset_frames;
  return j;
}

Camera CameraIntrinsicsFromJson(const Json& j, const std::string& where) {
  Camera c;
  c.name = RequireString(j, "name", where);
  CheckSafeName(c.name, where, "camera name");
  const std::string w = where + " camera '" + c.name + "'";
  const Json& size = RequireField(j, "image_size", w);
  TRIPOSE_CHECK(size.is_array() && size.size() == 2 && size[0].is_number() && size[1].is_number(),
                w << ": image_size must be [width, height]");
  // Range-checked as doubles first: converting 1e20 to int is undefined.
  const double width = size[0].get<double>(), height = size[1].get<double>();
  TRIPOSE_CHECK(width >= 1 && height >= 1 && width < 1e6 && height < 1e6 && width == std::floor(width) &&
                    height == std::floor(height),
                w << ": image_size must be two positive whole numbers of pixels below 1e6, got " << size.dump());
  c.width = static_cast<int>(width);
  c.height = static_cast<int>(height);
  c.K = Mat3FromJson(RequireField(j, "K", w), w + " K");
  TRIPOSE_CHECK(c.K(0, 0) > 0 && c.K(1, 1) > 0 && c.K(2, 2) == 1 && c.K(1, 0) == 0 && c.K(2, 0) == 0 && c.K(2, 1) == 0,
                w << ": K must be [[fx,s,cx],[0,fy,cy],[0,0,1]] with fx, fy > 0");
  if (j.contains("dist") && !j["dist"].is_null()) {
    const Json& d = j["dist"];
    TRIPOSE_CHECK(d.is_array() && d.size() <= 5, w << ": dist must be a list of up to 5 numbers [k1,k2,p1,p2,k3]");
    for (size_t i = 0; i < d.size(); ++i) {
      TRIPOSE_CHECK(d[i].is_number(), w << ": dist entries must be numbers");
      c.dist[i] = d[i].get<double>();
    }
  }
  if (j.contains("focal_is_guess")) {
    TRIPOSE_CHECK(j["focal_is_guess"].is_boolean(), w << ": focal_is_guess must be true or false");
    c.focal_is_guess = j["focal_is_guess"].get<bool>();
  }
  if (j.contains("focal_estimated")) {
    TRIPOSE_CHECK(j["focal_estimated"].is_boolean(), w << ": focal_estimated must be true or false");
    c.focal_estimated = j["focal_estimated"].get<bool>();
  }
  if (j.contains("time_offset_frames")) {
    TRIPOSE_CHECK(j["time_offset_frames"].is_number() && std::isfinite(j["time_offset_frames"].get<double>()),
                  w << ": time_offset_frames must be a number of frames");
    c.time_offset_frames = j["time_offset_frames"].get<double>();
  }
  if (j.contains("R")) c.cam_from_world_R = Mat3FromJson(j["R"], w + " R");
  if (j.contains("t")) {
    const Json& t = j["t"];
    TRIPOSE_CHECK(t.is_array() && t.size() == 3, w << ": t must be [x,y,z]");
    for (int i = 0; i < 3; ++i) {
      TRIPOSE_CHECK(t[i].is_number(), w << ": t entries must be numbers");
      c.cam_from_world_t[i] = t[i].get<double>();
    }
  }
  return c;
}

int Capture::CameraIndex(const std::string& name) const {
  for (size_t i = 0; i < cameras.size(); ++i)
    if (cameras[i].name == name) return static_cast<int>(i);
  return -1;
}

int Capture::SequenceIndex(const std::string& name) const {
  for (size_t i = 0; i < sequences.size(); ++i)
    if (sequences[i].name == name) return static_cast<int>(i);
  return -1;
}

JointArray Capture::LoadKeypoints(int s, int c) const {
  TRIPOSE_CHECK(s >= 0 && s < static_cast<int>(sequences.size()), "capture " << dir << ": no sequence " << s);
  TRIPOSE_CHECK(c >= 0 && c < static_cast<int>(cameras.size()), "capture " << dir << ": no camera " << c);
  const CaptureSequence& seq = sequences[s];
  auto it = seq.keypoint_files.find(cameras[c].name);
  if (it == seq.keypoint_files.end()) return AllMissing(seq.frames, kNumJoints);
  const std::string path = JoinPath(dir, it->second);
  ResolveInputInside(dir, it->second,
                     "capture.json sequence '" + seq.name + "' keypoints of camera '" + cameras[c].name + "'");
  JointArray a = ReadJointArray(path, 3);
  TRIPOSE_CHECK(a.frames == seq.frames, path << ": has " << a.frames << " frames but capture.json says sequence '"
                                             << seq.name << "' has " << seq.frames);
  NormaliseMissing(&a);
  return a;
}

bool Capture::HasPeople() const {
  for (const CaptureSequence& s : sequences)
    if (!s.people_files.empty()) return true;
  return false;
}

std::vector<PersonTrack> Capture::LoadPeople(int s, int c) const {
  TRIPOSE_CHECK(s >= 0 && s < static_cast<int>(sequences.size()), "capture " << dir << ": no sequence " << s);
  TRIPOSE_CHECK(c >= 0 && c < static_cast<int>(cameras.size()), "capture " << dir << ": no camera " << c);
  const CaptureSequence& seq = sequences[s];
  std::vector<PersonTrack> out;
  auto it = seq.people_files.find(cameras[c].name);
  if (it == seq.people_files.end()) return out;
  const std::string where = "capture.json sequence '" + seq.name + "' people of camera '" + cameras[c].name + "'";
  ResolveInputInside(dir, it->second.file, where);
  const std::string path = JoinPath(dir, it->second.file);
  JointArray a = ReadJointArray(path, 3);
  int64_t total = 0;
  for (const CaptureSequence::TrackSpan& t : it->second.spans) total += t.rows;
  TRIPOSE_CHECK(a.frames == total, path << ": has " << a.frames << " rows but the tracks listed for it in capture.json"
                                        << " hold " << total);
  NormaliseMissing(&a);
  int64_t offset = 0;
  for (const CaptureSequence::TrackSpan& t : it->second.spans) {
    PersonTrack p;
    p.id = t.id;
    p.first_row = t.first_row;
    p.kp2d_px = JointArray(t.rows);
    std::copy(a.data.begin() + offset * kNumJoints * 3, a.data.begin() + (offset + t.rows) * kNumJoints * 3,
              p.kp2d_px.data.begin());
    offset += t.rows;
    out.push_back(std::move(p));
  }
  return out;
}

JointArray Capture::LoadFullKeypoints(int s, int c) const {
  TRIPOSE_CHECK(s >= 0 && s < static_cast<int>(sequences.size()), "capture " << dir << ": no sequence " << s);
  TRIPOSE_CHECK(c >= 0 && c < static_cast<int>(cameras.size()), "capture " << dir << ": no camera " << c);
  const CaptureSequence& seq = sequences[s];
  if (seq.full_format.empty()) return JointArray(0);
  const int k = KeypointCount(KeypointFormatFromName(seq.full_format));
  auto it = seq.full_files.find(cameras[c].name);
  if (it == seq.full_files.end()) return AllMissing(seq.frames, k);
  ResolveInputInside(dir, it->second,
                     "capture.json sequence '" + seq.name + "' full keypoints of camera '" + cameras[c].name + "'");
  const std::string path = JoinPath(dir, it->second);
  JointArray a = ReadKeypointArray(path, k, 3);
  TRIPOSE_CHECK(a.frames == seq.frames, path << ": has " << a.frames << " frames but capture.json says sequence '"
                                             << seq.name << "' has " << seq.frames);
  NormaliseMissing(&a);
  return a;
}

Capture ReadCapture(const std::string& dir) {
  const std::string path = JoinPath(dir, "capture.json");
  const Json j = ReadJsonFile(path);
  Capture cap;
  cap.dir = dir;
  TRIPOSE_CHECK(j.is_object(), path << ": expected a JSON object");
  TRIPOSE_CHECK(RequireString(j, "format", path) == "tripose-capture",
                path << ": field 'format' must be \"tripose-capture\"");
  const double version = RequireNumber(j, "version", path);
  TRIPOSE_CHECK(version == 1 || version == 2,
                path << ": unsupported capture version " << version << " (this build reads 1 and 2)");
  if (j.contains("skeleton")) cap.skeleton = RequireString(j, "skeleton", path);
  TRIPOSE_CHECK(cap.skeleton == "h36m17", path << ": skeleton '" << cap.skeleton << "' is not supported (h36m17)");
  cap.fps = RequireNumber(j, "fps", path);
  TRIPOSE_CHECK(cap.fps > 0 && std::isfinite(cap.fps) && cap.fps <= kMaxFps,
                path << ": field 'fps' must be a frame rate in (0, " << kMaxFps << "] Hz, got " << cap.fps);
  const Json& cams = RequireField(j, "cameras", path);
  TRIPOSE_CHECK(cams.is_array() && !cams.empty(), path << ": 'cameras' must be a non-empty list");
  std::set<std::string> names;
  for (size_t i = 0; i < cams.size(); ++i) {
    Camera c = CameraIntrinsicsFromJson(cams[i], path + " cameras[" + std::to_string(i) + "]");
    c.cam_from_world_R.setIdentity();
    c.cam_from_world_t.setZero();
    TRIPOSE_CHECK(names.insert(c.name).second, path << ": duplicated camera name '" << c.name << "'");
    cap.cameras.push_back(c);
  }
  const Json& seqs = RequireField(j, "sequences", path);
  TRIPOSE_CHECK(seqs.is_array(), path << ": 'sequences' must be a list");
  std::set<std::string> seq_names;
  for (size_t i = 0; i < seqs.size(); ++i) {
    const std::string w = path + " sequences[" + std::to_string(i) + "]";
    CaptureSequence s;
    s.name = RequireString(seqs[i], "name", w);
    CheckSafeName(s.name, w, "sequence name");
    TRIPOSE_CHECK(seq_names.insert(s.name).second, path << ": duplicated sequence name '" << s.name << "'");
    const double frames = RequireNumber(seqs[i], "frames", w);
    TRIPOSE_CHECK(frames >= 1 && frames == std::floor(frames), w << ": 'frames' must be a positive integer");
    TRIPOSE_CHECK(frames <= kMaxCaptureFrames, w << ": 'frames' is " << frames << ", more than the "
                                                 << kMaxCaptureFrames << " frames a sequence may have");
    s.frames = static_cast<int64_t>(frames);
    const Json& kp = RequireField(seqs[i], "keypoints", w);
    TRIPOSE_CHECK(kp.is_object(), w << ": 'keypoints' must map camera names to .npy paths");
    for (auto it = kp.begin(); it != kp.end(); ++it) {
      TRIPOSE_CHECK(names.count(it.key()), w << ": keypoints for unknown camera '" << it.key() << "'");
      TRIPOSE_CHECK(it.value().is_string(), w << ": keypoints path for camera '" << it.key() << "' must be a string");
      s.keypoint_files[it.key()] = it.value().get<std::string>();
      CheckRelativeInputPath(s.keypoint_files[it.key()], w + " keypoints of camera '" + it.key() + "'");
    }
    if (seqs[i].contains("people")) {
      TRIPOSE_CHECK(version >= 2, w << ": 'people' needs capture version 2 (this file says " << version << ")");
      const Json& pp = seqs[i]["people"];
      TRIPOSE_CHECK(pp.is_object(), w << ": 'people' must map camera names to {file, tracks}");
      for (auto it = pp.begin(); it != pp.end(); ++it) {
        const std::string wc = w + " people of camera '" + it.key() + "'";
        TRIPOSE_CHECK(names.count(it.key()), w << ": people for unknown camera '" << it.key() << "'");
        CaptureSequence::PeopleFile pf;
        pf.file = RequireString(it.value(), "file", wc);
        CheckRelativeInputPath(pf.file, wc);
        const Json& tr = RequireField(it.value(), "tracks", wc);
        TRIPOSE_CHECK(tr.is_array() && tr.size() <= kMaxTracksPerCamera,
                      wc << ": 'tracks' must be a list of [id, first_row, rows] (at most " << kMaxTracksPerCamera << ")");
        std::set<int> ids;
        for (size_t k = 0; k < tr.size(); ++k) {
          const Json& t = tr[k];
          const std::string wt = wc + " tracks[" + std::to_string(k) + "]";
          TRIPOSE_CHECK(t.is_array() && t.size() == 3 && t[0].is_number_integer() && t[1].is_number_integer() &&
                            t[2].is_number_integer(),
                        wt << ": expected [id, first_row, rows], three integers");
          CaptureSequence::TrackSpan span;
          const int64_t id = t[0].get<int64_t>();
          span.first_row = t[1].get<int64_t>();
          span.rows = t[2].get<int64_t>();
          TRIPOSE_CHECK(id >= 0 && id < 1000000000, wt << ": the id must be in [0, 1e9), got " << id);
          span.id = static_cast<int>(id);
          TRIPOSE_CHECK(ids.insert(span.id).second, wt << ": track id " << span.id << " is listed twice");
          TRIPOSE_CHECK(span.rows >= 1 && span.first_row >= 0 && span.first_row <= s.frames - span.rows,
                        wt << ": rows " << span.first_row << " + " << span.rows << " do not fit the sequence's "
                           << s.frames << " frames");
          pf.spans.push_back(span);
        }
        s.people_files[it.key()] = pf;
      }
    }
    if (seqs[i].contains("keypoints_full")) {
      const std::string wf = w + " keypoints_full";
      const Json& kf = seqs[i]["keypoints_full"];
      TRIPOSE_CHECK(kf.is_object(), wf << ": expected {\"format\": ..., \"files\": {camera: path}}");
      s.full_format = KeypointFormatName(KeypointFormatFromName(RequireString(kf, "format", wf), wf + " format"));
      const Json& files = RequireField(kf, "files", wf);
      TRIPOSE_CHECK(files.is_object(), wf << ": 'files' must map camera names to .npy paths");
      for (auto it = files.begin(); it != files.end(); ++it) {
        TRIPOSE_CHECK(names.count(it.key()), wf << ": unknown camera '" << it.key() << "'");
        TRIPOSE_CHECK(it.value().is_string(), wf << ": the path of camera '" << it.key() << "' must be a string");
        s.full_files[it.key()] = it.value().get<std::string>();
        CheckRelativeInputPath(s.full_files[it.key()], wf + " of camera '" + it.key() + "'");
      }
    }
    cap.sequences.push_back(s);
  }
  int64_t view_frames = 0;
  for (const CaptureSequence& s : cap.sequences) view_frames += s.frames * static_cast<int64_t>(cap.cameras.size());
  TRIPOSE_CHECK(view_frames <= kMaxCaptureViewFrames,
                path << ": field 'frames': the sequences hold " << view_frames << " frames x cameras in all ("
                     << cap.cameras.size() << " cameras), more than the " << kMaxCaptureViewFrames
                     << " a capture may have (about " << kMaxCaptureViewFrames * 6 / 10000 / 1000.0
                     << " GB of working memory); split the recording into several captures");
  cap.has_ground_truth = j.contains("ground_truth") && !j["ground_truth"].is_null();
  return cap;
}

GroundTruth ReadGroundTruth(const Capture& cap) {
  const std::string path = JoinPath(cap.dir, "capture.json");
  const Json j = ReadJsonFile(path);
  TRIPOSE_CHECK(j.contains("ground_truth") && j["ground_truth"].is_object(),
                path << ": this capture has no ground_truth block");
  const Json& g = j["ground_truth"];
  GroundTruth gt;
  if (g.contains("cameras")) {
    TRIPOSE_CHECK(g["cameras"].is_object(), path << ": ground_truth.cameras must be an object");
    for (auto it = g["cameras"].begin(); it != g["cameras"].end(); ++it) {
      int ci = cap.CameraIndex(it.key());
      TRIPOSE_CHECK(ci >= 0, path << ": ground_truth for unknown camera '" << it.key() << "'");
      Json cj = CameraIntrinsicsToJson(cap.cameras[ci]);
      const std::string w = path + " ground_truth.cameras." + it.key();
      cj["R"] = RequireField(it.value(), "R", w);
      cj["t"] = RequireField(it.value(), "t", w);
      // The true time offset (synthetic captures of unsynchronised cameras).
      if (it.value().contains("time_offset_frames")) cj["time_offset_frames"] = it.value()["time_offset_frames"];
      gt.cameras[it.key()] = CameraIntrinsicsFromJson(cj, w);
    }
  }
  if (g.contains("poses3d_world")) {
    TRIPOSE_CHECK(g["poses3d_world"].is_object(), path << ": ground_truth.poses3d_world must be an object");
    for (auto it = g["poses3d_world"].begin(); it != g["poses3d_world"].end(); ++it) {
      TRIPOSE_CHECK(it.value().is_string(), path << ": ground_truth.poses3d_world." << it.key() << " must be a path");
      CheckSafeName(it.key(), path + " ground_truth.poses3d_world", "sequence name");
      const std::string rel = it.value().get<std::string>();
      const std::string p = JoinPath(cap.dir, rel);
      ResolveInputInside(cap.dir, rel, path + " ground_truth.poses3d_world." + it.key());
      JointArray a = ReadJointArray(p, 3);
      int si = cap.SequenceIndex(it.key());
      TRIPOSE_CHECK(si < 0 || a.frames == cap.sequences[si].frames,
                    p << ": has " << a.frames << " frames, sequence has " << cap.sequences[si].frames);
      gt.poses3d_world[it.key()] = std::move(a);
    }
  }
  if (g.contains("people")) {
    TRIPOSE_CHECK(g["people"].is_object(), path << ": ground_truth.people must be an object");
    for (auto it = g["people"].begin(); it != g["people"].end(); ++it) {
      const std::string w = path + " ground_truth.people." + it.key();
      const int si = cap.SequenceIndex(it.key());
      TRIPOSE_CHECK(si >= 0, w << ": no such sequence");
      if (it.value().contains("poses3d_world")) {
        const Json& list = it.value()["poses3d_world"];
        TRIPOSE_CHECK(list.is_array(), w << ".poses3d_world must be a list of paths");
        for (const Json& rel : list) {
          TRIPOSE_CHECK(rel.is_string(), w << ".poses3d_world entries must be paths");
          ResolveInputInside(cap.dir, rel.get<std::string>(), w + ".poses3d_world");
          JointArray a = ReadJointArray(JoinPath(cap.dir, rel.get<std::string>()), 3);
          TRIPOSE_CHECK(a.frames == cap.sequences[si].frames, w << ": " << rel.get<std::string>() << " has "
                                                               << a.frames << " frames, the sequence "
                                                               << cap.sequences[si].frames);
          gt.people3d_world[it.key()].push_back(std::move(a));
        }
      }
      if (it.value().contains("track_people")) {
        const Json& tp = it.value()["track_people"];
        TRIPOSE_CHECK(tp.is_object(), w << ".track_people must map camera names to paths");
        for (auto c = tp.begin(); c != tp.end(); ++c) {
          TRIPOSE_CHECK(cap.CameraIndex(c.key()) >= 0 && c.value().is_string(),
                        w << ".track_people: unknown camera '" << c.key() << "' or not a path");
          ResolveInputInside(cap.dir, c.value().get<std::string>(), w + ".track_people");
          const NpyArray a = ReadNpy(JoinPath(cap.dir, c.value().get<std::string>()));
          std::vector<int>& labels = gt.track_people[it.key()][c.key()];
          for (float v : a.AsFloat32()) labels.push_back(std::isfinite(v) ? static_cast<int>(v) : -1);
        }
      }
    }
  }
  return gt;
}

void WriteCapture(const std::string& dir, Capture cap, const std::vector<std::vector<JointArray>>& keypoints,
                  const GroundTruth* gt, const CapturePeople* people,
                  const std::vector<std::vector<JointArray>>* full) {
  TRIPOSE_CHECK(!full || full->size() == cap.sequences.size(), "WriteCapture: full must have one entry per sequence");
  TRIPOSE_CHECK(keypoints.size() == cap.sequences.size(), "WriteCapture: keypoints must have one entry per sequence");
  TRIPOSE_CHECK(!people || people->size() == cap.sequences.size(),
                "WriteCapture: people must have one entry per sequence");
  Json j;
  j["format"] = "tripose-capture";
  j["version"] = people ? 2 : 1;
  j["skeleton"] = "h36m17";
  j["fps"] = cap.fps;
  j["cameras"] = Json::array();
  for (const Camera& c : cap.cameras) j["cameras"].push_back(CameraIntrinsicsToJson(c));
  j["sequences"] = Json::array();
  for (size_t s = 0; s < cap.sequences.size(); ++s) {
    CaptureSequence& seq = cap.sequences[s];
    TRIPOSE_CHECK(keypoints[s].size() == cap.cameras.size(),
                  "WriteCapture: sequence '" << seq.name << "' needs one keypoint array per camera");
    Json sj;
    sj["name"] = seq.name;
    sj["frames"] = seq.frames;
    sj["keypoints"] = Json::object();
    for (size_t c = 0; c < cap.cameras.size(); ++c) {
      const JointArray& a = keypoints[s][c];
      if (a.frames == 0 && seq.frames > 0) continue;  // the camera does not see this sequence
      TRIPOSE_CHECK(a.frames == seq.frames, "WriteCapture: sequence '" << seq.name << "' camera '"
                                                                       << cap.cameras[c].name << "' has " << a.frames
                                                                       << " frames, expected " << seq.frames);
      const std::string rel = seq.name + "/" + cap.cameras[c].name + ".npy";
      WriteJointArray(OutputPath(dir, {seq.name, cap.cameras[c].name + ".npy"}), a);
      sj["keypoints"][cap.cameras[c].name] = rel;
    }
    if (people) {
      TRIPOSE_CHECK((*people)[s].size() == cap.cameras.size(),
                    "WriteCapture: sequence '" << seq.name << "' needs one list of tracks per camera");
      sj["people"] = Json::object();
      for (size_t c = 0; c < cap.cameras.size(); ++c) {
        const std::vector<PersonTrack>& tracks = (*people)[s][c];
        if (tracks.empty()) continue;
        int64_t total = 0;
        Json spans = Json::array();
        std::set<int> ids;
        for (const PersonTrack& t : tracks) {
          TRIPOSE_CHECK(t.kp2d_px.frames >= 1 && t.first_row >= 0 && t.end_row() <= seq.frames && t.id >= 0 &&
                            ids.insert(t.id).second,
                        "WriteCapture: sequence '" << seq.name << "' camera '" << cap.cameras[c].name << "' track "
                                                   << t.id << " does not fit the sequence or repeats an id");
          spans.push_back({t.id, t.first_row, t.kp2d_px.frames});
          total += t.kp2d_px.frames;
        }
        JointArray all(total);
        int64_t offset = 0;
        for (const PersonTrack& t : tracks) {
          std::copy(t.kp2d_px.data.begin(), t.kp2d_px.data.end(), all.data.begin() + offset * kNumJoints * 3);
          offset += t.kp2d_px.frames;
        }
        const std::string file = cap.cameras[c].name + ".people.npy";
        WriteJointArray(OutputPath(dir, {seq.name, file}), all);
        sj["people"][cap.cameras[c].name] = {{"file", seq.name + "/" + file}, {"tracks", spans}};
      }
    }
    if (full && !(*full)[s].empty() && !seq.full_format.empty()) {
      const int k = KeypointCount(KeypointFormatFromName(seq.full_format));
      TRIPOSE_CHECK((*full)[s].size() == cap.cameras.size(),
                    "WriteCapture: sequence '" << seq.name << "' needs one full keypoint array per camera");
      Json files = Json::object();
      for (size_t c = 0; c < cap.cameras.size(); ++c) {
        const JointArray& a = (*full)[s][c];
        TRIPOSE_CHECK(a.frames == seq.frames && a.joints == k && a.channels == 3,
                      "WriteCapture: sequence '" << seq.name << "' camera '" << cap.cameras[c].name
                                                 << "': full keypoints must be (" << seq.frames << "," << k << ",3)");
        const std::string file = cap.cameras[c].name + ".full.npy";
        WriteJointArray(OutputPath(dir, {seq.name, file}), a);
        files[cap.cameras[c].name] = seq.name + "/" + file;
      }
      sj["keypoints_full"] = {{"format", seq.full_format}, {"files", files}};
    }
    j["sequences"].push_back(sj);
  }
  if (gt) {
    Json g;
    g["cameras"] = Json::object();
    for (const auto& [name, c] : gt->cameras) {
      Json cj;
      cj["R"] = Mat3ToJson(c.cam_from_world_R);
      cj["t"] = {c.cam_from_world_t.x(), c.cam_from_world_t.y(), c.cam_from_world_t.z()};
      if (c.time_offset_frames != 0.0) cj["time_offset_frames"] = c.time_offset_frames;
      g["cameras"][name] = cj;
    }
    g["poses3d_world"] = Json::object();
    for (const auto& [name, a] : gt->poses3d_world) {
      const std::string rel = name + "/gt_world.npy";
      WriteJointArray(OutputPath(dir, {name, "gt_world.npy"}), a);
      g["poses3d_world"][name] = rel;
    }
    if (!gt->people3d_world.empty() || !gt->track_people.empty()) {
      g["people"] = Json::object();
      for (const auto& [name, poses] : gt->people3d_world) {
        Json list = Json::array();
        for (size_t k = 0; k < poses.size(); ++k) {
          const std::string file = "gt_world.p" + std::to_string(k) + ".npy";
          WriteJointArray(OutputPath(dir, {name, file}), poses[k]);
          list.push_back(name + "/" + file);
        }
        g["people"][name]["poses3d_world"] = list;
      }
      for (const auto& [name, cams] : gt->track_people) {
        g["people"][name]["track_people"] = Json::object();
        for (const auto& [cam, labels] : cams) {
          const std::string file = cam + ".people_truth.npy";
          std::vector<float> v(labels.begin(), labels.end());
          WriteNpyF32(OutputPath(dir, {name, file}), {static_cast<int64_t>(v.size())}, v);
          g["people"][name]["track_people"][cam] = name + "/" + file;
        }
      }
    }
    j["ground_truth"] = g;
  }
  WriteJsonFile(JoinPath(dir, "capture.json"), j);
}

}  // namespace tripose
