#pragma once
// Runs a program of the build as a user would, capturing its exit code, stdout and stderr.

#include <string>

namespace rhpos::test {

struct ToolRun {
  int code = -1;
  std::string out, err;
};

/// `program` is relative to the build folder ("tools/rhpos"); `args` is passed to the shell as is.
ToolRun run_program(const std::string& program, const std::string& args);
inline ToolRun run_rhpos(const std::string& args) { return run_program("tools/rhpos", args); }

std::string slurp(const std::string& path);

}  // namespace rhpos::test
