// Every command of the `tripose` binary: Run<Name>Command(argc, argv) with
// argv[0] the command's name, returning the exit code (0, 1 on an error, 2
// on a command-line error; train: 130 when stopped by SIGINT/SIGTERM after
// writing a checkpoint). main.cc holds the table.
//
// The commands that learn or run LibTorch models (train, infer, bench, detect and, with LibTorch, demo)
// live in the `tripose-learn` program, which links LibTorch; `tripose`
// itself does not, so that the other commands start at once, and it runs
// `tripose-learn` (installed beside it) for those.
#pragma once

namespace tripose {

int RunImportCommand(int argc, char** argv);
int RunSynthCommand(int argc, char** argv);
int RunCalibrateCommand(int argc, char** argv);
int RunTriangulateCommand(int argc, char** argv);
int RunEvalCommand(int argc, char** argv);
int RunExportCommand(int argc, char** argv);
int RunFilterCommand(int argc, char** argv);
int RunMergeCommand(int argc, char** argv);
int RunSessionCommand(int argc, char** argv);
int RunRenderCommand(int argc, char** argv);
int RunDemoCommand(int argc, char** argv);
int RunTrainCommand(int argc, char** argv);
int RunInferCommand(int argc, char** argv);
int RunBenchCommand(int argc, char** argv);
int RunDetectCommand(int argc, char** argv);
int RunPackModelCommand(int argc, char** argv);

}  // namespace tripose
