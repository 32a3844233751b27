#include "tripose/pipeline/launch.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <deque>
#include <iostream>
#include <set>

#include "tripose/core/error.h"

extern char** environ;

namespace tripose {
namespace {

std::atomic<int> g_signals_to_forward{0};

void OnLauncherSignal(int) { g_signals_to_forward.fetch_add(1); }

struct Worker {
  int rank = 0;
  pid_t pid = -1;
  int fd = -1;                   // read end of its stderr pipe (ranks > 0), -1 when closed
  std::string partial;           // an unfinished stderr line
  std::deque<std::string> last;  // its last stderr lines
  bool running = true;
  int status = 0;
};

// Signals a worker's whole process group (it and anything it started).
void Signal(const Worker& w, int sig) {
  if (::kill(-w.pid, sig) != 0) ::kill(w.pid, sig);
}

void KeepLine(Worker* w, const std::string& line) {
  std::cerr << "[rank " << w->rank << "] " << line << "\n";
  w->last.push_back(line);
  if (w->last.size() > 8) w->last.pop_front();
}

void ReadFrom(Worker* w) {
  char buf[4096];
  const ssize_t n = ::read(w->fd, buf, sizeof buf);
  if (n > 0) {
    w->partial.append(buf, static_cast<size_t>(n));
    size_t nl;
    while ((nl = w->partial.find('\n')) != std::string::npos) {
      KeepLine(w, w->partial.substr(0, nl));
      w->partial.erase(0, nl + 1);
    }
    return;
  }
  if (n < 0 && (errno == EINTR || errno == EAGAIN)) return;
  if (!w->partial.empty()) KeepLine(w, w->partial);
  w->partial.clear();
  ::close(w->fd);
  w->fd = -1;
}

// The line of a failed worker worth reporting: its last error line, else its last line.
std::string Reason(const Worker& w) {
  for (auto it = w.last.rbegin(); it != w.last.rend(); ++it)
    if (it->find("error") != std::string::npos || it->find("Error") != std::string::npos) return *it;
  return w.last.empty() ? std::string() : w.last.back();
}

}  // namespace

void LaunchOptions::Check() const {
  TRIPOSE_CHECK(nproc >= 1 && nproc <= 1024, "launch: --nproc must be in [1, 1024], got " << nproc);
  TRIPOSE_CHECK(!master_addr.empty(), "launch: the master address is empty");
  TRIPOSE_CHECK(master_port >= 0 && master_port <= 65535, "launch: port must be in [0, 65535], got " << master_port);
  TRIPOSE_CHECK(grace_s >= 0 && std::isfinite(grace_s), "launch: grace must be >= 0 seconds, got " << grace_s);
}

int FreeTcpPort(const std::string& addr) {
  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  TRIPOSE_CHECK(s >= 0, "launch: cannot open a socket to find a free port: " << std::strerror(errno));
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = 0;
  if (::inet_pton(AF_INET, addr.c_str(), &a.sin_addr) != 1) a.sin_addr.s_addr = htonl(INADDR_ANY);
  socklen_t len = sizeof a;
  const bool ok = ::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
                  ::getsockname(s, reinterpret_cast<sockaddr*>(&a), &len) == 0;
  const int err = errno;
  ::close(s);
  TRIPOSE_CHECK(ok, "launch: cannot find a free TCP port on " << addr << ": " << std::strerror(err));
  return ntohs(a.sin_port);
}

std::string SelfExecutable() {
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  TRIPOSE_CHECK(n > 0, "launch: cannot read /proc/self/exe: " << std::strerror(errno));
  return std::string(buf, static_cast<size_t>(n));
}

LaunchResult LaunchWorkers(const std::vector<std::string>& argv, const LaunchOptions& o) {
  o.Check();
  TRIPOSE_CHECK(!argv.empty(), "launch: no command to run");
  LaunchResult result;
  result.master_port = o.master_port > 0 ? o.master_port : FreeTcpPort(o.master_addr);

  // The environment of the workers: ours without the variables we set.
  static const std::set<std::string> ours = {"RANK",        "WORLD_SIZE",  "LOCAL_RANK",
                                             "MASTER_ADDR", "MASTER_PORT", "TRIPOSE_LAUNCHED"};
  std::vector<std::string> base;
  for (char** e = environ; e && *e; ++e) {
    const std::string kv = *e;
    if (!ours.count(kv.substr(0, kv.find('=')))) base.push_back(kv);
  }
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);

