#pragma once
/// Fusion, pure and single-threaded: INS samples, raw IMU samples and LiDAR fixes go in, in time
/// order; fused poses (at the INS rate) come out. The perception stage (perception/stage/) finds
/// the fixes with the motion prior this object publishes (prior()) and hands them to on_fix():
/// rhposd on its perception thread, `rhpos replay` inline. Either way the same code decides, so a
/// recorded run replays what ran.
///
/// One navigation filter (fusion/navigation_filter.hpp, chosen by fusion.mode: paper, full,
/// strapdown) does what depends on the mode. This object does the rest, the same in every mode:
/// the INS's plausibility and its steps, which target a fix is of, the fix covariance (built in
/// one place, fix_covariance_T), the gate's policy (refusal streaks, INS jumps, the motion check
/// where the filter asks for it), the status bits and validity, LiDAR-only publication while the
/// INS is silent, and the controller's commands.

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "fusion/fix_agreement.hpp"
#include "fusion/frames.hpp"
#include "fusion/ins_plausibility.hpp"
#include "fusion/ins_sample.hpp"
#include "fusion/sensor_clock.hpp"
#include "fusion/ins_track.hpp"
#include "fusion/navigation_filter.hpp"
#include "fusion/localizer/localizer_params.hpp"
#include "fusion/pose.hpp"
#include "fusion/localizer/target_set.hpp"
#include "fusion/localizer/target_watch.hpp"
#include "perception/stage/motion_prior.hpp"
#include "perception/target_fix.hpp"

namespace rhpos::fusion {

/// One LiDAR fix as fusion used it (fixes.csv).
struct FixRecord {
  double t_s = 0;          ///< the time the fix describes
  double t_applied_s = 0;  ///< the time it reached the filter (event time)
  Eigen::Vector3d p_T_ref_m = Eigen::Vector3d::Zero();  ///< LiDAR-only reference point in T
  YprDeg attitude_deg;                                  ///< B relative to T used for the fix
  Eigen::Vector3d std_m = Eigen::Vector3d::Zero();      ///< from the fix covariance, in T
  int target_id = 0;
  FixOutcome outcome = FixOutcome::kAccepted;
  double nis = 0;
  double range_m = 0;  ///< |c_B|
  perception::FixMethod method = perception::FixMethod::kNone;
  int rings = 0;
  int points = 0;
  Eigen::Vector3d c_B_m = Eigen::Vector3d::Zero();        ///< the sphere centre perception found, body frame
  Eigen::Vector3d fix_std_B_m = Eigen::Vector3d::Zero();  ///< perception's own std of c_B (its covariance), body axes
  /// Known-radius Cramer-Rao bound of the fit's points on the 3-D centre error (method.md:
  /// sqrt(trace F^-1), F = sum n n^T / sigma^2, sigma = perception.range_noise_m); +inf when singular.
  double crlb_m = 0;
};

/// One INS sample as a position of the reference point (ins.csv).
struct InsRecord {
  double t_s = 0;
  Eigen::Vector3d p_T_ref_m = Eigen::Vector3d::Zero();
  YprDeg attitude_deg;
  InsMode mode = InsMode::kUnknown;
};

struct LocalizerCounters {
  uint64_t ins_samples = 0, ins_unusable = 0, ins_out_of_order = 0;
  uint64_t imu_samples = 0, imu_out_of_order = 0;
  uint64_t imu_clock_resets = 0;  ///< steps of the INS device clock against the host's (re-seeded)
  uint64_t ins_clock_resets = 0;  ///< the same, seen on the navigation sentences
  uint64_t ins_time_outliers = 0; ///< INS samples whose device time alone disagreed (stamped on receipt)
  uint64_t fixes_accepted = 0, fixes_rejected = 0, fixes_too_old = 0, fixes_without_ins = 0;
  uint64_t fixes_rejected_motion = 0;  ///< full mode: motion since the last accepted fix contradicts the INS's
  uint64_t fixes_rejected_uninformative = 0;  ///< of the refused, a perception std beyond 0.2 m on an axis
  uint64_t zero_velocity_updates = 0, handovers = 0, poses = 0;
  uint64_t lidar_only_fixes = 0;  ///< fixes published alone while the INS was silent
  uint64_t reanchors = 0;         ///< lockouts ended by re-anchoring to agreeing refused fixes
  uint64_t fixes_not_selected = 0;  ///< fixes of another target than the controller selected
  uint64_t reinitialisations = 0;   ///< restarts requested by the controller
  /// Two surveyed targets in one frame (fusion/target_pair.hpp): pairs offered with an accepted fix,
  /// taken by the filter, refused by its gate, and not used (the same target twice, a baseline
  /// under 1 m, or a distance between the centres the survey does not have).
  uint64_t target_pairs = 0, target_pairs_accepted = 0, target_pairs_rejected = 0, target_pairs_unusable = 0;
  uint64_t ins_jumps = 0;         ///< steps of the INS position (re-alignments) taken up by the filter
  /// INS samples refused as implausible, by fusion::InsRefusal (index kNone unused).
  std::array<uint64_t, kInsRefusalCount> ins_refused{};
  uint64_t ins_steps_accepted = 0;  ///< persistent INS steps confirmed by the fixes and taken up
  /// ... of them, taken up unconfirmed after ins.plausibility.step_timeout_s (the fixes stopped)
  uint64_t ins_steps_unconfirmed = 0;
  /// New INS tracks started after a silence (ins.plausibility.restart_after_silence_s), taken up as
  /// INS jumps.
  uint64_t ins_restarts = 0;
  uint64_t targets_flagged_disturbed = 0;  ///< targets flagged disturbed (each once until acknowledged)
  double noise_scale = 1;         ///< process-noise variance scale now (1: as configured)
};

class Localizer {
 public:
  /// From a validated configuration: config::localizer_params() (at least one surveyed target).
  explicit Localizer(const LocalizerParams& params);

