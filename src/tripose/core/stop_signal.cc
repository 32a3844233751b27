#include "tripose/core/stop_signal.h"

#include <signal.h>

#include <atomic>

namespace tripose {

namespace {

std::atomic<bool> g_stop_signal{false};
std::atomic<int> g_signals{0};

void OnStopSignal(int sig) {
  g_stop_signal.store(true);
  if (g_signals.fetch_add(1) >= 1) ::signal(sig, SIG_DFL);
}

}  // namespace

bool StopSignalReceived() { return g_stop_signal.load(); }

void ClearStopSignal() {
  g_stop_signal.store(false);
  g_signals.store(0);
}

void InstallStopSignalHandlers() {
  struct sigaction sa = {};
  sa.sa_handler = OnStopSignal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

}  // namespace tripose
