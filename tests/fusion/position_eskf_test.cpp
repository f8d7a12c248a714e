// The 12-state error filter: consistency (NEES within chi-square bounds over Monte Carlo seeds on
// a synthetic truth simulated here), delayed fixes, gating, and the paper's discretisation.
#include "fusion/delayed_fix_filter.hpp"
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
  p.accel_error_sigma_mps2 = 2e-3;
  p.velocity_error_sigma_mps_per_sqrt_s = 2e-3;
  p.accel_bias_sigma_mps2 = 5e-4;
  p.initial_position_sigma_m = 0.5;
  p.initial_velocity_sigma_mps = 0.05;
  p.gate_chi2 = 11.34;
  p.history_s = 1.0;
  return p;
}

/// The INS error of the model, simulated independently of the filter's discretisation
/// (1 ms Euler-Maruyama steps of dp' = dv, dv' = da + da0 + qv w1, da' = -da / T_c + sigma w2).
class TruthError {
 public:
  TruthError(const FilterParams& p, std::mt19937_64& rng) : p_(p), rng_(rng) {
    for (int i = 0; i < 3; ++i) {
      x_(i) = p.initial_position_sigma_m * n_(rng_);
      x_(3 + i) = p.initial_velocity_sigma_mps * n_(rng_);
      x_(6 + i) = p.accel_error_sigma_mps2 * std::sqrt(p.accel_correlation_time_s / 2) * n_(rng_);
      x_(9 + i) = p.accel_bias_sigma_mps2 * n_(rng_);
    }
  }
  void run(double dt_total_s) {
    const double h = 1e-3;
    const int steps = static_cast<int>(std::lround(dt_total_s / h));
    for (int k = 0; k < steps; ++k)
      for (int i = 0; i < 3; ++i) {
        const double a = x_(6 + i);
        x_(i) += x_(3 + i) * h;
        x_(3 + i) += (a + x_(9 + i)) * h + p_.velocity_error_sigma_mps_per_sqrt_s * std::sqrt(h) * n_(rng_);
        x_(6 + i) += -a / p_.accel_correlation_time_s * h + p_.accel_error_sigma_mps2 * std::sqrt(h) * n_(rng_);
      }
  }
  const Vector12d& x() const { return x_; }
  Eigen::Vector3d fix(double sigma_m) {
    return x_.head<3>() + sigma_m * Eigen::Vector3d(n_(rng_), n_(rng_), n_(rng_));
  }

 private:
  FilterParams p_;
  std::mt19937_64& rng_;
  std::normal_distribution<double> n_{0.0, 1.0};
  Vector12d x_ = Vector12d::Zero();
};

TEST(PositionEskf, NeesWithinChiSquareBoundsOverMonteCarloSeeds) {
  const FilterParams p = test_params();
  const int runs = 30, ins_per_fix = 10, fixes = 300;  // 100 Hz INS, 10 Hz fixes, 30 s
  const double dt = 0.01, fix_sigma = 0.02;
  const Eigen::Matrix3d R = fix_sigma * fix_sigma * Eigen::Matrix3d::Identity();
  std::vector<double> nees_sum(fixes, 0.0), nis_sum(fixes, 0.0);
  for (int run = 0; run < runs; ++run) {
    std::mt19937_64 rng(1000 + run);
    TruthError truth(p, rng);
    PositionEskf f(p);
    for (int k = 0; k < fixes; ++k) {
      for (int j = 0; j < ins_per_fix; ++j) {
        truth.run(dt);
        f.predict(dt);
      }
      const FixUpdate u = f.update(truth.fix(fix_sigma), R, 0.0);
      ASSERT_TRUE(u.accepted);
      nis_sum[k] += u.nis;
      const Vector12d e = truth.x() - f.x();
      nees_sum[k] += e.dot(f.P().ldlt().solve(e));
    }
  }
  // N runs of a 12-dof NEES: N * mean ~ chi2(12 N); two-sided 95 % by the normal approximation.
  const double dof = 12, n = runs;
  const double lo = (dof * n - 1.96 * std::sqrt(2 * dof * n)) / n, hi = (dof * n + 1.96 * std::sqrt(2 * dof * n)) / n;
  int inside = 0;
  double mean_all = 0;
  for (int k = 0; k < fixes; ++k) {
    const double m = nees_sum[k] / n;
    inside += (m >= lo && m <= hi);
    mean_all += m / fixes;
  }
  EXPECT_GE(inside, static_cast<int>(0.90 * fixes)) << "mean NEES " << mean_all << " bounds " << lo << ".." << hi;
  EXPECT_NEAR(mean_all, dof, 1.0);
  // The innovations are consistent too (3 dof).
  double nis_mean = 0;
  for (int k = 10; k < fixes; ++k) nis_mean += nis_sum[k] / n / (fixes - 10);
  EXPECT_NEAR(nis_mean, 3.0, 0.3);
}

