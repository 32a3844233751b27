// What every command of the `tripose` binary shares: CLI11 parsing with
// --config, the one-line error contract and the resolved configuration.
// Each command lives in cli/<name>_command.cc, parses and validates its
// flags in Run<Name>Command(argc, argv) (cli/commands.h) and calls a
// pipeline RunXImpl(options) that has its own test; the table is in main.cc.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace tripose {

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
