#include "tripose/core/safe_path.h"

#include <sys/stat.h>

#include <filesystem>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"

namespace tripose {

namespace fs = std::filesystem;

namespace {

bool IsSafeNameChar(unsigned char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' || c == '_' || c == '-';
}

}  // namespace

std::string UnsafeNameReason(const std::string& name) {
  if (name.empty()) return "empty";
  if (name == "." || name == "..") return "'.' and '..' are not names";
  if (name.size() > kMaxNameLength) return "longer than " + std::to_string(kMaxNameLength) + " characters";
  for (unsigned char c : name) {
    if (IsSafeNameChar(c)) continue;
    if (c == '/') return "contains '/'";
    if (c == '\\') return "contains '\\'";
    if (c < 0x20 || c == 0x7f) return "contains a control character";
    if (c >= 0x80) return "contains a non-ASCII character";
    return std::string("contains '") + static_cast<char>(c) + "'";
  }
  return "";
}

void CheckSafeName(const std::string& name, const std::string& where, const std::string& what) {
  const std::string why = UnsafeNameReason(name);
  if (why.empty()) return;
  // Quote at most 64 characters of a hostile name.
  std::string shown = name.substr(0, 64);
  for (char& c : shown)
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = '?';
  TRIPOSE_FAIL(where << ": " << what << " '" << shown << (name.size() > 64 ? "..." : "") << "' is not a safe name ("
                     << why << "); names may use letters, digits, '.', '_' and '-' (at most " << kMaxNameLength
                     << " characters)");
}

std::string MakeSafeName(const std::string& name, const std::string& fallback) {
  std::string out = name.substr(0, kMaxNameLength);
  for (char& c : out)
    if (!IsSafeNameChar(static_cast<unsigned char>(c))) c = '_';
  return IsSafeName(out) ? out : fallback;
}

std::string OutputPath(const std::string& dir, std::initializer_list<std::string> components) {
  TRIPOSE_CHECK(!dir.empty(), "output path: the output folder is empty");
  std::string p = dir;
  for (const std::string& c : components) {
    CheckSafeName(c, "output path under " + dir, "component");
    p = JoinPath(p, c);
  }
  return p;
}

void CheckRelativeInputPath(const std::string& rel, const std::string& where) {
  TRIPOSE_CHECK(!rel.empty(), where << ": the path is empty");
  TRIPOSE_CHECK(rel.find('\0') == std::string::npos, where << ": the path contains a NUL byte");
  TRIPOSE_CHECK(rel[0] != '/', where << ": '" << rel << "' is an absolute path; paths must be relative to the folder");
  int depth = 0;
  for (const auto& part : fs::path(rel)) {
    const std::string s = part.string();
    if (s.empty() || s == ".") continue;
    if (s == "..") {
      TRIPOSE_CHECK(--depth >= 0, where << ": '" << rel << "' leaves the folder ('..'); paths must stay inside it");
    } else {
      ++depth;
    }
  }
  TRIPOSE_CHECK(depth > 0, where << ": '" << rel << "' names the folder itself, not a file");
}

std::string ResolveInputInside(const std::string& root, const std::string& rel, const std::string& where) {
  CheckRelativeInputPath(rel, where);
  const std::string joined = JoinPath(root, rel);
  std::error_code ec;
  const fs::path real_root = fs::canonical(root.empty() ? "." : root, ec);
  TRIPOSE_CHECK(!ec, root << ": cannot resolve the folder (" << ec.message() << ")");
  const fs::path real = fs::canonical(joined, ec);
  TRIPOSE_CHECK(!ec, joined << ": cannot open (" << ec.message() << ")"
                            << " (" << where << ")");
  const std::string rr = real_root.string(), rp = real.string();
  const bool inside =
      rp.size() > rr.size() && rp.compare(0, rr.size(), rr) == 0 && (rr.back() == '/' || rp[rr.size()] == '/');
  TRIPOSE_CHECK(inside, joined << ": resolves to " << rp << ", outside " << rr
                               << " (a symlink leading out of the folder; " << where << ")");
  struct stat st {};
  TRIPOSE_CHECK(::stat(rp.c_str(), &st) == 0, joined << ": cannot stat (" << where << ")");
  TRIPOSE_CHECK(S_ISREG(st.st_mode), joined << ": not a regular file (" << where << ")");
  return rp;
}

}  // namespace tripose
