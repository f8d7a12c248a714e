#pragma once
/// Reads a YAML configuration into config::Config, validating every field.
/// All errors of a file are collected; each names the YAML path and line, what was found and
/// what was expected. Unknown keys are errors, so a typo is never silently ignored.

#include <string>
#include <vector>

#include "config/config.hpp"

namespace rhpos::config {

struct ConfigError {
  std::string path;      ///< YAML path, e.g. lidar.units[1].port
  int line = 0;          ///< 1-based line in the file, 0 when unknown
  std::string found;
  std::string expected;
};

struct LoadResult {
  Config config;
  std::vector<ConfigError> errors;
  bool ok() const { return errors.empty(); }
};

/// What a configuration may hold, enforced while it is read and before any of it is kept: a
/// configuration is about 10 kB, so anything near these is a mistake or an attack, not a machine.
struct InputLimits {
  static constexpr size_t kMaxBytes = 1 << 20;      ///< the file (1 MiB)
  static constexpr size_t kMaxListEntries = 256;    ///< any one list; the schema's longest take 256 (the design's elements and points)
  static constexpr size_t kMaxMapKeys = 256;        ///< any one map; the largest section has about 40 keys
  static constexpr size_t kMaxDepth = 16;           ///< nesting of maps and lists; the schema's deepest is 5
  static constexpr size_t kMaxNodes = 20000;        ///< values in the whole file; the example rig has about 400
};

/// Parses and validates `text`; `source` names it in messages (a file name). Never throws: a
/// syntax error, a limit of InputLimits passed or memory running out is an error of the result.
LoadResult load_config_text(const std::string& text, const std::string& source = "<config>");
/// Reads the file at `path`, at most InputLimits::kMaxBytes of it; a missing, unreadable or larger
/// file is reported as an error, not thrown.
LoadResult load_config_file(const std::string& path);

/// "file:12: lidar.units[1].port: found 'abc', expected an integer in 1..65535"
std::string format_error(const ConfigError& error, const std::string& source);
std::string format_errors(const std::vector<ConfigError>& errors, const std::string& source);

/// The resolved configuration as YAML (every key, defaults included, with its description).
/// Loading this text again gives the same Config.
std::string dump_config(const Config& config);

}  // namespace rhpos::config
