// Full mode's error model with the INS attitude error: fixes alone cannot observe it; the
// accelerometer tilt check does, and the corrected output beats the 12-state model; consistency over
// Monte Carlo seeds; delayed fixes; the 12-state model is reproduced exactly when the line of sight
// carries no information; the INS position smoother removes the rounding without lag.
#include "fusion/delayed_fix_filter.hpp"
#include "fusion/frames.hpp"
#include "fusion/gravity_tilt.hpp"
#include "fusion/ins_smoother.hpp"
#include "fusion/ins_error_eskf.hpp"
#include "fusion/position_eskf.hpp"

#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Cholesky>
#include <gtest/gtest.h>

namespace rhpos::fusion {
namespace {

FilterParams test_params() {
  FilterParams p;
  p.accel_correlation_time_s = 60;
  p.accel_error_sigma_mps2 = 2e-4;
  p.velocity_error_sigma_mps_per_sqrt_s = 2e-4;
  p.accel_bias_sigma_mps2 = 1e-4;
  p.initial_position_sigma_m = 0.3;
  p.initial_velocity_sigma_mps = 0.01;
  p.attitude_error_sigma_deg = 0.05;
  p.attitude_error_walk_deg_per_sqrt_s = 1e-4;
  p.gate_chi2 = 11.34;
  p.history_s = 1.0;
  return p;
}

Eigen::Matrix3d small_rotation(const Eigen::Vector3d& th) {
  const double a = th.norm();
  return a > 0 ? Eigen::AngleAxisd(a, th / a).toRotationMatrix() : Eigen::Matrix3d::Identity();
}

/// A drive like the S-curve: the body reverses away from a target behind it (line of sight from
/// 3 m to 12 m), swaying and yawing, after standing still. The INS reports the body origin with a
/// drifting position error (simulated at 1 ms, independently of the filter) and an attitude with
/// a constant error `theta` (R_ins = exp(-[theta]x) R_true). Fixes at 10 Hz: the target seen from
/// the true pose (c_B with noise) and turned into a body position with the INS attitude (eqs. 8-9).
struct Drive {
  std::vector<double> ins_t;
  std::vector<Eigen::Vector3d> ins_err;  ///< p_ins - p_true at each INS time
  std::vector<Eigen::Vector3d> true_p, los;
  std::vector<Eigen::Matrix3d> true_R, ins_R;
  struct Fix {
    double t_s;
    size_t ins_index;
    Eigen::Vector3d z_m, los_T_m;
  };
  std::vector<Fix> fixes;
  Eigen::Vector3d theta = Eigen::Vector3d::Zero();
};

Eigen::Vector3d drive_p(double t) {
  const double s = t < 5 ? 0.0 : 0.1 * (t - 5);
  return {0.25 * std::sin(0.08 * s * 2 * M_PI), 3.0 + s, 0.4};
}
Eigen::Matrix3d drive_R(double t) {
  const double s = t < 5 ? 0.0 : 0.1 * (t - 5);
  // B relative to T: yaw with the sway, a gentle pitch undulation.
  return rotation_from_ypr({8.0 * std::cos(0.08 * s * 2 * M_PI), 1.0 * std::sin(0.5 * s), 0.5}).transpose();
}

Drive make_drive(const FilterParams& p, uint64_t seed, double duration_s, double fix_sigma_m) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  Drive d;
  d.theta = Eigen::Vector3d(0.02 * n(rng), 0.02 * n(rng), 0.03 * n(rng)) * kDegToRad;
  const Eigen::Matrix3d dR = small_rotation(-d.theta);
  Vector12d e = Vector12d::Zero();
  for (int i = 0; i < 3; ++i) {
    e(i) = 0.1 * n(rng);
    e(3 + i) = 0.005 * n(rng);
    e(9 + i) = p.accel_bias_sigma_mps2 * n(rng);
  }
  const Eigen::Vector3d target_T(0, 0, 0);
  const double h = 1e-3;
  int step = 0;
  for (double t = 0; t <= duration_s + 1e-9; t += 0.01) {
    // 10 ms of the INS error at 1 ms.
    if (t > 0)
      for (int k = 0; k < 10; ++k, ++step)
        for (int i = 0; i < 3; ++i) {
          e(i) += e(3 + i) * h;
          e(3 + i) += (e(6 + i) + e(9 + i)) * h + p.velocity_error_sigma_mps_per_sqrt_s * std::sqrt(h) * n(rng);
          e(6 + i) += -e(6 + i) / p.accel_correlation_time_s * h + p.accel_error_sigma_mps2 * std::sqrt(h) * n(rng);
        }
    d.ins_t.push_back(t);
    d.true_p.push_back(drive_p(t));
    d.true_R.push_back(drive_R(t));
    d.ins_R.push_back(dR * drive_R(t));
    d.ins_err.push_back(e.head<3>());
    const size_t k = d.ins_t.size() - 1;
    if (k % 10 == 5) {
      const Eigen::Vector3d c_B = d.true_R[k].transpose() * (target_T - d.true_p[k]) +
                                  fix_sigma_m * Eigen::Vector3d(n(rng), n(rng), n(rng));
      const Eigen::Vector3d p_lidar = lidar_fix_p_T_B(d.ins_R[k], c_B, target_T);
      const Eigen::Vector3d p_ins = d.true_p[k] + d.ins_err[k];
      d.fixes.push_back({t, k, p_lidar - p_ins, d.ins_R[k] * c_B});
    }
  }
  return d;
}

InsState ins_state(const Drive& d, size_t k) {
  InsState s;
  s.t_s = d.ins_t[k];
  s.p_T_B_m = d.true_p[k] + d.ins_err[k];
  s.q_T_B = Eigen::Quaterniond(d.ins_R[k]);
  return s;
}

/// Error of a reference point 4.9 m behind and below the body origin (as the rig's published point).
double ref_error_m(const Drive& d, size_t k, const Eigen::Vector3d& p_T_B, const Eigen::Matrix3d& R_T_B) {
  const Eigen::Vector3d ref_B(0.0, -4.8, -0.9);
  return ((p_T_B + R_T_B * ref_B) - (d.true_p[k] + d.true_R[k] * ref_B)).norm();
}

TEST(InsErrorEskf, ZeroLineOfSightReproducesTheTwelveStateFilter) {
  const FilterParams p = test_params();
  PositionEskf a(p);
  InsErrorEskf b(p);
  const Eigen::Matrix3d R = 0.01 * 0.01 * Eigen::Matrix3d::Identity();
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 0.05);
  for (int k = 0; k < 200; ++k) {
    a.predict(0.01);
    b.predict(0.01);
    if (k % 10 == 0) {
      const Eigen::Vector3d z(n(rng), n(rng), n(rng));
      EXPECT_EQ(a.update(z, R, 0.0).accepted, b.update(z, R, 0.0, Eigen::Vector3d::Zero()).accepted);
    }
  }
  EXPECT_LT((a.x() - b.x().head<12>()).norm(), 1e-12);
  EXPECT_LT((a.P() - b.P().topLeftCorner<12, 12>()).norm(), 1e-12);
  EXPECT_LT(b.attitude_error_rad().norm(), 1e-15);
}

