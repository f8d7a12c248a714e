#include "tools/cli/progress.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>

namespace rhpos::cli {

namespace {

constexpr double kSilentFirst_s = 1.0;       // work shorter than this shows nothing
constexpr double kTerminalRefresh_s = 0.25;  // at most four refreshes a second
constexpr double kUnknownTotalPeriod_s = 30.0;

double steady_now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

bool stderr_is_terminal() { return isatty(STDERR_FILENO) == 1; }

Progress::Progress(std::string label, double total, std::string unit, bool quiet)
    : Progress(std::move(label), total, std::move(unit), quiet, Output{stderr, stderr_is_terminal(), steady_now_s}) {}

Progress::Progress(std::string label, double total, std::string unit, bool quiet, Output output)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total), quiet_(quiet), out_(std::move(output)) {
  if (!out_.now_s) out_.now_s = steady_now_s;
  start_s_ = out_.now_s();
}

Progress::~Progress() { finish(); }

std::string Progress::text(double done) const {
  char buf[160];
  if (total_ > 0)
    std::snprintf(buf, sizeof buf, "%s: %.1f / %.1f %s (%.0f %%)", label_.c_str(), done, total_, unit_.c_str(),
                  std::min(100.0, 100.0 * done / total_));
  else
    std::snprintf(buf, sizeof buf, "%s: %.1f %s", label_.c_str(), done, unit_.c_str());
  return buf;
}

void Progress::show(double done, bool final_line) {
  const std::string t = text(done);
  if (out_.terminal) {
    // Padding clears what a longer previous line left behind.
    std::fprintf(out_.to, "\r%-72s%s", t.c_str(), final_line ? "\n" : "");
    on_line_ = !final_line;
  } else {
    std::fprintf(out_.to, "%s\n", t.c_str());
  }
  std::fflush(out_.to);
  ++lines_;
}

void Progress::update(double done) {
  if (quiet_ || finished_) return;
  last_done_ = done;
  const double now = out_.now_s();
  if (now - start_s_ < kSilentFirst_s) return;
  if (out_.terminal) {
    if (last_shown_s_ >= 0 && now - last_shown_s_ < kTerminalRefresh_s) return;
  } else {
    const int step = total_ > 0 ? static_cast<int>(std::floor(10.0 * done / total_))
                                : static_cast<int>(std::floor((now - start_s_) / kUnknownTotalPeriod_s));
    if (step <= last_step_) return;
    last_step_ = step;
  }
  last_shown_s_ = now;
  show(done, false);
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  if (quiet_ || lines_ == 0) return;
  // The end state, unless a plain line already said it.
  if (out_.terminal || !(total_ > 0 && last_step_ >= 10)) show(last_done_, true);
}

std::string describe_written(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return "missing";
  const std::string ext = fs::path(path).extension().string();
  if (ext == ".csv" || ext == ".log" || ext == ".yaml" || ext == ".md" || ext == ".json" || ext == ".txt") {
    std::ifstream in(path, std::ios::binary);
    uint64_t lines = 0;
    std::string line;
    while (std::getline(in, line)) ++lines;
    if (ext == ".csv") {
      const uint64_t rows = lines > 0 ? lines - 1 : 0;
      return std::to_string(rows) + (rows == 1 ? " row" : " rows");
    }
    return std::to_string(lines) + (lines == 1 ? " line" : " lines");
  }
  const auto bytes = fs::file_size(path, ec);
  char buf[48];
  if (bytes >= 1'000'000)
    std::snprintf(buf, sizeof buf, "%.1f MB", static_cast<double>(bytes) / 1e6);
  else if (bytes >= 1000)
    std::snprintf(buf, sizeof buf, "%.1f kB", static_cast<double>(bytes) / 1e3);
  else
    std::snprintf(buf, sizeof buf, "%llu bytes", static_cast<unsigned long long>(bytes));
  return buf;
}

void print_wrote(const std::string& path, std::FILE* to) {
  std::fprintf(to, "wrote %s (%s)\n", path.c_str(), describe_written(path).c_str());
  std::fflush(to);
}

}  // namespace rhpos::cli
