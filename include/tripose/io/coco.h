// COCO-style keypoint results: a JSON list with one entry per detected person,
//   [{"image_id": 12, "category_id": 1, "keypoints": [x,y,c, ...], "score": 0.93}, ...]
// (the format of the COCO keypoint challenge results, written by Detectron2,
// MMPose and others). A COCO annotation file, {"annotations": [...]}, is read
// the same way. AlphaPose results (alphapose.h) share the parser.
//
// - Entries are grouped into frames by image_id; frames are ordered by it.
//   An integer image_id is the frame number; string ids (file names such as
//   "000012.jpg") go through FrameNumbersFromNames (detections.h).
// - A frame with no entry has no row: the importer fills the gaps with missing
//   frames, so frames keep their numbers across cameras.
// - Entries whose category_id is present and not 1 (person) are skipped.
// - The keypoint count picks the format: 17 is COCO-17, 26 is HALPE-26
//   (where allowed), unless a format is given.
#pragma once

#include <string>
#include <vector>

#include "tripose/core/json.h"
#include "tripose/io/detections.h"

namespace tripose {

struct KeypointResultsOptions {
  std::string format = "auto";  // auto (by keypoint count) | coco17 | halpe26
  PersonSelectOptions select;

  void Check() const;
};

struct ParsedResults {
  KeypointFormat format = KeypointFormat::kCoco17;
  std::vector<DetectionFrame> frames;  // sorted by frame number
};

// Parses a results document; `allowed` lists the formats this reader takes
// (the first is the one named in errors); `format` is "auto" or one of them.
ParsedResults ParseKeypointResults(const Json& doc, const std::string& name, const std::vector<KeypointFormat>& allowed,
                                   const std::string& format);

// COCO-17 results file -> main person per frame, mapped to H36M-17.
KeypointTrack ReadCocoResults(const std::string& path, const KeypointResultsOptions& options = {});

}  // namespace tripose