TEST(InsErrorEskf, CorrectedAppliesPositionVelocityAndAttitude) {
  InsErrorEskf f;
  Vector15d x = Vector15d::Zero();
  x.head<3>() << 0.1, -0.2, 0.03;
  x.segment<3>(3) << 0.01, 0.0, -0.02;
  x.tail<3>() << 0.0, 0.0, 0.5 * kDegToRad;
  f.set_state(x, Matrix15d::Identity());
  InsState s;
  s.p_T_B_m = Eigen::Vector3d(1, 2, 3);
  s.v_T_mps = Eigen::Vector3d(0.1, 0.1, 0);
  s.q_T_B = Eigen::Quaterniond(rotation_from_ypr({10, 0, 0}).transpose());
  const InsState c = f.corrected(s);
  EXPECT_LT((c.p_T_B_m - Eigen::Vector3d(1.1, 1.8, 3.03)).norm(), 1e-12);
  EXPECT_LT((c.v_T_mps - Eigen::Vector3d(0.11, 0.1, -0.02)).norm(), 1e-12);
  // A rotation about T's Z by +0.5 degree turns B's yaw (eq. 2 sign: yaw > 0 is counter-clockwise).
  const YprDeg a = ypr_from_rotation(c.q_T_B.toRotationMatrix().transpose());
  EXPECT_NEAR(a.yaw, 10.5, 1e-9);
  EXPECT_NEAR(a.pitch, 0.0, 1e-9);
}

