// `tripose synth`: a synthetic capture (io/capture.h) with ground truth from
// mocap files (BVH, ASF/AMC, (F,17,3) .npy) or the built-in procedural
// motion, seen by the Human3.6M rig of a subject or a ring of cameras.
//   tripose synth --motion FILE --rig h36m:S1 --noise-px 5 --outliers 0.02 --fps 50 --seed 1 --out CAPTURE
// One sequence per --motion (named from the file stem) and per --builtin
// action ("builtin_<action>"); --motion builtin:walk is the same as
// --builtin walk.
#pragma once

#include <string>
#include <vector>

#include "tripose/io/motion.h"
#include "tripose/synth/rig.h"
#include "tripose/synth/synthesize.h"

namespace tripose {

struct SynthOptions {
  std::vector<std::string> motions;  // mocap files, or builtin:<action>
  std::vector<std::string> builtin;  // procedural actions (synth/procedural_motion.h)
  double builtin_seconds = 10.0;     // length of each built-in sequence (s)
  double builtin_fps = 50.0;         // rate the built-in motion is generated at before resampling (Hz)
  MotionLoadOptions load;            // --asf, --joint-map, --skip-frames, --npy-fps
  std::string rig = "h36m:S1";       // h36m:<subject>, ring:<cameras> or random:<cameras>
  RingRigOptions ring;               // --ring-radius, --ring-height, --focal, --image-size for ring:N
  RandomRigOptions random;           // --rig-roll-max for random:N; its seed: --rig-seed, 0 = --seed
  SynthesizeOptions synth;           // --fps, --noise-px, --outliers, --dropouts, --max-frames, --seed
  bool no_distortion = false;        // --no-distortion: the rig's lenses without distortion
  // --people N: every sequence is a scene of N people, the motions taken N
  // at a time in order (their count must be a multiple of N); written as a
  // capture with every person (version 2), synth/synthesize.h SynthesizeScene.
  int people = 1;
  std::string out;                   // capture directory to write
  std::string config_toml;           // written as out/synth_config.toml with the capture (empty: none)
  void Check() const;
};

struct SynthSummary {
  std::string out;
  std::vector<Camera> rig;
  std::vector<SynthSequence> sequences;  // keypoints and poses as written
  SynthStats stats;                      // over all sequences
  // A sequence with more than kSynthOutOfViewWarn of its keypoints behind
  // or outside every camera: the person left the rig, and a capture of
  // mostly empty frames makes calibration, triangulation and their speed
  // figures describe fewer frames than it has. Also in out/synth_report.json.
  std::vector<std::string> warnings;
  std::string BriefReport() const;       // a few lines for the terminal
};

constexpr double kSynthOutOfViewWarn = 0.25;

SynthSummary RunSynthImpl(const SynthOptions& options);

}  // namespace tripose
