// Spawns the worker processes of a one-machine data-parallel run
// (`tripose train --nproc N`), the way torchrun does: N copies of a
// command, each with RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR and
// MASTER_PORT set (core/distributed_env.h) and TRIPOSE_LAUNCHED=1 (so a
// worker does not launch again), on a free loopback port.
//
// - Rank 0 keeps this process's stderr (a terminal stays a terminal for its
//   progress bar); the other ranks' stderr is read through pipes and passed
//   on line by line prefixed "[rank r] ", the last lines kept for the report.
// - The workers get their own process group (a Ctrl-C on the terminal
//   reaches only this launcher, which forwards one SIGINT to each worker, so
//   they stop together after the same step) and die with the launcher
//   (PR_SET_PDEATHSIG).
// - When a worker fails (exit status not 0, or a signal), the others get
//   SIGTERM, then SIGKILL after grace_s; the result names the first failed
//   rank and its last stderr line.
#pragma once

#include <string>
#include <vector>

namespace tripose {

struct LaunchOptions {
  int nproc = 2;                          // worker processes, >= 1
  std::string master_addr = "127.0.0.1";  // where rank 0 serves the rendezvous store
  int master_port = 0;                    // its TCP port; 0: a free port chosen here
  double grace_s = 10;                    // seconds between SIGTERM and SIGKILL for the survivors of a failure
  std::string name = "launch";            // how the report names the run ("train --nproc 2")
  void Check() const;
};

struct LaunchResult {
  int exit_code = 0;          // 0: every worker exited 0; 130: every worker stopped by a forwarded signal
                              // (exit 130); else 1
  int failed_rank = -1;       // the first worker that failed, -1 if none
  std::string failure;        // "<name>: rank r failed (exit status s): <its last stderr line>"
  std::vector<int> statuses;  // per rank: the exit status, or 128 + signal when killed
  int master_port = 0;        // the port used
};

// Runs argv (argv[0]: the executable path) nproc times and waits for all.
// Throws Error only when a worker cannot be started.
LaunchResult LaunchWorkers(const std::vector<std::string>& argv, const LaunchOptions& options);

// A TCP port that was free on addr a moment ago (bind to port 0).
int FreeTcpPort(const std::string& addr = "127.0.0.1");

// The path of the running executable (/proc/self/exe).
std::string SelfExecutable();

}  // namespace tripose
