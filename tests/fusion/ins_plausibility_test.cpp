// fusion::InsPlausibility on hand-made INS streams: each absurd kind of sample is refused with its
// reason, field and limit, the sample after a spike is accepted again, ordinary motion with
// vibration never is refused, a persistent step forms a chain that stays refused until accepted.

#include "fusion/ins_plausibility.hpp"

#include <cmath>
#include <random>
#include <string>

#include <gtest/gtest.h>

namespace rhpos::fusion {
namespace {

constexpr double kRateHz = 100;
constexpr double kLat0Deg = 34.1, kLon0Deg = 117.2, kAlt0M = -350.0;
constexpr double kNorthMPerDeg = 110950.0;  // near 34 degrees north, to a few parts in 1e4

/// A roadheader creeping north-east at `speed_mps`, turning slowly, with vibration on velocity and
/// attitude and the $GPFPD rounding on every field.
class Stream {
 public:
  explicit Stream(double speed_mps = 0.1, uint32_t seed = 3) : speed_mps_(speed_mps), rng_(seed) {}
  InsSample next() {
    const double t = static_cast<double>(i_++) / kRateHz;
    InsSample s;
    s.t_s = 100 + t;
    s.gps_time_s = 345600 + t;
    s.has_position = s.has_attitude = s.has_velocity = true;
    s.mode = InsMode::kPureInertial;
    const double north_m = speed_mps_ * t * 0.8, east_m = speed_mps_ * t * 0.6;
    s.latitude_deg = round_to(kLat0Deg + north_m / kNorthMPerDeg, 1e-7);
    s.longitude_deg =
        round_to(kLon0Deg + east_m / (kNorthMPerDeg * std::cos(kLat0Deg * M_PI / 180)), 1e-7);
    s.altitude_m = round_to(kAlt0M + 0.01 * std::sin(0.5 * t), 0.01);
    std::normal_distribution<double> vib_mps(0, 0.01), vib_deg(0, 0.05);
    s.ve_mps = round_to(speed_mps_ * 0.6 + vib_mps(rng_), 0.001);
    s.vn_mps = round_to(speed_mps_ * 0.8 + vib_mps(rng_), 0.001);
    s.vu_mps = round_to(0.005 * std::cos(0.5 * t) + vib_mps(rng_), 0.001);
    s.heading_deg = std::fmod(359.5 + 2.0 * t + vib_deg(rng_) + 360, 360.0);  // crosses north
    s.pitch_deg = 1.0 + 0.5 * std::sin(0.3 * t) + vib_deg(rng_);
    s.roll_deg = -0.5 + vib_deg(rng_);
    return s;
  }

