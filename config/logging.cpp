#include "config/logging.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>

#include <ctime>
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
  int64_t last = last_ns_.load(std::memory_order_relaxed);
  if (now_ns - last >= interval_ns_ &&
      last_ns_.compare_exchange_strong(last, now_ns, std::memory_order_relaxed)) {
    suppressed = held_.exchange(0, std::memory_order_relaxed);
    return true;
  }
  held_.fetch_add(1, std::memory_order_relaxed);
  return false;
}

bool RateLimit::allow(uint64_t& suppressed) {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return allow(static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec, suppressed);
}

}  // namespace rhpos::logging
