#include "fusion/navigation_filter.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "fusion/fix_agreement.hpp"
#include "fusion/frames.hpp"
#include "fusion/gravity_tilt.hpp"
#include "fusion/ins_error_eskf.hpp"
#include "fusion/ins_smoother.hpp"
#include "fusion/noise_adapter.hpp"
#include "fusion/position_eskf.hpp"
#include "fusion/strapdown.hpp"

namespace rhpos::fusion {

std::optional<InsState> NavigationFilter::at_fix(double t_s, const InsTrack& ins) const {
  return track(ins).at(t_s, kMaxNavigationExtrapolationS);
}

std::optional<NavigationEstimate> NavigationFilter::now(const InsTrack& ins) const {
  const InsState* last = track(ins).latest();
  if (!last) return std::nullopt;
  return corrected(*last);
}

namespace {

class PaperNavigation final : public NavigationFilter {
 public:
  explicit PaperNavigation(const NavigationSetup& s) : params_(s.params), filter_(s.params) {}
  FilterMode mode() const override { return FilterMode::kPaper; }
  bool places_fixes_in_time() const override { return false; }
  std::optional<InsState> at_fix(double, const InsTrack& ins) const override {
    if (const InsState* last = ins.latest()) return *last;  // the latest sample, as the paper does
    return std::nullopt;
  }
  ImuStep on_imu(double, const Eigen::Vector3d&, const Eigen::Vector3d&, bool, const InsTrack&) override { return {}; }
  NavigationEstimate corrected(const InsState& s) const override {
    // Eq. 29: the last correction held on the INS output.
    NavigationEstimate e;
    e.state = s;
    e.state.p_T_B_m += filter_.position_error_m();
    e.state.v_T_mps += filter_.velocity_error_mps();
    e.position_cov_m2 = e.published_cov_m2 = filter_.position_cov_m2();
    // The paper's attitude is the INS's, uncorrected: its error is the INS's.
    const double att_rad = params_.fix_attitude_sigma_deg * kDegToRad;
    e.attitude_cov_rad2 = att_rad * att_rad * Eigen::Matrix3d::Identity();
    return e;
  }
  Eigen::Vector3d correction_at(double, double& std_3d_m) const override {
    std_3d_m = std::sqrt(filter_.position_cov_m2().trace());
    return filter_.position_error_m();
  }
  Eigen::Vector3d held_correction_m() const override { return filter_.position_error_m(); }
  Eigen::Matrix3d fix_covariance(const Eigen::Matrix3d&, const Eigen::Matrix3d&, double) override {
    return params_.fix_sigma_m * params_.fix_sigma_m * Eigen::Matrix3d::Identity();  // the paper's fixed R
  }
  FixVerdict apply_fix(const FixMeasurement& fix, double) override {
    // Discretised at the interval between fixes as they arrive; no gate.
    const double M_s = last_arrival_s_ > -1e299 ? fix.t_arrival_s - last_arrival_s_ : 0.0;
    last_arrival_s_ = fix.t_arrival_s;
    filter_.predict_paper(M_s);
    const FixUpdate u = filter_.update(fix.z_m, fix.R_m2, 0.0, false);
    return {u.accepted ? FixOutcome::kAccepted : FixOutcome::kBadCovariance, u.nis, false};
  }

 private:
  FilterParams params_;
  PositionEskf filter_;
  double last_arrival_s_ = -1e300;
};

class FullNavigation final : public NavigationFilter {
 public:
  explicit FullNavigation(const NavigationSetup& s)
      : params_(s.params), filter_(s.params), noise_(s.params.adaptive_noise, s.params.noise_scale_min, s.params.noise_scale_max),
        smoother_(s.params.ins_position_smoothing_s, s.lever_B_m),
        tilt_(s.R_T_N * Eigen::Vector3d(0, 0, -normal_gravity_mps2(s.latitude_deg, s.altitude_m)), s.R_I_B,
              s.params.tilt_sigma_mps2) {
    smoother_.set_jump_threshold(params_.ins_jump_m);
  }
  FilterMode mode() const override { return FilterMode::kFull; }
  bool checks_motion() const override { return true; }

