#include "tripose/core/output_folder.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"

namespace tripose {

namespace fs = std::filesystem;

namespace {

std::string Holder(int fd) {
  char buf[256] = {0};
  const ssize_t n = ::pread(fd, buf, sizeof(buf) - 1, 0);
  std::string s = n > 0 ? std::string(buf, static_cast<size_t>(n)) : std::string();
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

void FsyncDir(const std::string& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

bool IsDirectory(const std::string& p) {
  std::error_code ec;
  return fs::is_directory(fs::symlink_status(p, ec));
}

}  // namespace

std::string NormalOutputFolder(const std::string& dir, const std::string& what) {
  TRIPOSE_CHECK(!dir.empty(), what << ": the output path is empty");
  std::error_code ec;
  fs::path p = fs::absolute(dir, ec).lexically_normal();
  TRIPOSE_CHECK(!ec, dir << ": cannot resolve (" << ec.message() << ")");
  std::string s = p.string();
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  TRIPOSE_CHECK(s != "/" && !fs::path(s).filename().empty(), what << ": '" << dir << "' cannot be an output folder");
  return s;
}

FolderLock::FolderLock(const std::string& dir, const std::string& command, Mode mode) : mode_(mode) {
  const std::string d = NormalOutputFolder(dir, command);
  const fs::path p(d);
  MakeDirs(p.parent_path().string());
  lock_path_ = (p.parent_path() / ("." + p.filename().string() + ".lock")).string();
  for (int attempt = 0; attempt < 16; ++attempt) {
    const int fd = ::open(lock_path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    TRIPOSE_CHECK(fd >= 0,
                  lock_path_ << ": cannot create the lock file of " << d << " (" << std::strerror(errno) << ")");
    if (::flock(fd, (mode == Mode::kExclusive ? LOCK_EX : LOCK_SH) | LOCK_NB) != 0) {
      const int e = errno;
      const std::string holder = Holder(fd);
      ::close(fd);
      TRIPOSE_CHECK(e != EWOULDBLOCK, d << ": another process is writing this folder"
                                        << (holder.empty() ? "" : " (" + holder + ")")
                                        << "; wait for it to finish or choose another output");
      TRIPOSE_FAIL(lock_path_ << ": cannot lock (" << std::strerror(e) << ")");
    }
    // A holder that finished unlinks the file; a lock on an unlinked file
    // protects nothing, so check that the path is still this file.
    struct stat a {
    }, b{};
    if (::fstat(fd, &a) == 0 && ::stat(lock_path_.c_str(), &b) == 0 && a.st_ino == b.st_ino && a.st_dev == b.st_dev) {
      fd_ = fd;
      break;
    }
    ::close(fd);
  }
  TRIPOSE_CHECK(fd_ >= 0, lock_path_ << ": the lock file keeps changing; another process is writing " << d);
  if (mode_ == Mode::kExclusive) {
    const std::string rec = "tripose " + command + ", pid " + std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd_, 0) == 0) {
      const ssize_t n = ::pwrite(fd_, rec.data(), rec.size(), 0);
      (void)n;
    }
  }
}

FolderLock::~FolderLock() {
  if (fd_ < 0) return;
  // Exclusive holders remove the file while still holding the lock (a waiter
  // that opened it re-checks the inode); shared holders leave it.
  if (mode_ == Mode::kExclusive) ::unlink(lock_path_.c_str());
  ::close(fd_);
}

int64_t RemoveStaleTempFiles(const std::string& dir) {
  int64_t n = 0;
  std::error_code ec;
  if (!IsDirectory(dir)) return 0;
  for (auto it = fs::recursive_directory_iterator(dir, fs::directory_options::skip_permission_denied, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    std::error_code e2;
    if (it->is_regular_file(e2) && IsAtomicTempName(it->path().filename().string()) && fs::remove(it->path(), e2)) ++n;
  }
  return n;
}

int64_t RemoveStaleTempSiblings(const std::string& file_path) {
  const fs::path p = fs::absolute(file_path).lexically_normal();
  const std::string name = p.filename().string(), stem = p.stem().string(), ext = p.extension().string();
  if (name.empty()) return 0;
  int64_t n = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(p.parent_path(), ec)) {
    const std::string f = e.path().filename().string();
    std::string digits;
    if (f.rfind(name + ".tmp.", 0) == 0) {
      digits = f.substr(name.size() + 5);
    } else if (!ext.empty() && f.rfind(stem + ".tmp.", 0) == 0 && f.size() > ext.size() &&
               f.compare(f.size() - ext.size(), ext.size(), ext) == 0) {
      digits = f.substr(stem.size() + 5, f.size() - ext.size() - stem.size() - 5);
    }
    if (digits.empty() || digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) continue;
    const pid_t pid = static_cast<pid_t>(std::stol(digits));
    if (pid == ::getpid() || (::kill(pid, 0) == 0 || errno == EPERM)) continue;  // its writer may still run
    std::error_code e2;
    if (fs::remove(e.path(), e2)) ++n;
  }
  return n;
}

StagedFolder::StagedFolder(const std::string& final_dir, const std::string& command, const std::string& marker)
    : final_(NormalOutputFolder(final_dir, command)), lock_(final_, command) {
  const fs::path f(final_);
  const fs::path parent = f.parent_path();
  const std::string name = f.filename().string();
  const std::string staging_prefix = "." + name + ".staging.";
  const std::string old_prefix = "." + name + ".old.";
  std::error_code ec;
  // Leftovers of killed runs (we hold the lock: their writers are gone).
  // A run killed between the two renames of the fallback commit left the old
  // folder under .<name>.old.<pid> and no final folder: put it back.
  for (const auto& e : fs::directory_iterator(parent, ec)) {
    const std::string n = e.path().filename().string();
    std::error_code e2;
    if (n.rfind(old_prefix, 0) == 0 && !fs::exists(fs::symlink_status(f, e2))) {
      fs::rename(e.path(), f, e2);
      if (!e2) continue;
    }
    if (n.rfind(staging_prefix, 0) == 0 || n.rfind(old_prefix, 0) == 0) {
      fs::remove_all(e.path(), e2);
      ++stale_removed_;
    }
  }
  const fs::file_status st = fs::symlink_status(f, ec);
  if (fs::exists(st)) {
    TRIPOSE_CHECK(fs::is_directory(st), final_ << ": exists and is not a folder; " << command
                                               << " writes a folder here (nothing was written)");
    const bool empty = fs::is_empty(f, ec);
    TRIPOSE_CHECK(empty || fs::exists(f / marker),
                  final_ << ": exists and is not a " << command << " output (no " << marker
                         << "); choose a new output folder or empty this one (nothing was written)");
    stale_removed_ += RemoveStaleTempFiles(final_);
  }
  staging_ = (parent / (staging_prefix + std::to_string(::getpid()))).string();
  fs::create_directory(staging_, ec);
  TRIPOSE_CHECK(!ec, staging_ << ": cannot create the staging folder (" << ec.message() << ")");
}

StagedFolder::~StagedFolder() {
  if (committed_ || staging_.empty()) return;
  std::error_code ec;
  fs::remove_all(staging_, ec);
}

void StagedFolder::Commit() {
  TRIPOSE_CHECK(!committed_, final_ << ": committed twice");
  const std::string parent = fs::path(final_).parent_path().string();
  std::error_code ec;
  if (fs::exists(fs::symlink_status(final_, ec))) {
    if (::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, final_.c_str(), RENAME_EXCHANGE) == 0) {
      committed_ = true;
      FsyncDir(parent);
      fs::remove_all(staging_, ec);  // now the old result
      return;
    }
    // File systems without RENAME_EXCHANGE: two renames; a kill between them
    // leaves .<name>.old.<pid>, which the next run puts back.
    const std::string old =
        (fs::path(parent) / ("." + fs::path(final_).filename().string() + ".old." + std::to_string(::getpid())))
            .string();
    TRIPOSE_CHECK(::rename(final_.c_str(), old.c_str()) == 0,
                  final_ << ": cannot move the old result aside (" << std::strerror(errno) << ")");
    if (::rename(staging_.c_str(), final_.c_str()) != 0) {
      const int e = errno;
      ::rename(old.c_str(), final_.c_str());
      TRIPOSE_FAIL(final_ << ": cannot move the new result into place (" << std::strerror(e) << ")");
    }
    committed_ = true;
    FsyncDir(parent);
    fs::remove_all(old, ec);
    return;
  }
  TRIPOSE_CHECK(::rename(staging_.c_str(), final_.c_str()) == 0,
                final_ << ": cannot move the new result into place (" << std::strerror(errno) << ")");
  committed_ = true;
  FsyncDir(parent);
}

}  // namespace tripose