  /// A navigation sample. In paper and full mode it publishes a pose.
  void on_ins(const InsSample& sample);
  /// A raw IMU sample. In strapdown mode it publishes a pose.
  void on_imu(const ImuSample& sample);
  /// A fix the perception stage found: `t_now_s` is when it reaches fusion.
  void on_fix(const perception::TargetFix& fix, double t_now_s) { process_fix(fix, t_now_s); }
  /// The controller's choice of target (Modbus register 100): a surveyed id, from now on the only
  /// one whose fixes are taken (others are refused as not selected, and perception predicts it
  /// first); 0 returns to the automatic choice. False, and nothing changes, for an id not surveyed.
  bool select_target(int target_id);
  /// The controller's request to start over (Modbus register 101): the filters, tracks, perception
  /// prior and target anchors begin again as at start-up (initialising until a fix); the counters,
  /// the pose sequence and a selected target are kept.
  void reinitialise();
  /// The perception stage's rig check: bit u set while unit u is flagged moved (left out of the
  /// fixes). Published with every pose (FusedPose::units_moved, status kStatusRigFault).
  void set_units_moved(uint32_t mask) { units_moved_ = mask; }
  /// The controller acknowledged a disturbed target (Modbus register 103): the flags clear and the
  /// watch starts again; fused validity returns with the next agreeing fixes.
  void acknowledge_targets() { target_watch_.acknowledge(); }
  /// Bit k: survey target k flagged disturbed.
  uint32_t targets_disturbed() const { return target_watch_.disturbed_mask(); }
  const TargetWatch& target_watch() const { return target_watch_; }
  /// The selected target's id, or 0 for automatic.
  int selected_target_id() const;

  /// The estimate perception needs, as of the newest sample.
  perception::MotionPrior prior() const;
  /// The pose at the newest navigation sample with the filter's current correction: published by
  /// the daemon right after a fix, so a fix reaches the outputs without waiting for the next sample.
  /// nullopt before the first pose. Not added to take_poses().
  std::optional<FusedPose> pose_now() const;

