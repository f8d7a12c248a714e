#pragma once
/// The recorded run's `ins.log` (formats.md): one received sentence per line, prefixed by its host
/// receive time: `<seconds>.<microseconds> <sentence>`, the sentence as received without CR LF.
/// Seconds are those of the host clock (CLOCK_MONOTONIC when live), microseconds exactly six digits.

#include <cstdint>
#include <fstream>
#include <optional>
#include <string>
#include <string_view>

namespace rhpos::ins {

struct InsLogLine {
  int64_t t_us = 0;             ///< receive time, microseconds
  double t_s = 0;               ///< the same, seconds
  std::string_view sentence;    ///< view into the parsed line
};

/// Parses one line (a trailing CR or LF is tolerated). nullopt with `error` naming what was wrong
/// (no time prefix, microseconds not six digits, no space, empty sentence).
std::optional<InsLogLine> parse_ins_log_line(std::string_view line, std::string* error = nullptr);

/// True when `line` begins with a `<seconds>.<microseconds> ` prefix (to tell ins.log from a raw capture).
bool has_ins_log_prefix(std::string_view line);

/// One line of ins.log, without the line feed: `t_us` as `<seconds>.<6 digits> ` then the sentence.
std::string format_ins_log_line(int64_t t_us, std::string_view sentence);

/// Same with the time in seconds, rounded to the microsecond.
std::string format_ins_log_line(double t_s, std::string_view sentence);

/// Streams an ins.log file for replay: sentence lines in file order with their times. Empty and `#`
/// lines are passed over; a line that is not `<seconds>.<microseconds> <sentence>` is counted in
/// bad_lines(), described in last_error() (with its line number), and skipped.
class InsLogReader {
 public:
  explicit InsLogReader(const std::string& path);
  /// False when the file could not be opened; error() says why.
  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }

  /// The next sentence line; nullopt at the end of the file. The view is valid until the next call.
  std::optional<InsLogLine> next();

  uint64_t line_number() const { return line_no_; }
  uint64_t bad_lines() const { return bad_lines_; }
  const std::string& last_error() const { return last_error_; }

 private:
  std::ifstream in_;
  std::string line_, error_, last_error_;
  uint64_t line_no_ = 0, bad_lines_ = 0;
};

}  // namespace rhpos::ins
