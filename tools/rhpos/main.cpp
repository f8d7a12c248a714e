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

cli::Option quiet_option() {
  return {.name = "quiet", .help = "no progress line on stderr (the results and the 'wrote' lines stay)"};
}

std::vector<cli::Option> pipeline_mode_options() {
  return {{.name = "mode", .arg = "M", .help = "fusion mode: paper, full or strapdown",
           .default_text = "the run's config.yaml"},
          {.name = "perception", .arg = "P", .help = "perception mode: paper or refined",
           .default_text = "the run's config.yaml"}};
}

bool parse_pipeline_modes(const cli::Parsed& args, const char* command, std::optional<fusion::FilterMode>& mode,
                          std::optional<perception::PerceptionMode>& perception_mode) {
  // An option's value by the enum's own name table; an unknown one names what is accepted.
  auto parse = [&](const char* option, const auto& names, auto& out) {
    if (!args.has(option)) return true;
    const std::string value = args.get(option);
    for (size_t i = 0; i < names.size(); ++i)
      if (value == names[i]) {
        out = static_cast<typename std::decay_t<decltype(out)>::value_type>(i);
        return true;
      }
    std::string expected;
    for (size_t i = 0; i < names.size(); ++i)
      expected += std::string(i == 0 ? "" : i + 1 == names.size() ? " or " : ", ") + names[i];
    std::fprintf(stderr, "rhpos %s: --%s '%s' unknown, expected %s\n", command, option, value.c_str(), expected.c_str());
    return false;
  };
  return parse("mode", fusion::kFilterModeNames, mode) &&
         parse("perception", perception::kPerceptionModeNames, perception_mode);
}

}  // namespace rhpos::tool

namespace {

using rhpos::tool::Command;

std::vector<const Command*> sorted_commands() {
  std::vector<const Command*> out;
  for (const auto& c : rhpos::tool::commands()) out.push_back(&c);
  std::sort(out.begin(), out.end(), [](const Command* a, const Command* b) { return a->name < b->name; });
  return out;
}

void usage(FILE* to) {
  std::fprintf(to,
               "usage: rhpos SUBCOMMAND [ARGS]   (rhpos --version, rhpos --help, rhpos SUBCOMMAND --help)\n\n"
               "subcommands:\n");
  for (const Command* c : sorted_commands()) std::fprintf(to, "  %-14s %s\n", c->name.c_str(), c->spec.summary.c_str());
  std::fprintf(to, "\n'rhpos SUBCOMMAND --help' (or 'rhpos help SUBCOMMAND') shows its options with their defaults.\n");
}

const Command* find_command(const std::string& name) {
  for (const auto& c : rhpos::tool::commands())
    if (c.name == name) return &c;
  return nullptr;
}

int unknown_subcommand(const std::string& name) {
  std::fprintf(stderr, "rhpos: unknown subcommand '%s'; 'rhpos --help' lists them\n\n", name.c_str());
  usage(stderr);
  return rhpos::tool::kExitUsage;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace rhpos;
  using namespace rhpos::tool;
  if (argc < 2) {
    usage(stderr);
    return kExitUsage;
  }
  const std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    if (name == "help" && argc > 2) {
      const Command* c = find_command(argv[2]);
      if (!c) return unknown_subcommand(argv[2]);
      std::fputs(cli::help_text(c->spec).c_str(), stdout);
      return kExitOk;
    }
    usage(stdout);
    return kExitOk;
  }
  if (name == "--version") {
    std::printf("rhpos %s\n", RHPOS_VERSION);
    return kExitOk;
  }
  const Command* c = find_command(name);
  if (!c) return unknown_subcommand(name);
  cli::Parsed args;
  std::string error;
  switch (cli::parse(c->spec, std::vector<std::string>(argv + 2, argv + argc), args, error)) {
    case cli::Outcome::kHelp:
      std::fputs(cli::help_text(c->spec).c_str(), stdout);
      return kExitOk;
    case cli::Outcome::kUsageError:
      return cli::usage_error(c->spec, error);
    case cli::Outcome::kRun:
      break;
  }
  try {
    return c->run(args);
  } catch (const std::exception& e) {
    // A last line of defence: user errors are reported by the subcommands themselves.
    std::fprintf(stderr, "rhpos %s: %s\n", c->name.c_str(), e.what());
    return kExitUserError;
  }
}