  /// Moves out what was produced since the last call (appends to the given vectors).
  void take_poses(std::vector<FusedPose>& out);
  void take_fixes(std::vector<FixRecord>& out);
  void take_ins(std::vector<InsRecord>& out);
  /// The newest published pose (nullopt before the first).
  const std::optional<FusedPose>& latest_pose() const { return latest_; }

  /// Why the newest refused INS sample was refused (reason kNone before any).
  const InsVerdict& last_ins_refusal() const { return last_ins_refusal_; }

  /// Fusion's counters.
  LocalizerCounters counters() const;
  FilterMode mode() const { return params_.mode; }
  const TunnelFrame& tunnel() const { return tunnel_; }
  const TargetSet& targets() const { return targets_; }

 private:
  std::optional<InsState> ins_state_from(const InsSample& s) const;
  void process_fix(const perception::TargetFix& fix, double t_now_s);
  /// The INS is silent: the fix alone, with the last attitude, published flagged LiDAR-only.
  void publish_lidar_only(const perception::TargetFix& fix, const InsState& last, FixRecord& rec);
  /// The covariance in T of a fix's body position, the one place it is built: perception's
  /// covariance of the centre (perception_covariance_T), the attitude error across the line of
  /// sight, a floor, and `extra_sigma_m` more per axis (paper mode uses its fixed R instead).
  Eigen::Matrix3d fix_covariance_T(const perception::TargetFix& fix, const Eigen::Matrix3d& R_T_B,
                                   double attitude_sigma_rad, double extra_sigma_m) const;
  Eigen::Matrix3d perception_covariance_T(const perception::TargetFix& fix, const Eigen::Matrix3d& R_T_B) const;
  /// The share of a fix's perception error that the next fixes repeat: 1 while the body stands,
  /// falling as it moves by more than fusion.fix_correlation_length_m over a few seconds.
  double correlated_fraction(double t_s) const;
  /// An open chain of refused INS samples waits for the fixes: this one, against the chain's level,
  /// is evidence; enough agreeing evidence for a persistent chain accepts it.
  void weigh_ins_step(const perception::TargetFix& fix);
  /// The step was confirmed: the filter takes it up at this (accepted) sample.
  void take_up_ins_step(const InsState& st);
  void publish(const NavigationEstimate& e);
  /// `attitude_cov_rad2`: a small rotation in T (NavigationEstimate::attitude_cov_rad2).
  FusedPose make_pose(double t_s, const Eigen::Vector3d& p_T_B, const Eigen::Quaterniond& q_T_B,
                      const Eigen::Vector3d& v_T, const Eigen::Matrix3d& cov_m2,
                      const Eigen::Matrix3d& attitude_cov_rad2) const;
  uint32_t status_bits(double t_s) const;
  Eigen::Vector3d ref_point(const Eigen::Vector3d& p_T_B, const Eigen::Quaterniond& q_T_B) const;

  LocalizerParams given_;  ///< as constructed: reinitialise() starts from these
  int selected_index_ = -1;  ///< the controller's target (index into targets_), -1: automatic
  uint32_t units_moved_ = 0;
  TargetWatch target_watch_;
  FilterParams params_;
  TunnelFrame tunnel_;
  Eigen::Matrix3d R_I_B_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d lever_B_m_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d ref_B_m_ = Eigen::Vector3d::Zero();
  TargetSet targets_;

