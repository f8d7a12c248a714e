// The localizer with synthetic INS samples, IMU samples and target fixes made here from a known
// truth: time alignment through the whole chain, gating, dead reckoning, target handover without
// a jump, and the strapdown mode holding still with zero-velocity updates.
#include "fusion/localizer/localizer.hpp"
#include "fusion/noise_adapter.hpp"
#include "fusion/strapdown.hpp"
#include "config/localizer_params.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>

#include <gtest/gtest.h>

namespace rhpos::fusion {
namespace {

config::Config base_config() {
  config::Config c;
  c.survey.tunnel = {270.13, 0.02, 0.25};
  c.survey.targets.push_back({1, 34.2641234, 108.9412345, 412.35});
  c.ins.extrinsics.position_m = {0.2, 0.8, 0.6};
  c.body.reference_point_m = {0.0, -4.0, -0.5};
  c.fusion.mode = FilterMode::kFull;
  c.perception.mode = perception::PerceptionMode::kPaper;  // fixes are fed directly
  return c;
}

/// The truth: body origin in T moving along +Y with a sway in X, yawing with the sway.
struct Truth {
  double speed_mps = 0.1;
  double y0_m = 6.0;
  Eigen::Vector3d p(double t) const { return {0.3 * std::sin(0.2 * t), y0_m + speed_mps * t, -1.0}; }
  Eigen::Vector3d v(double t) const { return {0.06 * std::cos(0.2 * t), speed_mps, 0}; }
  YprDeg attitude(double t) const { return {3.0 * std::sin(0.2 * t), 0.5, -0.3}; }  // B relative to T
  Eigen::Matrix3d R_T_B(double t) const { return rotation_from_ypr(attitude(t)).transpose(); }
};

/// An INS sample of the truth, with a slowly growing position error (the INS drift).
InsSample ins_sample(const Localizer& loc, const config::Config& c, const Truth& truth, double t,
                     const Eigen::Vector3d& error_T_m) {
  const TunnelFrame& tf = loc.tunnel();
  const Eigen::Matrix3d R_T_B = truth.R_T_B(t);
  const Eigen::Vector3d lever(c.ins.extrinsics.position_m[0], c.ins.extrinsics.position_m[1],
                              c.ins.extrinsics.position_m[2]);
  const Eigen::Vector3d p_T_I = truth.p(t) + R_T_B * lever + error_T_m;
  const Eigen::Vector3d lla = tf.lla_from_p_T(p_T_I);
  const Eigen::Matrix3d R_N_B = tf.R_T_N.transpose() * R_T_B;
  const YprDeg a = ypr_from_rotation(R_N_B.transpose());  // R_I_N with R_I_B = I
  InsSample s;
  s.t_s = t;
  s.has_position = s.has_attitude = s.has_velocity = true;
  s.latitude_deg = lla.x();
  s.longitude_deg = lla.y();
  s.altitude_m = lla.z();
  s.heading_deg = std::fmod(-a.yaw + 360.0, 360.0);
  s.pitch_deg = a.pitch;
  s.roll_deg = a.roll;
  const Eigen::Vector3d v_N = tf.R_T_N.transpose() * truth.v(t);
  s.ve_mps = v_N.x();
  s.vn_mps = v_N.y();
  s.vu_mps = v_N.z();
  s.mode = InsMode::kPureInertial;
  return s;
}

/// What perception reports for the target at `target_T` seen from the truth at t.
perception::TargetFix target_fix(const Truth& truth, double t, const Eigen::Vector3d& target_T,
                                 const Eigen::Vector3d& noise_B_m, double sigma_m) {
  perception::TargetFix f;
  f.valid = true;
  f.t_s = t;
  f.c_B_m = truth.R_T_B(t).transpose() * (target_T - truth.p(t)) + noise_B_m;
  f.cov_B_m2 = sigma_m * sigma_m * Eigen::Matrix3d::Identity();
  f.method = perception::FixMethod::kFixedRadius;
  return f;
}

Eigen::Vector3d ref_truth(const config::Config& c, const Truth& truth, double t) {
  const Eigen::Vector3d ref(c.body.reference_point_m[0], c.body.reference_point_m[1], c.body.reference_point_m[2]);
  return truth.p(t) + truth.R_T_B(t) * ref;
}

Eigen::Vector3d xyz(const FusedPose& p) { return {p.x_m, p.y_m, p.z_m}; }

/// Drives a localizer over `duration` s: INS at 100 Hz with a drift, fixes at 10 Hz delivered
/// `delay_s` after the time they describe. Returns every pose.
std::vector<FusedPose> run(Localizer& loc, const config::Config& c, const Truth& truth, double duration_s,
                           double delay_s, unsigned seed, double fixes_until_s = 1e9,
                           std::vector<FixRecord>* fixes_out = nullptr) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  const double sigma = 0.02;
  std::vector<std::pair<double, perception::TargetFix>> pending;
  double next_fix_t = 0.0537;
  std::vector<FusedPose> poses;
  for (int k = 0; k * 0.01 <= duration_s + 1e-9; ++k) {
    const double t = k * 0.01;
    // The INS drifts: 5 cm offset growing by 2 mm/s, a little wander.
    const Eigen::Vector3d err(0.05 + 0.002 * t, -0.03 + 0.001 * t, 0.02 * std::sin(0.05 * t));
    loc.on_ins(ins_sample(loc, c, truth, t, err));
    while (next_fix_t <= t && next_fix_t <= fixes_until_s) {
      const Eigen::Vector3d noise(sigma * n(rng), sigma * n(rng), sigma * n(rng));
      pending.push_back({next_fix_t + delay_s, target_fix(truth, next_fix_t, Eigen::Vector3d::Zero(), noise, sigma)});
      next_fix_t += 0.1;
    }
    while (!pending.empty() && pending.front().first <= t + 1e-12) {
      loc.on_fix(pending.front().second, t);
      pending.erase(pending.begin());
    }
    loc.take_poses(poses);
  }
  if (fixes_out) loc.take_fixes(*fixes_out);
  return poses;
}

TEST(Localizer, FusedPoseFollowsTheTruthAtTheInsRate) {
  const config::Config c = base_config();
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  const std::vector<FusedPose> poses = run(loc, c, truth, 30.0, 0.06, 1);
  ASSERT_EQ(poses.size(), 3001u);  // one pose per INS sample
  double sq = 0;
  int n = 0;
  for (const FusedPose& p : poses) {
    if (p.t_s < 5) continue;
    sq += (xyz(p) - ref_truth(c, truth, p.t_s)).squaredNorm();
    ++n;
    EXPECT_TRUE(p.status & kStatusFusedValid);
  }
  const double rms = std::sqrt(sq / n);
  EXPECT_LT(rms, 0.015);
  // The attitude is that of B in T: the INS's (exact here) corrected by full mode's estimate of its
  // error, which the fixes alone barely move.
  const FusedPose& last = poses.back();
  EXPECT_NEAR(last.yaw_deg, truth.attitude(last.t_s).yaw, 0.005);
  EXPECT_NEAR(last.pitch_deg, 0.5, 0.005);
  // The gate is at 99 %: about one fix in a hundred of a consistent stream is refused.
  EXPECT_LE(loc.counters().fixes_rejected, loc.counters().fixes_accepted / 50);
  EXPECT_GT(loc.counters().fixes_accepted, 280u);
  EXPECT_EQ(loc.counters().fixes_rejected_motion, 0u);  // good fixes move as the INS does
}

TEST(Localizer, FixDelayedBy100msGivesTheSameEstimateAsOnTime) {
  config::Config c = base_config();
  // The innovation-driven noise scale sees the innovations in arrival order: off, for exactness.
  c.fusion.adaptive_noise = false;
  const Truth truth;
  Localizer on_time(config::localizer_params(c)), late(config::localizer_params(c));
  // The same fixes (same seed): on time they reach fusion at the first INS sample after their time.
  // Fixes stop before the end so that both have applied all of them.
  const std::vector<FusedPose> a = run(on_time, c, truth, 20.0, 0.0, 3, 19.5);
  const std::vector<FusedPose> b = run(late, c, truth, 20.0, 0.1, 3, 19.5);
  EXPECT_EQ(on_time.counters().fixes_accepted, late.counters().fixes_accepted);
  ASSERT_EQ(a.size(), b.size());
  const double d = (xyz(a.back()) - xyz(b.back())).norm();
  EXPECT_LT(d, 1e-6);
  EXPECT_LT((xyz(b.back()) - ref_truth(c, truth, b.back().t_s)).norm(), 0.02);
}

TEST(Localizer, OutlierFixIsRejectedAndCounted) {
  const config::Config c = base_config();
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  run(loc, c, truth, 10.0, 0.05, 4);
  const uint64_t rejected_before = loc.counters().fixes_rejected;
  const FusedPose before = *loc.latest_pose();
  // A look-alike 40 cm off the target.
  perception::TargetFix bad = target_fix(truth, 9.95, Eigen::Vector3d::Zero(), Eigen::Vector3d(0.0, 0.4, 0.1), 0.02);
  loc.on_fix(bad, 10.0);
  std::vector<FixRecord> fixes;
  loc.take_fixes(fixes);
  ASSERT_FALSE(fixes.empty());
  EXPECT_EQ(fixes.back().outcome, FixOutcome::kRejectedGate);
  EXPECT_GT(fixes.back().nis, c.fusion.gate_chi2);
  EXPECT_EQ(loc.counters().fixes_rejected, rejected_before + 1);
  InsSample next = ins_sample(loc, c, truth, 10.01, Eigen::Vector3d(0.07, -0.02, 0.0));
  loc.on_ins(next);
  EXPECT_LT((xyz(*loc.latest_pose()) - xyz(before)).norm(), 0.01);
}

/// A fix whose own std is metres (a look-alike of another size) would pass any gate: refused,
/// counted, and the filter still waits for its first fix.
TEST(Localizer, AFixThatLocatesNothingIsRefusedEvenAsTheFirst) {
  const config::Config c = base_config();
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  for (int k = 0; k <= 50; ++k) loc.on_ins(ins_sample(loc, c, truth, k * 0.01, Eigen::Vector3d::Zero()));
  // 1.4 m from the target, with a 1 m std: inside the start-up gate of any std.
  perception::TargetFix vague = target_fix(truth, 0.45, Eigen::Vector3d::Zero(), Eigen::Vector3d(0.8, 1.0, 0.6), 1.0);
  loc.on_fix(vague, 0.5);
  std::vector<FixRecord> fixes;
  loc.take_fixes(fixes);
  ASSERT_EQ(fixes.size(), 1u);
  EXPECT_EQ(fixes[0].outcome, FixOutcome::kRejectedGate);
  EXPECT_EQ(loc.counters().fixes_rejected_uninformative, 1u);
  EXPECT_EQ(loc.counters().fixes_accepted, 0u);
  ASSERT_TRUE(loc.pose_now());
  EXPECT_TRUE(loc.pose_now()->status & kStatusInitialising);
  // A fix of 0.2 m std is still one.
  loc.on_fix(target_fix(truth, 0.46, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 0.19), 0.5);
  EXPECT_EQ(loc.counters().fixes_accepted, 1u);
}

/// Valid only from fusion.valid_after_first_fix_s after the first fix, initialising until then.
TEST(Localizer, ThePoseIsValidOnlyHalfASecondAfterTheFirstFix) {
  const config::Config c = base_config();
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  std::vector<FixRecord> fixes;
  const std::vector<FusedPose> poses = run(loc, c, truth, 3.0, 0.05, 7, 1e9, &fixes);
  double first_fix_s = -1;
  for (const FixRecord& f : fixes)
    if (f.outcome == FixOutcome::kAccepted) {
      first_fix_s = f.t_s;
      break;
    }
  ASSERT_GT(first_fix_s, 0);
  double first_valid_s = -1;
  for (const FusedPose& p : poses) {
    if (p.t_s < first_fix_s + c.fusion.valid_after_first_fix_s - 1e-9) {
      EXPECT_FALSE(p.status & kStatusFusedValid) << p.t_s;
      if (p.t_s > first_fix_s + 0.02) {
        EXPECT_TRUE(p.status & kStatusInitialising) << p.t_s;
      }
    } else if (first_valid_s < 0 && (p.status & kStatusFusedValid)) {
      first_valid_s = p.t_s;
    }
  }
  EXPECT_NEAR(c.fusion.valid_after_first_fix_s, 0.5, 1e-12);
  EXPECT_GT(first_valid_s, 0);
  EXPECT_LT(first_valid_s, first_fix_s + c.fusion.valid_after_first_fix_s + 0.15);
  EXPECT_FALSE(poses.back().status & kStatusInitialising);
}

TEST(Localizer, AFixMovingOtherwiseThanTheInsIsRefused) {
  config::Config c = base_config();
  // The innovation gate wide open: the motion check alone must refuse the fix.
  c.fusion.gate_chi2 = 1e6;
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  run(loc, c, truth, 10.0, 0.05, 7);
  EXPECT_EQ(loc.counters().fixes_rejected_motion, 0u);
  const uint64_t rejected_before = loc.counters().fixes_rejected;
  const FusedPose before = *loc.latest_pose();
  // 0.1 s after the last fix the sphere is seen 30 cm from where the INS's motion puts it: what a
  // second sender with its clock 0.2 s ahead gives at creeping speed plus a small shift.
  perception::TargetFix moved = target_fix(truth, 9.99, Eigen::Vector3d::Zero(), Eigen::Vector3d(0.25, 0.15, 0.05), 0.01);
  loc.on_fix(moved, 10.0);
  std::vector<FixRecord> fixes;
  loc.take_fixes(fixes);
  ASSERT_FALSE(fixes.empty());
  EXPECT_EQ(fixes.back().outcome, FixOutcome::kRejectedGate);
  EXPECT_GT(fixes.back().nis, 25.0);
  EXPECT_EQ(loc.counters().fixes_rejected_motion, 1u);
  EXPECT_EQ(loc.counters().fixes_rejected, rejected_before + 1);
  loc.on_ins(ins_sample(loc, c, truth, 10.01, Eigen::Vector3d(0.07, -0.02, 0.0)));
  EXPECT_LT((xyz(*loc.latest_pose()) - xyz(before)).norm(), 0.01);  // the estimate did not follow it

  // The same offset 2 s after the last accepted fix: beyond the check's interval, the (open) gate decides.
  Localizer late(config::localizer_params(c));
  run(late, c, truth, 10.0, 0.05, 7, 8.0);
  perception::TargetFix late_fix = target_fix(truth, 9.99, Eigen::Vector3d::Zero(), Eigen::Vector3d(0.25, 0.15, 0.05), 0.01);
  late.on_fix(late_fix, 10.0);
  std::vector<FixRecord> late_fixes;
  late.take_fixes(late_fixes);
  ASSERT_FALSE(late_fixes.empty());
  EXPECT_EQ(late_fixes.back().outcome, FixOutcome::kAccepted);
  EXPECT_EQ(late.counters().fixes_rejected_motion, 0u);
}

TEST(Localizer, DeadReckoningWhenFixesStop) {
  const config::Config c = base_config();
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  const std::vector<FusedPose> poses = run(loc, c, truth, 20.0, 0.05, 5, 10.0);
  const FusedPose* fused = nullptr;
  for (const FusedPose& p : poses)
    if (p.t_s > 9.0 && p.t_s < 10.0) fused = &p;
  ASSERT_NE(fused, nullptr);
  EXPECT_TRUE(fused->status & kStatusFusedValid);
  const FusedPose& last = poses.back();
  EXPECT_TRUE(last.status & kStatusDeadReckoning);
  EXPECT_TRUE(last.status & kStatusDegraded);
  EXPECT_FALSE(last.status & kStatusFusedValid);
  EXPECT_GT(last.std_x_m, fused->std_x_m);  // the covariance grows
  EXPECT_GT(last.fix_age_s, 9.0);
  EXPECT_TRUE(poses.front().status & kStatusInitialising);
}

TEST(Localizer, HandoverToASecondTargetMakesNoJump) {
  config::Config c = base_config();
  // A second target surveyed 20 m further along the tunnel, its survey 3 cm off in X and 2 cm in Z.
  const Localizer probe(config::localizer_params(c));
  const Eigen::Vector3d true_second(0.0, 20.0, 0.0);
  const Eigen::Vector3d surveyed_second = true_second + Eigen::Vector3d(0.03, 0.0, -0.02);
  const Eigen::Vector3d lla = probe.tunnel().lla_from_p_T(surveyed_second);
  c.survey.targets.push_back({2, lla.x(), lla.y(), lla.z()});
  Localizer loc(config::localizer_params(c));
  Truth truth;
  truth.speed_mps = 0.5;
  truth.y0_m = 4.0;
  std::mt19937_64 rng(8);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<FusedPose> poses;
  const double sigma = 0.005;
  for (int k = 0; k <= 4000; ++k) {
    const double t = k * 0.01;
    loc.on_ins(ins_sample(loc, c, truth, t, Eigen::Vector3d(0.04 + 0.001 * t, 0.02, -0.01)));
    if (k % 10 == 5) {
      const double tf = t - 0.04;
      // The nearer target is the one seen (switches at y = 10, the body between the two).
      const Eigen::Vector3d target = truth.p(tf).y() < 10.0 ? Eigen::Vector3d::Zero() : true_second;
      loc.on_fix(target_fix(truth, tf, target, Eigen::Vector3d(sigma * n(rng), sigma * n(rng), sigma * n(rng)), sigma),
                 t);
    }
    loc.take_poses(poses);
  }
  EXPECT_EQ(loc.counters().handovers, 1u);
  EXPECT_EQ(poses.back().target_id, 2);
  double max_step = 0;
  for (size_t i = 1; i < poses.size(); ++i) {
    if (poses[i].t_s < 3) continue;
    // Output motion minus true motion, from one INS sample to the next.
    const Eigen::Vector3d step = (xyz(poses[i]) - xyz(poses[i - 1])) -
                                 (ref_truth(c, truth, poses[i].t_s) - ref_truth(c, truth, poses[i - 1].t_s));
    max_step = std::max(max_step, step.norm());
  }
  EXPECT_LT(max_step, 0.01);
  // The anchor relaxes toward the survey: in the end the output carries the survey's offset.
  const Eigen::Vector3d final_err = xyz(poses.back()) - ref_truth(c, truth, poses.back().t_s);
  EXPECT_NEAR(final_err.x(), 0.03, 0.01);
}

TEST(Localizer, TheControllersTargetIsTheOnlyOneTakenUntilItReturnsTheChoice) {
  // Two targets both in view (fixes of each alternate); the controller selects target 2, then
  // returns the choice to automatic. An id not surveyed changes nothing.
  config::Config c = base_config();
  const Localizer probe(config::localizer_params(c));
  const Eigen::Vector3d second(0.0, 20.0, 0.0);
  const Eigen::Vector3d lla = probe.tunnel().lla_from_p_T(second);
  c.survey.targets.push_back({2, lla.x(), lla.y(), lla.z()});
  Localizer loc(config::localizer_params(c));
  Truth truth;
  std::vector<FixRecord> fixes;
  auto drive = [&](int k0, int k1) {
    for (int k = k0; k < k1; ++k) {
      const double t = k * 0.01;
      loc.on_ins(ins_sample(loc, c, truth, t, Eigen::Vector3d(0.04, 0.02, -0.01)));
      if (k % 10 == 5)
        loc.on_fix(target_fix(truth, t - 0.04, (k / 10) % 2 ? second : Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
                              0.005),
                   t);
    }
    fixes.clear();
    loc.take_fixes(fixes);
  };
  drive(0, 500);
  EXPECT_EQ(loc.selected_target_id(), 0);
  EXPECT_FALSE(loc.select_target(7));
  EXPECT_EQ(loc.selected_target_id(), 0);
  ASSERT_TRUE(loc.select_target(2));
  EXPECT_EQ(loc.selected_target_id(), 2);
  const perception::MotionPrior m = loc.prior();
  EXPECT_EQ(m.target_count, 1u);
  EXPECT_EQ(m.target_index[0], 1);
  drive(500, 1000);
  size_t taken = 0, refused = 0;
  for (const FixRecord& f : fixes) {
    if (f.outcome == FixOutcome::kAccepted) {
      ++taken;
      EXPECT_EQ(f.target_id, 2);
    }
    if (f.outcome == FixOutcome::kNotSelected) {
      ++refused;
      EXPECT_EQ(f.target_id, 1);
    }
  }
  EXPECT_GE(taken, 20u);
  EXPECT_GE(refused, 20u);
  EXPECT_EQ(loc.counters().fixes_not_selected, refused);
  ASSERT_TRUE(loc.select_target(0));
  drive(1000, 1500);
  size_t of_first = 0;
  for (const FixRecord& f : fixes) of_first += f.outcome == FixOutcome::kAccepted && f.target_id == 1;
  EXPECT_GE(of_first, 20u);
  EXPECT_EQ(loc.counters().fixes_not_selected, refused);
}

TEST(Localizer, AReinitialisationStartsTheFilterOverAndKeepsTheSequence) {
  config::Config c = base_config();
  Localizer loc(config::localizer_params(c));
  Truth truth;
  std::vector<FusedPose> poses = run(loc, c, truth, 10.0, 0.05, 3);
  ASSERT_FALSE(poses.empty());
  ASSERT_TRUE(poses.back().status & kStatusFusedValid);
  const uint64_t sequence = poses.back().sequence;
  const uint64_t accepted = loc.counters().fixes_accepted;
  loc.reinitialise();
  EXPECT_EQ(loc.counters().reinitialisations, 1u);
  EXPECT_EQ(loc.counters().fixes_accepted, accepted);
  // The next INS sample: initialising, not valid, a newer sequence; valid again after fixes.
  loc.on_ins(ins_sample(loc, c, truth, 10.01, Eigen::Vector3d(0.07, -0.02, 0.0)));
  std::vector<FusedPose> after;
  loc.take_poses(after);
  ASSERT_FALSE(after.empty());
  EXPECT_GT(after.front().sequence, sequence);
  EXPECT_TRUE(after.front().status & kStatusInitialising);
  EXPECT_FALSE(after.front().status & kStatusFusedValid);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int k = 1002; k <= 1500; ++k) {
    const double t = k * 0.01;
    loc.on_ins(ins_sample(loc, c, truth, t, Eigen::Vector3d(0.07, -0.02, 0.0)));
    if (k % 10 == 5)
      loc.on_fix(target_fix(truth, t - 0.05, Eigen::Vector3d::Zero(),
                            Eigen::Vector3d(0.02 * n(rng), 0.02 * n(rng), 0.02 * n(rng)), 0.02),
                 t);
    loc.take_poses(after);
  }
  EXPECT_TRUE(after.back().status & kStatusFusedValid);
  EXPECT_LT((xyz(after.back()) - ref_truth(c, truth, after.back().t_s)).norm(), 0.05);
  for (size_t i = 1; i < after.size(); ++i) EXPECT_GT(after[i].sequence, after[i - 1].sequence);
}