  bool condition_ins(InsState& sample, bool has_velocity) override {
    sample = smoother_.smooth(sample, has_velocity);
    const Eigen::Vector3d& jump = smoother_.jumped();
    if (!(jump.squaredNorm() > 0) || !filter_.started()) return false;
    // The error of the INS changed by the step (its own re-alignment, or a fault): the position
    // error is now uncertain by as much.
    filter_.advance_to(sample.t_s);
    filter_.widen_position(jump.squaredNorm() * Eigen::Matrix3d::Identity());
    return true;
  }
  void take_up_ins_step(double t_s, const Eigen::Matrix3d& spread_m2) override {
    smoother_.reset();  // it starts on the new level
    if (!filter_.started()) return;
    filter_.advance_to(t_s);
    filter_.widen_position(spread_m2);
  }
  void advance_to(double t_s) override { filter_.advance_to(t_s); }
  ImuStep on_imu(double t_s, const Eigen::Vector3d&, const Eigen::Vector3d& accel_I_mps2, bool,
                 const InsTrack& ins) override {
    if (!(params_.tilt_sigma_mps2 > 0)) return {};
    // The accelerometers see the tilt error of the INS attitude (fusion/gravity_tilt.hpp). $GTIMU
    // may be read just after the $GPFPD of its own time; the tilt does not change in between.
    if (const std::optional<InsState> at = ins.at(t_s, kMaxNavigationExtrapolationS))
      if (const std::optional<AttitudeMeasurement> m = tilt_.add(t_s, accel_I_mps2, *at))
        filter_.apply_attitude(std::min(m->t_s, filter_.now_s()), m->z, m->R, params_.gate_chi2, m->H_attitude);
    return {};
  }
  NavigationEstimate corrected(const InsState& s) const override {
    NavigationEstimate e;
    e.state = filter_.now().corrected(s);
    e.position_cov_m2 = filter_.now().position_cov_m2();
    // The filter's own covariance cannot average away what the recent fixes share.
    e.published_cov_m2 = e.position_cov_m2 + correlated_T_m2_;
    const double noise_rad = params_.attitude_noise_deg * kDegToRad;
    e.attitude_cov_rad2 = filter_.now().attitude_cov_rad2() + noise_rad * noise_rad * Eigen::Matrix3d::Identity() +
                          pair_bias_.attitude_cov_rad2();
    return e;
  }
  Eigen::Vector3d correction_at(double t_s, double& std_3d_m) const override {
    const InsErrorEskf at = filter_.at(t_s);
    std_3d_m = std::sqrt(at.position_cov_m2().trace());
    return at.position_error_m();
  }
  Eigen::Vector3d held_correction_m() const override { return filter_.now().position_error_m(); }
  Eigen::Matrix3d fix_covariance(const Eigen::Matrix3d& chain_R_m2, const Eigen::Matrix3d& perception_m2,
                                 double correlated_fraction) override {
    // The innovations' scale applies to the fix as much as to the INS: when they are persistently
    // larger than predicted, every uncertainty is (the gain stays, the std becomes honest). The
    // part of the fix error that the next fixes share (the same cap geometry while the machine
    // stands or creeps) does not shrink by averaging: it joins R and stays under the published std.
    const double scale = noise_.scale();
    correlated_T_m2_ = scale * correlated_fraction * perception_m2;
    return scale * chain_R_m2 + correlated_T_m2_;
  }
  FixVerdict apply_fix(const FixMeasurement& fix, double gate_chi2) override {
    const DelayedFixResult r = filter_.apply_fix(fix.t_s, fix.z_m, fix.R_m2, gate_chi2, fix.los_T_m);
    FixVerdict v{r.outcome, r.nis, false};
    const bool accepted = r.outcome == FixOutcome::kAccepted;
    // The INS error level follows the innovations while fixes are being taken; in a lockout it is
    // frozen (a look-alike's innovations must not open the gate to it), and the re-anchor decides.
    if (fix.any_fix && (accepted || r.outcome == FixOutcome::kRejectedGate) &&
        fix.t_s - fix.last_fix_s <= params_.fix_timeout_s)
      filter_.set_noise_scale(noise_.add(r.nis, 3));
    if (accepted) {
      refused_.clear();
    } else if (r.outcome == FixOutcome::kRejectedGate && try_reanchor(fix)) {
      v.outcome = FixOutcome::kAccepted;
      v.reanchored = true;
    }
    return v;
  }
  double noise_scale() const override { return noise_.scale(); }
  FixVerdict apply_target_pair(const PairAttitude& pair, double gate_chi2) override {
    if (!params_.target_pair_heading || !filter_.started()) return {FixOutcome::kNotSelected, 0, false};
    const AttitudeMeasurement& m = pair.measurement;
    const Eigen::Matrix3d P_before = filter_.now().attitude_cov_rad2();
    const DelayedFixResult r = filter_.apply_attitude(m.t_s, m.z, m.R, gate_chi2, m.H_attitude);
    // What the pair's survey leaves in the attitude stays under its published std from now on.
    if (r.outcome == FixOutcome::kAccepted) pair_bias_.add(pair, P_before);
    return {r.outcome, r.nis, false};
  }

