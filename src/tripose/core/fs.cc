#include "tripose/core/fs.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "tripose/core/error.h"

namespace tripose {

namespace {

const char* FileTypeName(mode_t m) {
  if (S_ISDIR(m)) return "a directory";
  if (S_ISFIFO(m)) return "a FIFO";
  if (S_ISCHR(m)) return "a character device";
  if (S_ISBLK(m)) return "a block device";
  if (S_ISSOCK(m)) return "a socket";
  return "not a regular file";
}

// Opens a regular file for reading. O_NONBLOCK keeps open() of a FIFO from
// waiting for a writer; the type is checked on the open descriptor, so a
// path swapped between a stat and the open cannot slip through.
int OpenRegularFile(const std::string& path, int64_t* size) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  TRIPOSE_CHECK(fd >= 0, path << ": cannot open for reading (" << std::strerror(errno) << ")");
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    const int e = errno;
    ::close(fd);
    TRIPOSE_FAIL(path << ": cannot stat (" << std::strerror(e) << ")");
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    TRIPOSE_FAIL(path << ": not a regular file (" << FileTypeName(st.st_mode) << "); inputs must be regular files");
  }
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags >= 0) ::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);
  *size = static_cast<int64_t>(st.st_size);
  return fd;
}

std::string ReadUpTo(int fd, const std::string& path, int64_t count) {
  std::string out;
  out.resize(static_cast<size_t>(count));
  size_t off = 0;
  while (off < out.size()) {
    const ssize_t n = ::read(fd, &out[off], out.size() - off);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int e = errno;
      ::close(fd);
      TRIPOSE_FAIL(path << ": read failed (" << std::strerror(e) << ")");
    }
    if (n == 0) break;  // the file shrank while we read it
    off += static_cast<size_t>(n);
  }
  out.resize(off);
  return out;
}

}  // namespace

std::string ReadFile(const std::string& path, int64_t max_bytes) {
  int64_t size = 0;
  const int fd = OpenRegularFile(path, &size);
  if (size > max_bytes) {
    ::close(fd);
    TRIPOSE_FAIL(path << ": is " << size << " bytes, larger than the " << max_bytes << " bytes this reader accepts");
  }
  std::string out = ReadUpTo(fd, path, size);
  ::close(fd);
  return out;
}

std::string ReadFilePrefix(const std::string& path, int64_t count, int64_t* file_size) {
  int64_t size = 0;
  const int fd = OpenRegularFile(path, &size);
  if (file_size) *file_size = size;
  std::string out = ReadUpTo(fd, path, std::min(count, size));
  ::close(fd);
  return out;
}

void MakeDirs(const std::string& dir) {
  if (dir.empty()) return;
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  TRIPOSE_CHECK(!ec, dir << ": cannot create directory (" << ec.message() << ")");
}

bool PathExists(const std::string& path) {
  std::error_code ec;
  return std::filesystem::exists(path, ec);
}

std::string JoinPath(const std::string& a, const std::string& b) {
  if (a.empty() || (!b.empty() && b[0] == '/')) return b;
  if (a.back() == '/') return a + b;
  return a + "/" + b;
}

std::string BaseName(const std::string& path) {
  std::filesystem::path p(path);
  while (!p.empty() && p.filename().empty() && p != p.root_path()) p = p.parent_path();  // "dir/" -> "dir"
  return p.filename().string();
}

std::string DirName(const std::string& path) {
  auto p = std::filesystem::path(path).parent_path().string();
  return p.empty() ? "." : p;
}

std::string ExecutableDir() {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec || self.empty()) return ".";
  return DirName(self.string());
}

std::string AtomicTempName(const std::string& path) { return path + ".tmp." + std::to_string(::getpid()); }

bool IsAtomicTempName(const std::string& name) {
  const size_t p = name.rfind(".tmp.");
  if (p == std::string::npos || p == 0 || p + 5 >= name.size()) return false;
  for (size_t i = p + 5; i < name.size(); ++i)
    if (name[i] < '0' || name[i] > '9') return false;
  return true;
}

void WriteFileAtomic(const std::string& path, const std::string& bytes) {
  TRIPOSE_CHECK(!path.empty(), "cannot write a file with an empty path");
  MakeDirs(DirName(path));
  const std::string tmp = AtomicTempName(path);
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  TRIPOSE_CHECK(fd >= 0, tmp << ": cannot open for writing (" << std::strerror(errno) << ")");
  auto fail = [&](const char* what, int e) {
    ::close(fd);
    ::unlink(tmp.c_str());
    std::string hint;
    if (e == EFBIG) hint = "; the file-size limit (ulimit -f) is below " + std::to_string(bytes.size()) + " bytes";
    if (e == ENOSPC) hint = "; the disk is full";
    TRIPOSE_FAIL(path << ": " << what << " (" << std::strerror(e) << hint << ")");
  };
  size_t off = 0;
  while (off < bytes.size()) {
    ssize_t n = ::write(fd, bytes.data() + off, bytes.size() - off);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) fail("write failed", n < 0 ? errno : EIO);
    off += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0 && errno != EINVAL && errno != EROFS) fail("fsync failed", errno);
  if (::close(fd) != 0) {
    const int e = errno;
    ::unlink(tmp.c_str());
    TRIPOSE_FAIL(path << ": close failed (" << std::strerror(e) << ")");
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    int e = errno;
    ::unlink(tmp.c_str());
    TRIPOSE_FAIL(path << ": rename from temp file failed (" << std::strerror(e) << ")");
  }
}

}  // namespace tripose