TEST(PositionEskf, ConvergesToTheFixesAndStaysBelowTheirNoise) {
  const FilterParams p = test_params();
  std::mt19937_64 rng(7);
  TruthError truth(p, rng);
  PositionEskf f(p);
  const Eigen::Matrix3d R = 0.02 * 0.02 * Eigen::Matrix3d::Identity();
  double sq = 0;
  int count = 0;
  for (int k = 0; k < 600; ++k) {
    for (int j = 0; j < 10; ++j) {
      truth.run(0.01);
      f.predict(0.01);
    }
    f.update(truth.fix(0.02), R, p.gate_chi2);
    if (k >= 100) {
      sq += (truth.x().head<3>() - f.position_error_m()).squaredNorm();
      ++count;
    }
  }
  const double rms_3d = std::sqrt(sq / count);
  EXPECT_LT(rms_3d, 0.02 * std::sqrt(3.0));  // better than one raw fix
  EXPECT_LT(std::sqrt(f.position_cov_m2().trace()), 0.02 * std::sqrt(3.0));
}

TEST(PositionEskf, OutlierFixIsRejectedAndLeavesTheStateUntouched) {
  const FilterParams p = test_params();
  std::mt19937_64 rng(11);
  TruthError truth(p, rng);
  PositionEskf f(p);
  const Eigen::Matrix3d R = 0.02 * 0.02 * Eigen::Matrix3d::Identity();
  for (int k = 0; k < 100; ++k) {
    for (int j = 0; j < 10; ++j) {
      truth.run(0.01);
      f.predict(0.01);
    }
    ASSERT_TRUE(f.update(truth.fix(0.02), R, p.gate_chi2).accepted || k < 3);
  }
  const Vector12d before = f.x();
  const Eigen::Vector3d wrong = truth.x().head<3>() + Eigen::Vector3d(0.0, 0.5, 0.0);  // a look-alike 50 cm off
  const FixUpdate u = f.update(wrong, R, p.gate_chi2);
  EXPECT_FALSE(u.accepted);
  EXPECT_GT(u.nis, p.gate_chi2);
  EXPECT_EQ((f.x() - before).norm(), 0.0);
  // The next good fix is accepted.
  truth.run(0.1);
  f.predict(0.1);
  EXPECT_TRUE(f.update(truth.fix(0.02), R, p.gate_chi2).accepted);
}

TEST(PositionEskf, TransitionMatchesTheModelAndComposes) {
  const PositionEskf f(test_params());
  const Matrix12d F1 = f.transition(0.01), F2 = f.transition(0.02);
  EXPECT_LT((F1 * F1 - F2).norm(), 1e-12);  // exp(Phi a) exp(Phi b) = exp(Phi (a + b))
  // A constant bias da0 moves the position by da0 t^2 / 2.
  Vector12d x = Vector12d::Zero();
  x(9) = 1e-3;
  const Vector12d y = f.transition(10.0) * x;
  EXPECT_NEAR(y(0), 0.5 * 1e-3 * 100, 1e-12);
  EXPECT_NEAR(y(3), 1e-3 * 10, 1e-12);
  // The Gauss-Markov term decays with tau = -1/T_c (errata 4): it must not grow.
  x.setZero();
  x(6) = 1.0;
  EXPECT_NEAR((f.transition(60.0) * x)(6), std::exp(-1.0), 1e-12);
}

TEST(PositionEskf, PaperDiscretisationIsFirstOrder) {
  FilterParams p = test_params();
  PositionEskf f(p);
  Vector12d x = Vector12d::Zero();
  x(3) = 0.1;   // dv_x
  x(7) = 0.2;   // da_y
  x(11) = 0.3;  // da0_z
  f.set_state(x, Matrix12d::Identity());
  f.predict_paper(0.1);
  // Eq. 19: X_t = X_{t-1} + M Phi X_{t-1}.
  EXPECT_NEAR(f.x()(0), 0.1 * 0.1, 1e-15);
  EXPECT_NEAR(f.x()(4), 0.1 * 0.2, 1e-15);
  EXPECT_NEAR(f.x()(5), 0.1 * 0.3, 1e-15);
  EXPECT_NEAR(f.x()(7), 0.2 * (1 - 0.1 / p.accel_correlation_time_s), 1e-15);
  // Eq. 21: Q = M^2 sigma^2 on the acceleration error only; eq. 25 adds it to F P F^T.
  const double s = p.accel_error_sigma_mps2;
  const double a = 1 - 0.1 / p.accel_correlation_time_s;
  EXPECT_NEAR(f.P()(6, 6), a * a + 0.01 * s * s, 1e-15);
}

