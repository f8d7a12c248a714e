// The command-line idiom in-process: a table's parser and help agree, errors name what was wrong, and
// the progress line's pacing (on a clock the test drives, never the wall clock).

#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "tools/cli/options.hpp"
#include "tools/cli/progress.hpp"

namespace rhpos::cli {
namespace {

Spec sample() {
  Spec s;
  s.program = "rhpos sample";
  s.summary = "a sample";
  s.description = "A sample command.";
  s.positionals = {{"RUN_DIR", "the run"}};
  s.options = {{.name = "out", .arg = "DIR", .help = "where", .required = true},
               {.name = "seed", .arg = "N", .help = "the seed", .default_value = "1"},
               {.name = "mode", .arg = "M", .help = "the mode", .default_text = "the run's config.yaml"},
               {.name = "set", .arg = "K=V", .help = "a parameter", .repeatable = true},
               {.name = "quiet", .help = "no progress"}};
  s.examples = {"rhpos sample RUN --out OUT"};
  return s;
}

Outcome parse_words(const std::vector<std::string>& words, Parsed& p, std::string& error) {
  static const Spec spec = sample();
  return parse(spec, words, p, error);
}

TEST(CliOptions, ParsesValuesFlagsRepeatsAndDefaults) {
  Parsed p;
  std::string error;
  ASSERT_EQ(parse_words({"RUN", "--out", "O", "--set", "a=1", "--quiet", "--set=b=2", "--mode=full"}, p, error),
            Outcome::kRun)
      << error;
  EXPECT_EQ(p.positional, std::vector<std::string>{"RUN"});
  EXPECT_EQ(p.get("out"), "O");
  EXPECT_EQ(p.get("seed"), "1") << "the table's default when absent";
  EXPECT_FALSE(p.has("seed"));
  EXPECT_EQ(p.get("mode"), "full");
  EXPECT_TRUE(p.has("quiet"));
  EXPECT_EQ(p.all("set"), (std::vector<std::string>{"a=1", "b=2"}));
}

TEST(CliOptions, UsageErrorsNameTheProblem) {
  Parsed p;
  std::string error;
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"RUN", "--out", "O", "--colour", "red"}, "unknown option --colour"},
      {{"RUN", "--out"}, "--out needs a value DIR"},
      {{"RUN", "--out", "--seed", "2"}, "--out needs a value DIR (found the option --seed)"},
      {{"RUN", "--out", "O", "--quiet=yes"}, "--quiet is a flag and takes no value"},
      {{"RUN", "--out", "O", "--seed", "1", "--seed", "2"}, "--seed given twice"},
      {{"RUN"}, "--out DIR is required"},
      {{"--out", "O"}, "expected RUN_DIR, got 0 arguments"},
      {{"A", "B", "--out", "O"}, "expected RUN_DIR, got 2 arguments"},
      {{"RUN", "--out", "O", "-x"}, "unknown option '-x'"},
  };
  for (const auto& [words, message] : cases) {
    error.clear();
    EXPECT_EQ(parse_words(words, p, error), Outcome::kUsageError) << message;
    EXPECT_NE(error.find(message), std::string::npos) << "got: " << error;
  }
  // A negative number is a value or a positional, not an option.
  EXPECT_EQ(parse_words({"-5", "--out", "O"}, p, error), Outcome::kRun) << error;
  EXPECT_EQ(p.positional.front(), "-5");
}

TEST(CliOptions, HelpAnywhereWinsOverErrors) {
  Parsed p;
  std::string error;
  EXPECT_EQ(parse_words({"--colour", "--help"}, p, error), Outcome::kHelp);
  EXPECT_EQ(parse_words({"-h"}, p, error), Outcome::kHelp);
}

TEST(CliOptions, HelpShowsEveryOptionWithItsDefault) {
  const Spec s = sample();
  const std::string h = help_text(s);
  EXPECT_EQ(h.rfind("usage: rhpos sample RUN_DIR --out DIR [--seed N] [--mode M] [--set K=V]... [--quiet]", 0), 0u) << h;
  EXPECT_NE(h.find("A sample command."), std::string::npos);
  EXPECT_NE(h.find("--out DIR"), std::string::npos);
  EXPECT_NE(h.find("where (required)"), std::string::npos) << h;
  EXPECT_NE(h.find("the seed (default: 1)"), std::string::npos) << h;
  EXPECT_NE(h.find("the mode (default: the run's config.yaml)"), std::string::npos) << h;
  EXPECT_NE(h.find("a parameter (may be repeated) (default: none)"), std::string::npos) << h;
  EXPECT_NE(h.find("no progress (default: off)"), std::string::npos) << h;
  EXPECT_NE(h.find("example:\n  rhpos sample RUN --out OUT"), std::string::npos) << h;
}