TEST(Localizer, TheSurveyErrorMakesTheFixChainItselfJumpAtHandover) {
  // Why the test above means something: the same survey error seen by the fix chain alone (no
  // filter) makes the two targets' fixes differ by 3.6 cm, where the fused output moved < 1 cm.
  const Eigen::Vector3d surveyed_second(0.03, 20.0, -0.02);
  const Truth truth;
  const Eigen::Matrix3d R_T_B = truth.R_T_B(1.0);
  const perception::TargetFix f = target_fix(truth, 1.0, Eigen::Vector3d(0, 20, 0), Eigen::Vector3d::Zero(), 0.01);
  const Eigen::Vector3d p_from_survey = lidar_fix_p_T_B(R_T_B, f.c_B_m, surveyed_second);
  EXPECT_GT((p_from_survey - truth.p(1.0)).norm(), 0.03);
}

TEST(Localizer, PaperModeHoldsTheCorrectionBetweenFixes) {
  config::Config c = base_config();
  c.fusion.mode = FilterMode::kPaper;
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  const std::vector<FusedPose> poses = run(loc, c, truth, 20.0, 0.05, 6);
  ASSERT_EQ(poses.size(), 2001u);
  double sq = 0;
  int n = 0;
  for (const FusedPose& p : poses)
    if (p.t_s > 5) {
      sq += (xyz(p) - ref_truth(c, truth, p.t_s)).squaredNorm();
      ++n;
    }
  EXPECT_LT(std::sqrt(sq / n), 0.05);
}

