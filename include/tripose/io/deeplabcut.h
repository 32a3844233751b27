// DeepLabCut predictions and labels as CSV, one camera per file.
//
// Layouts (the header rows name their level in the first cell):
//   single animal   scorer,<model>,<model>,...
//                   bodyparts,nose,nose,nose,left_eye,...
//                   coords,x,y,likelihood,x,y,likelihood,...
//                   0,12.3,45.6,0.98,...
//   multi-animal    scorer,...
//                   individuals,ind1,ind1,ind1,...,ind2,...
//                   bodyparts,...
//                   coords,...
// A labelled-data file has (x, y) pairs without likelihood: present points
// get confidence 1. The data rows start with the index: the frame number
// (an integer), or an image path (one cell, or three cells as DLC >= 2.3
// writes labelled data: "labeled-data,<video>,img0012.png"), numbered by its
// last group of digits; the index width is where the first "x" of the
// coords row stands. Empty cells are missing points.
//
// Body parts are matched to COCO-17 by name, case and separators ignored
// ("left_shoulder", "LeftShoulder", "left-shoulder"; DeepLabCut's
// SuperAnimal-HumanBody model uses COCO's names); parts with other names are
// ignored and listed in the result's `ignored_bodyparts`. A file none of
// whose parts is a COCO-17 name is an error that lists the names expected.
// Each individual of a frame with at least one present point is one person;
// its index in the header is the person's detector id (source_id), so the
// tracker follows DeepLabCut's own identities. An individual named "single"
// (maDLC's unique body parts) is not a person.
//
// Bad input (a row of another length, a number that does not parse or is
// non-finite or |v| >= 1e9, a likelihood outside [0, 1] by more than 1e-3,
// repeated frame numbers, no data row, a header without bodyparts/coords)
// throws Error naming the file, the line and the column.
#pragma once

#include <string>
#include <vector>

#include "tripose/io/coco.h"
#include "tripose/io/detections.h"

namespace tripose {

struct DeepLabCutCsv {
  ParsedResults results;  // COCO-17, frames sorted by frame number
  std::vector<std::string> individuals;
  std::vector<std::string> ignored_bodyparts;
  bool has_likelihood = true;
};

DeepLabCutCsv ParseDeepLabCutCsv(const std::string& text, const std::string& name);

// Reads one camera's CSV; `format` must be "auto" or "coco17".
KeypointTrack ReadDeepLabCut(const std::string& path, const KeypointResultsOptions& options = {});

}  // namespace tripose
