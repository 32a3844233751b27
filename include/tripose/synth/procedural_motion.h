// A built-in procedural human motion generator (ours), so that `tripose
// demo` and the tests need no mocap file.
//
// A subject is drawn from the seed: stature 1.55-1.92 m, H36M-17 bone
// lengths scaled from the Human3.6M means (core/skeleton.h, taken as a 1.72 m
// person) with +-3% per-bone and +-4% leg/trunk proportion jitter, and a
// "style" (step frequency, arm swing, trunk lean, elbow carry, small smooth
// wobble on every angle). Each action produces joint angles as functions of
// time (hip flexion/abduction, knee flexion, shoulder flexion/abduction/
// rotation, elbow flexion, trunk lean/twist/side bend, neck flexion) plus a
// root velocity and turn rate:
//   walk   0.9-1.6 m/s, stride 0.8-1.0 Hz, on circles of radius 1.2-2.0 m
//   jog    2.0-3.2 m/s, stride 1.3-1.5 Hz, circles of 1.5-2.2 m, flight phases
//   jump   crouch, ballistic flight 0.15-0.40 m (in place or forward), land
//   turn   small steps while turning in place at 50-110 deg/s, alternating
//   squat  down to 85-115 deg hip flexion and back, 2.4-4 s per repetition
//   wave   standing, one arm raised waving at 1.5-2.5 Hz, weight shifts
//   freestyle  in place, a new pose every 0.9-1.6 s drawn within anatomical
//          ranges (trunk lean -15..50 deg, twist +-35, side bend +-20;
//          shoulders flexed -40..170, abducted 0..150; elbows 0..140; 35% of
//          the keyframes on one leg with the other free: hip flexion
//          -20..100, abduction 0..50, knee 0..120), smoothstep between them
//   mixed  3-6 s segments of walk..wave with 0.6 s cross-fades (not freestyle)
// Joint positions follow by forward kinematics on the H36M tree; the pelvis
// height keeps the lower ankle at ankle height above the floor z = 0 (plus
// the flight height), so feet touch the ground. Output: (F,17,3) metres,
// world Z up, starting near the origin. Deterministic for a given seed.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tripose/io/motion.h"

namespace tripose {

struct ProceduralMotionOptions {
  std::string action = "walk";  // walk, jog, jump, turn, squat, wave, freestyle, mixed
  double duration_s = 10.0;     // length of the clip (s)
  double fps = 50.0;            // frame rate (Hz)
  uint64_t seed = 1;            // subject, style and randomness
  double stature_m = 0.0;       // subject height (m); 0 = drawn from U(1.55, 1.92)
  void Check() const;
};

// The action names accepted by ProceduralMotionOptions::action.
const std::vector<std::string>& ProceduralActions();

// Clip named "builtin_<action>", poses3d_world (F,17,3), F = round(duration * fps).
MotionClip MakeProceduralMotion(const ProceduralMotionOptions& options);

}  // namespace tripose
