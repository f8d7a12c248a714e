#pragma once
/// Subcommands of the rhpos tool register themselves here, one file each (cmd_*.cpp). Each declares
/// one option table (cli::Spec); main.cpp parses the arguments against it and prints its --help, so
/// a subcommand's run() sees only arguments its table allows.

#include <optional>
#include <string>
#include <vector>

#include "fusion/filter_params.hpp"
#include "perception/target_params.hpp"
#include "tools/cli/options.hpp"
#include "tools/cli/progress.hpp"

namespace rhpos::tool {

struct Command {
  std::string name;  ///< the subcommand: "replay"
  cli::Spec spec;    ///< its program is "rhpos NAME"
  int (*run)(const cli::Parsed& args);  ///< returns the exit code
};

std::vector<Command>& commands();

struct Registration {
  Registration(std::string name, cli::Spec spec, int (*run)(const cli::Parsed&)) {
    spec.program = "rhpos " + name;
    commands().push_back({std::move(name), std::move(spec), run});
  }
};

/// Exit codes (docs/cli.md): 0 success, 1 a user error with a message, 2 usage.
constexpr int kExitOk = 0;
constexpr int kExitUserError = 1;
constexpr int kExitUsage = 2;

/// --quiet, the same on every subcommand that shows progress.
cli::Option quiet_option();
/// --mode and --perception of the commands that run the pipeline.
std::vector<cli::Option> pipeline_mode_options();

/// --mode (paper, full, strapdown) and --perception (paper, refined) into `mode` and `perception`
/// when given; false with the message printed (as `command`) for an unknown value, a usage error.
bool parse_pipeline_modes(const cli::Parsed& args, const char* command, std::optional<fusion::FilterMode>& mode,
                          std::optional<perception::PerceptionMode>& perception_mode);

}  // namespace rhpos::tool