  g_signals_to_forward.store(0);
  struct sigaction sa = {}, old_int = {}, old_term = {};
  sa.sa_handler = OnLauncherSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, &old_int);
  sigaction(SIGTERM, &sa, &old_term);

  const pid_t parent = ::getpid();
  std::vector<Worker> workers(static_cast<size_t>(o.nproc));
  std::string start_error;
  for (int r = 0; r < o.nproc; ++r) {
    Worker& w = workers[static_cast<size_t>(r)];
    w.rank = r;
    std::vector<std::string> env = base;
    env.push_back("RANK=" + std::to_string(r));
    env.push_back("WORLD_SIZE=" + std::to_string(o.nproc));
    env.push_back("LOCAL_RANK=" + std::to_string(r));
    env.push_back("MASTER_ADDR=" + o.master_addr);
    env.push_back("MASTER_PORT=" + std::to_string(result.master_port));
    env.push_back("TRIPOSE_LAUNCHED=1");
    std::vector<char*> envp;
    for (auto& kv : env) envp.push_back(const_cast<char*>(kv.c_str()));
    envp.push_back(nullptr);
    int fds[2] = {-1, -1};
    if (r > 0 && ::pipe2(fds, O_CLOEXEC) != 0) {
      start_error = std::string("cannot create a pipe: ") + std::strerror(errno);
      break;
    }
    const pid_t pid = ::fork();
    if (pid < 0) {
      start_error = std::string("cannot fork: ") + std::strerror(errno);
      if (fds[0] >= 0) ::close(fds[0]), ::close(fds[1]);
      break;
    }
    if (pid == 0) {
      // Child: only async-signal-safe calls until execve.
      ::setpgid(0, 0);
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (::getppid() != parent) ::_exit(127);
      struct sigaction dfl = {};
      dfl.sa_handler = SIG_DFL;
      sigemptyset(&dfl.sa_mask);
      ::sigaction(SIGINT, &dfl, nullptr);
      ::sigaction(SIGTERM, &dfl, nullptr);
      if (fds[1] >= 0) ::dup2(fds[1], 2);
      ::execve(args[0], args.data(), envp.data());
      const char msg[] = "launch: cannot execute the worker program\n";
      ssize_t ignored = ::write(2, msg, sizeof msg - 1);
      (void)ignored;
      ::_exit(127);
    }
    w.pid = pid;
    ::setpgid(pid, pid);  // also here, so that signals reach the group from the start
    if (fds[1] >= 0) ::close(fds[1]);
    w.fd = fds[0];
  }

  int forwarded = 0;
  bool failed = false;
  auto deadline = std::chrono::steady_clock::time_point::max();
  if (!start_error.empty()) {
    failed = true;
    result.failure = o.name + ": " + start_error;
    for (auto& w : workers)
      if (w.pid > 0) Signal(w, SIGTERM);
    deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int64_t>(o.grace_s * 1000));
  }
  for (auto& w : workers)
    if (w.pid <= 0) w.running = false;

  for (;;) {
    std::vector<pollfd> pfds;
    std::vector<Worker*> owners;
    for (auto& w : workers)
      if (w.fd >= 0) {
        pfds.push_back({w.fd, POLLIN, 0});
        owners.push_back(&w);
      }
    bool any_running = false;
    for (const auto& w : workers) any_running = any_running || w.running;
    if (!any_running && pfds.empty()) break;
    if (!pfds.empty()) {
      const int n = ::poll(pfds.data(), pfds.size(), 100);
      if (n > 0)
        for (size_t i = 0; i < pfds.size(); ++i)
          if (pfds[i].revents & (POLLIN | POLLHUP | POLLERR)) ReadFrom(owners[i]);
    } else {
      ::usleep(50 * 1000);
    }
    // Ctrl-C / SIGTERM on the launcher: one SIGINT to every worker per signal.
    for (const int want = g_signals_to_forward.load(); forwarded < want; ++forwarded)
      for (const auto& w : workers)
        if (w.running) Signal(w, SIGINT);
    for (auto& w : workers) {
      if (!w.running) continue;
      int st = 0;
      const pid_t p = ::waitpid(w.pid, &st, WNOHANG);
      if (p != w.pid) continue;
      w.running = false;
      w.status = WIFEXITED(st) ? WEXITSTATUS(st) : WIFSIGNALED(st) ? 128 + WTERMSIG(st) : 1;
      const bool stopped = w.status == 130 && forwarded > 0;
      if (w.status != 0 && !stopped && !failed) {
        failed = true;
        result.failed_rank = w.rank;
        std::string why = WIFSIGNALED(st) ? "killed by signal " + std::to_string(WTERMSIG(st))
                                          : "exit status " + std::to_string(w.status);
        // Drain what it wrote last before quoting it.
        while (w.fd >= 0) ReadFrom(&w);
        const std::string reason = w.rank == 0 ? "see its message above" : Reason(w);
        result.failure = o.name + ": rank " + std::to_string(w.rank) + " failed (" + why + ")" +
                         (reason.empty() ? "" : ": " + reason);
        for (const auto& other : workers)
          if (other.running) Signal(other, SIGTERM);
        deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int64_t>(o.grace_s * 1000));
      }
    }
    if (std::chrono::steady_clock::now() > deadline) {
      for (const auto& w : workers)
        if (w.running) Signal(w, SIGKILL);
      deadline = std::chrono::steady_clock::time_point::max();
    }
  }
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);

  bool any_stopped = false;
  for (const auto& w : workers) {
    result.statuses.push_back(w.status);
    any_stopped = any_stopped || w.status == 130;
  }
  result.exit_code = failed ? 1 : any_stopped ? 130 : 0;
  return result;
}

}  // namespace tripose
