#include "tripose/cli/command.h"

#include <algorithm>
#include <csignal>
#include <map>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <new>
#include <sstream>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/io/config_toml.h"

namespace tripose {

namespace {

// "--config FILE" or "--config=FILE" in argv, else "".
std::string ConfigPathFromArgs(int argc, char** argv) {
  std::string path;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--") break;
    if (a == "--config" && i + 1 < argc)
      path = argv[++i];
    else if (a.rfind("--config=", 0) == 0)
      path = a.substr(9);
  }
  return path;
}

// True when `o` is an output path flag (--out / -o), which must not be empty.
bool IsOutFlag(const CLI::Option* o) {
  for (const std::string& n : o->get_lnames())
    if (n == "out") return true;
  return false;
}

}  // namespace

void ValidateConfigFile(const CLI::App& app, const std::string& path) {
  std::vector<ConfigKey> keys;
  for (const CLI::Option* o : app.get_options()) {
    if (!o->get_configurable()) continue;
    ConfigKey k;
    k.list = o->get_items_expected_max() > 1;
    if (o->get_expected_min() == 0 || o->get_type_size() == 0) {  // a switch (add_flag)
      k.kind = ConfigKey::Kind::kSwitch;
    } else {
      std::string type = o->get_type_name();
      const size_t cut = type.find_first_of(": ");
      if (cut != std::string::npos) type = type.substr(0, cut);
      if (type == "INT")
        k.kind = ConfigKey::Kind::kInteger;
      else if (type == "UINT")
        k.kind = ConfigKey::Kind::kUnsigned;
      else if (type == "FLOAT" || type == "NUMBER")
        k.kind = ConfigKey::Kind::kReal;
      else if (type == "BOOLEAN")
        k.kind = ConfigKey::Kind::kSwitch;
      else
        k.kind = ConfigKey::Kind::kText;
    }
    for (const std::string& n : o->get_lnames()) {
      if (n == "help" || n == "config") continue;
      k.name = n;
      keys.push_back(k);
    }
  }
  ValidateConfigToml(ReadFile(path, int64_t{16} << 20), path, keys,
                     "`tripose " + app.get_name() + " --help` lists the flags");
}

int RunCommand(CLI::App& app, int argc, char** argv, const std::function<void()>& impl) {
  // A file-size limit (ulimit -f) must make a write fail with EFBIG and a
  // message, not kill the process with SIGXFSZ.
  std::signal(SIGXFSZ, SIG_IGN);
  app.set_config("--config", "",
                 "read flags from a TOML file (keys are the long flag names without '--'; flags "
                 "given on the command line win; an unknown key or a value of the wrong type is an "
                 "error)");
  app.get_formatter()->column_width(34);
  const std::string config = ConfigPathFromArgs(argc, argv);
  if (!config.empty()) {
    try {
      ValidateConfigFile(app, config);
    } catch (const Error& e) {
      std::cerr << "tripose " << app.get_name() << ": error: --config " << e.what() << std::endl;
      return 2;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  for (const CLI::Option* o : app.get_options()) {
    if (!IsOutFlag(o) || o->count() == 0) continue;
    for (const std::string& r : o->results())
      if (r.empty()) {
        std::cerr << "tripose " << app.get_name() << ": error: " << o->get_name() << " must not be empty (give a path)"
                  << std::endl;
        return 2;
      }
  }
  try {
    impl();
  } catch (const Error& e) {
    std::cerr << "tripose " << app.get_name() << ": error: " << e.what() << std::endl;
    return 1;
  } catch (const std::bad_alloc&) {
    std::cerr << "tripose " << app.get_name()
              << ": error: out of memory: the input needs more memory than this machine has (split it into "
                 "smaller captures or sequences)"
              << std::endl;
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "tripose " << app.get_name() << ": error: " << e.what() << std::endl;
    return 1;
  }
  return 0;
}

std::string ResolvedConfig(const CLI::App& app) {
  // CLI11 writes an unset repeatable flag, and an unset option without a
  // default (--subject-height), as `name=""`, which reads back as one empty
  // value (not a number); such lines are left out so that the file replays.
  std::istringstream in(app.config_to_str(true, false));
  std::string out, line;
  while (std::getline(in, line)) {
    const size_t eq = line.find('=');
    // Positionals (CAPTURE) belong to the command line, not to the flags a
    // --config file holds (the reader refuses them as unknown keys).
    if (eq != std::string::npos) {
      const CLI::Option* p = app.get_option_no_throw(line.substr(0, eq));
      if (p && !p->nonpositional()) continue;
    }
    if (eq != std::string::npos && line.compare(eq, std::string::npos, "=\"\"") == 0) {
      const CLI::Option* o = app.get_option_no_throw("--" + line.substr(0, eq));
      if (o && (o->get_items_expected_max() > 1 || (o->count() == 0 && o->get_default_str().empty()))) continue;
    }
    out += line + "\n";
  }
  return out;
}

void ParseImageSizeFlag(const std::string& s, const std::string& command, int* w, int* h) {
  if (s.empty()) return;
  int a = 0, b = 0;
  char x = 0, extra = 0;
  const int got = std::sscanf(s.c_str(), "%d%c%d%c", &a, &x, &b, &extra);
  TRIPOSE_CHECK(got == 3 && (x == 'x' || x == 'X') && a > 0 && b > 0,
                command << ": --image-size must be WxH in pixels (e.g. 1920x1080), got '" << s << "'");
  *w = a;
  *h = b;
}

}  // namespace tripose
