#include "tripose/io/alphapose.h"

#include "tripose/core/error.h"

namespace tripose {

KeypointTrack ReadAlphaPose(const std::string& path, const KeypointResultsOptions& options) {
  options.Check();
  ParsedResults r = ParseKeypointResults(ReadJsonFile(path), path, {KeypointFormat::kCoco17, KeypointFormat::kHalpe26, KeypointFormat::kCocoWholeBody133},
                                         options.format);
  KeypointTrack track = SelectMainPerson(r.frames, r.format, options.select, path);
  track.detections = std::move(r.frames);
  return track;
}

}  // namespace tripose
