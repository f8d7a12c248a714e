#include <algorithm>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "rhpos_version.hpp"
#include "tools/rhpos/command.hpp"

namespace rhpos::tool {

std::vector<Command>& commands() {
  static std::vector<Command> all;
  return all;
}

Args Args::parse(const std::vector<std::string>& args, const std::vector<std::string>& flags) {
  Args out;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a.size() > 2 && a.rfind("--", 0) == 0) {
      std::string name = a.substr(2), value;
      const auto eq = name.find('=');
      if (eq != std::string::npos) {
        value = name.substr(eq + 1);
        name = name.substr(0, eq);
      } else if (std::find(flags.begin(), flags.end(), name) == flags.end()) {
        if (i + 1 >= args.size()) {
          out.error = "option --" + name + " needs a value";
          return out;
        }
        value = args[++i];
      }
      out.options.emplace_back(name, value);
    } else {
      out.positional.push_back(a);
    }
  }
  return out;
}

bool parse_pipeline_modes(const Args& args, const char* command, std::optional<fusion::FilterMode>& mode,
                          std::optional<perception::PerceptionMode>& perception_mode) {
  if (args.has("mode")) {
    const std::string m = args.get("mode");
    if (m == "paper") mode = fusion::FilterMode::kPaper;
    else if (m == "full") mode = fusion::FilterMode::kFull;
    else if (m == "strapdown") mode = fusion::FilterMode::kStrapdown;
    else {
      std::fprintf(stderr, "rhpos %s: --mode '%s' unknown, expected paper, full or strapdown\n", command, m.c_str());
      return false;
    }
  }
  if (args.has("perception")) {
    const std::string m = args.get("perception");
    if (m == "paper") perception_mode = perception::PerceptionMode::kPaper;
    else if (m == "refined") perception_mode = perception::PerceptionMode::kRefined;
    else {
      std::fprintf(stderr, "rhpos %s: --perception '%s' unknown, expected paper or refined\n", command, m.c_str());
      return false;
    }
  }
  return true;
}

bool Args::has(const std::string& name) const {
  return std::any_of(options.begin(), options.end(), [&](const auto& o) { return o.first == name; });
}

std::string Args::get(const std::string& name, const std::string& fallback) const {
  for (const auto& o : options)
    if (o.first == name) return o.second;
  return fallback;
}

std::vector<std::string> Args::unknown(const std::vector<std::string>& known) const {
  std::vector<std::string> out;
  for (const auto& o : options)
    if (std::find(known.begin(), known.end(), o.first) == known.end()) out.push_back(o.first);
  return out;
}

}  // namespace rhpos::tool

namespace {
void usage(FILE* to) {
  std::fprintf(to, "usage: rhpos SUBCOMMAND [ARGS]   (rhpos --version, rhpos --help)\n\nsubcommands:\n");
  auto cmds = rhpos::tool::commands();
  std::sort(cmds.begin(), cmds.end(), [](const auto& a, const auto& b) { return std::string(a.name) < b.name; });
  for (const auto& c : cmds) {
    // The summary's first line; the rest (option details) is for 'rhpos SUBCOMMAND --help'.
    const std::string summary = c.summary;
    std::fprintf(to, "  %-60s %s\n", c.usage, summary.substr(0, summary.find('\n')).c_str());
  }
  std::fprintf(to, "\n'rhpos SUBCOMMAND --help' shows a subcommand's usage.\n");
}
}  // namespace

int main(int argc, char** argv) {
  using namespace rhpos::tool;
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    usage(argc < 2 ? stderr : stdout);
    return argc < 2 ? kExitUsage : kExitOk;
  }
  if (std::string(argv[1]) == "--version") {
    std::printf("rhpos %s\n", RHPOS_VERSION);
    return kExitOk;
  }
  const std::string name = argv[1];
  for (const auto& c : commands()) {
    if (name != c.name) continue;
    std::vector<std::string> args(argv + 2, argv + argc);
    if (std::find(args.begin(), args.end(), "--help") != args.end()) {
      std::printf("usage: rhpos %s\n%s\n", c.usage, c.summary);
      return kExitOk;
    }
    try {
      return c.run(args);
    } catch (const std::exception& e) {
      // A last line of defence: user errors are reported by the subcommands themselves.
      std::fprintf(stderr, "rhpos %s: %s\n", c.name, e.what());
      return kExitUserError;
    }
  }
  std::fprintf(stderr, "rhpos: unknown subcommand '%s'\n\n", name.c_str());
  usage(stderr);
  return kExitUsage;
}