TEST(Localizer, ThePosesAttitudeStdIsTheFiltersOwnOrTheConfiguredInsError) {
  // Paper mode has no attitude state: the INS's configured attitude error, the same on each angle
  // for an isotropic error near level.
  config::Config c = base_config();
  c.fusion.mode = FilterMode::kPaper;
  c.fusion.fix_attitude_sigma_deg = 0.04;
  const Truth truth;
  Localizer paper(config::localizer_params(c));
  const std::vector<FusedPose> a = run(paper, c, truth, 5.0, 0.05, 6);
  ASSERT_FALSE(a.empty());
  EXPECT_NEAR(a.back().yaw_std_deg, 0.04, 0.0005);
  EXPECT_NEAR(a.back().pitch_std_deg, 0.04, 0.0005);
  EXPECT_NEAR(a.back().roll_std_deg, 0.04, 0.0005);
  // Full mode: the filter's attitude covariance, from its prior (attitude_error_sigma_deg) down by
  // what the fixes taught it, and the INS sample's own noise (attitude_noise_deg), which no filter
  // averages away: never below that noise, never above the prior and its walk.
  c = base_config();
  c.fusion.attitude_error_sigma_deg = 0.05;
  c.fusion.attitude_noise_deg = 0.01;
  Localizer full(config::localizer_params(c));
  const std::vector<FusedPose> b = run(full, c, truth, 20.0, 0.05, 6);
  ASSERT_FALSE(b.empty());
  const double prior_deg = std::hypot(0.05, 0.01);
  EXPECT_NEAR(b.front().yaw_std_deg, prior_deg, 0.001);
  for (const FusedPose& p : b) {
    EXPECT_GE(p.yaw_std_deg, 0.01);
    EXPECT_GE(p.pitch_std_deg, 0.01);
    EXPECT_LT(p.yaw_std_deg, prior_deg + 0.001);
    EXPECT_LT(p.pitch_std_deg, prior_deg + 0.001);
  }
  // The INS's attitude is exact here: the published yaw is within its std.
  EXPECT_LT(std::abs(b.back().yaw_deg - truth.attitude(b.back().t_s).yaw), 3 * b.back().yaw_std_deg);
}

