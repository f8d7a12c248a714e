#include "tool_run.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>

namespace rhpos::test {

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

ToolRun run_program(const std::string& program, const std::string& args) {
  static int n = 0;
  const std::string base = (std::filesystem::temp_directory_path() /
                            ("rhpos-cli-test-" + std::to_string(getpid()) + "-" + std::to_string(n++)))
                               .string();
  const std::string cmd = "cd " + std::string(RHPOS_SOURCE_DIR) + " && " + std::string(RHPOS_BINARY_DIR) + "/" +
                          program + " " + args + " >" + base + ".out 2>" + base + ".err </dev/null";
  const int status = std::system(cmd.c_str());
  ToolRun r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(base + ".out");
  r.err = slurp(base + ".err");
  std::remove((base + ".out").c_str());
  std::remove((base + ".err").c_str());
  return r;
}

}  // namespace rhpos::test