 private:
  /// A refused fix joins the lockout's evidence; true when the filter was re-anchored to it.
  bool try_reanchor(const FixMeasurement& fix) {
    if (!(params_.reanchor_after_s > 0)) return false;
    RefusedFix f;
    f.t_s = fix.t_s;
    f.R_m2 = fix.R_m2;
    // The innovation against the estimate at the fix's own time: the INS's own motion and the
    // modelled drift between the refused fixes are taken out, what is left is the estimate's error.
    f.innovation_m = fix.z_m - InsErrorEskf::fix_jacobian(fix.los_T_m) * filter_.at(fix.t_s).x();
    refused_.push(f);
    if (fix.t_s - fix.last_fix_s < params_.reanchor_after_s) return false;
    // The newest refused fixes, within the lockout's last stretch, must agree with each other.
    const size_t need = static_cast<size_t>(std::max(2, params_.reanchor_fixes));
    if (refused_.count < need) return false;
    Eigen::Vector3d mean;
    Eigen::Matrix3d mean_cov;
    if (!agreeing_mean(refused_, fix.t_s, std::max(params_.reanchor_after_s, 0.5), need, mean, mean_cov)) return false;
    if (mean.norm() > params_.reanchor_max_m) return false;
    const Eigen::Matrix3d spread = (mean.squaredNorm() + mean_cov.trace()) * Eigen::Matrix3d::Identity();
    const double lockout_s = fix.t_s - fix.last_fix_s;
    const DelayedFixResult r = filter_.reanchor(fix.t_s, fix.z_m, fix.R_m2, spread, lockout_s, fix.los_T_m);
    if (r.outcome != FixOutcome::kAccepted) return false;
    refused_.clear();
    return true;
  }

  FilterParams params_;
  DelayedInsErrorFilter filter_;
  NoiseAdapter noise_;
  InsPositionSmoother smoother_;  ///< the INS position without its rounding
  GravityTilt tilt_;              ///< the INS tilt error seen by the accelerometers
  RefusedFixes refused_;          ///< the fixes refused since the last accepted one (a lockout's evidence)
  Eigen::Matrix3d correlated_T_m2_ = Eigen::Matrix3d::Zero();  ///< the last fix's shared error
  PairBias pair_bias_;  ///< what the target pairs' survey leaves in the attitude
};

/// Zero-velocity updates while still, at this interval.
constexpr double kZuptIntervalS = 0.1;
/// The magnitude of gravity is measured at rest over this long after seeding.
constexpr double kGravityCalibrationS = 1.0;

class StrapdownNavigation final : public NavigationFilter {
 public:
  explicit StrapdownNavigation(const NavigationSetup& s)
      : params_(s.params), filter_(s.params, s.R_T_N, s.latitude_deg, s.altitude_m), R_I_B_(s.R_I_B),
        lever_B_m_(s.lever_B_m), nav_(std::max(2.0, s.params.history_s + 1.0)) {}
  FilterMode mode() const override { return FilterMode::kStrapdown; }
  bool own_mechanisation() const override { return true; }
  bool ready() const override { return filter_.initialised(); }
  const InsTrack& track(const InsTrack&) const override { return nav_; }

