// 2D detector skeletons and their mapping into the canonical H36M-17
// skeleton (core/skeleton.h). docs/skeletons.md has the tables.
//
// Supported detector layouts (keypoint order as the detector writes it):
//   coco17   COCO-17 (also AlphaPose "coco", MMPose, Detectron2)
//   body25   OpenPose BODY_25 (Neck at 1, MidHip at 8)
//   body25b  OpenPose BODY_25B (experimental model used by Pose2Sim: the 17
//            COCO keypoints, then UpperNeck 17, HeadTop 18, then the feet)
//   halpe26  HALPE-26 (AlphaPose / MMPose full body: COCO-17, then Head 17,
//            Neck 18, Hip 19, then the feet)
//   coco133  COCO-WholeBody (MMPose RTMW / DWPose / wholebody RTMPose,
//            AlphaPose): COCO-17, the feet 17-22 (LBigToe, LSmallToe, LHeel,
//            RBigToe, RSmallToe, RHeel), the face 23-90 (Face0..Face67), the
//            left hand 91-111 and the right hand 112-132 (LHand0..LHand20,
//            the wrist first; Pose2Sim's LThumb, LIndex, LPinky are the
//            thumb, index and pinky knuckles LHand2, LHand5, LHand17)
//   blazepose MediaPipe BlazePose's 33 landmarks (as Pose2Sim's MediaPipe
//            converter writes them into OpenPose JSON: pixels, visibility
//            as the confidence), named as Pose2Sim names them
//
// A keypoint is present when its x and y are finite and its confidence is
// finite and > min_confidence; otherwise it is missing. Every H36M joint has a
// rule: a list of alternatives, each giving the joint as
//     mean(base points) + extrapolate * (mean(to points) - mean(from points))
// over detector keypoints and H36M joints computed earlier. An alternative
// is usable when all of its sources are present; its confidence is the
// minimum confidence of those sources, clamped to [0, 1]. Alternatives have a
// tier: the lowest tier with a usable alternative wins, and within a tier the
// most confident one. A joint with no usable alternative is missing
// (NaN, NaN, 0). Derived joints: pelvis = mid-hips (or the detector's own
// MidHip/Hip), thorax = mid-shoulders (or the detector's Neck), spine =
// mid(pelvis, thorax), Neck/Nose = nose, head = the detector's head top or an
// estimate from the eyes, ears or nose (coefficients fitted on the Pose2Sim
// demo's BODY_25B head tops; docs/skeletons.md).
#pragma once

#include <array>
#include <string>
#include <vector>

#include "tripose/core/skeleton.h"

namespace tripose {

enum class KeypointFormat { kCoco17, kBody25, kBody25B, kHalpe26, kBlazePose33, kCocoWholeBody133 };

// "coco17", "body25", "body25b", "halpe26", "blazepose", "coco133".
const char* KeypointFormatName(KeypointFormat f);
// Accepts the names above and the common spellings (coco, coco_17, body_25,
// BODY_25B, halpe, halpe_26; case-insensitive). Throws Error naming `where`.
KeypointFormat KeypointFormatFromName(const std::string& name, const std::string& where = "keypoint format");
int KeypointCount(KeypointFormat f);
// The detector's keypoint names in its own order (size KeypointCount(f)).
const std::vector<std::string>& KeypointNames(KeypointFormat f);
// The keypoints' marker names in Pose2Sim's skeletons and OpenSim marker
// sets (docs/skeletons.md): KeypointNames() but BODY_25B's UpperNeck ->
// "Neck", HeadTop -> "Head", and BODY_25's MidHip -> "CHip".
const std::vector<std::string>& Pose2SimMarkerNames(KeypointFormat f);
// Index of a keypoint by name in a format; -1 when the format lacks it.
int KeypointIndex(KeypointFormat f, const std::string& name);

// One source point of a rule: a detector keypoint or an H36M joint computed
// earlier in the evaluation order.
struct JointSource {
  bool h36m = false;  // true: `index` is an H36M joint; false: a detector keypoint
  int index = 0;
};

struct JointAlternative {
  int tier = 0;                   // lower tiers are preferred
  std::vector<JointSource> base;  // averaged
  double extrapolate = 0.0;       // unitless factor on (mean(to) - mean(from))
  std::vector<JointSource> from, to;
  std::string description;  // e.g. "mid(LHip, RHip)"
};

struct JointRule {
  std::vector<JointAlternative> alternatives;
};

// The 17 rules of a format, indexed by H36M joint.
const std::array<JointRule, kNumJoints>& H36mRules(KeypointFormat f);
// The order the rules are evaluated in: every H36M source of a rule comes
// before the rule's own joint.
const std::array<int, kNumJoints>& H36mEvaluationOrder();

// Maps one person: `kp` holds KeypointCount(f) * 3 floats (x px, y px,
// confidence), `out` receives 17 * 3 floats in the same layout. Missing
// joints come out as (NaN, NaN, 0); confidences are clamped to [0, 1].
void MapToH36m(KeypointFormat f, const float* kp, float* out, float min_confidence = 0.f);
std::vector<float> MapToH36m(KeypointFormat f, const std::vector<float>& kp, float min_confidence = 0.f);

// True when keypoint i of a person (K*3 floats) is present.
bool KeypointPresent(const float* kp, int i, float min_confidence = 0.f);

}  // namespace tripose
