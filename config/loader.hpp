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

/// Parses and validates `text`; `source` names it in messages (a file name).
LoadResult load_config_text(const std::string& text, const std::string& source = "<config>");
/// Reads the file at `path`; a missing or unreadable file is reported as an error, not thrown.
LoadResult load_config_file(const std::string& path);

/// "file:12: lidar.units[1].port: found 'abc', expected an integer in 1..65535"
std::string format_error(const ConfigError& error, const std::string& source);
std::string format_errors(const std::vector<ConfigError>& errors, const std::string& source);

/// The resolved configuration as YAML (every key, defaults included, with its description).
/// Loading this text again gives the same Config.
std::string dump_config(const Config& config);

}  // namespace rhpos::config
