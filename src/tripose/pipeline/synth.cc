#include "tripose/pipeline/synth.h"

#include <algorithm>
#include <cctype>
#include <iomanip>
#include <map>
#include <sstream>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/core/output_folder.h"
#include "tripose/synth/procedural_motion.h"

namespace tripose {

namespace {

const std::string kBuiltinPrefix = "builtin:";

bool IsBuiltin(const std::string& m) { return m.compare(0, kBuiltinPrefix.size(), kBuiltinPrefix) == 0; }

}  // namespace

void SynthOptions::Check() const {
  TRIPOSE_CHECK(!motions.empty() || !builtin.empty(),
                "synth: nothing to synthesize: give --motion FILE (repeatable) or --builtin walk,jog,...");
  TRIPOSE_CHECK(!out.empty(), "synth: --out CAPTURE is required");
  TRIPOSE_CHECK(builtin_seconds > 0 && builtin_seconds <= 3600,
                "synth: --builtin-seconds must be in (0, 3600], got " << builtin_seconds);
  TRIPOSE_CHECK(builtin_fps > 0 && builtin_fps <= 1000,
                "synth: --builtin-fps must be in (0, 1000], got " << builtin_fps);
  const auto& actions = ProceduralActions();
  auto check_action = [&](const std::string& a) {
    std::string known;
    for (const auto& s : actions) known += (known.empty() ? "" : ", ") + s;
    TRIPOSE_CHECK(std::find(actions.begin(), actions.end(), a) != actions.end(),
                  "synth: unknown built-in motion '" << a << "' (known: " << known << ")");
  };
  for (const std::string& a : builtin) check_action(a);
  for (const std::string& m : motions) {
    TRIPOSE_CHECK(!m.empty(), "synth: empty --motion");
    if (IsBuiltin(m)) check_action(m.substr(kBuiltinPrefix.size()));
  }
  TRIPOSE_CHECK(people >= 1 && people <= 50, "synth: --people must be in [1, 50], got " << people);
  TRIPOSE_CHECK(people == 1 || (motions.size() + builtin.size()) % static_cast<size_t>(people) == 0,
                "synth --people " << people << ": give a multiple of " << people << " motions (got "
                                  << motions.size() + builtin.size() << "); they are taken " << people
                                  << " at a time, one scene each");
  load.Check();
  synth.Check();
  ring.Check();
}

std::string SynthSummary::BriefReport() const {
  std::ostringstream os;
  int64_t frames = 0;
  for (const SynthSequence& s : sequences) frames += s.poses3d_world.frames;
  os << "synth: " << sequences.size() << " sequence" << (sequences.size() == 1 ? "" : "s") << ", " << frames
     << " frames at " << (sequences.empty() ? 0.0 : sequences.front().fps) << " fps, " << rig.size() << " cameras -> "
     << out << "\n";
  for (const SynthSequence& s : sequences)
  {
    os << "  " << std::left << std::setw(20) << s.name << std::right << " " << std::setw(6) << s.poses3d_world.frames
       << " frames  " << s.source << "\n";
    if (!s.tracks.empty()) {
      int64_t tracks = 0;
      for (const auto& t : s.tracks) tracks += static_cast<int64_t>(t.size());
      os << "    " << s.people3d_world.size() << " people, " << tracks << " tracks over " << s.tracks.size()
         << " cameras, " << s.track_switches << " identity switches inside tracks\n";
    }
  }
  os << "  " << stats.BriefReport() << "\n";
  return os.str();
}

SynthSummary RunSynthImpl(const SynthOptions& o) {
  o.Check();
  StagedFolder staged(o.out, "synth", "capture.json");  // written as a whole, one writer at a time
  SynthSummary summary;
  summary.out = o.out;
  RandomRigOptions random = o.random;
  if (random.seed == 0) random.seed = o.synth.seed;
  summary.rig = MakeRig(o.rig, o.ring, random);
  if (o.no_distortion)
    for (Camera& c : summary.rig) c.dist = {0, 0, 0, 0, 0};
  // Motions in command-line order: files (and builtin:<action>), then --builtin.
  std::vector<MotionClip> clips;
  int builtin_index = 0;
  auto add_builtin = [&](const std::string& action) {
    ProceduralMotionOptions p;
    p.action = action;
    p.duration_s = o.builtin_seconds;
    p.fps = o.builtin_fps;
    // One subject per sequence, all derived from --seed.
    p.seed = o.synth.seed * 1000003ull + static_cast<uint64_t>(builtin_index++);
    clips.push_back(MakeProceduralMotion(p));
  };
  for (const std::string& m : o.motions) {
    if (IsBuiltin(m))
      add_builtin(m.substr(kBuiltinPrefix.size()));
    else
      clips.push_back(LoadMotion(m, o.load));
  }
  for (const std::string& a : o.builtin) add_builtin(a);
  // Unique, file-name-safe sequence names: a repeated stem gets "_2", "_3".
  std::map<std::string, int> seen;
  for (MotionClip& c : clips) {
    std::string name;
    for (char ch : c.name) name += (std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-') ? ch : '_';
    name = name.substr(0, 100);
    if (name.empty() || name == "." || name == "..") name = "motion";
    const int k = ++seen[name];
    c.name = k == 1 ? name : name + "_" + std::to_string(k);
  }
  if (o.people > 1) {
    for (size_t i = 0; i < clips.size(); i += static_cast<size_t>(o.people)) {
      const std::vector<MotionClip> scene(clips.begin() + static_cast<std::ptrdiff_t>(i),
                                          clips.begin() + static_cast<std::ptrdiff_t>(i) + o.people);
      summary.sequences.push_back(
          SynthesizeScene(scene, summary.rig, o.synth, static_cast<int>(i / static_cast<size_t>(o.people))));
      summary.stats.Add(summary.sequences.back().stats);
    }
  } else {
    for (size_t i = 0; i < clips.size(); ++i) {
      // Without --fps, sequences keep their own rate, which must then agree.
      summary.sequences.push_back(SynthesizeSequence(clips[i], summary.rig, o.synth, static_cast<int>(i)));
      summary.stats.Add(summary.sequences.back().stats);
    }
  }
  // The ground truth records each camera's true time offset (the capture's
  // cameras never do: calibration must find them from the 2D).
  std::vector<Camera> truth = summary.rig;
  for (size_t c = 0; c < truth.size() && c < o.synth.time_offsets_frames.size(); ++c)
    truth[c].time_offset_frames = o.synth.time_offsets_frames[c];
  // Per sequence, the share of keypoints out of view; a warning above
  // kSynthOutOfViewWarn; all of it in synth_report.json.
  Json report = {{"sequences", Json::array()}, {"warnings", Json::array()}};
  for (const SynthSequence& s : summary.sequences) {
    const double share =
        s.stats.observations > 0 ? static_cast<double>(s.stats.behind + s.stats.outside) / s.stats.observations : 0.0;
    report["sequences"].push_back({{"name", s.name}, {"observations", s.stats.observations},
                                   {"out_of_view_fraction", share}});
    if (share > kSynthOutOfViewWarn) {
      std::ostringstream w;
      w << "sequence '" << s.name << "': " << std::fixed << std::setprecision(1) << 100.0 * share
        << "% of its keypoints are out of view (behind or outside the cameras): the person leaves the rig, and "
           "frames without keypoints cost calibration and triangulation almost nothing, so figures on this "
           "capture describe fewer frames than it has; keep the motion in the rig (--rig, --ring-radius, a "
           "shorter take) or expect it";
      summary.warnings.push_back(w.str());
      report["warnings"].push_back(w.str());
    }
  }
  WriteSyntheticCapture(staged.path(), truth, summary.sequences);
  WriteFileAtomic(JoinPath(staged.path(), "synth_report.json"), report.dump(2) + "\n");
  if (!o.config_toml.empty()) WriteFileAtomic(JoinPath(staged.path(), "synth_config.toml"), o.config_toml);
  staged.Commit();
  return summary;
}

}  // namespace tripose
