#include "tripose/pipeline/command.h"

#include <cstdio>
#include <iostream>

#include "tripose/core/error.h"

namespace tripose {

std::vector<CommandInfo>& CommandRegistry() {
  static std::vector<CommandInfo> registry;
  return registry;
}

CommandRegistrar::CommandRegistrar(const char* name, const char* summary, CommandFn fn) {
  CommandRegistry().push_back({name, summary, fn});
}

int RunCommand(CLI::App& app, int argc, char** argv, const std::function<void()>& impl) {
  app.set_config("--config", "", "read flags from a TOML file (flags given on the command line win)");
  app.get_formatter()->column_width(34);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    impl();
  } catch (const Error& e) {
    std::cerr << "tripose " << app.get_name() << ": error: " << e.what() << std::endl;
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "tripose " << app.get_name() << ": error: " << e.what() << std::endl;
    return 1;
  }
  return 0;
}

std::string ResolvedConfig(const CLI::App& app) { return app.config_to_str(true, false); }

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
