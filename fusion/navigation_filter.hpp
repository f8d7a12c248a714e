#pragma once
/// The navigation filter behind the localizer: one interface, three implementations, chosen by
/// fusion.mode (method.md, "Fusion"):
/// - paper: step 7 as written (errata applied): the 12-state filter discretised at the interval
///   between fixes, the fix paired with the latest INS sample, fixed R, no gate; between fixes the
///   last correction is held on the INS output (eq. 29).
/// - full: the INS error model (position, velocity, attitude, biases) predicted at every INS
///   sample; each fix applied at its own time with the INS interpolated to it and the correction
///   carried forward; R from perception, scaled with the innovations, plus the share of the fix
///   error the next fixes repeat; the accelerometers' view of the tilt; re-anchoring after a
///   lockout; the motion check in the gate.
/// - strapdown: its own mechanisation of the raw IMU (attitude seeded from the INS), a 15-state
///   filter, zero-velocity updates while the machine stands still.
///
/// Pure and single-threaded. The localizer (fusion/localizer/) owns one and decides everything
/// that does not depend on the mode: plausibility, targets, the gate's policy, validity, output.

#include <memory>
#include <optional>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "fusion/delayed_fix_filter.hpp"
#include "fusion/filter_params.hpp"
#include "fusion/ins_track.hpp"
#include "fusion/target_pair.hpp"

namespace rhpos::fusion {

/// A fix (or an IMU sample) may describe a time this far past the newest navigation sample: the
/// navigation is extrapolated.
constexpr double kMaxNavigationExtrapolationS = 0.05;

/// The estimate of the body at one instant.
struct NavigationEstimate {
  InsState state;  ///< corrected body origin, attitude and velocity in T
  Eigen::Matrix3d position_cov_m2 = Eigen::Matrix3d::Identity();   ///< the filter's own
  Eigen::Matrix3d published_cov_m2 = Eigen::Matrix3d::Identity();  ///< what the published std promises
  /// The attitude's, as a small rotation in T (R_true = exp([dtheta]x) R): the filter's own where it
  /// has attitude states, else the configured INS attitude error (fix_attitude_sigma_deg).
  Eigen::Matrix3d attitude_cov_rad2 = Eigen::Matrix3d::Zero();
};

/// Where the filters work: the tunnel's orientation and place on the Earth (gravity, Earth rate)
/// and the INS's mounting on the body.
struct NavigationSetup {
  FilterParams params;
  Eigen::Matrix3d R_T_N = Eigen::Matrix3d::Identity();
  double latitude_deg = 0, altitude_m = 0;
  Eigen::Matrix3d R_I_B = Eigen::Matrix3d::Identity();
  Eigen::Vector3d lever_B_m = Eigen::Vector3d::Zero();  ///< INS origin in B
};

/// A LiDAR fix as a filter takes it.
struct FixMeasurement {
  double t_s = 0;          ///< the time the fix describes
  double t_arrival_s = 0;  ///< when it reached fusion
  Eigen::Vector3d p_lidar_B_m = Eigen::Vector3d::Zero();  ///< the body origin in T the fix implies
  Eigen::Vector3d z_m = Eigen::Vector3d::Zero();          ///< p_lidar_B_m minus the navigation's at t_s
  Eigen::Matrix3d R_m2 = Eigen::Matrix3d::Identity();     ///< its covariance (fix_covariance())
  Eigen::Matrix3d R_T_B = Eigen::Matrix3d::Identity();    ///< the attitude at t_s
  Eigen::Vector3d los_T_m = Eigen::Vector3d::Zero();      ///< R_T_B c_B, the line of sight
  bool any_fix = false;         ///< a fix was accepted before
  double last_fix_s = -1e300;   ///< the time the newest accepted fix described
};

struct FixVerdict {
  FixOutcome outcome = FixOutcome::kRejectedGate;
  double nis = 0;
  bool reanchored = false;  ///< full: refused by the gate, and the lockout it ended re-anchored the filter
};

/// What one raw IMU sample did.
struct ImuStep {
  bool navigated = false;              ///< the filter's own navigation moved on: publish its estimate
  bool zero_velocity_update = false;   ///< a zero-velocity update was taken
};

class NavigationFilter {
 public:
  virtual ~NavigationFilter() = default;
  virtual FilterMode mode() const = 0;

