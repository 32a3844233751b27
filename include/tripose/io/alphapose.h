// AlphaPose results (alphapose-results.json, the default --format):
//   [{"image_id": "0.jpg", "category_id": 1, "keypoints": [x,y,c, ...], "score": 2.87,
//     "box": [x,y,w,h], "idx": [0.0]}, ...]
// One entry per detected person; image_id is the frame's file name (its
// digits give the frame number, detections.h) or an integer. The keypoint
// count picks the skeleton: 17 is COCO-17, 26 is HALPE-26. AlphaPose
// keypoint scores can exceed 1; they are kept for the main-person choice and
// clamped to [0, 1] in the capture. The person tracking id ("idx") and box
// are not used: the main person is chosen as in detections.h.
#pragma once

#include <string>

#include "tripose/io/coco.h"

namespace tripose {

KeypointTrack ReadAlphaPose(const std::string& path, const KeypointResultsOptions& options = {});

}  // namespace tripose