/// Runs the drive through the 15-state filter (with or without the accelerometer tilt check) and
/// the 12-state filter; mean error of the reference point after 30 s.
struct DriveResult {
  double ref_error_att_m = 0, ref_error_pos_m = 0;
  Eigen::Vector3d attitude_error_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d attitude_std_rad = Eigen::Vector3d::Zero();
};

DriveResult run_drive(const FilterParams& p, const Drive& d, double fix_sigma_m, bool tilt, uint64_t seed) {
  const Eigen::Matrix3d R = fix_sigma_m * fix_sigma_m * Eigen::Matrix3d::Identity();
  const Eigen::Vector3d g_T(0, 0, -9.80665);
  GravityTilt gt(g_T, Eigen::Matrix3d::Identity(), 0.005);
  std::mt19937_64 rng(seed * 7919);
  std::normal_distribution<double> n(0.0, 0.005);
  InsErrorEskf att(p);
  PositionEskf pos(p);
  size_t next = 0;
  DriveResult out;
  int count = 0;
  for (size_t k = 0; k < d.ins_t.size(); ++k) {
    const double t = d.ins_t[k];
    if (k > 0) {
      att.predict(0.01);
      pos.predict(0.01);
    }
    if (tilt) {
      // The accelerometer: the true specific force in I (= B here), with white noise.
      const double h = 1e-3;
      const Eigen::Vector3d a_T = (drive_p(t + h) - 2 * drive_p(t) + drive_p(t - h)) / (h * h);
      const Eigen::Vector3d f_I = d.true_R[k].transpose() * (a_T - g_T) + Eigen::Vector3d(n(rng), n(rng), n(rng));
      InsState s = ins_state(d, k);
      s.v_T_mps = (drive_p(t + h) - drive_p(t - h)) / (2 * h);
      // Gated as in the localizer: the window across the start of the drive (a step in velocity
      // that the 1 ms derivative turns into a spike) must be refused.
      if (const auto m = gt.add(t, f_I, s))
        att.update(m->z, m->R, p.gate_chi2, Eigen::Matrix3d::Zero(), m->H_attitude);
    }
    while (next < d.fixes.size() && d.fixes[next].ins_index == k) {
      att.update(d.fixes[next].z_m, R, 0.0, d.fixes[next].los_T_m);
      pos.update(d.fixes[next].z_m, R, 0.0);
      ++next;
    }
    if (t < 30) continue;  // compare once both have converged
    const InsState s = ins_state(d, k);
    const InsState c = att.corrected(s);
    out.ref_error_att_m += ref_error_m(d, k, c.p_T_B_m, c.q_T_B.toRotationMatrix());
    out.ref_error_pos_m += ref_error_m(d, k, s.p_T_B_m + pos.position_error_m(), d.ins_R[k]);
    ++count;
  }
  out.ref_error_att_m /= count;
  out.ref_error_pos_m /= count;
  out.attitude_error_rad = att.attitude_error_rad() - d.theta;
  out.attitude_std_rad = att.attitude_cov_rad2().diagonal().cwiseSqrt();
  return out;
}

TEST(InsErrorEskf, FixesAloneCannotSeparateAttitudeFromPositionError) {
  // The finding behind the accelerometer check: a whole drive of fixes (line of sight 3-12 m,
  // swaying) leaves the attitude std at its prior, because the INS position error may drift.
  const FilterParams p = test_params();
  const Drive d = make_drive(p, 1, 95.0, 0.005);
  const DriveResult r = run_drive(p, d, 0.005, false, 1);
  const double prior = p.attitude_error_sigma_deg * kDegToRad;
  for (int i = 0; i < 3; ++i) EXPECT_GT(r.attitude_std_rad(i), 0.9 * prior) << "axis " << i;
}

