#pragma once
/// Subcommands of the rhpos tool register themselves here, one file each (cmd_*.cpp).

#include <optional>
#include <string>
#include <vector>

#include "fusion/filter_params.hpp"
#include "perception/target_params.hpp"

namespace rhpos::tool {

struct Command {
  const char* name;
  const char* usage;    ///< one line: "decode PCAP [--profile gu16|vlp16] ..."
  const char* summary;  ///< one line: what it does
  int (*run)(const std::vector<std::string>& args);  ///< args after the subcommand; returns the exit code
};

std::vector<Command>& commands();

struct Registration {
  explicit Registration(Command c) { commands().push_back(c); }
};

/// Exit codes (docs/cli.md): 0 success, 1 a user error with a message, 2 usage.
constexpr int kExitOk = 0;
constexpr int kExitUserError = 1;
constexpr int kExitUsage = 2;

/// Minimal option parsing shared by the subcommands: --name VALUE and --flag, positionals in order.
struct Args {
  std::vector<std::string> positional;
  std::vector<std::pair<std::string, std::string>> options;  ///< name without dashes, value ("" for flags)
  std::string error;  ///< non-empty when parsing failed

  /// `flags` lists the options that take no value.
  static Args parse(const std::vector<std::string>& args, const std::vector<std::string>& flags = {});
  bool has(const std::string& name) const;
  std::string get(const std::string& name, const std::string& fallback = "") const;
  /// The names given that are not in `known`: callers reject them as usage errors.
  std::vector<std::string> unknown(const std::vector<std::string>& known) const;
};

/// --mode (paper, full, strapdown) and --perception (paper, refined) of the commands that run the
/// pipeline, into `mode` and `perception` when given; false with the message printed (as `command`)
/// for an unknown value, which is a usage error.
bool parse_pipeline_modes(const Args& args, const char* command, std::optional<fusion::FilterMode>& mode,
                          std::optional<perception::PerceptionMode>& perception_mode);

}  // namespace rhpos::tool