/// Reference: the plain filter predicting to the fix time, updating, predicting on.
struct Scenario {
  std::vector<double> ins_t;
  std::vector<std::pair<double, Eigen::Vector3d>> fixes;
};

Scenario make_scenario(const FilterParams& p, unsigned seed) {
  std::mt19937_64 rng(seed);
  TruthError truth(p, rng);
  Scenario s;
  double t = 0;
  for (int k = 0; k <= 1000; ++k) {
    s.ins_t.push_back(k * 0.01);
  }
  // Fixes at 10 Hz, between INS samples (scan times are not INS times).
  for (int k = 1; k < 95; ++k) {
    const double tf = k * 0.1 + 0.0037;
    truth.run(tf - t);
    t = tf;
    s.fixes.push_back({tf, truth.fix(0.02)});
  }
  return s;
}

Vector12d reference_at_end(const FilterParams& p, const Scenario& s) {
  PositionEskf f(p);
  const Eigen::Matrix3d R = 0.02 * 0.02 * Eigen::Matrix3d::Identity();
  double t = 0;
  size_t next = 0;
  for (double ti : s.ins_t) {
    while (next < s.fixes.size() && s.fixes[next].first <= ti) {
      f.predict(s.fixes[next].first - t);
      t = s.fixes[next].first;
      f.update(s.fixes[next].second, R, p.gate_chi2);
      ++next;
    }
    f.predict(ti - t);
    t = ti;
  }
  return f.x();
}

TEST(DelayedFixFilter, FixDelayedBy100msGivesTheSameEstimateAsOnTime) {
  const FilterParams p = test_params();
  const Scenario s = make_scenario(p, 5);
  const Eigen::Matrix3d R = 0.02 * 0.02 * Eigen::Matrix3d::Identity();
  const Vector12d on_time = reference_at_end(p, s);
  DelayedFixFilter d(p);
  size_t next = 0;
  int accepted = 0;
  for (double ti : s.ins_t) {
    d.advance_to(ti);
    // Each fix arrives 100 ms after the time it describes.
    while (next < s.fixes.size() && s.fixes[next].first + 0.1 <= ti + 1e-12) {
      const DelayedFixResult r = d.apply_fix(s.fixes[next].first, s.fixes[next].second, R, p.gate_chi2);
      accepted += r.outcome == FixOutcome::kAccepted;
      ++next;
    }
  }
  EXPECT_EQ(next, s.fixes.size());
  EXPECT_GE(accepted, static_cast<int>(s.fixes.size()) - 2);
  EXPECT_LT((d.now().x() - on_time).head<3>().norm(), 1e-9);
  EXPECT_LT((d.now().x() - on_time).norm(), 1e-8);
}

TEST(DelayedFixFilter, UsingTheFixAsIfOnArrivalIsWorseThanAligning) {
  // The paper's way: the delayed fix is applied at its arrival time. The reference is on time.
  const FilterParams p = test_params();
  const Scenario s = make_scenario(p, 9);
  const Eigen::Matrix3d R = 0.02 * 0.02 * Eigen::Matrix3d::Identity();
  DelayedFixFilter aligned(p), naive(p);
  size_t next = 0;
  for (double ti : s.ins_t) {
    aligned.advance_to(ti);
    naive.advance_to(ti);
    while (next < s.fixes.size() && s.fixes[next].first + 0.1 <= ti + 1e-12) {
      aligned.apply_fix(s.fixes[next].first, s.fixes[next].second, R, p.gate_chi2);
      naive.apply_fix(ti, s.fixes[next].second, R, p.gate_chi2);
      ++next;
    }
  }
  const Vector12d on_time = reference_at_end(p, s);
  EXPECT_LT((aligned.now().x() - on_time).norm(), (naive.now().x() - on_time).norm());
}

TEST(DelayedFixFilter, RefusesFixesOutsideTheHistory) {
  FilterParams p = test_params();
  p.history_s = 0.5;
  DelayedFixFilter d(p);
  const Eigen::Matrix3d R = 0.02 * 0.02 * Eigen::Matrix3d::Identity();
  for (int k = 0; k <= 200; ++k) d.advance_to(k * 0.01);
  EXPECT_EQ(d.apply_fix(1.0, Eigen::Vector3d::Zero(), R, p.gate_chi2).outcome, FixOutcome::kTooOld);
  EXPECT_EQ(d.apply_fix(2.5, Eigen::Vector3d::Zero(), R, p.gate_chi2).outcome, FixOutcome::kInFuture);
  EXPECT_EQ(d.apply_fix(1.8, Eigen::Vector3d::Zero(), -R, p.gate_chi2).outcome, FixOutcome::kBadCovariance);
  EXPECT_EQ(d.apply_fix(1.8, Eigen::Vector3d::Zero(), R, p.gate_chi2).outcome, FixOutcome::kAccepted);
}

}  // namespace
}  // namespace rhpos::fusion
