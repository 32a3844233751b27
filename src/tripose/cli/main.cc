// tripose: one binary, a table of commands (pipeline/command.h).
#include <algorithm>
#include <cstring>
#include <iostream>

#include "tripose/pipeline/command.h"

namespace {

void PrintUsage(std::ostream& os) {
  auto cmds = tripose::CommandRegistry();
  std::sort(cmds.begin(), cmds.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  os << "TriPose: weakly-supervised 3D human pose from uncalibrated multi-view video.\n\n"
        "Usage: tripose <command> [flags]     (tripose <command> --help for its flags)\n\n"
        "Commands:\n";
  for (const auto& c : cmds) {
    os << "  " << c.name;
    for (size_t i = c.name.size(); i < 14; ++i) os << ' ';
    os << c.summary << "\n";
  }
  os << "\nConventions: [R|t] maps world to camera (cam_from_world), translations in metres;\n"
        "poses use the Human3.6M 17-joint skeleton. Docs: docs/ in the source tree.\n";
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h") || !std::strcmp(argv[1], "help")) {
    PrintUsage(std::cout);
    return argc < 2 ? 2 : 0;
  }
  if (!std::strcmp(argv[1], "--version")) {
    std::cout << "tripose 0.1.0\n";
    return 0;
  }
  for (const auto& c : tripose::CommandRegistry())
    if (c.name == argv[1]) return c.fn(argc - 1, argv + 1);
  std::cerr << "tripose: unknown command '" << argv[1] << "'\n\n";
  PrintUsage(std::cerr);
  return 2;
}
