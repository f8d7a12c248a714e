#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>

#include <chrono>
#include <sstream>
#include <thread>

#include "config/logging.hpp"

using rhpos::logging::RateLimit;

namespace {
constexpr int64_t kS = 1'000'000'000;
}

TEST(RateLimit, FirstBurstOfEachIntervalPassesAndTheNextReportsWhatWasHeldBack) {
  RateLimit limit(1.0, 3);
  uint64_t suppressed = 99;
  const int64_t t0 = 100 * kS;
  int passed = 0;
  for (int i = 0; i < 1000; ++i) {
    if (limit.allow(t0 + i * 100'000, suppressed)) {  // 1000 messages within 0.1 s
      ++passed;
      EXPECT_EQ(suppressed, 0u);
    }
  }
  EXPECT_EQ(passed, 3);
  EXPECT_EQ(limit.take_expired(t0 + kS / 2), 0u);  // the interval is not over
  ASSERT_TRUE(limit.allow(t0 + kS, suppressed));
  EXPECT_EQ(suppressed, 997u);
  ASSERT_TRUE(limit.allow(t0 + kS + 1, suppressed));
  EXPECT_EQ(suppressed, 0u);  // reported once only
}

TEST(RateLimit, WhatAStoppedFloodHeldBackIsTakenOnceItsIntervalIsOver) {
  RateLimit limit(2.0, 1);
  uint64_t suppressed = 0;
  EXPECT_TRUE(limit.allow(10 * kS, suppressed));
  for (int i = 1; i <= 5; ++i) EXPECT_FALSE(limit.allow(10 * kS + i, suppressed));
  EXPECT_EQ(limit.take_expired(11 * kS), 0u);
  EXPECT_EQ(limit.take_expired(12 * kS), 5u);
  EXPECT_EQ(limit.take_expired(13 * kS), 0u);
  EXPECT_TRUE(limit.allow(13 * kS, suppressed));
  EXPECT_EQ(suppressed, 0u);
}

TEST(RateLimit, LimitedLogsTheBurstThenOneSummaryLine) {
  std::ostringstream out;
  auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(out);
  spdlog::logger log("rate-limit-test", sink);
  log.set_pattern("%v");
  log.set_level(spdlog::level::info);
  RateLimit limit(0.5, 2);  // the test sleeps past it; nothing asserts on time
  for (int i = 0; i < 10000; ++i)
    rhpos::logging::limited(log, spdlog::level::warn, limit, "test messages", "message {}", i);
  EXPECT_EQ(out.str(), "message 0\nmessage 1\n");
  std::this_thread::sleep_for(std::chrono::milliseconds(550));
  rhpos::logging::limited(log, spdlog::level::warn, limit, "test messages", "message {}", 10000);
  EXPECT_EQ(out.str(), "message 0\nmessage 1\ntest messages: 9998 more suppressed\nmessage 10000\n");
  // Below the logger's level nothing is counted or printed.
  rhpos::logging::limited(log, spdlog::level::debug, limit, "test messages", "quiet {}", 1);
  EXPECT_EQ(out.str().find("quiet"), std::string::npos);
}