/// A progress line on a clock the test advances.
struct Clocked {
  double now_s = 0;
  std::FILE* file = std::tmpfile();
  ~Clocked() { std::fclose(file); }
  Progress::Output output(bool terminal) {
    return {file, terminal, [this] { return now_s; }};
  }
  std::string text() {
    std::fflush(file);
    std::rewind(file);
    std::string out;
    char buf[512];
    while (size_t n = std::fread(buf, 1, sizeof buf, file)) out.append(buf, n);
    return out;
  }
};

TEST(CliProgress, PlainLinesAtEveryTenthAfterTheFirstSecond) {
  Clocked c;
  {
    Progress p("replay", 60, "s of the run", false, c.output(false));
    for (int k = 0; k <= 600; ++k) {  // 60 s of run replayed in 6 s, updated every 10 ms
      c.now_s = k * 0.01;
      p.update(k * 0.1);
    }
    p.finish();
  }
  const std::string t = c.text();
  EXPECT_EQ(t.find("replay: 6.0 /"), std::string::npos) << "the first second is silent:\n" << t;
  EXPECT_EQ(t.rfind("replay: 10.0 / 60.0 s of the run (17 %)\n", 0), 0u) << "the first line once a second passed:\n" << t;
  EXPECT_NE(t.find("replay: 12.0 / 60.0 s of the run (20 %)\n"), std::string::npos) << t;
  EXPECT_NE(t.find("replay: 60.0 / 60.0 s of the run (100 %)\n"), std::string::npos) << t;
  EXPECT_EQ(t.find('\r'), std::string::npos);
  int lines = 0;
  for (char ch : t) lines += ch == '\n';
  EXPECT_EQ(lines, 10) << "the first line, then 20 % .. 100 %, one line each:\n" << t;
}

TEST(CliProgress, TerminalRefreshesInPlaceAtMostFourTimesASecond) {
  Clocked c;
  Progress p("simulate", 10, "s simulated", false, c.output(true));
  for (int k = 0; k <= 300; ++k) {  // 3 s of work, 100 updates a second
    c.now_s = k * 0.01;
    p.update(k * 10.0 / 300);
  }
  p.finish();
  const std::string t = c.text();
  EXPECT_NE(t.find("\rsimulate: "), std::string::npos) << t;
  EXPECT_LE(p.lines(), 2 * 4 + 2) << "2 s shown at <= 4 a second, and the final line";
  EXPECT_GE(p.lines(), 2);
  EXPECT_EQ(t.back(), '\n') << "the terminal line is ended";
}

TEST(CliProgress, QuietAndShortWorkShowNothing) {
  Clocked quiet, brief;
  {
    Progress p("sweep", 10, "worlds", true, quiet.output(false));
    for (int k = 0; k <= 100; ++k) {
      quiet.now_s = k * 0.1;
      p.update(k * 0.1);
    }
  }
  {
    Progress p("sweep", 10, "worlds", false, brief.output(true));
    for (int k = 0; k <= 90; ++k) {
      brief.now_s = k * 0.01;  // done within 0.9 s
      p.update(k / 9.0);
    }
  }
  EXPECT_EQ(quiet.text(), "");
  EXPECT_EQ(brief.text(), "");
}

TEST(CliProgress, UnknownTotalPrintsWhatIsDone) {
  Clocked c;
  Progress p("record", 0, "s recorded", false, c.output(false));
  for (int k = 0; k <= 65; ++k) {
    c.now_s = k;
    p.update(k);
  }
  p.finish();
  const std::string t = c.text();
  EXPECT_NE(t.find("record: 30.0 s recorded\n"), std::string::npos) << t;
  EXPECT_NE(t.find("record: 60.0 s recorded\n"), std::string::npos) << t;
  EXPECT_NE(t.find("record: 65.0 s recorded\n"), std::string::npos) << "the end state:\n" << t;
}

TEST(CliWrote, DescribesTheFileOnDisk) {
  const std::string csv = std::string(RHPOS_BINARY_DIR) + "/cli_wrote_test.csv";
  std::FILE* f = std::fopen(csv.c_str(), "w");
  std::fputs("a,b\n1,2\n3,4\n", f);
  std::fclose(f);
  EXPECT_EQ(describe_written(csv), "2 rows");
  std::remove(csv.c_str());
  EXPECT_EQ(describe_written(csv), "missing");
}

}  // namespace
}  // namespace rhpos::cli