/// IMU samples of a machine standing still: Earth rate and gravity (reaction) in I, with biases.
TEST(Localizer, StrapdownHoldsPositionWithZeroVelocityUpdates) {
  config::Config c = base_config();
  c.fusion.mode = FilterMode::kStrapdown;
  c.ins.use_imu = true;
  auto run_still = [&](double zupt_speed_mps) {
    config::Config cc = c;
    cc.fusion.zupt_speed_mps = zupt_speed_mps;
    Localizer loc(config::localizer_params(cc));
    Truth truth;
    truth.speed_mps = 0;
    const TunnelFrame& tf = loc.tunnel();
    const double lat = cc.survey.targets[0].latitude_deg * kDegToRad;
    const Eigen::Vector3d w_ie_N(0, 7.292115e-5 * std::cos(lat), 7.292115e-5 * std::sin(lat));
    const Eigen::Vector3d g_N(0, 0, -normal_gravity_mps2(cc.survey.targets[0].latitude_deg, cc.survey.targets[0].altitude_m));
    std::mt19937_64 rng(12);
    std::normal_distribution<double> n(0.0, 1.0);
    const Eigen::Vector3d accel_bias(2e-4, -1.5e-4, 1e-4), gyro_bias_dps(2e-4, -1e-4, 1.5e-4);
    std::vector<FusedPose> poses;
    Truth still = truth;
    still.y0_m = 6.0;
    for (int k = 0; k <= 6000; ++k) {
      const double t = k * 0.01;
      // Attitude fixed: the sway terms vanish at t = 0 only, so freeze time at 0 for the truth.
      InsSample s = ins_sample(loc, cc, still, 0.0, Eigen::Vector3d::Zero());
      s.t_s = t;
      s.ve_mps = s.vn_mps = s.vu_mps = 0;
      loc.on_ins(s);
      const Eigen::Matrix3d R_T_B = still.R_T_B(0.0);
      const Eigen::Matrix3d R_N_I = tf.R_T_N.transpose() * R_T_B;  // R_I_B = I
      ImuSample imu;
      imu.t_s = t + 0.001;
      const Eigen::Vector3d w_I = R_N_I.transpose() * w_ie_N;
      const Eigen::Vector3d f_I = -(R_N_I.transpose() * g_N);
      for (int i = 0; i < 3; ++i) {
        imu.gyro_dps[i] = w_I(i) * kRadToDeg + gyro_bias_dps(i) + 0.001 * std::sqrt(100.0) * n(rng);
        imu.accel_g[i] = (f_I(i) + accel_bias(i) + 0.0005 * std::sqrt(100.0) * n(rng)) / 9.80665;
      }
      loc.on_imu(imu);
      loc.take_poses(poses);
    }
    return std::make_pair(poses, loc.counters().zero_velocity_updates);
  };
  const auto [with_zupt, zupts] = run_still(0.005);
  const auto [without, none] = run_still(0.0);
  ASSERT_FALSE(with_zupt.empty());
  EXPECT_GT(zupts, 500u);
  EXPECT_EQ(none, 0u);
  const Eigen::Vector3d start = xyz(with_zupt.front());
  double max_drift = 0;
  for (const FusedPose& p : with_zupt) max_drift = std::max(max_drift, (xyz(p) - start).norm());
  EXPECT_LT(max_drift, 0.02);
  const double free_drift = (xyz(without.back()) - xyz(without.front())).norm();
  EXPECT_GT(free_drift, 5 * max_drift);
}

}  // namespace
}  // namespace rhpos::fusion