 private:
  static double round_to(double x, double q) { return std::round(x / q) * q; }
  double speed_mps_;
  std::mt19937 rng_;
  uint64_t i_ = 0;
};

/// Feeds `n` ordinary samples; all must be accepted.
void feed_ordinary(InsPlausibility& p, Stream& s, int n) {
  for (int i = 0; i < n; ++i) {
    const InsVerdict v = p.check(s.next());
    ASSERT_TRUE(v.accepted()) << "sample " << i << ": " << describe(v);
  }
}

TEST(InsPlausibility, OrdinaryMotionWithVibrationIsNeverRefused) {
  InsPlausibility p;
  Stream s(0.1);
  feed_ordinary(p, s, 6000);  // a minute
  Stream fast(0.9, 5);        // just under the top speed
  InsPlausibility q;
  feed_ordinary(q, fast, 3000);
  EXPECT_FALSE(q.disputed());
}

struct AbsurdCase {
  const char* name;
  void (*spoil)(InsSample&);
  InsRefusal reason;
  const char* field;
};

class AbsurdSample : public ::testing::TestWithParam<AbsurdCase> {};

TEST_P(AbsurdSample, IsRefusedNamedAndTheNextSampleIsAcceptedAgain) {
  const AbsurdCase& c = GetParam();
  InsPlausibility p;
  Stream s;
  feed_ordinary(p, s, 300);
  InsSample bad = s.next();
  c.spoil(bad);
  const InsVerdict v = p.check(bad);
  EXPECT_EQ(v.reason, c.reason) << describe(v);
  EXPECT_STREQ(v.field, c.field);
  EXPECT_GT(v.measured, v.limit);
  const std::string text = describe(v);
  EXPECT_NE(text.find(c.field), std::string::npos) << text;
  EXPECT_NE(text.find(ins_refusal_name(c.reason)), std::string::npos) << text;
  // A spike: the next sample is on the accepted track again, and nothing stays disputed.
  const InsVerdict after = p.check(s.next());
  EXPECT_TRUE(after.accepted()) << describe(after);
  EXPECT_FALSE(p.disputed());
  feed_ordinary(p, s, 200);
}

TEST_P(AbsurdSample, ASpikeAfterWhichTheLineStallsIsStillASpike) {
  const AbsurdCase& c = GetParam();
  InsPlausibility p;
  Stream s;
  feed_ordinary(p, s, 300);
  // As an injected sentence comes: a copy of the last real one (the same device time), spoiled, 1 ms
  // after it; then the line stalls 120 ms (a loaded host) and the held samples arrive bunched. The
  // stall widens the allowance from the spike (60 deg/s x 0.12 s is 7 degrees): the real samples must
  // still be taken as the accepted track coming back, not as the spike's chain continuing.
  InsSample real = s.next();
  ASSERT_TRUE(p.check(real).accepted());
  InsSample bad = real;
  bad.t_s += 0.001;
  c.spoil(bad);
  EXPECT_FALSE(p.check(bad).accepted());
  const double resume_s = bad.t_s + 0.12;
  for (int j = 0; j < 30; ++j) {
    InsSample next = s.next();
    next.t_s = std::max(next.t_s, resume_s + 0.001 * j);
    const InsVerdict v = p.check(next);
    EXPECT_TRUE(v.accepted()) << "sample " << j << " after the spike: " << describe(v);
  }
  EXPECT_FALSE(p.disputed());
}

INSTANTIATE_TEST_SUITE_P(
    Kinds, AbsurdSample,
    ::testing::Values(
        AbsurdCase{"altitude_99999", [](InsSample& s) { s.altitude_m = 99999; }, InsRefusal::kPositionStep, "altitude"},
        AbsurdCase{"heading_plus_180", [](InsSample& s) { s.heading_deg = std::fmod(s.heading_deg + 180, 360); },
                   InsRefusal::kAttitudeStep, "heading"},
        AbsurdCase{"velocity_999", [](InsSample& s) { s.vn_mps = 999; }, InsRefusal::kSpeed, "velocity"},
        AbsurdCase{"latitude_plus_0_001", [](InsSample& s) { s.latitude_deg += 0.001; }, InsRefusal::kPositionStep,
                   "latitude"},
        AbsurdCase{"longitude_plus_0_001", [](InsSample& s) { s.longitude_deg += 0.001; }, InsRefusal::kPositionStep,
                   "longitude"},
        // Under the top speed, but 0.5 m/s gained in one 10 ms sample: 50 m/s^2.
        AbsurdCase{"velocity_jump", [](InsSample& s) { s.ve_mps += 0.5; }, InsRefusal::kAcceleration, "velocity"},
        // 3 degrees of roll in 10 ms: 300 degree/s, finite and in range, not a motion.
        AbsurdCase{"roll_rate", [](InsSample& s) { s.roll_deg += 3; }, InsRefusal::kAttitudeStep, "roll"},
        AbsurdCase{"pitch_rate", [](InsSample& s) { s.pitch_deg -= 2; }, InsRefusal::kAttitudeStep, "pitch"}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(InsPlausibility, AnAttitudeRateAboveTheLimitIsRefusedEvenInSmallSteps) {
  // 0.9 degree of heading per 10 ms (90 degree/s): each step inside the per-step allowance (60
  // degree/s x 0.01 s + 0.5 degree), the turn over the window not.
  InsPlausibility p;
  Stream s;
  feed_ordinary(p, s, 100);
  InsRefusal seen = InsRefusal::kNone;
  int at = 0;
  for (int i = 1; i <= 50 && seen == InsRefusal::kNone; ++i) {
    InsSample a = s.next();
    a.heading_deg = std::fmod(a.heading_deg + 0.9 * i + 360, 360);
    seen = p.check(a).reason;
    at = i;
  }
  EXPECT_EQ(seen, InsRefusal::kAttitudeStep);
  EXPECT_LE(at, 5);
  // 50 degree/s, under the limit, passes all along: the check is a limit, not a refusal of all turning.
  InsPlausibility q;
  Stream t;
  feed_ordinary(q, t, 100);
  for (int i = 1; i <= 200; ++i) {
    InsSample b = t.next();
    b.heading_deg = std::fmod(b.heading_deg + 0.5 * i + 360, 360);
    const InsVerdict v = q.check(b);
    ASSERT_TRUE(v.accepted()) << i << ": " << describe(v);
  }
}

TEST(InsPlausibility, ASpeedAboveTheLimitInSmallStepsIsRefused) {
  // Without a reported velocity (NMEA sources) the position runs at 1.5 m/s: 15 mm a sample, each
  // step inside its allowance (1 m/s x 0.01 s + 0.05 m), the distance over the window not.
  InsPlausibility p;
  Stream s(0.0);
  auto no_velocity = [](InsSample x) {
    x.has_velocity = false;
    return x;
  };
  for (int i = 0; i < 100; ++i) ASSERT_TRUE(p.check(no_velocity(s.next())).accepted());
  InsRefusal seen = InsRefusal::kNone;
  int at = 0;
  for (int i = 1; i <= 100 && seen == InsRefusal::kNone; ++i) {
    InsSample x = no_velocity(s.next());
    x.latitude_deg += i * 0.015 / kNorthMPerDeg;
    seen = p.check(x).reason;
    at = i;
  }
  EXPECT_EQ(seen, InsRefusal::kPositionStep);
  EXPECT_LE(at, 15);
}

TEST(InsPlausibility, APositionThatCreepsAgainstItsVelocityIsRefused) {
  // Each step 2 mm (well inside the step limit), but the velocity says the machine stands.
  InsPlausibility p;
  Stream s(0.0);
  feed_ordinary(p, s, 200);
  InsRefusal seen = InsRefusal::kNone;
  for (int i = 1; i <= 100 && seen == InsRefusal::kNone; ++i) {
    InsSample x = s.next();
    x.latitude_deg += i * 0.002 / kNorthMPerDeg;
    const InsVerdict v = p.check(x);
    seen = v.reason;
    if (!v.accepted()) {
      EXPECT_GT(v.measured, p.params().max_velocity_mismatch_m);
      EXPECT_LT(i, 80);  // 0.1 m of mismatch after 50 samples, within the 1 s window
    }
  }
  EXPECT_EQ(seen, InsRefusal::kVelocityMismatch);
}

TEST(InsPlausibility, APersistentStepStaysRefusedUntilAccepted) {
  InsPlausibility p;
  Stream s;
  feed_ordinary(p, s, 200);
  // A new constant offset of 0.4 m up (a re-alignment), held from now on.
  InsVerdict first = [&] {
    InsSample x = s.next();
    x.altitude_m += 0.4;
    return p.check(x);
  }();
  EXPECT_EQ(first.reason, InsRefusal::kPositionStep) << describe(first);
  EXPECT_TRUE(first.opened_chain);
  EXPECT_TRUE(p.disputed());
  EXPECT_FALSE(p.step_persistent());
  // The allowance against the accepted track grows with time (1 m/s x dt), so it would cover 0.4 m
  // after 0.35 s: the chain must stay refused however long it lasts.
  for (int i = 0; i < 300; ++i) {
    InsSample x = s.next();
    x.altitude_m += 0.4;
    const InsVerdict v = p.check(x);
    ASSERT_EQ(v.reason, InsRefusal::kUnconfirmedStep) << i << ": " << describe(v);
    EXPECT_TRUE(v.continued_chain);
  }
  EXPECT_TRUE(p.step_persistent());
  EXPECT_LT(p.chain_attitude_step_deg(), 0.5);
  p.accept_chain();
  EXPECT_FALSE(p.disputed());
  for (int i = 0; i < 200; ++i) {
    InsSample x = s.next();
    x.altitude_m += 0.4;
    ASSERT_TRUE(p.check(x).accepted()) << i;
  }
  // And the old level is now the step.
  EXPECT_EQ(p.check(s.next()).reason, InsRefusal::kPositionStep);
}

TEST(InsPlausibility, AShortRunOfBadSamplesIsASpikeNotAStep) {
  InsPlausibility p;
  Stream s;
  feed_ordinary(p, s, 200);
  for (int i = 0; i < 5; ++i) {
    InsSample x = s.next();
    x.altitude_m += 0.4;
    EXPECT_FALSE(p.check(x).accepted());
  }
  EXPECT_TRUE(p.disputed());
  EXPECT_FALSE(p.step_persistent());
  EXPECT_TRUE(p.check(s.next()).accepted());
  EXPECT_FALSE(p.disputed());
}

TEST(InsPlausibility, BunchedSamplesUseTheDeviceTimeButALyingOneWidensNothing) {
  // Held up on the line, two samples arrive 0.1 ms apart; the INS's own clock says 10 ms.
  InsPlausibility p;
  Stream s(0.9);
  feed_ordinary(p, s, 100);
  InsSample a = s.next();
  InsSample b = s.next();
  b.t_s = a.t_s + 1e-4;
  b.roll_deg = a.roll_deg + 1.0;  // 0.6 + 0.5 degree allowed over 10 ms, 0.506 over 0.1 ms
  EXPECT_TRUE(p.check(a).accepted());
  EXPECT_TRUE(p.check(b).accepted()) << describe(p.check(b));
  // A device time 1000 s ahead does not make a 111 m step a motion.
  InsSample c = s.next();
  c.t_s = b.t_s + 0.01;
  c.gps_time_s += 1000;
  c.latitude_deg += 0.001;
  EXPECT_EQ(p.check(c).reason, InsRefusal::kPositionStep);
}

TEST(InsPlausibility, AfterASilenceATrackTheOldOneDoesNotExplainStartsANewOne) {
  // The INS silent for 2 s, then back 10 m north (a restart that re-initialised its position):
  // beyond what 2 s at the top speed explain.
  constexpr double kJumpDeg = 10.0 / kNorthMPerDeg;
  InsPlausibility p;
  Stream s;
  feed_ordinary(p, s, 300);
  for (int i = 0; i < 200; ++i) s.next();
  InsSample x = s.next();
  x.latitude_deg += kJumpDeg;
  // The physical limits still hold after a silence.
  InsSample absurd = x;
  absurd.vn_mps = 999;
  EXPECT_EQ(p.check(absurd).reason, InsRefusal::kSpeed);
  const InsVerdict v = p.check(x);
  EXPECT_TRUE(v.accepted()) << describe(v);
  EXPECT_TRUE(v.restarted);
  for (int i = 0; i < 100; ++i) {
    InsSample y = s.next();
    y.latitude_deg += kJumpDeg;
    const InsVerdict w = p.check(y);
    ASSERT_TRUE(w.accepted()) << i << ": " << describe(w);
    EXPECT_FALSE(w.restarted);
  }
  EXPECT_FALSE(p.disputed());
}

TEST(InsPlausibility, AfterASilenceASampleOnTheOldTrackIsNoRestart) {
  InsPlausibility p;
  Stream s;
  feed_ordinary(p, s, 300);
  for (int i = 0; i < 200; ++i) s.next();
  const InsVerdict v = p.check(s.next());
  EXPECT_TRUE(v.accepted()) << describe(v);
  EXPECT_FALSE(v.restarted);
}

TEST(InsPlausibility, AChainOpenWhenTheInsFallsSilentEndsWhenItComesBack) {
  // A persistent 0.4 m step the fixes never confirmed (no target in view), then 2 s of silence:
  // the INS coming back on the new level starts a new track instead of refusing it for good.
  InsPlausibility p;
  Stream s;
  feed_ordinary(p, s, 200);
  for (int i = 0; i < 50; ++i) {
    InsSample x = s.next();
    x.altitude_m += 0.4;
    EXPECT_FALSE(p.check(x).accepted());
  }
  EXPECT_TRUE(p.disputed());
  for (int i = 0; i < 200; ++i) s.next();
  InsSample x = s.next();
  x.altitude_m += 0.4;
  const InsVerdict v = p.check(x);
  EXPECT_TRUE(v.accepted() && v.restarted) << describe(v);
  EXPECT_FALSE(p.disputed());
}

TEST(InsPlausibility, DisabledAcceptsEverything) {
  InsPlausibilityParams params;
  params.enabled = false;
  InsPlausibility p(params);
  Stream s;
  feed_ordinary(p, s, 10);
  InsSample x = s.next();
  x.altitude_m = 99999;
  EXPECT_TRUE(p.check(x).accepted());
}

}  // namespace
}  // namespace rhpos::fusion
