// File helpers. Every output of the project goes through WriteFileAtomic:
// the bytes go to "<path>.tmp.<pid>", are flushed, and the temp file is
// renamed over <path>, so an interrupted job never leaves a truncated file
// under the final name.
#pragma once

#include <string>

namespace tripose {

// Reads a whole file; throws Error("<path>: cannot open ...") when missing.
std::string ReadFile(const std::string& path);

// Atomic write (temp file + fsync + rename). Creates parent directories.
void WriteFileAtomic(const std::string& path, const std::string& bytes);

// mkdir -p. Throws on failure.
void MakeDirs(const std::string& dir);

bool PathExists(const std::string& path);

// Joins with '/', leaving absolute `b` unchanged.
std::string JoinPath(const std::string& a, const std::string& b);

// Directory part of a path ("." when none).
std::string DirName(const std::string& path);

}  // namespace tripose