namespace rhpos::fusion {
namespace {

// An NMEA INS sends position (GGA, no velocity) and attitude (PASHR) in separate sentences: each
// position is paired with the attitude sentence just before it, and full mode fuses them as it
// fuses $GPFPD; a position without a recent attitude is not used.
TEST(Localizer, NmeaPositionAndAttitudeSentencesArePaired) {
  config::Config c = base_config();
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  std::mt19937_64 rng(11);
  std::normal_distribution<double> n(0.0, 1.0);
  const double sigma = 0.005;
  std::vector<FusedPose> poses;
  double next_fix_t = 0.0537;
  for (int k = 0; k * 0.01 <= 20.0 + 1e-9; ++k) {
    const double t = k * 0.01;
    const InsSample full = ins_sample(loc, c, truth, t, Eigen::Vector3d(0.05, -0.03, 0.02));
    InsSample attitude = full, position = full;
    attitude.t_s = t - 0.004;  // PASHR just before GGA
    attitude.has_position = attitude.has_velocity = false;
    position.has_attitude = position.has_velocity = false;
    // From 12 s to 13 s the PASHR sentences are lost: those GGA positions have no attitude.
    if (t < 12.0 || t >= 13.0) loc.on_ins(attitude);
    loc.on_ins(position);
    while (next_fix_t <= t) {
      const Eigen::Vector3d noise(sigma * n(rng), sigma * n(rng), sigma * n(rng));
      loc.on_fix(target_fix(truth, next_fix_t, Eigen::Vector3d::Zero(), noise, sigma), t);
      next_fix_t += 0.1;
    }
    loc.take_poses(poses);
  }
  // One pose per GGA that had an attitude: 2001 positions, of which those from 12.2 s to 13 s had
  // none recent enough (the attitude before 12 s still pairs for 0.2 s), plus the LiDAR-only ones.
  EXPECT_GE(poses.size(), 1900u);
  EXPECT_LE(poses.size(), 1935u);
  EXPECT_GE(loc.counters().ins_unusable, 70u);
  int lidar_only = 0;
  for (const FusedPose& p : poses) {
    if (p.t_s < 5) continue;
    if (p.status & kStatusLidarOnly) {
      // Past the INS timeout in the gap the fixes go out alone, with the attitude held.
      EXPECT_GT(p.t_s, 12.0 + c.fusion.ins_timeout_s) << p.t_s;
      EXPECT_LT(p.t_s, 13.0) << p.t_s;
      EXPECT_FALSE(p.status & kStatusFusedValid) << p.t_s;
      ++lidar_only;
      continue;
    }
    EXPECT_TRUE(p.status & kStatusFusedValid) << p.t_s;
    EXPECT_LT((xyz(p) - ref_truth(c, truth, p.t_s)).norm(), 0.03) << p.t_s;
    EXPECT_NEAR(p.yaw_deg, truth.attitude(p.t_s).yaw, 0.2) << p.t_s;
  }
  EXPECT_GE(lidar_only, 2);
}

// The INS falls silent for 5 s while fixes go on: past the INS timeout each fix is published
// alone, flagged LiDAR-only and not fused valid, with the last attitude; when the INS returns the
// output is fused again, with no gap in the published poses beyond one fix interval.
TEST(Localizer, LidarOnlyWhileTheInsIsSilent) {
  const config::Config c = base_config();
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(0.0, 1.0);
  const double sigma = 0.005, gap_from_s = 10.0, gap_to_s = 15.0;
  std::vector<FusedPose> poses;
  std::vector<FixRecord> fixes;
  double next_fix_t = 0.0537;
  for (int k = 0; k * 0.01 <= 25.0 + 1e-9; ++k) {
    const double t = k * 0.01;
    if (t < gap_from_s || t >= gap_to_s) loc.on_ins(ins_sample(loc, c, truth, t, Eigen::Vector3d(0.05, -0.03, 0.02)));
    while (next_fix_t <= t) {
      const Eigen::Vector3d noise(sigma * n(rng), sigma * n(rng), sigma * n(rng));
      loc.on_fix(target_fix(truth, next_fix_t, Eigen::Vector3d::Zero(), noise, sigma), t);
      next_fix_t += 0.1;
    }
    loc.take_poses(poses);
  }
  loc.take_fixes(fixes);
  int lidar_only = 0;
  double max_gap_s = 0;
  for (size_t i = 0; i < poses.size(); ++i) {
    const FusedPose& p = poses[i];
    if (i > 0) max_gap_s = std::max(max_gap_s, p.t_s - poses[i - 1].t_s);
    if (p.t_s > gap_from_s + c.fusion.ins_timeout_s + 0.2 && p.t_s < gap_to_s) {
      // The body turns by up to 3 degree over the gap; the held attitude turns the lever to the
      // reference point (4 m) with it, so a few centimetres are honest here.
      EXPECT_TRUE(p.status & kStatusLidarOnly) << p.t_s;
      EXPECT_FALSE(p.status & kStatusFusedValid) << p.t_s;
      EXPECT_FALSE(p.status & kStatusInsOk) << p.t_s;
      EXPECT_LT((xyz(p) - ref_truth(c, truth, p.t_s)).norm(), 0.25) << p.t_s;
      ++lidar_only;
    }
    if (p.t_s > gap_to_s + 1.0) {
      EXPECT_TRUE(p.status & kStatusFusedValid) << p.t_s;
      EXPECT_FALSE(p.status & kStatusLidarOnly) << p.t_s;
      EXPECT_LT((xyz(p) - ref_truth(c, truth, p.t_s)).norm(), 0.02) << p.t_s;
    }
  }
  EXPECT_GE(lidar_only, 40);  // a pose per fix over the 4.3 s of silence past the timeout
  EXPECT_LE(max_gap_s, 0.1 + c.fusion.ins_timeout_s + 1e-6);
  EXPECT_EQ(loc.counters().lidar_only_fixes, static_cast<uint64_t>(lidar_only) + 2u);
  int flagged = 0;
  for (const FixRecord& f : fixes) flagged += f.outcome == FixOutcome::kLidarOnly;
  EXPECT_EQ(static_cast<uint64_t>(flagged), loc.counters().lidar_only_fixes);
}

}  // namespace
}  // namespace rhpos::fusion