  void seed(const InsState& sample) override {
    if (filter_.initialised()) return;
    const Eigen::Matrix3d R_T_B = sample.q_T_B.toRotationMatrix();
    const Eigen::Matrix3d R_T_I = R_T_B * R_I_B_.transpose();
    filter_.initialise(sample.t_s, sample.p_T_B_m + R_T_B * lever_B_m_, sample.v_T_mps, R_T_I);
  }
  ImuStep on_imu(double t_s, const Eigen::Vector3d& w, const Eigen::Vector3d& a, bool still, const InsTrack&) override {
    ImuStep step;
    if (!filter_.initialised()) return step;
    if (!gravity_calibrated_) {
      if (gravity_count_ == 0) gravity_start_s_ = t_s;
      if (!still) {
        gravity_calibrated_ = true;  // moving from the start: keep normal gravity
      } else {
        gravity_sum_mps2_ += a.norm();
        ++gravity_count_;
        if (t_s - gravity_start_s_ >= kGravityCalibrationS && gravity_count_ >= 20) {
          filter_.set_gravity_magnitude(gravity_sum_mps2_ / gravity_count_);
          gravity_calibrated_ = true;
        }
      }
    }
    filter_.propagate(t_s, w, a);
    if (still && t_s - last_zupt_s_ >= kZuptIntervalS) {
      step.zero_velocity_update = filter_.update_zero_velocity().accepted;
      last_zupt_s_ = t_s;
    }
    const Eigen::Matrix3d R_T_B = filter_.R_T_I() * R_I_B_;
    const Eigen::Quaterniond q_T_B(R_T_B);
    InsState nav;
    nav.t_s = t_s;
    nav.p_T_B_m = filter_.p_T_I_m() - R_T_B * lever_B_m_;
    nav.q_T_B = q_T_B.normalized();
    nav.v_T_mps = filter_.v_T_mps();
    nav_.push(nav);
    step.navigated = true;
    return step;
  }
  NavigationEstimate corrected(const InsState& s) const override {
    // The navigation is the filter's own: nothing to add.
    NavigationEstimate e;
    e.state = s;
    e.position_cov_m2 = e.published_cov_m2 = filter_.P().topLeftCorner<3, 3>();
    // Its attitude error is local (in I): turned into T.
    const Eigen::Matrix3d R_T_I = filter_.R_T_I();
    e.attitude_cov_rad2 = R_T_I * filter_.P().block<3, 3>(6, 6) * R_T_I.transpose();
    return e;
  }
  Eigen::Vector3d correction_at(double, double& std_3d_m) const override {
    std_3d_m = std::sqrt(filter_.P().topLeftCorner<3, 3>().trace());
    return Eigen::Vector3d::Zero();
  }
  FixVerdict apply_fix(const FixMeasurement& fix, double gate_chi2) override {
    const Eigen::Vector3d p_I = fix.p_lidar_B_m + fix.R_T_B * lever_B_m_;
    const FixUpdate u = filter_.update_position(p_I, fix.R_m2, fix.t_s, gate_chi2);
    return {u.accepted ? FixOutcome::kAccepted : FixOutcome::kRejectedGate, u.nis, false};
  }

 private:
  FilterParams params_;
  StrapdownFilter filter_;
  Eigen::Matrix3d R_I_B_;
  Eigen::Vector3d lever_B_m_;
  InsTrack nav_;  ///< the solution in T, body origin
  double last_zupt_s_ = -1e300;
  // Gravity measured at rest over the first second after seeding.
  bool gravity_calibrated_ = false;
  double gravity_sum_mps2_ = 0, gravity_start_s_ = 0;
  int gravity_count_ = 0;
};

}  // namespace

std::unique_ptr<NavigationFilter> make_navigation_filter(const NavigationSetup& setup) {
  switch (setup.params.mode) {
    case FilterMode::kPaper: return std::make_unique<PaperNavigation>(setup);
    case FilterMode::kStrapdown: return std::make_unique<StrapdownNavigation>(setup);
    case FilterMode::kFull: break;
  }
  return std::make_unique<FullNavigation>(setup);
}

}  // namespace rhpos::fusion
