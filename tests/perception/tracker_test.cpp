#include "perception/target_tracker.hpp"

#include <gtest/gtest.h>

#include "fusion/frames.hpp"

namespace rhpos::perception {
namespace {

TargetFix fix_at(const Eigen::Vector3d& c_B, double t_s) {
  TargetFix f;
  f.valid = true;
  f.c_B_m = c_B;
  f.t_s = t_s;
  return f;
}

TEST(Tracker, ANewTrackPublishesAfterConsistentFixes) {
  TargetParams p;
  p.track_acquire_frames = 2;
  TargetTracker tr(p);
  const Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  EXPECT_FALSE(tr.predict(0.0, R).has_value());
  TargetFix a = fix_at({0, -6, 0.5}, 0.0);
  EXPECT_FALSE(tr.update(a, R));
  EXPECT_FALSE(a.valid);
  EXPECT_EQ(a.reason, NoFixReason::kInconsistent);
  TargetFix b = fix_at({0.01, -6.0, 0.5}, 0.1);
  EXPECT_TRUE(tr.update(b, R));
  EXPECT_TRUE(b.valid);
  EXPECT_TRUE(tr.tracking());
  const auto pred = tr.predict(0.2, R);
  ASSERT_TRUE(pred.has_value());
  EXPECT_LT((*pred - b.c_B_m).norm(), 1e-12);
}

TEST(Tracker, RejectsAJumpAndFollowsTheAttitude) {
  TargetParams p;
  p.tracking_gate_m = 0.5;
  TargetTracker tr(p);
  const Eigen::Matrix3d R0 = Eigen::Matrix3d::Identity();
  TargetFix a = fix_at({0, -6, 0.5}, 0.0), b = fix_at({0, -6, 0.5}, 0.1);
  tr.update(a, R0);
  ASSERT_TRUE(tr.update(b, R0));
  // A look-alike 1.5 m to the side is refused.
  TargetFix jump = fix_at({1.5, -6, 0.5}, 0.2);
  EXPECT_FALSE(tr.update(jump, R0));
  EXPECT_EQ(jump.reason, NoFixReason::kInconsistent);
  // The machine turns 10 degree: the target moves in the body frame, the prediction moves with it.
  const Eigen::Matrix3d R_B_T = fusion::rotation_from_ypr({10, 0, 0});
  const Eigen::Matrix3d R1 = R_B_T.transpose();
  const Eigen::Vector3d expected = R1.transpose() * Eigen::Vector3d(0, -6, 0.5);
  const auto pred = tr.predict(0.3, R1);
  ASSERT_TRUE(pred.has_value());
  EXPECT_LT((*pred - expected).norm(), 1e-9);
  TargetFix turned = fix_at(expected + Eigen::Vector3d(0.02, 0, 0), 0.3);
  EXPECT_TRUE(tr.update(turned, R1));
  // The body moves 0.3 m toward the target (tunnel -Y) in 1 s: the prediction accounts for it.
  const Eigen::Vector3d v_T(0, -0.3, 0);
  const auto moved = tr.predict(1.3, R1, v_T);
  ASSERT_TRUE(moved.has_value());
  EXPECT_LT((*moved - R1.transpose() * (R1 * turned.c_B_m - v_T * 1.0)).norm(), 1e-9);
}

TEST(Tracker, DropsAStaleTrackAndReacquires) {
  TargetParams p;
  p.track_lost_s = 1.0;
  TargetTracker tr(p);
  const Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  TargetFix a = fix_at({0, -6, 0.5}, 0.0), b = fix_at({0, -6, 0.5}, 0.1);
  tr.update(a, R);
  ASSERT_TRUE(tr.update(b, R));
  EXPECT_FALSE(tr.predict(2.0, R).has_value());
  // Far away and late: a new tentative track, not a rejection against the old one.
  TargetFix c = fix_at({1.0, -4, 0.5}, 2.0), d = fix_at({1.0, -4, 0.5}, 2.1);
  EXPECT_FALSE(tr.update(c, R));
  EXPECT_TRUE(tr.update(d, R));
}

TEST(Tracker, AllowsForTheMotionBetweenFixesAfterADrive) {
  TargetParams p;
  TargetTracker tr(p);
  const Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d tight = 1e-6 * Eigen::Matrix3d::Identity();  // 1 mm fixes
  TargetFix a = fix_at({0, -6, 0.5}, 0.0), b = fix_at({0, -6, 0.5}, 0.1);
  a.cov_B_m2 = b.cov_B_m2 = tight;
  tr.update(a, R);
  ASSERT_TRUE(tr.update(b, R));
  // 0.9 s later, after a drive at 0.2 m/s whose estimated velocity was 5 cm/s off: 4.5 cm of
  // unexplained motion is within what the velocity error allows over that time.
  TargetFix c = fix_at({0, -6.0 - 0.18 - 0.045, 0.5}, 1.0);
  c.cov_B_m2 = tight;
  EXPECT_TRUE(tr.update(c, R, Eigen::Vector3d(0, 0.2, 0)));
}

TEST(Tracker, RefusedFixesThatAgreeTakeTheTrackOverFromABadFix) {
  TargetParams p;
  p.track_acquire_frames = 2;
  TargetTracker tr(p);
  const Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d tight = 1e-6 * Eigen::Matrix3d::Identity();
  // The track was born on two-ring caps 12 cm off in z, with a covariance they do not deserve.
  TargetFix a = fix_at({0, -6, 0.62}, 0.0), b = fix_at({0, -6, 0.62}, 0.1);
  a.cov_B_m2 = b.cov_B_m2 = tight;
  tr.update(a, R);
  ASSERT_TRUE(tr.update(b, R));
  // ... the good fixes after it disagree with it; the first is refused, the second agrees with
  // the first and the track follows them from then on.
  TargetFix g1 = fix_at({0, -6, 0.5}, 0.3), g2 = fix_at({0.005, -6, 0.5}, 0.4), g3 = fix_at({0, -6, 0.5}, 0.5);
  g1.cov_B_m2 = g2.cov_B_m2 = g3.cov_B_m2 = tight;
  EXPECT_FALSE(tr.update(g1, R));
  EXPECT_TRUE(tr.update(g2, R));
  EXPECT_TRUE(tr.update(g3, R));
  // One look-alike frame never takes the track: it is refused and the next good fix is accepted.
  TargetFix odd = fix_at({0, -6, 0.7}, 0.6), g4 = fix_at({0, -6, 0.5}, 0.7);
  odd.cov_B_m2 = g4.cov_B_m2 = tight;
  EXPECT_FALSE(tr.update(odd, R));
  EXPECT_TRUE(tr.update(g4, R));
}

}  // namespace
}  // namespace rhpos::perception
