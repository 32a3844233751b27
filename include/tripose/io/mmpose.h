// MMPose / RTMPose predictions (MMPose 1.x), one camera per file or folder.
// Three layouts, each a list of instances per image or frame:
//   instance  {"keypoints": [[x, y], ...], "keypoint_scores": [s, ...],
//              "bbox": [[x1, y1, x2, y2]], "bbox_score": s}   (bbox, bbox_score optional)
//
// 1. Per-image files: MMPoseInferencer's pred_out_dir (demo/inferencer_demo.py
//    --pred-out-dir) for images or a folder of images writes one JSON per
//    image, named after it, holding the list of instances:
//        [{"keypoints": ..., "keypoint_scores": ..., ...}, ...]
//    Read from a folder: its *.json files (not recursive) are the frames,
//    numbered by the digits of their names (FrameNumbersFromNames,
//    detections.h). One such file read on its own is one frame, numbered by
//    its name's last group of digits (0 when it has none).
// 2. The demo scripts' --save-predictions (topdown_demo_with_mmdet.py,
//    bottomup_demo.py), one file per video:
//        {"meta_info": {dataset meta: "num_keypoints", "keypoint_id2name", ...},
//         "instance_info": [{"frame_id": 1, "instances": [...]}, ...]}
//    The demos count frame_id from 1. For an image input, "instance_info" is
//    the image's list of instances: one frame, numbered as in 1.
// 3. MMPoseInferencer's pred_out_dir for a video: one file named after the
//    video, a list of frames [{"frame_id": 0, "instances": [...]}, ...]
//    (frame_id counts from 0).
//
// - frame_id is the frame number (an integer in [0, 1e15), no repeats); the
//   frames are ordered by it. A file holds at most 10,000,000 frames.
//   Frames keep their numbers across cameras, so the cameras of one capture
//   must come from the same tool (1 and 3 count from 0, 2 from 1).
// - A frame with an empty instance list is a frame with no people; a file
//   (or folder) with no instance at all is an error.
// - keypoint_scores go into the confidence slot (PersonDetection::kp is
//   K * 3 floats: x px, y px, score). RTMPose (SimCC) scores can exceed 1:
//   they are kept for the main-person choice and clamped to [0, 1] in the
//   mapped track. bbox_score is PersonDetection::score; "track_id", when
//   present and a non-negative integer, is PersonDetection::source_id (a
//   negative one means untracked). The bbox is checked, not used: the main
//   person is chosen as in detections.h.
// - The keypoint count picks the skeleton: 17 is COCO-17 (body8/COCO
//   models), 26 is HALPE-26 (body8-halpe26 models), and 133 (COCO-WholeBody:
//   RTMW, DWPose, wholebody RTMPose) is read as its first 17 keypoints,
//   which are the COCO-17 body: the feet, face and hands are dropped and
//   the format is COCO-17. A forced format "coco17" takes 17 or 133,
//   "halpe26" takes 26. When meta_info gives "num_keypoints" it must match.
// - Bad input (missing or mistyped fields, keypoints that are not [x, y],
//   a keypoint_scores list of another length, non-finite or |v| >= 1e9
//   numbers, keypoint counts that change between instances, an empty
//   document) throws Error naming the file, the entry and the field.
#pragma once

#include <string>

#include "tripose/core/json.h"
#include "tripose/io/coco.h"
#include "tripose/io/detections.h"

namespace tripose {

// Parses one MMPose document (layout 2 or 3, or a single layout-1 list,
// numbered from the digits of `name`); `format` is "auto", "coco17" or
// "halpe26". Frames are sorted by frame number; every person has
// KeypointCount(result.format) * 3 numbers.
ParsedResults ParseMmposeJson(const Json& doc, const std::string& name, const std::string& format);

// `path` is a results file (layout 2 or 3, or one layout-1 file) or a
// folder of per-image files (layout 1) -> main person per frame, mapped to
// H36M-17, with every detection in `detections`. options.format is as above.
KeypointTrack ReadMmpose(const std::string& path, const KeypointResultsOptions& options = {});

}  // namespace tripose
