#include "config/logging.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>

#include <mutex>

namespace rhpos::logging {
namespace {
std::mutex g_mutex;
spdlog::level::level_enum g_level = spdlog::level::info;
}  // namespace

bool set_level(const std::string& level) {
  const auto l = spdlog::level::from_str(level);
  // from_str maps unknown names to "off"; only accept "off" when asked for it.
  if (l == spdlog::level::off && level != "off") return false;
  std::lock_guard<std::mutex> lock(g_mutex);
  g_level = l;
  spdlog::set_level(l);
  return true;
}

std::shared_ptr<spdlog::logger> get(const std::string& component) {
  std::lock_guard<std::mutex> lock(g_mutex);
  if (auto existing = spdlog::get(component)) return existing;
  auto logger = spdlog::stderr_color_mt(component);
  logger->set_level(g_level);
  logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ [%n] %v");
  return logger;
}

bool RateLimit::allow(int64_t now_ns, uint64_t& suppressed) {
  int64_t window = window_ns_.load(std::memory_order_relaxed);
  if (now_ns - window >= interval_ns_ && window_ns_.compare_exchange_strong(window, now_ns, std::memory_order_relaxed)) {
    in_window_.store(1, std::memory_order_relaxed);
    suppressed = held_.exchange(0, std::memory_order_relaxed);
    return true;
  }
  if (in_window_.fetch_add(1, std::memory_order_relaxed) < burst_) {
    suppressed = held_.exchange(0, std::memory_order_relaxed);
    return true;
  }
  held_.fetch_add(1, std::memory_order_relaxed);
  suppressed = 0;
  return false;
}

bool RateLimit::allow(uint64_t& suppressed) { return allow(clock::monotonic_ns(), suppressed); }

uint64_t RateLimit::take_expired(int64_t now_ns) {
  if (held_.load(std::memory_order_relaxed) == 0) return 0;
  if (now_ns - window_ns_.load(std::memory_order_relaxed) < interval_ns_) return 0;
  return held_.exchange(0, std::memory_order_relaxed);
}


void flush_suppressed(spdlog::logger& log, spdlog::level::level_enum level, RateLimit& limit, const char* kind,
                      int64_t now_ns, bool all) {
  if (const uint64_t n = all ? limit.take_held() : limit.take_expired(now_ns))
    log.log(level, "{}: {} more suppressed", kind, n);
}

}  // namespace rhpos::logging
