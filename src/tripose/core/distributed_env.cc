#include "tripose/core/distributed_env.h"

#include <cerrno>
#include <cstdlib>
#include <sstream>

#include "tripose/core/error.h"

namespace tripose {
namespace {

bool ParseInt(const std::string& s, long* out) {
  if (s.empty()) return false;
  errno = 0;
  char* end = nullptr;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (errno != 0 || end == s.c_str() || *end != '\0') return false;
  *out = v;
  return true;
}

const char* Env(const char* name) {
  const char* v = std::getenv(name);
  return (v && *v) ? v : nullptr;
}

int EnvInt(const char* name, long lo, long hi) {
  long v = 0;
  TRIPOSE_CHECK(ParseInt(Env(name), &v) && v >= lo && v <= hi,
                "environment: " << name << "='" << Env(name) << "' must be an integer in [" << lo << ", " << hi << "]");
  return static_cast<int>(v);
}

}  // namespace

void DistributedEnv::Check() const {
  TRIPOSE_CHECK(world_size >= 1, "distributed: WORLD_SIZE must be >= 1, got " << world_size);
  TRIPOSE_CHECK(rank >= 0 && rank < world_size,
                "distributed: RANK=" << rank << " must be in [0, WORLD_SIZE=" << world_size << ")");
  TRIPOSE_CHECK(local_rank >= 0, "distributed: LOCAL_RANK must be >= 0, got " << local_rank);
  TRIPOSE_CHECK(!master_addr.empty(), "distributed: MASTER_ADDR is empty");
  TRIPOSE_CHECK(master_port >= 1 && master_port <= 65535,
                "distributed: MASTER_PORT must be in [1, 65535], got " << master_port);
}

std::string DistributedEnv::BriefReport() const {
  std::ostringstream ss;
  ss << "rank " << rank << "/" << world_size << " (local " << local_rank << "), store " << master_addr << ":"
     << master_port;
  return ss.str();
}

DistributedEnv DistributedEnv::FromEnvironment() {
  DistributedEnv e;
  const bool has_rank = Env("RANK") != nullptr, has_world = Env("WORLD_SIZE") != nullptr;
  TRIPOSE_CHECK(has_rank == has_world, "environment: RANK and WORLD_SIZE must be set together (got only "
                                           << (has_rank ? "RANK" : "WORLD_SIZE") << ")");
  if (has_rank) {
    e.from_environment = true;
    e.world_size = EnvInt("WORLD_SIZE", 1, 1 << 20);
    e.rank = EnvInt("RANK", 0, e.world_size - 1);
    e.local_rank = Env("LOCAL_RANK") ? EnvInt("LOCAL_RANK", 0, 1 << 20) : e.rank;
  }
  if (Env("MASTER_ADDR")) e.master_addr = Env("MASTER_ADDR");
  if (Env("MASTER_PORT")) e.master_port = EnvInt("MASTER_PORT", 1, 65535);
  e.Check();
  return e;
}

void ParseShard(const std::string& text, int* index, int* count, const std::string& where) {
  const size_t slash = text.find('/');
  long i = -1, n = 0;
  const bool ok = slash != std::string::npos && ParseInt(text.substr(0, slash), &i) &&
                  ParseInt(text.substr(slash + 1), &n) && n >= 1 && n <= (1 << 20) && i >= 0 && i < n;
  TRIPOSE_CHECK(ok, where << ": expected i/N with 0 <= i < N (e.g. 0/4), got '" << text << "'");
  *index = static_cast<int>(i);
  *count = static_cast<int>(n);
}

}  // namespace tripose
