#pragma once
/// Per-thread heartbeats: each pipeline thread beats once per loop turn (its loops wake at least
/// every 100 ms even without input), and the main loop sends the systemd watchdog only while every
/// beat is fresh — a thread stuck in a driver or a deadlocked loop stops the watchdog.

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "config/clock.hpp"

namespace rhpos::daemon {

class Heartbeat {
 public:
  void beat(int64_t now_ns = clock::monotonic_ns()) { last_ns_.store(now_ns, std::memory_order_relaxed); }
  /// Seconds since the last beat; infinite before the first.
  double age_s(int64_t now_ns = clock::monotonic_ns()) const {
    const int64_t last = last_ns_.load(std::memory_order_relaxed);
    return last == 0 ? 1e300 : static_cast<double>(now_ns - last) * 1e-9;
  }

 private:
  std::atomic<int64_t> last_ns_{0};
};

struct NamedHeartbeat {
  std::string name;
  const Heartbeat* heartbeat;
};

/// Empty when every heartbeat is younger than `max_age_s`, else the names of the stale ones.
inline std::string stale_heartbeats(const std::vector<NamedHeartbeat>& beats, double max_age_s,
                                    int64_t now_ns = clock::monotonic_ns()) {
  std::string stale;
  for (const auto& b : beats) {
    if (b.heartbeat->age_s(now_ns) <= max_age_s) continue;
    if (!stale.empty()) stale += ", ";
    stale += b.name;
  }
  return stale;
}

}  // namespace rhpos::daemon
