// The navigation-filter interface: each fusion mode behind it, by what the localizer relies on
// (which solution a fix is placed against, which R a fix gets, what a fix does to the estimate).
#include "fusion/navigation_filter.hpp"

#include <cmath>

#include <gtest/gtest.h>

namespace rhpos::fusion {
namespace {

NavigationSetup setup(FilterMode mode) {
  NavigationSetup s;
  s.params.mode = mode;
  s.params.fix_sigma_m = 0.02;
  s.params.initial_position_sigma_m = 0.5;
  s.params.gate_chi2 = 11.34;
  s.latitude_deg = 34.26;
  s.altitude_m = 412;
  return s;
}

InsTrack still_track(double t0_s, double t1_s, const Eigen::Vector3d& p_m) {
  InsTrack track(3.0);
  for (double t = t0_s; t <= t1_s + 1e-9; t += 0.01) {
    InsState s;
    s.t_s = t;
    s.p_T_B_m = p_m;
    track.push(s);
  }
  return track;
}

FixMeasurement fix_at(double t_s, const Eigen::Vector3d& z_m, const Eigen::Vector3d& p_ins_m, double sigma_m) {
  FixMeasurement m;
  m.t_s = t_s;
  m.t_arrival_s = t_s + 0.05;
  m.z_m = z_m;
  m.p_lidar_B_m = p_ins_m + z_m;
  m.R_m2 = sigma_m * sigma_m * Eigen::Matrix3d::Identity();
  m.los_T_m = Eigen::Vector3d(0, -6, 2);
  return m;
}

TEST(NavigationFilter, EachModeIsBuiltWithWhatTheLocalizerAsksOfIt) {
  for (const FilterMode mode : {FilterMode::kPaper, FilterMode::kFull, FilterMode::kStrapdown}) {
    const auto f = make_navigation_filter(setup(mode));
    EXPECT_EQ(f->mode(), mode);
    EXPECT_EQ(f->own_mechanisation(), mode == FilterMode::kStrapdown) << name(mode);
    EXPECT_EQ(f->places_fixes_in_time(), mode != FilterMode::kPaper) << name(mode);
    EXPECT_EQ(f->checks_motion(), mode == FilterMode::kFull) << name(mode);
    EXPECT_EQ(f->ready(), mode != FilterMode::kStrapdown) << name(mode);
  }
}

TEST(NavigationFilter, ThePaperFormPairsAFixWithTheLatestSampleAndUsesItsFixedR) {
  const auto f = make_navigation_filter(setup(FilterMode::kPaper));
  const InsTrack ins = still_track(10.0, 11.0, Eigen::Vector3d(1, 2, 3));
  // A fix of 0.5 s ago meets the newest sample, not the one of its own time.
  const std::optional<InsState> at = f->at_fix(10.5, ins);
  ASSERT_TRUE(at);
  EXPECT_DOUBLE_EQ(at->t_s, ins.latest()->t_s);
  const Eigen::Matrix3d big = 4.0 * Eigen::Matrix3d::Identity();
  EXPECT_TRUE(f->fix_covariance(big, big, 1.0).isApprox(0.02 * 0.02 * Eigen::Matrix3d::Identity()));
}

TEST(NavigationFilter, AFixPullsTheCorrectedPositionTowardItInEveryIndirectMode) {
  for (const FilterMode mode : {FilterMode::kPaper, FilterMode::kFull}) {
    const auto f = make_navigation_filter(setup(mode));
    const Eigen::Vector3d p(1, 2, 3);
    const InsTrack ins = still_track(10.0, 11.0, p);
    f->advance_to(11.0);
    const Eigen::Vector3d z(0.10, -0.05, 0.02);  // the INS is this far off
    const FixVerdict v = f->apply_fix(fix_at(11.0, z, p, 0.005), 0.0);
    EXPECT_EQ(v.outcome, FixOutcome::kAccepted) << name(mode);
    const std::optional<NavigationEstimate> e = f->now(ins);
    ASSERT_TRUE(e);
    // From a 0.5 m start-up sigma, a 5 mm fix moves the estimate nearly all the way.
    EXPECT_LT((e->state.p_T_B_m - (p + z)).norm(), 0.01) << name(mode);
    EXPECT_LT(std::sqrt(e->position_cov_m2.trace()), 0.02) << name(mode);
    EXPECT_LT((f->held_correction_m() - z).norm(), 0.01) << name(mode);
  }
}

TEST(NavigationFilter, FullModePublishesTheShareOfTheFixErrorTheNextFixesRepeat) {
  const auto f = make_navigation_filter(setup(FilterMode::kFull));
  const Eigen::Matrix3d perception = 0.004 * 0.004 * Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d chain = 0.006 * 0.006 * Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d R = f->fix_covariance(chain, perception, 1.0);
  EXPECT_TRUE(R.isApprox(chain + perception));
  const InsTrack ins = still_track(10.0, 11.0, Eigen::Vector3d::Zero());
  f->advance_to(11.0);
  const std::optional<NavigationEstimate> e = f->now(ins);
  ASSERT_TRUE(e);
  EXPECT_TRUE(e->published_cov_m2.isApprox(e->position_cov_m2 + perception));
  // Moving, the fixes decorrelate: nothing shared is added.
  f->fix_covariance(chain, perception, 0.0);
  EXPECT_TRUE(f->now(ins)->published_cov_m2.isApprox(f->now(ins)->position_cov_m2));
}

TEST(NavigationFilter, StrapdownNavigatesOnlyOnceSeededAndPublishesItsOwnSolution) {
  const auto f = make_navigation_filter(setup(FilterMode::kStrapdown));
  const InsTrack ins = still_track(10.0, 11.0, Eigen::Vector3d(1, 2, 3));
  const Eigen::Vector3d w = Eigen::Vector3d::Zero();
  const Eigen::Vector3d up(0, 0, 9.79);
  EXPECT_FALSE(f->on_imu(10.0, w, up, true, ins).navigated);
  EXPECT_FALSE(f->now(ins));  // its own track is empty: the INS's does not stand in
  f->seed(*ins.latest());
  EXPECT_TRUE(f->ready());
  ImuStep last;
  for (int i = 1; i <= 50; ++i) last = f->on_imu(11.0 + 0.01 * i, w, up, true, ins);
  EXPECT_TRUE(last.navigated);
  const std::optional<NavigationEstimate> e = f->now(ins);
  ASSERT_TRUE(e);
  EXPECT_DOUBLE_EQ(e->state.t_s, 11.5);
  EXPECT_LT((e->state.p_T_B_m - Eigen::Vector3d(1, 2, 3)).norm(), 0.05);
}

}  // namespace
}  // namespace rhpos::fusion