TEST(InsErrorEskf, TiltCheckRemovesTheSharedAttitudeErrorAndBeatsThePositionOnlyModel) {
  const FilterParams p = test_params();
  double sum_att = 0, sum_pos = 0;
  int better = 0;
  const int runs = 6;
  for (uint64_t seed = 1; seed <= runs; ++seed) {
    const Drive d = make_drive(p, seed, 95.0, 0.005);
    const DriveResult r = run_drive(p, d, 0.005, true, seed);
    sum_att += r.ref_error_att_m;
    sum_pos += r.ref_error_pos_m;
    better += r.ref_error_att_m < r.ref_error_pos_m;
    // Tilt (about T's X and Y) to a few thousandths of a degree; heading stays near its prior.
    EXPECT_LT(std::abs(r.attitude_error_rad.x()), 0.004 * kDegToRad) << "seed " << seed;
    EXPECT_LT(std::abs(r.attitude_error_rad.y()), 0.004 * kDegToRad) << "seed " << seed;
    EXPECT_LT(r.attitude_std_rad.x(), 0.004 * kDegToRad);
    EXPECT_LT(r.attitude_std_rad.y(), 0.004 * kDegToRad);
  }
  // The heading error (0.03 degree, larger than the tilt's 0.02) stays in both, so the gain is the
  // tilt's share of the reference point error.
  EXPECT_GE(better, runs - 1);
  EXPECT_LT(sum_att, 0.95 * sum_pos);
}

TEST(InsErrorEskf, NeesWithinChiSquareBoundsOverMonteCarloSeeds) {
  // Consistency of the 15 states: the true error [dp, dv, -, -, theta] against the estimate.
  const FilterParams p = test_params();
  const double fix_sigma = 0.005;
  const Eigen::Matrix3d R = fix_sigma * fix_sigma * Eigen::Matrix3d::Identity();
  const int runs = 40;
  std::vector<double> nees_pos, nees_att;
  for (int check = 0; check < 3; ++check) {
    nees_pos.push_back(0);
    nees_att.push_back(0);
  }
  for (int r = 0; r < runs; ++r) {
    FilterParams pr = p;
    const Drive d = make_drive(pr, 100 + r, 60.0, fix_sigma);
    InsErrorEskf f(pr);
    // The drive's initial errors are smaller than the filter's priors; the attitude error prior
    // matches the drive's (0.02-0.03 degree) within the 0.05 degree of the parameters.
    size_t next = 0;
    int check = 0;
    for (size_t k = 0; k < d.ins_t.size(); ++k) {
      if (k > 0) f.predict(0.01);
      while (next < d.fixes.size() && d.fixes[next].ins_index == k) {
        f.update(d.fixes[next].z_m, R, 0.0, d.fixes[next].los_T_m);
        ++next;
      }
      if (k == 2000 || k == 4000 || k == 6000) {
        const Eigen::Vector3d ep = f.position_error_m() - (-d.ins_err[k]);
        const Eigen::Vector3d ea = f.attitude_error_rad() - d.theta;
        nees_pos[check] += ep.dot(f.position_cov_m2().ldlt().solve(ep));
        nees_att[check] += ea.dot(f.attitude_cov_rad2().ldlt().solve(ea));
        ++check;
      }
    }
  }
  // Mean NEES of 3 dof over 40 runs: chi-square(120)/40, 99 % two-sided bounds 2.26-3.90; a margin
  // for the attitude error, which the drive holds constant (the model lets it walk).
  for (int c = 0; c < 3; ++c) {
    EXPECT_GT(nees_pos[c] / runs, 1.0) << "check " << c;
    EXPECT_LT(nees_pos[c] / runs, 3.9) << "check " << c;
    EXPECT_LT(nees_att[c] / runs, 3.9) << "check " << c;
  }
}

TEST(DelayedInsErrorFilter, FixDelayedBy100msGivesTheSameEstimateAsOnTime) {
  const FilterParams p = test_params();
  const double fix_sigma = 0.005;
  const Eigen::Matrix3d R = fix_sigma * fix_sigma * Eigen::Matrix3d::Identity();
  const Drive d = make_drive(p, 7, 20.0, fix_sigma);
  DelayedInsErrorFilter on_time(p), late(p);
  size_t next_on = 0, next_late = 0;
  int accepted = 0;
  for (size_t k = 0; k < d.ins_t.size(); ++k) {
    const double t = d.ins_t[k];
    on_time.advance_to(t);
    late.advance_to(t);
    while (next_on < d.fixes.size() && d.fixes[next_on].t_s <= t + 1e-12) {
      const auto& fx = d.fixes[next_on++];
      on_time.apply_fix(fx.t_s, fx.z_m, R, p.gate_chi2, fx.los_T_m);
    }
    while (next_late < d.fixes.size() && d.fixes[next_late].t_s + 0.1 <= t + 1e-12) {
      const auto& fx = d.fixes[next_late++];
      accepted += late.apply_fix(fx.t_s, fx.z_m, R, p.gate_chi2, fx.los_T_m).outcome == FixOutcome::kAccepted;
    }
  }
  // Apply the fixes still in flight on the late filter, then compare at the same time.
  for (; next_late < d.fixes.size(); ++next_late) {
    const auto& fx = d.fixes[next_late];
    accepted += late.apply_fix(fx.t_s, fx.z_m, R, p.gate_chi2, fx.los_T_m).outcome == FixOutcome::kAccepted;
  }
  EXPECT_GE(accepted, static_cast<int>(d.fixes.size()) - 5);
  EXPECT_LT((late.now().x() - on_time.now().x()).head<3>().norm(), 1e-9);
  EXPECT_LT((late.now().x() - on_time.now().x()).norm(), 1e-8);
  EXPECT_GT(on_time.now().attitude_error_rad().norm(), 0.0);
}

