// Names and paths that come from input files.
//
// A camera or sequence name read from capture.json, cameras.json, a
// calibration TOML or a folder name becomes part of output paths
// (<seq>/<camera>.pose3d_cam.npy). Such names must be safe file-name
// components: 1 to kMaxNameLength characters from [A-Za-z0-9._-], not "."
// or "..". Readers check every name with CheckSafeName when the file is
// read, and every output path built from such names goes through
// OutputPath, which refuses anything else, so that nothing an input file
// says can write outside --out.
//
// Paths inside an input file (capture.json's keypoint and ground-truth
// files) go through CheckRelativeInputPath when the file is read (relative,
// no ".." that leaves the folder) and ResolveInputInside before they are
// opened (the real path, symlinks followed, stays inside the folder, and is
// a regular file).
#pragma once

#include <initializer_list>
#include <string>

namespace tripose {

constexpr size_t kMaxNameLength = 128;

// Empty when `name` is a safe file-name component, else why not.
std::string UnsafeNameReason(const std::string& name);
inline bool IsSafeName(const std::string& name) { return UnsafeNameReason(name).empty(); }

// Throws Error("<where>: <what> '<name>' is not a safe name (<reason>); names
// may use letters, digits, '.', '_' and '-'").
void CheckSafeName(const std::string& name, const std::string& where, const std::string& what = "name");

// `name` made safe for tools that name things freely (a Pose2Sim TOML's
// "cam 2", a folder "Kamera 1"): every other character becomes '_', the
// length is cut to kMaxNameLength; `fallback` when nothing usable is left.
std::string MakeSafeName(const std::string& name, const std::string& fallback);

// dir/c1/c2/...: every component must be a safe name (throws otherwise, naming
// the component). The one way to build an output path from input data.
std::string OutputPath(const std::string& dir, std::initializer_list<std::string> components);

// Throws unless `rel` is a relative path whose normal form stays inside its
// folder (no leading '/', no ".." that climbs out, not empty).
void CheckRelativeInputPath(const std::string& rel, const std::string& where);

// The real path of root/rel after CheckRelativeInputPath: throws when it does
// not exist, when a symlink leads it outside the real path of `root`, or when
// it is not a regular file (a FIFO, a device, a directory).
std::string ResolveInputInside(const std::string& root, const std::string& rel, const std::string& where);

}  // namespace tripose
