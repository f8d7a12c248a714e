// The target watch on its own: a target pushed while the body stands is flagged, the fixes' noise
// and a moving body are not, a far target's centimetre fixes need a larger push, and an
// acknowledgement clears the flag.
#include <gtest/gtest.h>

#include <random>

#include "fusion/localizer/target_watch.hpp"

namespace {

using rhpos::fusion::TargetWatch;
using rhpos::fusion::TargetWatchParams;
using Eigen::Vector3d;

struct World {
  TargetWatch watch{TargetWatchParams{}, 2};
  std::mt19937 gen{3};
  std::normal_distribution<double> n01{0, 1};
  Vector3d body{0.5, 6.0, -2.25};
  Vector3d target_shift{0, 0, 0};
  double fix_std_m = 0.005;
  double speed_mps = 0;

  /// Runs from t0 to t1: INS at 100 Hz (velocity reported), fixes of target 0 at 10 Hz.
  void run(double t0, double t1, bool with_velocity = true) {
    for (int k = 0; t0 + 0.01 * k < t1; ++k) {
      const double t = t0 + 0.01 * k;
      body.y() += speed_mps * 0.01;
      const Vector3d v(0, speed_mps, 0);
      watch.on_ins(t, body, with_velocity ? &v : nullptr, Eigen::Quaterniond::Identity());
      if (k % 10 == 0) {
        // The fixes assume the target where surveyed: a pushed target moves them the other way.
        const Vector3d noise(n01(gen), n01(gen), n01(gen));
        watch.on_fix(t, 0, body - target_shift + fix_std_m * noise, Vector3d::Constant(fix_std_m));
      }
    }
  }
};

TEST(TargetWatch, APushWhileStandingIsFlaggedWithinSeconds) {
  World w;
  w.run(0, 10);
  EXPECT_TRUE(w.watch.standing());
  EXPECT_EQ(w.watch.disturbed_mask(), 0u);
  w.target_shift = {0.05, 0, 0};
  double flagged_at = -1;
  for (double t = 10; t < 20 && flagged_at < 0; t += 0.1) {
    w.run(t, t + 0.1);
    if (w.watch.disturbed_mask() & 1u) flagged_at = t + 0.1;
  }
  ASSERT_GT(flagged_at, 0) << "a 5 cm push was never flagged";
  EXPECT_LT(flagged_at - 10, 5.0);
  EXPECT_GT(flagged_at - 10, 1.0);  // it waits for the median and the confirmation
  EXPECT_EQ(w.watch.flags(), 1u);
  EXPECT_NEAR(w.watch.last_shift_m(), 0.05, 0.01);
  // It stays flagged, standing or not, until acknowledged.
  w.speed_mps = 0.1;
  w.run(20, 25);
  EXPECT_EQ(w.watch.disturbed_mask(), 1u);
  w.watch.acknowledge();
  EXPECT_EQ(w.watch.disturbed_mask(), 0u);
}

TEST(TargetWatch, NoiseAndSmallPushesAreNotFlagged) {
  World w;
  w.fix_std_m = 0.01;
  w.run(0, 60);
  EXPECT_EQ(w.watch.disturbed_mask(), 0u);
  w.target_shift = {0.015, 0.01, 0};  // under the 3 cm threshold
  w.run(60, 90);
  EXPECT_EQ(w.watch.disturbed_mask(), 0u);
  EXPECT_EQ(w.watch.flags(), 0u);
}

TEST(TargetWatch, FixesOfCentimetresNeedMoreThanTheThreshold) {
  // Far from the target a fix has two lines and 4 cm of std: a 4 cm shift of its median is chance.
  World w;
  w.fix_std_m = 0.04;
  w.run(0, 10);
  w.target_shift = {0.0, 0.04, 0};
  w.run(10, 30);
  EXPECT_EQ(w.watch.disturbed_mask(), 0u);
  w.target_shift = {0.0, 0.15, 0};
  w.run(30, 40);
  EXPECT_EQ(w.watch.disturbed_mask(), 1u);
}

TEST(TargetWatch, AMovingBodyIsNeverWatched) {
  // The machine trams at 5 cm/s: the fixes move with it, and that is not a push.
  World w;
  w.speed_mps = 0.05;
  w.run(0, 30);
  EXPECT_FALSE(w.watch.standing());
  EXPECT_EQ(w.watch.disturbed_mask(), 0u);
  // Nor when the INS reports no velocity (NMEA): its positions tell.
  World g;
  g.speed_mps = 0.05;
  g.run(0, 30, false);
  EXPECT_FALSE(g.watch.standing());
  EXPECT_EQ(g.watch.disturbed_mask(), 0u);
  g.speed_mps = 0;
  g.run(30, 35, false);
  EXPECT_TRUE(g.watch.standing());
}

TEST(TargetWatch, APushSeenAfterTheMachineStopsAgainIsNotReflagged) {
  // After an acknowledgement the watch starts again from where the fixes now put the body: the
  // target as it now hangs (re-surveyed or not) is the reference.
  World w;
  w.run(0, 5);
  w.target_shift = {0.06, 0, 0};
  w.run(5, 15);
  ASSERT_EQ(w.watch.disturbed_mask(), 1u);
  w.watch.acknowledge();
  w.run(15, 40);
  EXPECT_EQ(w.watch.disturbed_mask(), 0u);
}

TEST(TargetWatch, OffDoesNothing) {
  TargetWatchParams p;
  p.enabled = false;
  World w;
  w.watch = TargetWatch(p, 2);
  w.run(0, 5);
  w.target_shift = {0.1, 0, 0};
  w.run(5, 20);
  EXPECT_EQ(w.watch.disturbed_mask(), 0u);
}

}  // namespace