TEST(DelayedInsErrorFilter, OutlierFixIsRejected) {
  const FilterParams p = test_params();
  const Eigen::Matrix3d R = 0.005 * 0.005 * Eigen::Matrix3d::Identity();
  const Drive d = make_drive(p, 11, 10.0, 0.005);
  DelayedInsErrorFilter f(p);
  size_t next = 0;
  for (size_t k = 0; k < d.ins_t.size(); ++k) {
    f.advance_to(d.ins_t[k]);
    while (next < d.fixes.size() && d.fixes[next].t_s <= d.ins_t[k] + 1e-12) {
      const auto& fx = d.fixes[next++];
      f.apply_fix(fx.t_s, fx.z_m, R, next == 1 ? 0.0 : p.gate_chi2, fx.los_T_m);
    }
  }
  const Vector15d before = f.now().x();
  const auto& last = d.fixes.back();
  const DelayedFixResult r =
      f.apply_fix(last.t_s, last.z_m + Eigen::Vector3d(0.3, 0, 0), R, p.gate_chi2, last.los_T_m);
  EXPECT_EQ(r.outcome, FixOutcome::kRejectedGate);
  EXPECT_GT(r.nis, p.gate_chi2);
  EXPECT_EQ((f.now().x() - before).norm(), 0.0);
}

TEST(InsPositionSmoother, RemovesTheRoundingWithoutLag) {
  // A body accelerating, turning and pitching (the velocity is the INS point's, lever 1.1 m), its
  // position rounded to 1 cm per axis as $GPFPD's 1e-7 degree and 0.01 m do.
  const Eigen::Vector3d lever(0.5, 1.0, 0.2);
  InsPositionSmoother sm(1.0, lever);
  auto p_B = [](double t) -> Eigen::Vector3d { return Eigen::Vector3d(0.25 * std::sin(0.3 * t), 1.0 + 0.01 * t * t, 0.05 * std::cos(t)); };
  auto R_TB = [](double t) -> Eigen::Matrix3d { return rotation_from_ypr({8 * std::sin(0.3 * t), 1.5 * std::sin(0.7 * t), 0.5}).transpose(); };
  auto p_I = [&](double t) -> Eigen::Vector3d { return p_B(t) + R_TB(t) * lever; };
  double raw = 0, smoothed = 0;
  int n = 0;
  for (int k = 0; k <= 3000; ++k) {
    const double t = 0.01 * k, h = 1e-4;
    InsState s;
    s.t_s = t;
    s.q_T_B = Eigen::Quaterniond(R_TB(t));
    const Eigen::Vector3d rounded = (p_I(t) / 0.01).array().round().matrix() * 0.01;
    s.p_T_B_m = rounded - s.q_T_B * lever;
    s.v_T_mps = (p_I(t + h) - p_I(t - h)) / (2 * h);
    const InsState o = sm.smooth(s);
    if (t < 5) continue;
    raw += (s.p_T_B_m - p_B(t)).norm();
    smoothed += (o.p_T_B_m - p_B(t)).norm();
    ++n;
  }
  raw /= n;
  smoothed /= n;
  EXPECT_GT(raw, 0.004);        // the rounding: about 4.3 mm in 3-D
  EXPECT_LT(smoothed, 0.0008);  // averaged out, and no lag in the motion
  // Without a velocity the sample passes unchanged.
  InsState s;
  s.t_s = 31;
  s.p_T_B_m = Eigen::Vector3d(1, 2, 3);
  EXPECT_EQ((sm.smooth(s, false).p_T_B_m - s.p_T_B_m).norm(), 0.0);
}

}  // namespace
}  // namespace rhpos::fusion
