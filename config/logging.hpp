#pragma once
/// One named spdlog logger per component ("lidar", "ins", "perception", ...), and a rate limiter
/// so a flood of one bad input gives one line per interval with a count, not a flood of lines.

#include <spdlog/spdlog.h>

#include <atomic>
#include <memory>
#include <string>

#include "config/clock.hpp"

namespace rhpos::logging {

/// Sets the level of every current and future component logger ("info", "debug", ...).
/// Returns false (and changes nothing) for an unknown level name.
bool set_level(const std::string& level);

/// The logger of `component`, created on first use, writing to stderr
/// (journald adds time stamps under systemd).
std::shared_ptr<spdlog::logger> get(const std::string& component);

/// Lets the first `burst` messages of each interval through and holds back the rest, counting them;
/// the first message let through after held-back ones reports how many there were. Every log line a
/// peer or a device can trigger goes through one of these (one per kind of message), so no input,
/// however fast, makes the log grow faster than burst lines per interval per kind.
/// Lock-free so a driver's receive path can use it.
class RateLimit {
 public:
  explicit RateLimit(double interval_s = 5.0, uint32_t burst = 1)
      : interval_ns_(static_cast<int64_t>(interval_s * 1e9)), burst_(burst == 0 ? 1 : burst) {}
  /// True when a message may be logged now; `suppressed` is how many were held back before it that
  /// no earlier message has reported yet.
  bool allow(int64_t now_ns, uint64_t& suppressed);
  /// Same, on CLOCK_MONOTONIC.
  bool allow(uint64_t& suppressed);
  /// The held-back count once their interval is over and no message has reported it; 0 otherwise.
  /// For a summary line when a flood stops: nothing would report it then.
  uint64_t take_expired(int64_t now_ns);
  /// The held-back count whatever the interval, reset.
  uint64_t take_held() { return held_.exchange(0, std::memory_order_relaxed); }
  int64_t interval_ns() const { return interval_ns_; }

 private:
  int64_t interval_ns_;
  uint32_t burst_;
  std::atomic<int64_t> window_ns_{INT64_MIN / 2};
  std::atomic<uint32_t> in_window_{0};
  std::atomic<uint64_t> held_{0};
};

/// Messages of one kind per interval that a peer-triggered log call lets through (RateLimit burst).
constexpr uint32_t kPeerLogBurst = 5;


/// Logs through `limit`: a held-back message is dropped; the first one let through after some were
/// held back is preceded by the summary line "<kind>: N more suppressed".
template <typename... Args>
void limited(spdlog::logger& log, spdlog::level::level_enum level, RateLimit& limit, const char* kind,
             spdlog::format_string_t<Args...> format, Args&&... args) {
  if (!log.should_log(level)) return;
  uint64_t suppressed = 0;
  if (!limit.allow(suppressed)) return;
  if (suppressed) log.log(level, "{}: {} more suppressed", kind, suppressed);
  log.log(level, format, std::forward<Args>(args)...);
}

/// The summary line of what `limit` held back in an interval that is over (see take_expired), or of
/// everything it holds back when `all` (its owner stops: nothing would report it later).
void flush_suppressed(spdlog::logger& log, spdlog::level::level_enum level, RateLimit& limit, const char* kind,
                      int64_t now_ns, bool all = false);

}  // namespace rhpos::logging
