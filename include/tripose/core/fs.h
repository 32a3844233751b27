// File helpers. Every output of the project goes through WriteFileAtomic:
// the bytes go to "<path>.tmp.<pid>", are flushed, and the temp file is
// renamed over <path>, so an interrupted job never leaves a truncated file
// under the final name. Every input goes through ReadFile, which reads
// regular files only (a FIFO or a device such as /dev/zero is refused before
// a byte is read) and never more than the file's size.
#pragma once

#include <cstdint>
#include <string>

namespace tripose {

// The largest file ReadFile reads by default (4 GiB).
constexpr int64_t kMaxReadFileBytes = int64_t{4} << 30;

// Reads a whole regular file; throws Error("<path>: cannot open ...") when
// missing, Error("<path>: not a regular file (...)") for a FIFO, socket,
// device or directory, and Error("<path>: ... larger than ...") when it
// holds more than max_bytes.
std::string ReadFile(const std::string& path, int64_t max_bytes = kMaxReadFileBytes);

// Reads at most `count` bytes from the start of a regular file (same checks
// as ReadFile); *file_size receives the file's size when not null.
std::string ReadFilePrefix(const std::string& path, int64_t count, int64_t* file_size = nullptr);

// Atomic write (temp file + fsync + rename). Creates parent directories.
// A write that the file-size limit (ulimit -f) or a full disk stops is an
// Error naming the file, and the temp file is removed.
void WriteFileAtomic(const std::string& path, const std::string& bytes);

// The temp file name WriteFileAtomic uses for `path` in this process.
std::string AtomicTempName(const std::string& path);

// True for names WriteFileAtomic leaves while writing ("<name>.tmp.<digits>").
bool IsAtomicTempName(const std::string& file_name);

// mkdir -p. Throws on failure.
void MakeDirs(const std::string& dir);

bool PathExists(const std::string& path);

// Joins with '/', leaving absolute `b` unchanged.
std::string JoinPath(const std::string& a, const std::string& b);

// Last component of a path, trailing slashes ignored ("a/b/" -> "b",
// "walk.trc" -> "walk.trc"; "" for "" and "/").
std::string BaseName(const std::string& path);

// Directory part of a path ("." when none).
std::string DirName(const std::string& path);

// The folder of the running program (/proc/self/exe); "." when unknown.
// tripose finds tripose-learn and the vendored models from it.
std::string ExecutableDir();

}  // namespace tripose