namespace rhpos::fusion {
namespace {

/// INS at 100 Hz whose position error steps by `jump_T_m` at `jump_at_s` (a re-alignment, or a
/// drift the configured noise does not allow for); fixes at 10 Hz of `fix_target_T` (the true
/// target, or a look-alike beside it) from `fixes_from_s` on, 2 cm noise, 50 ms late.
struct JumpRun {
  std::vector<FusedPose> poses;
  std::vector<FixRecord> fixes;
};
JumpRun run_with_jump(Localizer& loc, const config::Config& c, const Truth& truth, double duration_s,
                      double jump_at_s, const Eigen::Vector3d& jump_T_m, const Eigen::Vector3d& fix_target_T,
                      double fixes_from_s, double ramp_s = 0, double lasts_s = 1e9, double no_fixes_from_s = 1e9,
                      double no_fixes_to_s = 1e9) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(0.0, 1.0);
  JumpRun out;
  std::vector<std::pair<double, perception::TargetFix>> pending;
  double next_fix_t = 0.0537;
  for (int k = 0; k * 0.01 <= duration_s + 1e-9; ++k) {
    const double t = k * 0.01;
    // The step is spread over ramp_s: faster than any drift the filter allows for, slower than
    // the smoother's jump detection (a step between two samples).
    double u = ramp_s > 0 ? std::clamp((t - jump_at_s) / ramp_s, 0.0, 1.0) : (t >= jump_at_s ? 1.0 : 0.0);
    if (t >= jump_at_s + lasts_s - 1e-9) u = 0;  // a spike: the INS back on its track
    const Eigen::Vector3d err = Eigen::Vector3d(0.05, -0.03, 0.0) + u * jump_T_m;
    loc.on_ins(ins_sample(loc, c, truth, t, err));
    while (next_fix_t <= t) {
      const Eigen::Vector3d noise(0.02 * n(rng), 0.02 * n(rng), 0.02 * n(rng));
      const Eigen::Vector3d target = next_fix_t >= fixes_from_s ? fix_target_T : Eigen::Vector3d::Zero();
      // The target out of sight (or the LiDARs down) for a while: no fixes.
      if (next_fix_t < no_fixes_from_s || next_fix_t >= no_fixes_to_s)
        pending.push_back({next_fix_t + 0.05, target_fix(truth, next_fix_t, target, noise, 0.02)});
      next_fix_t += 0.1;
    }
    while (!pending.empty() && pending.front().first <= t + 1e-12) {
      loc.on_fix(pending.front().second, t);
      pending.erase(pending.begin());
    }
    loc.take_poses(out.poses);
  }
  loc.take_fixes(out.fixes);
  return out;
}

TEST(Localizer, ALockoutEndsByReanchoringToAgreeingFixes) {
  config::Config c = base_config();
  c.fusion.adaptive_noise = false;          // the re-anchor alone
  c.fusion.ins_position_smoothing_s = 0;    // the INS's run below reaches the filter as it is
  // The run is faster than the plausibility check lets through (1.25 m/s, against its own
  // velocity): off, so the gate's lockout is what is tested.
  c.ins.plausibility.enabled = false;
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  // The INS runs 25 cm sideways within 0.2 s from 10 s, faster than any drift the filter allows
  // for: the fixes are refused by the gate until the re-anchor.
  const JumpRun r =
      run_with_jump(loc, c, truth, 20.0, 10.0, Eigen::Vector3d(0.25, 0.0, 0.0), Eigen::Vector3d::Zero(), 0, 0.2);
  EXPECT_EQ(loc.counters().reanchors, 1u);
  double reanchor_t = -1;
  for (const auto& p : r.poses)
    if ((p.status & kStatusReanchored) && reanchor_t < 0) reanchor_t = p.t_s;
  ASSERT_GT(reanchor_t, 10.9) << "re-anchored before the lockout lasted reanchor_after_s";
  EXPECT_LT(reanchor_t, 12.0);
  EXPECT_EQ(loc.counters().ins_jumps, 0u);
  // While locked out the pose said so (dead reckoning after fix_timeout_s); after, it is fused again.
  for (const auto& p : r.poses) {
    const double err = (xyz(p) - ref_truth(c, truth, p.t_s)).norm();
    if (p.t_s > reanchor_t + 1.0) {
      EXPECT_TRUE(p.status & kStatusFusedValid) << p.t_s;
      EXPECT_LT(err, 0.03) << p.t_s;
    }
    if (p.t_s > reanchor_t + 1.0 && p.t_s < reanchor_t + c.fusion.reanchor_flag_s - 0.1) {
      EXPECT_TRUE(p.status & kStatusReanchored) << p.t_s;
    }
    if (p.t_s > reanchor_t + c.fusion.reanchor_flag_s + 0.2) {
      EXPECT_FALSE(p.status & kStatusReanchored) << p.t_s;
    }
    // A valid pose is never off by more than its own std allows, once two fixes have been refused
    // (the second reaches fusion at 10.31 s; before, nothing but the INS has seen the run, and its
    // velocity does not show it either).
    if ((p.status & kStatusFusedValid) && p.t_s > 10.315) {
      EXPECT_LT(err, 0.05 + 3 * std::hypot(p.std_x_m, p.std_y_m, p.std_z_m)) << p.t_s;
    }
  }
}

TEST(Localizer, ALookAlikeBeyondTheReanchorLimitIsNeverTaken) {
  const config::Config c = base_config();
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  // From 10 s on the only sphere found is a look-alike 0.8 m from the target, steady as a rock.
  const JumpRun r = run_with_jump(loc, c, truth, 25.0, 1e9, Eigen::Vector3d::Zero(), Eigen::Vector3d(0.8, 0.0, 0.0), 10.0);
  EXPECT_EQ(loc.counters().reanchors, 0u);
  for (const auto& p : r.poses) {
    if (p.t_s < 11.0) continue;
    EXPECT_FALSE(p.status & kStatusFusedValid) << p.t_s;
    EXPECT_LT((xyz(p) - ref_truth(c, truth, p.t_s)).norm(), 0.2) << p.t_s;
  }
}

TEST(Localizer, AnInsJumpWidensTheFilterAndWithdrawsValidityUntilTheNextFix) {
  config::Config c = base_config();
  // The INS believed as it is (no plausibility check): the smoother's jump path alone.
  c.ins.plausibility.enabled = false;
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  // A 25 cm step between two INS samples (a re-alignment): the fixes decide at once.
  const JumpRun r = run_with_jump(loc, c, truth, 14.0, 10.0, Eigen::Vector3d(0.25, 0.0, 0.0), Eigen::Vector3d::Zero(), 0);
  EXPECT_EQ(loc.counters().ins_jumps, 1u);
  EXPECT_EQ(loc.counters().reanchors, 0u);
  bool invalid_after_jump = false;
  for (const auto& p : r.poses) {
    const double err = (xyz(p) - ref_truth(c, truth, p.t_s)).norm();
    if (p.t_s >= 10.0 && p.t_s < 10.04) invalid_after_jump = invalid_after_jump || !(p.status & kStatusFusedValid);
    if (p.status & kStatusFusedValid) {
      EXPECT_LT(err, 0.05) << p.t_s;
    }
    if (p.t_s > 10.5) {
      EXPECT_TRUE(p.status & kStatusFusedValid) << p.t_s;
    }
  }
  EXPECT_TRUE(invalid_after_jump);
}

TEST(Localizer, AnInsStepIsRefusedUntilTheFixesConfirmItThenTakenUp) {
  const config::Config c = base_config();
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  // The same 25 cm re-alignment with the plausibility check on: the samples at the new level are
  // refused (a chain) until step_confirm_s has passed and the fixes against the new level agree.
  const JumpRun r = run_with_jump(loc, c, truth, 14.0, 10.0, Eigen::Vector3d(0.25, 0.0, 0.0), Eigen::Vector3d::Zero(), 0);
  const LocalizerCounters k = loc.counters();
  EXPECT_EQ(k.ins_steps_accepted, 1u);
  EXPECT_EQ(k.ins_refused[static_cast<size_t>(InsRefusal::kPositionStep)], 1u);
  EXPECT_GT(k.ins_refused[static_cast<size_t>(InsRefusal::kUnconfirmedStep)], 25u);  // at least step_confirm_s
  EXPECT_EQ(k.reanchors, 0u);
  double first_valid_after = -1;
  bool invalid_after_step = false;
  for (const auto& p : r.poses) {
    const double err = (xyz(p) - ref_truth(c, truth, p.t_s)).norm();
    if (p.t_s >= 10.0 && !(p.status & kStatusFusedValid)) invalid_after_step = true;
    if (p.t_s >= 10.0 && (p.status & kStatusFusedValid) && first_valid_after < 0) first_valid_after = p.t_s;
    // Valid only where the machine is: never the INS's new level before the fixes said so.
    if (p.status & kStatusFusedValid) {
      EXPECT_LT(err, 0.05) << p.t_s;
    }
  }
  EXPECT_TRUE(invalid_after_step);
  EXPECT_GT(first_valid_after, 10.0 + c.ins.plausibility.step_confirm_s);
  EXPECT_LT(first_valid_after, 11.5);  // bounded: the fixes at 10 Hz confirm within a second
  for (const auto& p : r.poses)
    if (p.t_s > 12.0) {
      EXPECT_TRUE(p.status & kStatusFusedValid) << p.t_s;
    }
}

TEST(Localizer, AnUnconfirmedInsStepEndsAfterTheTimeoutAndWaitsForAFix) {
  const config::Config c = base_config();
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  // The same 25 cm step while the fixes are gone from 9.5 s to 25 s: nothing can confirm it. The
  // chain must not stay open for good: after step_timeout_s it is taken up as an INS jump, and the
  // pose is valid again only after a fix from when they return.
  constexpr double kStepS = 10.0, kFixesBackS = 25.0;
  ASSERT_LT(kStepS + c.ins.plausibility.step_timeout_s, kFixesBackS);
  const JumpRun r = run_with_jump(loc, c, truth, 30.0, kStepS, Eigen::Vector3d(0.25, 0.0, 0.0),
                                  Eigen::Vector3d::Zero(), 0, 0, 1e9, 9.5, kFixesBackS);
  const LocalizerCounters k = loc.counters();
  EXPECT_EQ(k.ins_steps_accepted, 1u);
  EXPECT_EQ(k.ins_steps_unconfirmed, 1u);
  // Refused for the timeout (100 Hz samples), then accepted again.
  const double refused_s = 0.01 * k.ins_refused[static_cast<size_t>(InsRefusal::kUnconfirmedStep)];
  EXPECT_GT(refused_s, c.ins.plausibility.step_timeout_s - 0.1);
  EXPECT_LT(refused_s, c.ins.plausibility.step_timeout_s + 0.1);
  double first_valid_after = -1, worst_m = 0, worst_sigmas = 0;
  for (const auto& p : r.poses) {
    if (p.t_s >= kStepS && (p.status & kStatusFusedValid) && first_valid_after < 0) first_valid_after = p.t_s;
    if (!(p.status & kStatusFusedValid)) continue;
    // The first valid pose rests on one fix (2 cm per axis here) against a filter widened by the
    // step: the promise is its std, three of them, and about 5 cm.
    const double err_m = (xyz(p) - ref_truth(c, truth, p.t_s)).norm();
    const double std_m = std::sqrt(p.std_x_m * p.std_x_m + p.std_y_m * p.std_y_m + p.std_z_m * p.std_z_m);
    worst_m = std::max(worst_m, err_m);
    worst_sigmas = std::max(worst_sigmas, err_m / std_m);
    EXPECT_LT(err_m, std::min(3 * std_m, 0.06)) << p.t_s;
  }
  std::printf("unconfirmed step: valid again at %.2f s, largest error of a valid pose %.4f m (%.2f std)\n",
              first_valid_after, worst_m, worst_sigmas);
  EXPECT_GT(first_valid_after, kFixesBackS);
  EXPECT_LT(first_valid_after, kFixesBackS + 1.5);
  for (const auto& p : r.poses)
    if (p.t_s > kFixesBackS + 2.0) {
      EXPECT_TRUE(p.status & kStatusFusedValid) << p.t_s;
    }
}

TEST(Localizer, AnIsolatedInsSpikeIsDroppedAndTheValidPoseDoesNotMove) {
  const config::Config c = base_config();
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  // A 25 cm step lasting one sample: refused, the next sample is back on the track.
  const JumpRun r =
      run_with_jump(loc, c, truth, 14.0, 10.0, Eigen::Vector3d(0.25, 0.0, 0.0), Eigen::Vector3d::Zero(), 0, 0, 0.01);
  EXPECT_EQ(loc.counters().ins_refused[static_cast<size_t>(InsRefusal::kPositionStep)], 1u);
  EXPECT_EQ(loc.counters().ins_steps_accepted, 0u);
  EXPECT_EQ(loc.counters().ins_jumps, 0u);
  for (const auto& p : r.poses) {
    if (p.t_s > 5.0) {
      EXPECT_TRUE(p.status & kStatusFusedValid) << p.t_s;
    }
    if (p.status & kStatusFusedValid) {
      EXPECT_LT((xyz(p) - ref_truth(c, truth, p.t_s)).norm(), 0.05) << p.t_s;
    }
  }
}

TEST(Localizer, ConsistentFixesLeaveTheNoiseScaleAtItsPrior) {
  const config::Config c = base_config();
  const Truth truth;
  Localizer loc(config::localizer_params(c));
  std::vector<FixRecord> fixes;
  run(loc, c, truth, 30.0, 0.05, 3, 1e9, &fixes);
  double sum = 0;
  for (const auto& f : fixes) sum += f.nis;

  std::printf("mean nis %.3f over %zu\n", sum / fixes.size(), fixes.size());
  EXPECT_LE(loc.counters().noise_scale, 1.5);
  EXPECT_GE(loc.counters().noise_scale, c.fusion.noise_scale_min);
  EXPECT_EQ(loc.counters().reanchors, 0u);
}

TEST(NoiseAdapter, PersistentlyLargeInnovationsRaiseTheScaleToItsBound) {
  NoiseAdapter a(true, 0.5, 20.0);
  for (int i = 0; i < 40; ++i) a.add(3.0, 3);
  EXPECT_DOUBLE_EQ(a.scale(), 1.0);
  double last = a.scale();
  for (int i = 0; i < 60; ++i) {
    a.add(20.0, 3);
    EXPECT_GE(a.scale(), last);
    last = a.scale();
  }
  EXPECT_GT(a.scale(), 5.0);
  for (int i = 0; i < 200; ++i) a.add(1e6, 3);  // capped: a burst moves it by bounded steps
  EXPECT_DOUBLE_EQ(a.scale(), 20.0);
  for (int i = 0; i < 800; ++i) a.add(0.3, 3);
  EXPECT_DOUBLE_EQ(a.scale(), 0.5);
  NoiseAdapter off(false, 0.5, 20.0);
  for (int i = 0; i < 100; ++i) off.add(100.0, 3);
  EXPECT_DOUBLE_EQ(off.scale(), 1.0);
}

/// The INS's heading off by `heading_bias_deg`, a second target hung 4 m behind the first; each
/// fix carries the second target's centre from the same frame when `pairs`. Returns the poses.
std::vector<FusedPose> run_with_second_target(bool pairs, double heading_bias_deg, config::Config& c,
                                              Localizer*& out_loc, std::unique_ptr<Localizer>& holder) {
  const Truth truth;
  const Eigen::Vector3d second_T(0.2, -4.0, 0.05);
  {
    const Localizer one(config::localizer_params(c));
    const Eigen::Vector3d lla = one.tunnel().lla_from_p_T(second_T);
    c.survey.targets.push_back({2, lla.x(), lla.y(), lla.z()});
  }
  holder = std::make_unique<Localizer>(config::localizer_params(c));
  Localizer& loc = *holder;
  out_loc = holder.get();
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  const double sigma = 0.004;
  std::vector<FusedPose> poses;
  double next_fix_t = 0.0537;
  for (int k = 0; k * 0.01 <= 30.0 + 1e-9; ++k) {
    const double t = k * 0.01;
    InsSample s = ins_sample(loc, c, truth, t, Eigen::Vector3d(0.05 + 0.002 * t, -0.03, 0.0));
    s.heading_deg = std::fmod(s.heading_deg + heading_bias_deg + 360.0, 360.0);
    loc.on_ins(s);
    while (next_fix_t <= t) {
      const auto noise = [&] { return Eigen::Vector3d(sigma * n(rng), sigma * n(rng), sigma * n(rng)); };
      perception::TargetFix f = target_fix(truth, next_fix_t, Eigen::Vector3d::Zero(), noise(), sigma);
      if (pairs) {
        const perception::TargetFix second = target_fix(truth, next_fix_t, second_T, noise(), sigma);
        f.companion = {true, second.c_B_m, second.cov_B_m2};
      }
      loc.on_fix(f, t);
      next_fix_t += 0.1;
    }
    loc.take_poses(poses);
  }
  return poses;
}

// One target: a constant heading error of the INS stays (a fix cannot tell it from position
// drift). Two targets in one frame: their direction against the survey measures it, and the
// yaw's std says how well.
TEST(Localizer, ASecondTargetInTheFrameMeasuresTheInsHeadingError) {
  const Truth truth;
  const double bias_deg = 0.04;
  for (const bool pairs : {false, true}) {
    config::Config c = base_config();
    c.fusion.target_survey_sigma_m = 0.001;
    Localizer* loc = nullptr;
    std::unique_ptr<Localizer> holder;
    const std::vector<FusedPose> poses = run_with_second_target(pairs, bias_deg, c, loc, holder);
    double sq = 0, ratio_sq = 0;
    int count = 0;
    for (const FusedPose& p : poses) {
      if (p.t_s < 10) continue;
      const double err = p.yaw_deg - truth.attitude(p.t_s).yaw;
      sq += err * err;
      ratio_sq += err * err / (p.yaw_std_deg * p.yaw_std_deg);
      ++count;
    }
    ASSERT_GT(count, 1000);
    const double rms_deg = std::sqrt(sq / count);
    const double ratio = std::sqrt(ratio_sq / count);
    if (pairs) {
      EXPECT_GT(loc->counters().target_pairs_accepted, 250u);
      EXPECT_EQ(loc->counters().target_pairs_unusable, 0u);
      EXPECT_LT(rms_deg, 0.01);
      EXPECT_LT(poses.back().yaw_std_deg, 0.03);
    } else {
      EXPECT_EQ(loc->counters().target_pairs, 0u);
      EXPECT_GT(rms_deg, 0.02);  // the bias, partly learned at most
    }
    EXPECT_LT(ratio, 1.3) << (pairs ? "pairs" : "one target");
  }
}

}  // namespace
}  // namespace rhpos::fusion
