#pragma once
/// What a long run shows while it works (a progress line on stderr) and what it leaves behind (one
/// "wrote FILE (...)" line per file on stdout), the same for every subcommand.

#include <cstdio>
#include <functional>
#include <string>

namespace rhpos::cli {

/// A progress line such as `replay: 12.0 / 60.0 s of the run (20 %)`. Nothing is shown for work
/// that ends within the first second. On a terminal the line is refreshed in place (carriage
/// return) at most four times a second; otherwise one plain line at every further tenth of the
/// total (every 30 s when the total is unknown), so a log or a pipe nobody reads gets a dozen
/// lines, not thousands. Quiet: nothing at all.
class Progress {
 public:
  struct Output {
    std::FILE* to = stderr;
    bool terminal = false;                 ///< refresh in place rather than print lines
    std::function<double()> now_s;         ///< a monotonic clock, seconds
  };
  /// `label` starts the line ("replay"); `unit` follows the numbers ("s of the run"); a total <= 0 is
  /// unknown (the line shows what is done only).
  Progress(std::string label, double total, std::string unit, bool quiet);
  Progress(std::string label, double total, std::string unit, bool quiet, Output output);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void update(double done);
  /// For work whose length is known only once it started (<= 0: unknown).
  void set_total(double total) { total_ = total; }
  /// Shows the last state once more (ending the terminal line) if anything was shown.
  void finish();
  /// Lines printed so far (tests).
  int lines() const { return lines_; }

 private:
  std::string text(double done) const;
  void show(double done, bool final_line);

  std::string label_, unit_;
  double total_;
  bool quiet_;
  Output out_;
  double start_s_ = 0, last_shown_s_ = -1;
  double last_done_ = 0;
  int last_step_ = 0;  ///< plain lines: the last tenth (or 30 s period) printed
  int lines_ = 0;
  bool on_line_ = false, finished_ = false;
};

/// True when stderr is a terminal.
bool stderr_is_terminal();

/// Prints `wrote PATH (N rows)` for a CSV (rows after the header), `(N lines)` for other text files
/// and `(N bytes)` for the rest, from the file as it is on disk; `wrote PATH (missing)` when it is not
/// there, so a line never claims a file that was not written.
void print_wrote(const std::string& path, std::FILE* to = stdout);
/// The parenthesised part of that line, for tests.
std::string describe_written(const std::string& path);

}  // namespace rhpos::cli
