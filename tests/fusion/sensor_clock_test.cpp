// fusion/sensor_clock.hpp: device time onto the host clock, so receive jitter never enters a step.

#include "fusion/sensor_clock.hpp"

#include <gtest/gtest.h>

#include <random>

namespace rhpos::fusion {
namespace {

constexpr double kPeriodS = 0.005;  // $GTIMU at 200 Hz

TEST(SensorClock, StepsComeFromTheDeviceNotFromWhenTheBytesWereRead) {
  SensorClock clock;
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> jitter_s(0.0, 0.001);
  const double t0_dev = 183245.0, latency_s = 0.003, host_minus_dev_s = 1.7e9;
  double prev = 0, worst_step_error_s = 0, worst_receive_error_s = 0;
  for (int k = 0; k < 4000; ++k) {
    const double t_dev = t0_dev + k * kPeriodS;
    const double t_host = t_dev + host_minus_dev_s + latency_s + jitter_s(rng);
    const double t = clock.host_time_s(t_host, t_dev);
    if (k >= 1000) {  // 5 s: the envelope has seen its least delayed samples, the smoothing settled
      // Never meaningfully later than the read.
      EXPECT_LE(t, t_host + 1e-4);
      worst_step_error_s = std::max(worst_step_error_s, std::abs((t - prev) - kPeriodS));
      worst_receive_error_s = std::max(worst_receive_error_s, std::abs(t - (t_dev + host_minus_dev_s + latency_s)));
    }
    prev = t;
  }
  // The raw receive steps are off by up to 1 ms; the mapped ones by the drift allowance only.
  EXPECT_LT(worst_step_error_s, 2e-6);
  EXPECT_LT(worst_receive_error_s, 1.5e-4);
  EXPECT_EQ(clock.resets(), 0u);
}

TEST(SensorClock, FollowsAHostClockThatRunsFast) {
  SensorClock clock;
  const double drift = 5e-5;  // 50 ppm
  double worst_s = 0, worst_step_s = 0, prev = 0;
  for (int k = 0; k < 20000; ++k) {  // 100 s
    const double t_dev = 1000 + k * kPeriodS;
    const double t_host = 5000 + (k * kPeriodS) * (1 + drift) + 0.002;
    const double t = clock.host_time_s(t_host, t_dev);
    worst_s = std::max(worst_s, std::abs(t - t_host));
    if (k > 0) worst_step_s = std::max(worst_step_s, std::abs((t - prev) - kPeriodS * (1 + drift)));
    prev = t;
  }
  // The smoothing lags a drifting offset by drift x its time constant (50 us); the steps keep the
  // host's rate.
  EXPECT_LT(worst_s, 1e-4);
  EXPECT_LT(worst_step_s, 1e-6);
  EXPECT_EQ(clock.resets(), 0u);
}

TEST(SensorClock, TheGpsWeekRolloverIsNoStep) {
  SensorClock clock;
  double prev = 0;
  for (int k = -100; k < 100; ++k) {
    double t_dev = SensorClock::kGpsWeekS + k * kPeriodS;
    if (t_dev >= SensorClock::kGpsWeekS) t_dev -= SensorClock::kGpsWeekS;
    const double t = clock.host_time_s(2e6 + k * kPeriodS, t_dev);
    if (k > -100) {
      EXPECT_NEAR(t - prev, kPeriodS, 1e-6) << k;
    }
    prev = t;
  }
  EXPECT_EQ(clock.resets(), 0u);
}

TEST(SensorClock, AClockStepReseedsAndIsCounted) {
  SensorClock clock;
  for (int k = 0; k < 100; ++k) clock.host_time_s(100 + k * kPeriodS, 50 + k * kPeriodS);
  // The device clock set 10 s back (a re-synchronisation): stamped on receipt at once, and the
  // second sample that agrees re-seeds the mapping.
  EXPECT_NEAR(clock.host_time_s(100 + 100 * kPeriodS, 40 + 100 * kPeriodS), 100 + 100 * kPeriodS, 1e-9);
  EXPECT_EQ(clock.resets(), 0u);
  EXPECT_EQ(clock.outliers(), 1u);
  EXPECT_NEAR(clock.host_time_s(100 + 101 * kPeriodS, 40 + 101 * kPeriodS), 100 + 101 * kPeriodS, 1e-9);
  EXPECT_EQ(clock.resets(), 1u);
  EXPECT_NEAR(clock.host_time_s(100 + 102 * kPeriodS, 40 + 102 * kPeriodS), 100 + 102 * kPeriodS, 1e-9);
}

TEST(SensorClock, OneForgedTimeStampMovesNothing) {
  // Forged or corrupt device times, 0.3 s ahead (within reset_s: it would be a new least delay),
  // 0.3 s behind, and 5 s ahead, each alone between good samples.
  for (const double lie_s : {0.3, -0.3, 5.0}) {
    SensorClock clock;
    const double latency_s = 0.004;
    int k = 0;
    auto good = [&] { const double t_dev = 200 + k * kPeriodS; ++k; return clock.host_time_s(t_dev + 1000 + latency_s, t_dev); };
    for (; k < 2000;) good();
    const double before_s = clock.offset_s();
    const double t_dev = 200 + k * kPeriodS, t_host = t_dev + 1000 + latency_s;
    ++k;
    // Never stamped after it was read, whatever the sentence says.
    EXPECT_LE(clock.host_time_s(t_host, t_dev + lie_s), t_host + SensorClock::kMaxLeadS) << lie_s;
    // At most kMaxSingleDropS of the lie enters the mapping, and the envelope rises back from it
    // at the drift allowance (1 ms in 5 s).
    double worst_s = 0, last_s = 0;
    for (int n = 0; n < 4000; ++n) {
      const double expect_s = 200 + k * kPeriodS + 1000 + latency_s;
      last_s = std::abs(good() - expect_s);
      worst_s = std::max(worst_s, last_s);
    }
    EXPECT_LT(worst_s, SensorClock::kMaxSingleDropS + 1e-5) << lie_s;
    EXPECT_LT(last_s, 1e-5) << lie_s;
    EXPECT_NEAR(clock.offset_s(), before_s, 1e-5) << lie_s;
    EXPECT_EQ(clock.resets(), 0u) << lie_s;
  }
}

TEST(SensorClock, UnstampedSamplesKeepTheirReceiveTime) {
  SensorClock clock;
  EXPECT_DOUBLE_EQ(clock.host_time_s(12.345, 0), 12.345);
  EXPECT_EQ(clock.resets(), 0u);
}

}  // namespace
}  // namespace rhpos::fusion
