#include "tripose/pipeline/command.h"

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

}  // namespace tripose
