// A short simulated run through rhpos simulate, replay and evaluate as a user runs them: the "wrote"
// lines name exactly the files each created, --quiet silences the progress, what progress there is
// on a non-terminal is plain lines, and the CSV files replay writes carry exactly the columns
// docs/formats.md documents (and rhpos replay --help prints).

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "tool_run.hpp"

namespace rhpos::test {
namespace {

namespace fs = std::filesystem;

std::set<std::string> wrote_paths(const std::string& out) {
  std::set<std::string> paths;
  std::istringstream in(out);
  std::string line;
  const std::regex wrote("^wrote (.+) \\(([0-9.]+ (rows?|lines?|bytes|kB|MB))\\)$");
  while (std::getline(in, line)) {
    std::smatch m;
    if (line.rfind("wrote ", 0) == 0) {
      EXPECT_TRUE(std::regex_match(line, m, wrote)) << "malformed: " << line;
      paths.insert(fs::path(m[1].str()).lexically_normal().string());
    }
  }
  return paths;
}

std::set<std::string> listing(const fs::path& dir) {
  std::set<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.insert(e.path().lexically_normal().string());
  return out;
}

/// Every stderr line is a progress line of `label` (plain, since stderr is a file here).
void expect_only_progress(const std::string& err, const std::string& label) {
  std::istringstream in(err);
  std::string line;
  const std::regex progress("^" + label + ": [0-9.]+ / [0-9.]+ [a-z ]+ \\([0-9]+ %\\)$");
  while (std::getline(in, line)) EXPECT_TRUE(std::regex_match(line, progress)) << "not a progress line: " << line;
  EXPECT_EQ(err.find('\r'), std::string::npos);
}

struct DocFile {
  std::string name;
  std::vector<std::pair<std::string, std::string>> columns;  ///< name, unit
};

/// The files and columns of docs/formats.md's section on what replay writes.
std::vector<DocFile> documented_replay_files() {
  const std::string text = slurp(std::string(RHPOS_SOURCE_DIR) + "/docs/formats.md");
  const auto start = text.find("## What `rhpos replay` writes");
  EXPECT_NE(start, std::string::npos);
  std::vector<DocFile> files;
  std::istringstream in(text.substr(start));
  std::string line;
  std::getline(in, line);
  const std::regex file("^### `([a-z_]+\\.[a-z]+)`$");
  const std::regex row("^\\| `([a-z_]+)` \\| ([^|]+) \\| .*\\|$");
  while (std::getline(in, line)) {
    if (line.rfind("## ", 0) == 0) break;
    std::smatch m;
    if (std::regex_match(line, m, file)) files.push_back({m[1], {}});
    else if (std::regex_match(line, m, row) && !files.empty()) {
      std::string unit = m[2];
      unit.erase(unit.find_last_not_of(' ') + 1);
      files.back().columns.emplace_back(m[1], unit);
    }
  }
  return files;
}

class CliRun : public ::testing::Test {
 protected:
  static fs::path dir() { return fs::path(RHPOS_BINARY_DIR) / "cli_run_test"; }
  static fs::path run() { return dir() / "run"; }
  static fs::path rep() { return dir() / "replay"; }
  static ToolRun& simulated() { static ToolRun r; return r; }
  static ToolRun& replayed() { static ToolRun r; return r; }

  static void SetUpTestSuite() {
    fs::remove_all(dir());
    fs::create_directories(dir());
    simulated() = run_rhpos("simulate s-curve --seed 3 --duration 8 --out " + run().string());
    replayed() = run_rhpos("replay " + run().string() + " --out " + rep().string());
  }
};

TEST_F(CliRun, SimulateWroteLinesAreTheRunFolder) {
  ASSERT_EQ(simulated().code, 0) << simulated().err;
  EXPECT_EQ(wrote_paths(simulated().out), listing(run())) << simulated().out;
  EXPECT_NE(simulated().out.find("run folder: "), std::string::npos) << "the summary stays on stdout";
  expect_only_progress(simulated().err, "simulate");
}

TEST_F(CliRun, ReplayWroteLinesAreTheReplayFolder) {
  ASSERT_EQ(replayed().code, 0) << replayed().err;
  EXPECT_EQ(wrote_paths(replayed().out), listing(rep())) << replayed().out;
  EXPECT_EQ(replayed().out.rfind("replay " + run().string() + " (mode ", 0), 0u) << replayed().out;
  expect_only_progress(replayed().err, "replay");
}

TEST_F(CliRun, ReplayColumnsAreTheDocumentedOnes) {
  ASSERT_EQ(replayed().code, 0) << replayed().err;
  const auto docs = documented_replay_files();
  std::set<std::string> documented;
  for (const auto& f : docs) documented.insert((rep() / f.name).lexically_normal().string());
  EXPECT_EQ(documented, listing(rep())) << "docs/formats.md lists other files than replay writes";
  const std::string help = run_rhpos("replay --help").out;
  for (const auto& f : docs) {
    EXPECT_NE(help.find("  " + f.name + ": "), std::string::npos) << f.name << " not in rhpos replay --help";
    if (f.name.size() < 4 || f.name.substr(f.name.size() - 4) != ".csv") continue;
    EXPECT_FALSE(f.columns.empty()) << f.name;
    std::ifstream in(rep() / f.name);
    std::string header;
    std::getline(in, header);
    std::string documented_header;
    for (const auto& [name, unit] : f.columns) {
      documented_header += (documented_header.empty() ? "" : ",") + name;
      const std::regex help_line("\n    " + name + " +" + std::regex_replace(unit, std::regex("[$^.*+?()]"), "\\$&") + " +[^\n]+");
      EXPECT_TRUE(std::regex_search(help, help_line)) << f.name << ": " << name << " [" << unit << "] not in --help";
    }
    EXPECT_EQ(header, documented_header) << f.name;
  }
}

TEST_F(CliRun, QuietSilencesTheProgress) {
  ASSERT_EQ(replayed().code, 0) << replayed().err;
  const fs::path quiet_run = dir() / "quiet-run", quiet_rep = dir() / "quiet-replay";
  ToolRun r = run_rhpos("simulate s-curve --seed 3 --duration 8 --quiet --out " + quiet_run.string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_EQ(wrote_paths(r.out).size(), 5u) << "--quiet keeps the wrote lines:\n" << r.out;
  r = run_rhpos("replay " + quiet_run.string() + " --quiet --out " + quiet_rep.string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  r = run_rhpos("evaluate " + quiet_run.string() + " " + quiet_rep.string() + " --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  r = run_rhpos("inspect " + quiet_run.string() + " --quiet --png " + (dir() / "inspect.png").string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err, "");
}

TEST_F(CliRun, EvaluateWroteLinesAreTheFilesItAdded) {
  ASSERT_EQ(replayed().code, 0) << replayed().err;
  const fs::path copy = dir() / "evaluated";
  fs::remove_all(copy);
  fs::copy(rep(), copy);
  const std::set<std::string> before = listing(copy);
  const ToolRun r = run_rhpos("evaluate " + run().string() + " " + copy.string() + " --json " +
                              (copy / "figures.json").string());
  ASSERT_EQ(r.code, 0) << r.err;
  std::set<std::string> added;
  for (const auto& p : listing(copy))
    if (!before.count(p)) added.insert(p);
  EXPECT_EQ(wrote_paths(r.out), added) << r.out;
  EXPECT_TRUE(added.count((copy / "report.md").lexically_normal().string()));
  expect_only_progress(r.err, "evaluate");
}

}  // namespace
}  // namespace rhpos::test
