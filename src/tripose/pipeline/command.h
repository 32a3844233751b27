// The command table of the `tripose` binary. Each command lives in its own
// pipeline/<name>_command.cc, parses and validates its flags with CLI11 in
// RunX(argc, argv), and calls a RunXImpl(options) that has its own test.
// Commands register themselves:
//   TRIPOSE_REGISTER_COMMAND(calibrate, "self-calibrate a rig from 2D keypoints", RunCalibrate);
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace tripose {

using CommandFn = int (*)(int argc, char** argv);

struct CommandInfo {
  std::string name;
  std::string summary;
  CommandFn fn;
};

std::vector<CommandInfo>& CommandRegistry();

struct CommandRegistrar {
  CommandRegistrar(const char* name, const char* summary, CommandFn fn);
};

#define TRIPOSE_REGISTER_COMMAND(name, summary, fn) \
  static ::tripose::CommandRegistrar tripose_register_##name(#name, summary, fn)

// Parses argv with `app` (argv[0] is the command name), adds --config FILE
// (TOML) to every command, and runs `impl`. Returns the exit code: 0 on
// success, 1 on a tripose::Error (printed as one line "tripose <cmd>: error:
// <message>" on stderr), 2 on a command-line error. --help prints every flag
// with its default.
int RunCommand(CLI::App& app, int argc, char** argv, const std::function<void()>& impl);

// Checks a --config file against `app`'s flags before CLI11 reads it
// (io/config_toml.h: keys are the long flag names without "--"; an unknown
// key, a value of the wrong type or invalid TOML is an Error naming it).
void ValidateConfigFile(const CLI::App& app, const std::string& path);

// The resolved configuration of a parsed app as TOML (for writing next to
// outputs; `tripose X --config that.toml` replays it).
std::string ResolvedConfig(const CLI::App& app);

// Parses an --image-size value "WxH" (pixels) into *w, *h; leaves them alone
// when s is empty. Throws with "<command>: --image-size must be WxH ..." .
void ParseImageSizeFlag(const std::string& s, const std::string& command, int* w, int* h);

}  // namespace tripose