  // The INS and the navigation filter.
  InsTrack ins_track_;   ///< raw INS in T (accepted samples)
  std::unique_ptr<NavigationFilter> nav_;
  // INS plausibility (fusion/ins_plausibility.hpp): refused samples never reach the filter.
  InsPlausibility plausibility_;
  InsVerdict last_ins_refusal_;
  InsTrack step_track_;  ///< the samples of an open chain of refused samples, in T
  /// The same samples moved onto the accepted track (the body's motion as the chain says, from
  /// where the accepted track ended): perception's prior while the chain is open.
  InsTrack step_prior_track_;
  Eigen::Quaterniond step_prior_q_T_T_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d step_prior_first_p_m_ = Eigen::Vector3d::Zero(), step_prior_base_p_m_ = Eigen::Vector3d::Zero();
  void open_step_prior(const InsState& first);
  /// An open chain older than step_timeout_s: taken up unconfirmed when it is a re-alignment's size.
  void end_unconfirmed_step();
  InsState step_prior_state(const InsState& s) const;
  /// Fixes against the chain's level, as corrections the filter would have to make, newest last.
  RefusedFixes step_evidence_;
  bool step_confirmed_ = false;  ///< the chain was accepted: the next sample takes it up
  Eigen::Matrix3d step_spread_m2_ = Eigen::Matrix3d::Zero();
  /// Gate refusals since the last accepted fix: two in a row and the estimate disagrees with what
  /// the LiDAR sees, so the pose is not published as valid (an INS jump, a drift, a look-alike).
  int refusal_streak_ = 0;
  /// Full mode: the last accepted fix, for the motion check of the next ones: its LiDAR body
  /// position, the raw INS body position at its time, and its covariance (all in T).
  struct AcceptedFix {
    bool valid = false;
    double t_s = 0;
    int target_id = 0;
    Eigen::Vector3d p_lidar_B_m = Eigen::Vector3d::Zero();
    Eigen::Vector3d p_ins_B_m = Eigen::Vector3d::Zero();
    Eigen::Matrix3d R_m2 = Eigen::Matrix3d::Zero();
  };
  AcceptedFix last_accepted_;
  /// True when the fix moved, since the last accepted fix, otherwise than the INS did (method.md).
  bool motion_contradicts_ins(double t_s, int target_id, const Eigen::Vector3d& p_lidar_B_m,
                              const Eigen::Vector3d& p_ins_B_m, const Eigen::Matrix3d& R_m2, double& d2) const;
  /// The INS position jumped: not valid until a fix has been taken since.
  bool ins_jump_pending_ = false;
  double ins_jump_t_s_ = -1e300;
  double last_reanchor_s_ = -1e300;
  double last_ins_s_ = -1e300, last_usable_ins_s_ = -1e300, last_imu_s_ = -1e300;
  SensorClock imu_clock_;  ///< $GTIMU device time onto the host clock
  SensorClock ins_clock_;  ///< $GPFPD device time onto the host clock
  double last_fix_applied_s_ = -1e300;  ///< time the last accepted fix described
  double last_ins_speed_mps_ = 1e9;
  bool any_fix_ = false;
  double first_fix_s_ = 0;  ///< time of the first accepted fix
  std::optional<InsSample> last_attitude_;
  /// Fixes describing a time the INS (or the strapdown solution) has not reached yet. A fixed pool
  /// whose slots are copy-assigned, so their point buffers are reused: deferring never allocates.
  struct DeferredFix {
    bool used = false;
    uint64_t order = 0;  ///< arrival order: deferred fixes are applied in the order they came
    double t_arrival_s = 0;
    perception::TargetFix fix;
  };
  std::array<DeferredFix, 8> deferred_{};
  /// Bit k: target k's survey was confirmed against another target's by an accepted target pair
  /// (a handover to it re-anchors nothing).
  uint32_t pair_confirmed_ = 0;
  /// The distance between the centres of the latest two targets paired, against their survey.
  struct PairLength {
    int first = -1, second = -1;
    double residual_sum_m = 0, variance_sum_m2 = 0;
    int count = 0;
  };
  PairLength pair_length_;
  uint64_t deferred_order_ = 0;
  void apply_deferred(double t_nav_s);
  /// The fix's companion (another target in its frame), after the fix of target `index` was taken.
  void apply_target_pair(const perception::TargetFix& fix, int index, const InsState& ins,
                         const Eigen::Vector3d& est_B_m);

  std::optional<InsState> lidar_only_;  ///< the newest LiDAR-only body state (INS silent)
  double lidar_only_std_m_ = 1e9;
  std::optional<FusedPose> latest_;
  uint64_t sequence_ = 0;
  std::vector<FusedPose> poses_;
  std::vector<FixRecord> fixes_;
  std::vector<InsRecord> ins_;
  LocalizerCounters counters_;
};

}  // namespace rhpos::fusion
