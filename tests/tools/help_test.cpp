// rhpos and rhposd help and usage errors as a newcomer meets them: the list of subcommands equals
// README's and docs/cli.md's tables; every subcommand's --help shows each option with its default,
// and each option it shows is one the parser takes; an unknown option names itself and --help.

#include <gtest/gtest.h>

#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "tool_run.hpp"

namespace rhpos::test {
namespace {

/// The subcommands `rhpos --help` lists: the first word of each line of its "subcommands:" block.
std::set<std::string> listed_subcommands() {
  const ToolRun r = run_rhpos("--help");
  EXPECT_EQ(r.code, 0) << r.err;
  std::set<std::string> out;
  std::istringstream in(r.out);
  std::string line;
  bool in_list = false;
  while (std::getline(in, line)) {
    if (line == "subcommands:") {
      in_list = true;
      continue;
    }
    if (in_list && line.empty()) break;
    if (in_list) {
      std::istringstream words(line);
      std::string w;
      words >> w;
      out.insert(w);
    }
  }
  return out;
}

/// `rhpos WORD` in the first cell of the rows of the first table after `heading` in a Markdown file;
/// `bare`: the table names subcommands without the program (`WORD ARGS`).
std::set<std::string> table_subcommands(const std::string& path, const std::string& heading, bool bare) {
  const std::string text = slurp(path);
  const auto start = text.find(heading);
  EXPECT_NE(start, std::string::npos) << heading << " not in " << path;
  std::set<std::string> out;
  std::istringstream in(text.substr(start + heading.size()));
  std::string line;
  bool in_table = false;
  const std::regex word("`rhpos ([a-z][a-z-]*)");
  const std::regex bare_first("^\\| `([a-z][a-z-]*)[ `]");
  while (std::getline(in, line)) {
    if (line.rfind("|", 0) != 0) {
      if (in_table) break;
      continue;
    }
    in_table = true;
    const std::string first = line.substr(0, line.find('|', 1) + 1);
    for (std::sregex_iterator it(first.begin(), first.end(), word), end; it != end; ++it) out.insert((*it)[1]);
    std::smatch m;
    if (bare && std::regex_search(first, m, bare_first)) out.insert(m[1]);
  }
  out.erase("--version");
  return out;
}

struct HelpOption {
  std::string name, arg, text;
  bool flag = false;
};

/// The options block of a subcommand's help: "  --name ARG   text (default: X)" lines, continuations joined.
std::vector<HelpOption> help_options(const std::string& help) {
  std::vector<HelpOption> out;
  std::istringstream in(help);
  std::string line;
  bool in_options = false;
  const std::regex head("^  --([a-z][a-z-]*)( ([A-Z_=]+))?\\s{2,}(.*)$");
  while (std::getline(in, line)) {
    if (line == "options:") {
      in_options = true;
      continue;
    }
    if (!in_options) continue;
    if (line.empty() || line.rfind("  --help, -h", 0) == 0) break;
    std::smatch m;
    if (std::regex_match(line, m, head)) {
      out.push_back({m[1], m[3], m[4], !m[2].matched});
    } else if (!out.empty()) {
      out.back().text.append(" ").append(line, line.find_first_not_of(' '));
    }
  }
  return out;
}

TEST(CliHelp, SubcommandsAreTheReadmeAndCliMdTables) {
  const std::set<std::string> listed = listed_subcommands();
  ASSERT_GE(listed.size(), 10u);
  EXPECT_EQ(table_subcommands(std::string(RHPOS_SOURCE_DIR) + "/README.md", "## Command line\n", false), listed);
  EXPECT_EQ(table_subcommands(std::string(RHPOS_SOURCE_DIR) + "/docs/cli.md", "## rhpos\n", true), listed);
  EXPECT_EQ(run_rhpos("help").out, run_rhpos("--help").out);
}

TEST(CliHelp, EverySubcommandShowsEveryOptionWithItsDefault) {
  for (const std::string& sub : listed_subcommands()) {
    for (const char* ask : {"--help", "-h"}) {
      const ToolRun r = run_rhpos(sub + " " + ask);
      ASSERT_EQ(r.code, 0) << sub << " " << ask << ": " << r.err;
      EXPECT_EQ(r.out.rfind("usage: rhpos " + sub, 0), 0u) << r.out;
      EXPECT_NE(r.out.find("\nexample"), std::string::npos) << sub << " has no example:\n" << r.out;
    }
    const std::string help = run_rhpos(sub + " --help").out;
    EXPECT_EQ(run_rhpos("help " + sub).out, help);
    const auto options = help_options(help);
    EXPECT_FALSE(options.empty()) << sub << ":\n" << help;
    for (const auto& o : options) {
      const bool has_default = o.text.find("(default: ") != std::string::npos || o.text.find("(required)") != std::string::npos;
      EXPECT_TRUE(has_default) << "rhpos " << sub << " --" << o.name << " shows no default: " << o.text;
      // In the usage line too, and the parser knows it: given with three stray arguments, the
      // complaint is about the arguments, never about the option.
      EXPECT_NE(help.find("--" + o.name + (o.flag ? "" : " " + o.arg)), std::string::npos);
      const ToolRun r = run_rhpos(sub + " --" + o.name + (o.flag ? "" : " x") + " stray1 stray2 stray3");
      EXPECT_EQ(r.code, 2) << sub << " --" << o.name << ": " << r.err;
      EXPECT_EQ(r.err.find("unknown option"), std::string::npos) << sub << " --" << o.name << ": " << r.err;
    }
  }
}

TEST(CliHelp, DefaultsShownAreTheOnesOfTheCode) {
  // Spot checks of defaults whose value the code takes from the table.
  const std::vector<std::pair<std::string, std::string>> expected = {
      {"sweep", "(default: sweep)"},          {"sweep", "first seed (default: 1)"},
      {"decode", "gu16 or vlp16 (default: gu16)"}, {"can-decode", "(default: 0x300)"},
      {"bench-latency", "(default: 1000)"},   {"inspect", "(default: 0.06)"},
      {"ins-decode", "(default: all)"},       {"record", "(default: /etc/rhpos/rhposd.yaml)"},
      {"replay", "(required)"},               {"simulate", "(default: 1)"}};
  for (const auto& [sub, text] : expected) {
    const std::string help = run_rhpos(sub + " --help").out;
    std::string joined;  // wrapped lines joined, as one reads them
    for (const auto& o : help_options(help)) joined += o.text + "\n";
    EXPECT_NE(joined.find(text), std::string::npos) << sub << ": " << text << " not in\n" << joined;
  }
}

TEST(CliHelp, UnknownOptionNamesItAndPointsToHelp) {
  for (const std::string& sub : listed_subcommands()) {
    const ToolRun r = run_rhpos(sub + " --no-such-option");
    EXPECT_EQ(r.code, 2) << sub;
    EXPECT_NE(r.err.find("rhpos " + sub + ": unknown option --no-such-option"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("'rhpos " + sub + " --help'"), std::string::npos) << r.err;
  }
  const ToolRun r = run_rhpos("no-such-subcommand");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("unknown subcommand 'no-such-subcommand'"), std::string::npos) << r.err;
}

TEST(CliHelp, RhposdHelpAndErrors) {
  ToolRun r = run_program("daemon/rhposd", "--help");
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* text : {"usage: rhposd --config FILE", "SIGHUP"})
    EXPECT_NE(r.out.find(text), std::string::npos) << text << " not in\n" << r.out;
  std::set<std::string> names;
  for (const auto& o : help_options(r.out)) {
    names.insert(o.name);
    EXPECT_TRUE(o.text.find("(default: ") != std::string::npos || o.text.find("(required)") != std::string::npos)
        << o.name;
    if (o.name == "log-level") {
      EXPECT_NE(o.text.find("(default: the configuration's logging.level)"), std::string::npos) << o.text;
    }
  }
  EXPECT_EQ(names, (std::set<std::string>{"config", "check", "log-level", "run-for", "version"}));
  r = run_program("daemon/rhposd", "--config x.yaml --colour red");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("rhposd: unknown option --colour"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("'rhposd --help'"), std::string::npos) << r.err;
  r = run_program("daemon/rhposd", "");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--config FILE is required"), std::string::npos) << r.err;
  r = run_program("daemon/rhposd", "--version");
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.out.rfind("rhposd ", 0), 0u) << r.out;
}

}  // namespace
}  // namespace rhpos::test
