// A stop request from the terminal or the system for a long job.
#pragma once

namespace tripose {

// SIGINT/SIGTERM for a training process: the handlers only set a flag that
// a run's on_step callback reads (pipeline/train.cc's does); a second signal
// restores the default action, so a third Ctrl-C kills at once.
void InstallStopSignalHandlers();
bool StopSignalReceived();
void ClearStopSignal();

}  // namespace tripose