  /// Strapdown integrates the IMU itself: its navigation is its own, the INS only seeds it, it
  /// publishes at the IMU rate and it is ready once seeded. The others correct the INS's
  /// solution and publish at the INS rate.
  virtual bool own_mechanisation() const { return false; }
  virtual bool ready() const { return true; }
  /// Fixes are applied at their own time (deferred until the navigation reaches it); the paper's
  /// form pairs each with the latest INS sample instead.
  virtual bool places_fixes_in_time() const { return true; }
  /// The motion since the last accepted fix is checked against the INS's before the gate.
  virtual bool checks_motion() const { return false; }

  /// The navigation solution fixes are placed against and the prior is taken from.
  virtual const InsTrack& track(const InsTrack& ins) const { return ins; }
  /// The navigation state at a fix's time, or nullopt when the solution does not reach it.
  virtual std::optional<InsState> at_fix(double t_s, const InsTrack& ins) const;

  /// An INS sample that passed the plausibility check, before it joins the track; the filter may
  /// condition it. True when the INS position jumped (the filter then widened its own position).
  virtual bool condition_ins(InsState& /*sample*/, bool /*has_velocity*/) { return false; }
  /// The INS's error changed by a step the fixes confirmed: the filter's position is uncertain by
  /// `spread_m2` more from `t_s` on.
  virtual void take_up_ins_step(double /*t_s*/, const Eigen::Matrix3d& /*spread_m2*/) {}
  /// The filter follows the INS to `t_s` (a sample on the track).
  virtual void advance_to(double /*t_s*/) {}
  /// Own mechanisation: seeds it from an INS sample (once).
  virtual void seed(const InsState& /*sample*/) {}
  /// A raw IMU sample: angular rate (rad/s) and specific force (m/s^2) in I. `still`: the INS says
  /// the machine stands.
  virtual ImuStep on_imu(double t_s, const Eigen::Vector3d& gyro_I_radps, const Eigen::Vector3d& accel_I_mps2,
                         bool still, const InsTrack& ins) = 0;

  /// A navigation sample (from track()) with the filter's current correction.
  virtual NavigationEstimate corrected(const InsState& sample) const = 0;
  /// The newest estimate; nullopt before the first navigation sample.
  std::optional<NavigationEstimate> now(const InsTrack& ins) const;
  /// The position correction at the past time `t_s` and its 3-D standard deviation: where the
  /// filter puts the sphere when a fix of that time arrives (which target it is).
  virtual Eigen::Vector3d correction_at(double t_s, double& std_3d_m) const = 0;
  /// The position correction held now (an INS step's evidence is weighed against it).
  virtual Eigen::Vector3d held_correction_m() const { return Eigen::Vector3d::Zero(); }

  /// The covariance the filter takes for a fix, from the fix chain's (`chain_R_m2`: perception,
  /// attitude, floor), perception's own part of it, and the share of it the next fixes repeat.
  virtual Eigen::Matrix3d fix_covariance(const Eigen::Matrix3d& chain_R_m2, const Eigen::Matrix3d& perception_m2,
                                         double correlated_fraction) {
    (void)perception_m2;
    (void)correlated_fraction;
    return chain_R_m2;
  }
  /// Applies a fix (`gate_chi2` <= 0: no gate).
  virtual FixVerdict apply_fix(const FixMeasurement& fix, double gate_chi2) = 0;

  /// Two surveyed targets seen in one frame (fusion/target_pair.hpp): a measurement of the INS
  /// attitude error. Full mode only (its attitude error states); the others refuse it (kNotSelected)
  /// and keep the INS's heading.
  virtual FixVerdict apply_target_pair(const PairAttitude& /*pair*/, double /*gate_chi2*/) {
    return {FixOutcome::kNotSelected, 0, false};
  }

  /// The process-noise scale the innovations set (1: as configured).
  virtual double noise_scale() const { return 1; }
};

std::unique_ptr<NavigationFilter> make_navigation_filter(const NavigationSetup& setup);

}  // namespace rhpos::fusion
