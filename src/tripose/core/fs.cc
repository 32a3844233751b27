#include "tripose/core/fs.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "tripose/core/error.h"

namespace tripose {

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  TRIPOSE_CHECK(in.good(), path << ": cannot open for reading (" << std::strerror(errno) << ")");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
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

std::string DirName(const std::string& path) {
  auto p = std::filesystem::path(path).parent_path().string();
  return p.empty() ? "." : p;
}

void WriteFileAtomic(const std::string& path, const std::string& bytes) {
  MakeDirs(DirName(path));
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  TRIPOSE_CHECK(fd >= 0, tmp << ": cannot open for writing (" << std::strerror(errno) << ")");
  size_t off = 0;
  while (off < bytes.size()) {
    ssize_t n = ::write(fd, bytes.data() + off, bytes.size() - off);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      int e = errno;
      ::close(fd);
      ::unlink(tmp.c_str());
      TRIPOSE_FAIL(path << ": write failed (" << std::strerror(e) << ")");
    }
    off += static_cast<size_t>(n);
  }
  ::fsync(fd);
  ::close(fd);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    int e = errno;
    ::unlink(tmp.c_str());
    TRIPOSE_FAIL(path << ": rename from temp file failed (" << std::strerror(e) << ")");
  }
}

}  // namespace tripose
