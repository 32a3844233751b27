// tripose: one program, a table of commands (COLMAP exe/colmap.cc style).
//
// Built twice: `tripose` (TRIPOSE_CLI_LEARN undefined) has every command but
// those that need LibTorch or OpenCV's video and image I/O (render), and runs
// `tripose-learn` from its own folder for those; `tripose-learn`
// (TRIPOSE_CLI_LEARN=1) has them all. So `tripose --help`, `import`,
// `export`, `eval`, `calibrate`... never load LibTorch or OpenCV (and the
// hundreds of codec libraries OpenCV's video I/O pulls in).
#include <limits.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

#include "tripose/cli/commands.h"
#include "tripose/core/fs.h"
#ifdef TRIPOSE_CLI_LEARN
#include "tripose/learn/threading.h"
#endif

namespace {

using CommandFn = int (*)(int argc, char** argv);

struct Command {
  const char* name;
  const char* summary;
  CommandFn fn;  // null: in tripose-learn
};

#ifdef TRIPOSE_CLI_LEARN
#define TRIPOSE_LEARN_FN(f) f
#else
#define TRIPOSE_LEARN_FN(f) nullptr
#endif

// Whether demo needs LibTorch follows the build: with the learning layer its
// steps 4-6 train and infer.
#ifdef TRIPOSE_WITH_LEARNING
#define TRIPOSE_DEMO_FN TRIPOSE_LEARN_FN(tripose::RunDemoCommand)
#else
#define TRIPOSE_DEMO_FN tripose::RunDemoCommand
#endif

// render (OpenCV video I/O) lives in tripose-learn when there is one.
#ifdef TRIPOSE_WITH_LEARNING
#define TRIPOSE_RENDER_FN TRIPOSE_LEARN_FN(tripose::RunRenderCommand)
#else
#define TRIPOSE_RENDER_FN tripose::RunRenderCommand
#endif

const std::vector<Command>& Commands() {
  static const std::vector<Command> table = {
      {"bench", "benchmarks: `bench lifter` (training / inference throughput)",
       TRIPOSE_LEARN_FN(tripose::RunBenchCommand)},
      {"calibrate", "self-calibrate a rig from 2D keypoints", tripose::RunCalibrateCommand},
      {"detect", "2D poses from the cameras' videos (built-in MoveNet) into a capture",
       TRIPOSE_LEARN_FN(tripose::RunDetectCommand)},
      {"demo", "the whole method on built-in data: synth, calibrate, triangulate, train, infer, eval", TRIPOSE_DEMO_FN},
      {"eval", "score predicted 3D poses (and a rig) against ground truth", tripose::RunEvalCommand},
      {"export", "export 3D poses (CSV, JSON, TRC, BVH) and cameras (Pose2Sim TOML)", tripose::RunExportCommand},
      {"filter", "fill short gaps and low-pass 3D poses (zero-lag Butterworth, as Pose2Sim)", tripose::RunFilterCommand},
      {"import", "import OpenPose / AlphaPose / COCO keypoints into a capture", tripose::RunImportCommand},
      {"infer", "lift a camera's 2D keypoints to root-relative 3D with a trained model",
       TRIPOSE_LEARN_FN(tripose::RunInferCommand)},
      {"merge", "merge captures of several rigs (and their triangulations) into one to train on",
       tripose::RunMergeCommand},
      {"pack-model", "pack a trained lifter's weights and options into one file for inference",
       TRIPOSE_LEARN_FN(tripose::RunPackModelCommand)},
      {"render", "draw keypoints and 3D skeletons to video, PNG stills and an HTML viewer", TRIPOSE_RENDER_FN},
      {"session", "a Pose2Sim-like project folder: import, calibrate pooled, triangulate, filter, export per trial",
       tripose::RunSessionCommand},
      {"synth", "synthesize a capture with ground truth from mocap or built-in motion", tripose::RunSynthCommand},
      {"train", "train a 2D-to-3D lifter (supervised, multi-view weak supervision, up3d)",
       TRIPOSE_LEARN_FN(tripose::RunTrainCommand)},
      {"triangulate", "3D poses of every frame (self-calibrates without --cameras)", tripose::RunTriangulateCommand},
  };
  return table;
}

bool Learns(const Command& c) {
#ifndef TRIPOSE_WITH_LEARNING
  // A build without LibTorch: train, infer and bench are not there at all.
  (void)c;
  return false;
#else
  const std::string n = c.name;
  return n == "train" || n == "infer" || n == "bench" || n == "demo" || n == "detect" || n == "pack-model" ||
         n == "render";
#endif
}

void PrintUsage(std::ostream& os) {
  os << "TriPose: weakly-supervised 3D human pose from uncalibrated multi-view video.\n\n"
        "Usage: tripose <command> [flags]     (tripose <command> --help for its flags)\n\n"
        "Commands:\n";
  for (const Command& c : Commands()) {
#ifndef TRIPOSE_WITH_LEARNING
    const std::string n = c.name;
    if (n == "train" || n == "infer" || n == "bench" || n == "detect" || n == "pack-model") continue;
#endif
    os << "  " << c.name;
    for (size_t i = std::strlen(c.name); i < 14; ++i) os << ' ';
    os << c.summary << "\n";
  }
  os << "\nConventions: [R|t] maps world to camera (cam_from_world), translations in metres;\n"
        "poses use the Human3.6M 17-joint skeleton. Docs: docs/ in the source tree.\n";
}

// Runs tripose-learn (beside this program) with the same arguments.
int RunLearnProgram(char** argv) {
  const std::string learn = tripose::JoinPath(tripose::ExecutableDir(), "tripose-learn");
  argv[0] = const_cast<char*>(learn.c_str());
  ::execv(learn.c_str(), argv);
  std::cerr << "tripose " << argv[1] << ": error: cannot run " << learn << " (" << std::strerror(errno)
            << "): the learning commands and render live in tripose-learn, which is built with LibTorch "
               "(TRIPOSE_WITH_TORCH=ON) and installed beside tripose\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
#ifdef TRIPOSE_CLI_LEARN
  tripose::KeepLargeAllocations();  // training and inference reuse their large tensors' memory
#endif
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h") || !std::strcmp(argv[1], "help")) {
    PrintUsage(std::cout);
    return argc < 2 ? 2 : 0;
  }
  if (!std::strcmp(argv[1], "--version")) {
    std::cout << "tripose 0.1.0\n";
    return 0;
  }
  for (const Command& c : Commands()) {
    if (c.name != std::string(argv[1])) continue;
    if (c.fn == nullptr) {
      if (Learns(c)) return RunLearnProgram(argv);
      break;
    }
    return c.fn(argc - 1, argv + 1);
  }
  std::cerr << "tripose: unknown command '" << argv[1] << "'\n\n";
  PrintUsage(std::cerr);
  return 2;
}
