#pragma once
/// One named spdlog logger per component ("lidar", "ins", "perception", ...), and a rate limiter
/// so a flood of one bad input gives one line per interval with a count, not a flood of lines.

#include <spdlog/spdlog.h>

#include <atomic>
#include <memory>
#include <string>

namespace rhpos::logging {

/// Sets the level of every current and future component logger ("info", "debug", ...).
/// Returns false (and changes nothing) for an unknown level name.
bool set_level(const std::string& level);

/// The logger of `component`, created on first use, writing to stderr
/// (journald adds time stamps under systemd).
std::shared_ptr<spdlog::logger> get(const std::string& component);

/// Lets one message through per interval; reports how many were held back in between.
/// Lock-free so a driver's receive path can use it.
class RateLimit {
 public:
  explicit RateLimit(double interval_s = 5.0) : interval_ns_(static_cast<int64_t>(interval_s * 1e9)) {}
  /// True when a message may be logged now; `suppressed` is how many were held back since the last.
  bool allow(int64_t now_ns, uint64_t& suppressed);
  /// Same, on CLOCK_MONOTONIC.
  bool allow(uint64_t& suppressed);

 private:
  int64_t interval_ns_;
  std::atomic<int64_t> last_ns_{INT64_MIN / 2};
  std::atomic<uint64_t> held_{0};
};

}  // namespace rhpos::logging
