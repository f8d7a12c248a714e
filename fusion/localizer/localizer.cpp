#include "fusion/localizer/localizer.hpp"

#include <algorithm>
#include <cmath>

#include "perception/sphere_fit.hpp"

namespace rhpos::fusion {

namespace {

constexpr double kStandardGravityMps2 = 9.80665;  // the "g" of $GTIMU accelerations
constexpr double kMaxInsExtrapolationS = kMaxNavigationExtrapolationS;
/// A target is re-anchored at a handover only when the estimate is at least this good (3-D std).
constexpr double kAnchorMaxStdM = 0.1;
/// An attitude-only sentence is paired with positions this long after it.
constexpr double kMaxAttitudeAgeS = 0.2;
// The position spread added beyond the jump itself when the INS starts a new track after a
// silence: the machine may have moved meanwhile.
constexpr double kRestartSpreadM = 0.1;
/// A fix may wait this long for the navigation solution to reach its time.
constexpr double kMaxDeferS = 0.25;
/// Two targets closer together than this measure the heading too coarsely to be used.
constexpr double kMinPairBaselineM = 1.0;
/// The pairs of two targets confirm their surveys (no anchor at a handover between them) once the
/// mean distance between the centres over at least kConfirmPairs of them is known this well and
/// agrees with the survey's within 3 of its std plus this.
constexpr double kConfirmLengthSigmaM = 0.005;
constexpr int kConfirmPairs = 10;
constexpr size_t kDeferredFixPoints = 4096;
/// LiDAR-only: the attitude is the INS's last, held, so its uncertainty grows with the time since
/// (a roadheader slewing along an S turns by about a degree a second). It widens the fix across the
/// line of sight and moves the reference point on its lever.
constexpr double kHeldAttitudeSigmaDeg = 0.5;
constexpr double kHeldAttitudeGrowthDegPerS = 0.5;
/// The window over which the body's motion decorrelates successive fixes' errors.
constexpr double kCorrelationWindowS = 3.0;
/// This many gate refusals in a row withdraw fused validity until a fix is accepted again.
constexpr int kMaxRefusalStreak = 2;
/// Motion check (full mode): a fix this close in time to the last accepted one must have moved as
/// the INS did. Over so short an interval the INS's relative motion is good to its rounding and a
/// little velocity error; beyond it the INS drift makes the check meaningless and the gate alone decides.
constexpr double kMotionCheckMaxS = 1.0;
constexpr double kMotionInsSigmaM = 0.03;
constexpr double kMotionInsSigmaMps = 0.05;
/// A fix is refused when its motion differs from the INS's by more than this many combined
/// standard deviations (Mahalanobis distance, 3 dof: chi-square 25, p about 2e-5 for a good fix).
constexpr double kMotionCheckSigmas = 5.0;
/// A fix whose perception std exceeds this on an axis is refused as locating nothing (a 2-line
/// cap of a 30 cm sphere at 12 m has 3-8 cm vertically; a look-alike of another size, metres).
constexpr double kUninformativeFixStdM = 0.2;

YprDeg ypr(const Mounting& m) { return {m.yaw_deg, m.pitch_deg, m.roll_deg}; }

/// B relative to T in the eq. 2 convention: angles of R_B_T.
YprDeg attitude_of(const Eigen::Quaterniond& q_T_B) { return ypr_from_rotation(q_T_B.toRotationMatrix().transpose()); }

perception::BodyState body_state(const InsState& s) { return {s.t_s, s.p_T_B_m, s.q_T_B, s.v_T_mps}; }

}  // namespace

Localizer::Localizer(const LocalizerParams& given)
    : given_(given), params_(given.filter) {
  const SurveyedTargetLla origin = given.targets.empty() ? SurveyedTargetLla{} : given.targets.front();
  tunnel_ = TunnelFrame::from_survey(origin.latitude_deg, origin.longitude_deg, origin.altitude_m,
                                     given.tunnel_azimuth_deg, given.tunnel_grade_deg, given.tunnel_cross_fall_deg);
  std::vector<SurveyedTargetT> targets;
  for (const auto& t : given.targets)
    targets.push_back({t.id, tunnel_.p_T_from_lla(t.latitude_deg, t.longitude_deg, t.altitude_m)});
  if (targets.empty()) targets.push_back({0, Eigen::Vector3d::Zero()});
  target_watch_ = TargetWatch(given.target_watch, targets.size());
  targets_ = TargetSet(std::move(targets), params_.handover_relax_mps);
  // Deferred fixes are copied into these slots; room for any fix up front keeps the data path free
  // of allocations (a 30 cm sphere at 3 m carries well under a thousand returns of three units).
  for (DeferredFix& d : deferred_) {
    d.fix.points_B.reserve(kDeferredFixPoints);
    d.fix.point_unit.reserve(kDeferredFixPoints);
    d.fix.detail.reserve(256);
  }
  R_I_B_ = rotation_from_ypr(ypr(given.ins));
  lever_B_m_ = vec3(given.ins.position_m);
  plausibility_ = InsPlausibility(given.ins_plausibility);
  ref_B_m_ = vec3(given.reference_point_B_m);
  NavigationSetup setup;
  setup.params = params_;
  setup.R_T_N = tunnel_.R_T_N;
  setup.latitude_deg = origin.latitude_deg;
  setup.altitude_m = origin.altitude_m;
  setup.R_I_B = R_I_B_;
  setup.lever_B_m = lever_B_m_;
  nav_ = make_navigation_filter(setup);
  // Output buffers for a burst well beyond the daemon's INS queue (256 samples): no growth later.
  poses_.reserve(1024);
  ins_.reserve(1024);
  fixes_.reserve(64);
  ins_track_ = InsTrack(std::max(2.0, params_.history_s + 1.0));
}

std::optional<InsState> Localizer::ins_state_from(const InsSample& s) const {
  if (!s.has_position || !s.has_attitude || !ins_mode_usable(s.mode)) return std::nullopt;
  InsState st;
  st.t_s = s.t_s;
  const Eigen::Matrix3d R_T_B = R_T_B_from_ins(tunnel_, s.heading_deg, s.pitch_deg, s.roll_deg, R_I_B_);
  st.p_T_B_m = ins_p_T_B(tunnel_, s.latitude_deg, s.longitude_deg, s.altitude_m, R_T_B, lever_B_m_);
  st.q_T_B = Eigen::Quaterniond(R_T_B).normalized();
  if (s.has_velocity) st.v_T_mps = tunnel_.R_T_N * Eigen::Vector3d(s.ve_mps, s.vn_mps, s.vu_mps);
  return st;
}

Eigen::Vector3d Localizer::ref_point(const Eigen::Vector3d& p_T_B, const Eigen::Quaterniond& q_T_B) const {
  return p_T_B + q_T_B * ref_B_m_;
}

uint32_t Localizer::status_bits(double t_s) const {
  uint32_t st = 0;
  const bool ins_ok = t_s - last_usable_ins_s_ <= params_.ins_timeout_s;
  const bool imu_ok = t_s - last_imu_s_ <= params_.ins_timeout_s;
  const bool nav_ok = nav_->own_mechanisation() ? imu_ok && nav_->ready() : ins_ok;
  if (nav_ok) st |= kStatusInsOk;
  const bool fresh = any_fix_ && t_s - last_fix_applied_s_ <= params_.fix_timeout_s;
  if (fresh) st |= kStatusLidarFixFresh;
  // The first fixes alone do not yet say which side of a two-line cap the centre is on.
  const bool converging = any_fix_ && t_s - first_fix_s_ < params_.valid_after_first_fix_s;
  if (!any_fix_ || converging) st |= kStatusInitialising;
  if (any_fix_ && !fresh) st |= kStatusDeadReckoning;
  // Fixes arrive but are refused, or the INS jumped: the estimate may be off, whichever is wrong.
  // Or the INS disagrees with its own accepted track (refused samples not yet back on it).
  const bool disputed = refusal_streak_ >= kMaxRefusalStreak || ins_jump_pending_ || plausibility_.disputed() ||
                        step_confirmed_ || converging;
  const bool target_disturbed = target_watch_.disturbed_mask() != 0;
  if (target_disturbed) st |= kStatusTargetDisturbed;
  if (fresh && nav_ok && !disputed && !target_disturbed) st |= kStatusFusedValid;
  if (!(fresh && nav_ok) || disputed || target_disturbed) st |= kStatusDegraded;
  if (t_s - last_reanchor_s_ <= params_.reanchor_flag_s) st |= kStatusReanchored;
  return st;
}

FusedPose Localizer::make_pose(double t_s, const Eigen::Vector3d& p_T_B, const Eigen::Quaterniond& q_T_B,
                               const Eigen::Vector3d& v_T, const Eigen::Matrix3d& cov_m2,
                               const Eigen::Matrix3d& attitude_cov_rad2) const {
  const Eigen::Vector3d std_m = cov_m2.diagonal().cwiseMax(0.0).cwiseSqrt();
  FusedPose p;
  p.t_s = t_s;
  const Eigen::Vector3d r = ref_point(p_T_B, q_T_B);
  p.x_m = r.x();
  p.y_m = r.y();
  p.z_m = r.z();
  const YprDeg a = attitude_of(q_T_B);
  p.yaw_deg = a.yaw;
  p.pitch_deg = a.pitch;
  p.roll_deg = a.roll;
  p.vx_mps = v_T.x();
  p.vy_mps = v_T.y();
  p.vz_mps = v_T.z();
  p.std_x_m = std_m.x();
  p.std_y_m = std_m.y();
  p.std_z_m = std_m.z();
  p.cov_xy_m2 = cov_m2(0, 1);
  p.cov_xz_m2 = cov_m2(0, 2);
  p.cov_yz_m2 = cov_m2(1, 2);
  const Eigen::Vector3d att_std_deg = ypr_std_deg(q_T_B.toRotationMatrix(), attitude_cov_rad2);
  p.yaw_std_deg = att_std_deg[0];
  p.pitch_std_deg = att_std_deg[1];
  p.roll_std_deg = att_std_deg[2];
  p.status = status_bits(t_s);
  // Valid promises the accuracy the controller cuts by: a pose whose std exceeds it is published,
  // honestly, as degraded.
  const double limit = params_.valid_max_std_m;
  if (limit > 0 && (p.status & kStatusFusedValid) && !(std_m.maxCoeff() <= limit))
    p.status = (p.status & ~kStatusFusedValid) | kStatusDegraded;
  p.target_id = targets_.active_id();
  p.fix_age_s = any_fix_ ? t_s - last_fix_applied_s_ : -1;
  p.sequence = sequence_;
  p.units_moved = units_moved_;
  if (units_moved_) p.status |= kStatusRigFault;
  p.targets_disturbed = target_watch_.disturbed_mask();
  return p;
}

void Localizer::publish(const NavigationEstimate& e) {
  ++sequence_;
  latest_ = make_pose(e.state.t_s, e.state.p_T_B_m, e.state.q_T_B, e.state.v_T_mps, e.published_cov_m2,
                      e.attitude_cov_rad2);
  poses_.push_back(*latest_);
  ++counters_.poses;
}

std::optional<FusedPose> Localizer::pose_now() const {
  if (!latest_) return std::nullopt;
  if (latest_->status & kStatusLidarOnly) return latest_;
  const std::optional<NavigationEstimate> e = nav_->now(ins_track_);
  if (!e) return std::nullopt;
  return make_pose(e->state.t_s, e->state.p_T_B_m, e->state.q_T_B, e->state.v_T_mps, e->published_cov_m2,
                   e->attitude_cov_rad2);
}

namespace {

/// The last `kRecentPosesSpanS` of the track into the prior, oldest first, at most kRecentPoses
/// (every k-th sample at higher INS rates). Positions are integrated from the velocity backward
/// from the newest sample when the INS reports one: they are smooth where the reported position
/// steps by its rounding.
constexpr double kRecentPosesSpanS = 0.35;

void fill_recent_poses(const InsTrack& track, perception::MotionPrior& m) {
  m.recent_count = 0;
  const size_t n = track.size();
  if (n < 2) return;
  const double t_last = track[n - 1].t_s;
  size_t first = n - 1;
  bool has_velocity = false;
  while (first > 0 && t_last - track[first - 1].t_s <= kRecentPosesSpanS) --first;
  for (size_t i = first; i < n; ++i) has_velocity = has_velocity || track[i].v_T_mps.squaredNorm() > 0;
  const size_t count = n - first;
  const size_t stride = (count + perception::MotionPrior::kRecentPoses - 1) / perception::MotionPrior::kRecentPoses;
  // Walk back from the newest, integrating the velocity (trapezoid) between kept samples.
  std::array<perception::PoseSample, perception::MotionPrior::kRecentPoses> back{};
  size_t k = 0;
  Eigen::Vector3d p = track[n - 1].p_T_B_m;
  for (size_t i = n - 1;; ) {
    const InsState& s = track[i];
    perception::PoseSample& o = back[k++];
    o.t_s = s.t_s;
    for (int a = 0; a < 3; ++a) o.p_T_m[a] = has_velocity ? p[a] : s.p_T_B_m[a];
    o.q_T_B_wxyz[0] = s.q_T_B.w();
    o.q_T_B_wxyz[1] = s.q_T_B.x();
    o.q_T_B_wxyz[2] = s.q_T_B.y();
    o.q_T_B_wxyz[3] = s.q_T_B.z();
    if (k == back.size() || i < first + stride) break;
    for (size_t j = 0; j < stride; ++j, --i)
      p -= 0.5 * (track[i].v_T_mps + track[i - 1].v_T_mps) * (track[i].t_s - track[i - 1].t_s);
  }
  for (size_t i = 0; i < k; ++i) m.recent[i] = back[k - 1 - i];
  m.recent_count = k;
}

}  // namespace

perception::MotionPrior Localizer::prior() const {
  perception::MotionPrior m;
  const InsTrack* source = &nav_->track(ins_track_);
  // While the INS's samples are refused the accepted track stops; perception would soon run
  // without motion and find no fix to confirm or refute the INS with. The refused chain's motion
  // still describes the body's (it is consistent sample to sample), carried on from the accepted
  // track's end.
  if (!nav_->own_mechanisation() && plausibility_.disputed() && step_prior_track_.latest() &&
      (!source->latest() || step_prior_track_.latest()->t_s > source->latest()->t_s))
    source = &step_prior_track_;
  const InsTrack& track = *source;
  const InsState* last = track.latest();
  if (!last) return m;
  m.valid = true;
  m.located = any_fix_;
  m.target_T_m = perception::array(targets_.position_T_m(selected_index_ >= 0 ? selected_index_ : targets_.active()));
  // Every surveyed target, active first (the stage predicts and gates around each in view); only
  // the one the controller selected, when it has.
  if (selected_index_ >= 0) {
    m.targets_T_m[0] = m.target_T_m;
    m.target_index[0] = selected_index_;
    m.target_count = 1;
  }
  for (size_t i = 0; selected_index_ < 0 && i < targets_.size() && m.target_count < perception::MotionPrior::kMaxTargets; ++i) {
    const int k = i == 0 ? targets_.active() : static_cast<int>(i) - (static_cast<int>(i) <= targets_.active() ? 1 : 0);
    m.targets_T_m[m.target_count] = perception::array(targets_.position_T_m(k));
    m.target_index[m.target_count] = k;
    ++m.target_count;
  }
  if (lidar_only_ && lidar_only_->t_s > last->t_s) {
    // The INS is silent: the LiDAR-only position, standing still as far as anyone knows.
    m.located = true;
    m.set_state(body_state(*lidar_only_));
    m.position_std_m = lidar_only_std_m_;
    return m;
  }
  const NavigationEstimate e = nav_->corrected(*last);
  m.position_std_m = std::sqrt(e.position_cov_m2.trace());
  m.set_state(body_state(e.state));
  fill_recent_poses(track, m);
  // The turn rate over the last 0.1 s of attitude, in body axes.
  if (const std::optional<InsState> before = track.at(last->t_s - 0.1, 0.0); before && last->t_s > before->t_s) {
    const Eigen::AngleAxisd d(before->q_T_B.conjugate() * last->q_T_B);
    m.angular_rate_B_radps = perception::array(d.axis() * d.angle() / (last->t_s - before->t_s));
  }
  return m;
}

LocalizerCounters Localizer::counters() const {
  LocalizerCounters c = counters_;
  c.noise_scale = nav_->noise_scale();
  c.targets_flagged_disturbed = target_watch_.flags();
  // The clocks keep their own counts (and survive a re-initialisation).
  c.imu_clock_resets = imu_clock_.resets();
  c.ins_clock_resets = ins_clock_.resets();
  c.ins_time_outliers = imu_clock_.outliers() + ins_clock_.outliers();
  return c;
}

void Localizer::on_ins(const InsSample& received) {
  ++counters_.ins_samples;
  // On the device's own time: lines held up in the serial path and read at once keep their real
  // spacing, and the plausibility limits (motion per time) measure the time the motion took.
  InsSample sample = received;
  if (params_.ins_device_time) sample.t_s = ins_clock_.host_time_s(received.t_s, received.gps_time_s);
  if (!(sample.t_s > last_ins_s_)) {
    ++counters_.ins_out_of_order;
    return;
  }
  // NMEA sources split position (GGA) and attitude (PASHR): pair a position with a recent attitude.
  InsSample merged = sample;
  if (sample.has_attitude && !sample.has_position) {
    last_attitude_ = sample;
    return;
  }
  if (merged.has_position && !merged.has_attitude && last_attitude_ &&
      merged.t_s - last_attitude_->t_s <= kMaxAttitudeAgeS) {
    merged.has_attitude = true;
    merged.heading_deg = last_attitude_->heading_deg;
    merged.pitch_deg = last_attitude_->pitch_deg;
    merged.roll_deg = last_attitude_->roll_deg;
  }
  const double dt = last_ins_s_ > -1e299 ? sample.t_s - last_ins_s_ : 0;
  last_ins_s_ = sample.t_s;
  std::optional<InsState> st = ins_state_from(merged);
  if (!st) {
    ++counters_.ins_unusable;
    return;
  }
  // A well-formed sample can still describe a motion no roadheader makes: refused, counted, not fed.
  const InsVerdict verdict = plausibility_.check(merged);
  if (!verdict.accepted()) {
    ++counters_.ins_refused[static_cast<size_t>(verdict.reason)];
    last_ins_refusal_ = verdict;
    if (verdict.opened_chain) {
      // A new chain: the evidence gathered for an earlier one does not apply to it.
      step_track_.clear();
      step_prior_track_.clear();
      step_evidence_.clear();
      open_step_prior(*st);
    }
    if (verdict.opened_chain || verdict.continued_chain) {
      step_track_.push(*st);
      step_prior_track_.push(step_prior_state(*st));
    }
    // An own mechanisation only seeds its solution from the INS (the fixes correct it): a
    // persistent step is taken as it is.
    if (nav_->own_mechanisation()) {
      if (plausibility_.step_persistent()) {
        plausibility_.accept_chain();
        ++counters_.ins_steps_accepted;
      }
    } else {
      end_unconfirmed_step();
    }
    return;
  }
  if (verdict.restarted) {
    // A new track after a silence: whatever the old one said no longer describes the INS's error.
    // Taken up as an INS jump of the distance between the two, so a fix from after it must pass
    // the gate before the pose is valid again.
    ++counters_.ins_restarts;
    step_track_.clear();
    step_prior_track_.clear();
    step_evidence_.clear();
    const InsState* last = ins_track_.latest();
    const double jump_m = last ? (st->p_T_B_m - last->p_T_B_m).norm() : 0.0;
    step_spread_m2_ = (jump_m * jump_m + kRestartSpreadM * kRestartSpreadM) * Eigen::Matrix3d::Identity();
    step_confirmed_ = true;
  }
  if (!step_track_.empty()) {
    step_track_.clear();  // the chain ended on the accepted track: a spike, dropped
    step_prior_track_.clear();
    step_evidence_.clear();
  }
  if (step_confirmed_) take_up_ins_step(*st);
  if (nav_->condition_ins(*st, merged.has_velocity)) {
    // The INS position jumped (its own re-alignment, or a fault): the filter widened its position,
    // and the pose is not valid until a fix says.
    ins_jump_pending_ = true;
    ins_jump_t_s_ = st->t_s;
    ++counters_.ins_jumps;
  }
  last_usable_ins_s_ = sample.t_s;
  ins_track_.push(*st);
  target_watch_.on_ins(st->t_s, st->p_T_B_m, merged.has_velocity ? &st->v_T_mps : nullptr, st->q_T_B);
  targets_.relax(dt);
  if (sample.has_velocity) last_ins_speed_mps_ = st->v_T_mps.norm();
  InsRecord rec;
  rec.t_s = st->t_s;
  rec.p_T_ref_m = ref_point(st->p_T_B_m, st->q_T_B);
  rec.attitude_deg = attitude_of(st->q_T_B);
  rec.mode = sample.mode;
  ins_.push_back(rec);

  if (nav_->own_mechanisation()) {
    nav_->seed(*st);  // it publishes on the IMU
    return;
  }
  nav_->advance_to(st->t_s);
  apply_deferred(st->t_s);
  publish(nav_->corrected(*st));
}

void Localizer::end_unconfirmed_step() {
  const InsPlausibilityParams& pp = plausibility_.params();
  if (!(plausibility_.chain_age_s() >= pp.step_timeout_s)) return;
  // Without fixes nothing confirms the chain, and refusing it for good would leave the filter
  // without its INS until the INS came back to a level it may never return to. A step a
  // re-alignment can make is taken up as an INS jump: the filter's position is widened by the
  // step and the pose is not valid until a fix after it passes the gate, so the LiDAR still has
  // the last word. A larger one (or an attitude step one sphere cannot check) is not a
  // re-alignment: the chain stays refused, as a lost INS.
  const Eigen::Vector3d step_m = step_prior_first_p_m_ - step_prior_base_p_m_;
  if (!(step_m.norm() <= pp.max_step_m) || !(plausibility_.chain_attitude_step_deg() <= pp.max_step_attitude_deg))
    return;
  plausibility_.accept_chain();
  ++counters_.ins_steps_accepted;
  ++counters_.ins_steps_unconfirmed;
  step_confirmed_ = true;
  step_spread_m2_ = step_m.squaredNorm() * Eigen::Matrix3d::Identity();
  step_track_.clear();
  step_prior_track_.clear();
  step_evidence_.clear();
}

void Localizer::open_step_prior(const InsState& first) {
  // The body did not jump with the INS: where the accepted track, carried on by its last velocity,
  // puts it at the chain's first sample. Nothing accepted yet: the chain as it is.
  step_prior_q_T_T_ = Eigen::Quaterniond::Identity();
  step_prior_first_p_m_ = first.p_T_B_m;
  step_prior_base_p_m_ = first.p_T_B_m;
  if (const InsState* last = ins_track_.latest()) {
    step_prior_base_p_m_ = last->p_T_B_m + last->v_T_mps * (first.t_s - last->t_s);
    step_prior_q_T_T_ = (last->q_T_B * first.q_T_B.conjugate()).normalized();
  }
}

InsState Localizer::step_prior_state(const InsState& s) const {
  InsState out = s;
  out.q_T_B = (step_prior_q_T_T_ * s.q_T_B).normalized();
  out.p_T_B_m = step_prior_base_p_m_ + step_prior_q_T_T_ * (s.p_T_B_m - step_prior_first_p_m_);
  out.v_T_mps = step_prior_q_T_T_ * s.v_T_mps;
  return out;
}

void Localizer::take_up_ins_step(const InsState& st) {
  step_confirmed_ = false;
  // The INS's error changed by the step. What it held before no longer describes it: the smoother
  // and the track start on the new level, the filter's position error is widened by the step the
  // fixes measured, and the pose is not valid until a fix from after it has been taken (the
  // INS-jump path).
  ins_track_.clear();
  nav_->take_up_ins_step(st.t_s, step_spread_m2_);
  ins_jump_pending_ = true;
  ins_jump_t_s_ = st.t_s;
}

void Localizer::weigh_ins_step(const perception::TargetFix& fix) {
  const InsPlausibilityParams& pp = plausibility_.params();
  // One sphere fixes a position, not an attitude: a step of the attitude beyond what the filter's
  // attitude error takes up is never confirmed (the INS stays refused, fixes go out LiDAR-only).
  if (!(plausibility_.chain_attitude_step_deg() <= pp.max_step_attitude_deg)) return;
  const std::optional<InsState> level = step_track_.at(fix.t_s, kMaxInsExtrapolationS);
  if (!level) return;
  const Eigen::Matrix3d R_T_B = level->q_T_B.toRotationMatrix();
  const Eigen::Vector3d p_lidar_B = lidar_fix_p_T_B(R_T_B, fix.c_B_m, targets_.position_T_m(targets_.active()));
  const Eigen::Vector3d held = nav_->held_correction_m();
  RefusedFix f;
  f.t_s = fix.t_s;
  f.R_m2 = fix_covariance_T(fix, R_T_B, params_.fix_attitude_sigma_deg * kDegToRad, 0.0);
  // The change of correction the new level needs: zero when the machine really moved as the INS
  // says, the offset when the INS took a new error.
  f.innovation_m = p_lidar_B - level->p_T_B_m - held;
  step_evidence_.push(f);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d mean_cov = Eigen::Matrix3d::Zero();
  const size_t need = static_cast<size_t>(std::max(2, params_.reanchor_fixes));
  if (!agreeing_mean(step_evidence_, fix.t_s, std::max(params_.reanchor_after_s, 0.5), need, mean, mean_cov))
    return;
  // The fixes agree from the start of the chain, but a spike of a few samples is not a step: the
  // chain must also have lasted step_confirm_s.
  if (!(mean.norm() <= pp.max_step_m) || !plausibility_.step_persistent()) return;
  plausibility_.accept_chain();
  ++counters_.ins_steps_accepted;
  step_confirmed_ = true;
  step_spread_m2_ = (mean.squaredNorm() + mean_cov.trace()) * Eigen::Matrix3d::Identity();
  step_track_.clear();
  step_prior_track_.clear();
  step_evidence_.clear();
}

void Localizer::on_imu(const ImuSample& sample) {
  ++counters_.imu_samples;
  // Integrate over the device's own sample times: receive jitter times vibration would otherwise
  // become velocity error (fusion/sensor_clock.hpp).
  const double t_s =
      params_.imu_device_time ? imu_clock_.host_time_s(sample.t_s, sample.gps_time_s) : sample.t_s;
  if (!(t_s > last_imu_s_)) {
    ++counters_.imu_out_of_order;
    return;
  }
  last_imu_s_ = t_s;
  const Eigen::Vector3d a =
      Eigen::Vector3d(sample.accel_g[0], sample.accel_g[1], sample.accel_g[2]) * kStandardGravityMps2;
  const Eigen::Vector3d w = Eigen::Vector3d(sample.gyro_dps[0], sample.gyro_dps[1], sample.gyro_dps[2]) * kDegToRad;
  // Still: the INS says so (its velocity), recently.
  const bool still = t_s - last_usable_ins_s_ <= params_.ins_timeout_s &&
                     last_ins_speed_mps_ < params_.zupt_speed_mps;
  const ImuStep step = nav_->on_imu(t_s, w, a, still, ins_track_);
  if (step.zero_velocity_update) ++counters_.zero_velocity_updates;
  if (!step.navigated) return;
  apply_deferred(t_s);
  if (const std::optional<NavigationEstimate> e = nav_->now(ins_track_)) publish(*e);
}

void Localizer::apply_deferred(double t_nav_s) {
  for (;;) {
    // The oldest deferred fix whose time the navigation solution has reached, or one that waited
    // too long (the INS stopped: it cannot be placed in time).
    DeferredFix* next = nullptr;
    for (DeferredFix& d : deferred_) {
      if (!d.used) continue;
      if (d.fix.t_s > t_nav_s && t_nav_s - d.t_arrival_s > kMaxDeferS) {
        ++counters_.fixes_without_ins;
        d.used = false;
        continue;
      }
      if (d.fix.t_s <= t_nav_s && (!next || d.order < next->order)) next = &d;
    }
    if (!next) return;
    next->used = false;  // process_fix will not defer it again: its time is reached
    process_fix(next->fix, std::max(next->t_arrival_s, t_nav_s));
  }
}

bool Localizer::motion_contradicts_ins(double t_s, int target_id, const Eigen::Vector3d& p_lidar_B_m,
                                       const Eigen::Vector3d& p_ins_B_m, const Eigen::Matrix3d& R_m2,
                                       double& d2) const {
  const AcceptedFix& a = last_accepted_;
  const double dt_s = std::fabs(t_s - a.t_s);
  // Another target's survey error, or an INS jump in between, is motion the check cannot tell apart.
  if (!a.valid || a.target_id != target_id || dt_s > kMotionCheckMaxS ||
      ins_jump_t_s_ >= std::min(t_s, a.t_s) - kMotionCheckMaxS)
    return false;
  const Eigen::Vector3d d_m = (p_lidar_B_m - a.p_lidar_B_m) - (p_ins_B_m - a.p_ins_B_m);
  const double ins_sigma_m = kMotionInsSigmaM + kMotionInsSigmaMps * dt_s;
  const Eigen::Matrix3d S_m2 = R_m2 + a.R_m2 + ins_sigma_m * ins_sigma_m * Eigen::Matrix3d::Identity();
  d2 = d_m.dot(S_m2.ldlt().solve(d_m));
  return d2 > kMotionCheckSigmas * kMotionCheckSigmas;
}

void Localizer::process_fix(const perception::TargetFix& fix, double t_now_s) {
  if (plausibility_.disputed() && !nav_->own_mechanisation()) weigh_ins_step(fix);
  // A fix of a time the navigation solution has not reached waits for the next samples.
  if (nav_->places_fixes_in_time()) {
    const InsState* last = nav_->track(ins_track_).latest();
    if (last && fix.t_s > last->t_s && fix.t_s - last->t_s <= kMaxDeferS) {
      DeferredFix* slot = nullptr;
      for (DeferredFix& d : deferred_)
        if (!d.used && (!slot || d.order < slot->order)) slot = &d;
      if (!slot) {
        // Every slot waits for the INS: the oldest one gives way (it is the least likely to be placed).
        for (DeferredFix& d : deferred_)
          if (!slot || d.order < slot->order) slot = &d;
        ++counters_.fixes_without_ins;
      }
      slot->fix = fix;
      slot->t_arrival_s = t_now_s;
      slot->order = ++deferred_order_;
      slot->used = true;
      return;
    }
  }
  FixRecord rec;
  rec.t_s = fix.t_s;
  rec.t_applied_s = t_now_s;
  rec.range_m = fix.c_B_m.norm();
  rec.method = fix.method;
  rec.rings = fix.rings_total;
  rec.points = static_cast<int>(fix.points_B.size());
  rec.c_B_m = fix.c_B_m;
  rec.fix_std_B_m = fix.cov_B_m2.diagonal().cwiseMax(0.0).cwiseSqrt();
  rec.crlb_m = perception::known_radius_crlb_m(fix.points_B, fix.c_B_m, given_.range_noise_m);

  // Attitude and navigation at the fix time (the paper's form: the latest sample).
  const std::optional<InsState> ins = nav_->at_fix(fix.t_s, ins_track_);
  if (!ins) {
    const InsState* last = nav_->track(ins_track_).latest();
    if (last && fix.t_s - last->t_s > params_.ins_timeout_s) {
      publish_lidar_only(fix, *last, rec);
      return;
    }
    ++counters_.fixes_without_ins;
    return;
  }
  const Eigen::Matrix3d R_T_B = ins->q_T_B.toRotationMatrix();
  rec.attitude_deg = attitude_of(ins->q_T_B);

  // A fix whose own std passes this locates no sphere: its covariance would open any gate (the
  // first one, against the INS's start-up std, too) and let a look-alike start the filter; refused
  // before it can select a target or reach the target watch. Paper mode takes every fix, as the paper.
  const Eigen::Vector3d fix_std_T_m = perception_covariance_T(fix, R_T_B).diagonal().cwiseMax(0.0).cwiseSqrt();
  if (nav_->mode() != FilterMode::kPaper && !(fix_std_T_m.maxCoeff() <= kUninformativeFixStdM)) {
    // Recorded against the active target, with its own std (fixes.csv).
    rec.target_id = targets_.active_id();
    rec.p_T_ref_m = ref_point(lidar_fix_p_T_B(R_T_B, fix.c_B_m, targets_.position_T_m(targets_.active())), ins->q_T_B);
    rec.std_m = fix_std_T_m;
    rec.outcome = FixOutcome::kRejectedGate;
    rec.nis = -1;
    ++counters_.fixes_rejected_uninformative;
    ++counters_.fixes_rejected;
    ++refusal_streak_;
    fixes_.push_back(rec);
    return;
  }
  // Which target: the one nearest to where the estimate puts the sphere.
  double est_std_m = 1e9;
  const Eigen::Vector3d est_B = ins->p_T_B_m + nav_->correction_at(fix.t_s, est_std_m);
  const Eigen::Vector3d centre_T = est_B + R_T_B * fix.c_B_m;
  const int k = targets_.nearest(centre_T);
  if (selected_index_ >= 0 && k != selected_index_) {
    // The controller chose another target: this fix is not one to steer by.
    rec.target_id = targets_.id(k);
    rec.outcome = FixOutcome::kNotSelected;
    ++counters_.fixes_not_selected;
    fixes_.push_back(rec);
    return;
  }
  // A target whose survey a target pair confirmed against the active one's needs no anchor:
  // anchored, it would take on the error of this one fix (and the estimate's) instead.
  const bool confirmed = k < 32 && ((pair_confirmed_ >> k) & 1u) && !((target_watch_.disturbed_mask() >> k) & 1u);
  const bool anchor = any_fix_ && est_std_m < kAnchorMaxStdM && !confirmed;
  if (targets_.select(k, anchor ? &centre_T : nullptr)) ++counters_.handovers;
  rec.target_id = targets_.active_id();

  const Eigen::Vector3d p_lidar_B = lidar_fix_p_T_B(R_T_B, fix.c_B_m, targets_.position_T_m(k));
  rec.p_T_ref_m = ref_point(p_lidar_B, ins->q_T_B);
  // The fix chain's covariance, and what the filter makes of it (the paper's fixed R; full mode
  // scales it and adds the share of the fix error the next fixes repeat).
  const Eigen::Matrix3d R_T =
      nav_->fix_covariance(fix_covariance_T(fix, R_T_B, params_.fix_attitude_sigma_deg * kDegToRad, 0.0),
                           perception_covariance_T(fix, R_T_B), correlated_fraction(fix.t_s));
  rec.std_m = R_T.diagonal().cwiseSqrt();
  target_watch_.on_fix(fix.t_s, static_cast<size_t>(k), p_lidar_B, rec.std_m);

  // Every fix is gated, the first one too: before it the covariance is the INS's own start-up
  // uncertainty (initial_position_sigma_m), so a look-alike metres from where the INS and the
  // survey put the target is never the first fix. After it a fix far outside the fused
  // uncertainty is a look-alike, not a reason to jump. While fixes are refused the covariance
  // grows, so a true fix is let in again once the estimate's own uncertainty covers it.
  // The gate's first part: a fix that moved otherwise than the INS since the last accepted fix is
  // not of the machine's motion (a second sender, a look-alike that a widened innovation gate would
  // let in). Refused before the filter sees it: a gate refusal (its nis is the motion check's
  // chi-square), counted apart too; it neither moves the noise level nor joins a re-anchor.
  double motion_d2 = 0;
  if (nav_->checks_motion() &&
      motion_contradicts_ins(fix.t_s, rec.target_id, p_lidar_B, ins->p_T_B_m, R_T, motion_d2)) {
    rec.outcome = FixOutcome::kRejectedGate;
    rec.nis = motion_d2;
    ++counters_.fixes_rejected_motion;
    ++counters_.fixes_rejected;
    ++refusal_streak_;
    fixes_.push_back(rec);
    return;
  }
  FixMeasurement m;
  m.t_s = fix.t_s;
  m.t_arrival_s = t_now_s;
  m.p_lidar_B_m = p_lidar_B;
  m.z_m = p_lidar_B - ins->p_T_B_m;
  m.R_m2 = R_T;
  m.R_T_B = R_T_B;
  m.los_T_m = R_T_B * fix.c_B_m;
  m.any_fix = any_fix_;
  m.last_fix_s = last_fix_applied_s_;
  const FixVerdict v = nav_->apply_fix(m, params_.gate_chi2);
  rec.nis = v.nis;
  rec.outcome = v.outcome;
  if (v.outcome == FixOutcome::kTooOld || v.outcome == FixOutcome::kInFuture) ++counters_.fixes_too_old;
  if (v.reanchored) {
    ++counters_.reanchors;
    last_reanchor_s_ = fix.t_s;
  }
  const bool accepted = v.outcome == FixOutcome::kAccepted;
  if (!accepted && rec.outcome == FixOutcome::kRejectedGate) ++refusal_streak_;
  if (accepted) {
    refusal_streak_ = 0;
    if (fix.t_s > ins_jump_t_s_) ins_jump_pending_ = false;  // a fix from after the jump
    ++counters_.fixes_accepted;
    if (!any_fix_) first_fix_s_ = fix.t_s;
    any_fix_ = true;
    last_fix_applied_s_ = std::max(last_fix_applied_s_, fix.t_s);
    last_accepted_ = {true, fix.t_s, rec.target_id, p_lidar_B, ins->p_T_B_m, R_T};
    if (fix.companion.valid) apply_target_pair(fix, k, *ins, est_B);
  } else if (rec.outcome == FixOutcome::kRejectedGate) {
    ++counters_.fixes_rejected;
  }
  fixes_.push_back(rec);
}

void Localizer::apply_target_pair(const perception::TargetFix& fix, int index, const InsState& ins,
                                  const Eigen::Vector3d& est_B_m) {
  if (nav_->mode() != FilterMode::kFull || !params_.target_pair_heading) return;  // one target at a time
  ++counters_.target_pairs;
  const Eigen::Matrix3d R_T_B = ins.q_T_B.toRotationMatrix();
  const int other = targets_.nearest(est_B_m + R_T_B * fix.companion.c_B_m);
  if (other == index) {
    ++counters_.target_pairs_unusable;
    return;
  }
  // The surveys themselves, not the anchors: an anchor is set from the estimate, whose heading
  // error is what the pair is to measure.
  TargetPairSighting s;
  s.t_s = fix.t_s;
  s.first_c_B_m = fix.c_B_m;
  s.first_cov_B_m2 = fix.cov_B_m2;
  s.second_c_B_m = fix.companion.c_B_m;
  s.second_cov_B_m2 = fix.companion.cov_B_m2;
  s.first_T_m = targets_.survey_T_m(index);
  s.second_T_m = targets_.survey_T_m(other);
  PairParams pp;
  pp.survey_sigma_m = params_.target_survey_sigma_m;
  pp.min_baseline_m = kMinPairBaselineM;
  pp.correlated_fraction = correlated_fraction(fix.t_s);
  PairRefusal why = PairRefusal::kNone;
  const std::optional<PairAttitude> pair = pair_attitude(s, R_T_B, pp, why);
  if (!pair) {
    ++counters_.target_pairs_unusable;
    return;
  }
  const FixVerdict v = nav_->apply_target_pair(*pair, params_.gate_chi2);
  if (v.outcome == FixOutcome::kAccepted) {
    ++counters_.target_pairs_accepted;
    // The direction is what the pair measures; the surveys are confirmed only once the mean
    // distance between the centres over the pairs is known to 5 mm and agrees with the survey's.
    PairLength& L = pair_length_;
    if (L.first != index || L.second != other) L = {index, other, 0, 0, 0};
    L.residual_sum_m += pair->length_residual_m;
    L.variance_sum_m2 += pair->length_sigma_m * pair->length_sigma_m;
    ++L.count;
    const double mean_m = L.residual_sum_m / L.count, mean_sigma_m = std::sqrt(L.variance_sum_m2) / L.count;
    const bool length_ok = L.count >= kConfirmPairs && mean_sigma_m <= kConfirmLengthSigmaM &&
                           std::abs(mean_m) <= 3 * mean_sigma_m + kConfirmLengthSigmaM;
    if (length_ok && index < 32 && other < 32) pair_confirmed_ |= (1u << index) | (1u << other);
  } else if (v.outcome == FixOutcome::kRejectedGate) {
    ++counters_.target_pairs_rejected;
  } else {
    ++counters_.target_pairs_unusable;
  }
}

Eigen::Matrix3d Localizer::perception_covariance_T(const perception::TargetFix& fix,
                                                   const Eigen::Matrix3d& R_T_B) const {
  const Eigen::Matrix3d C = R_T_B * fix.cov_B_m2 * R_T_B.transpose();
  if (!C.allFinite() || !(C.trace() > 0)) return params_.fix_sigma_m * params_.fix_sigma_m * Eigen::Matrix3d::Identity();
  return C;
}

Eigen::Matrix3d Localizer::fix_covariance_T(const perception::TargetFix& fix, const Eigen::Matrix3d& R_T_B,
                                            double attitude_sigma_rad, double extra_sigma_m) const {
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  // Perception's covariance of the centre, plus what the fix chain adds: the attitude error turns
  // the line of sight (range x angle, across it), a floor for extrinsics and timing, and what
  // the caller adds (a held attitude's lever).
  const double range = fix.c_B_m.norm();
  const Eigen::Vector3d u = range > 0 ? Eigen::Vector3d(R_T_B * fix.c_B_m / range) : Eigen::Vector3d::UnitY();
  const double across = range * attitude_sigma_rad;
  const double floor2 = params_.fix_sigma_floor_m * params_.fix_sigma_floor_m + extra_sigma_m * extra_sigma_m;
  return perception_covariance_T(fix, R_T_B) + across * across * (I - u * u.transpose()) + floor2 * I;
}

double Localizer::correlated_fraction(double t_s) const {
  const double L = params_.fix_correlation_length_m;
  if (!(L > 0)) return 0.0;
  // How far the body moved over the window: the fixes' geometry changes with it.
  const std::optional<InsState> now = ins_track_.at(t_s, kMaxInsExtrapolationS);
  const std::optional<InsState> before = ins_track_.at(t_s - kCorrelationWindowS, 0.0);
  const double moved_m = now && before ? (now->p_T_B_m - before->p_T_B_m).norm() : 0.0;
  return L / (L + moved_m);
}

void Localizer::publish_lidar_only(const perception::TargetFix& fix, const InsState& last, FixRecord& rec) {
  const Eigen::Matrix3d R_T_B = last.q_T_B.toRotationMatrix();
  rec.attitude_deg = attitude_of(last.q_T_B);
  rec.target_id = targets_.active_id();
  const Eigen::Vector3d p_B = lidar_fix_p_T_B(R_T_B, fix.c_B_m, targets_.position_T_m(targets_.active()));
  rec.p_T_ref_m = ref_point(p_B, last.q_T_B);
  const double held_rad =
      (kHeldAttitudeSigmaDeg + kHeldAttitudeGrowthDegPerS * std::max(0.0, fix.t_s - last.t_s)) * kDegToRad;
  // The held attitude also swings the published point on its lever.
  const Eigen::Matrix3d R_T = fix_covariance_T(fix, R_T_B, held_rad, ref_B_m_.norm() * held_rad);
  rec.std_m = R_T.diagonal().cwiseSqrt();
  rec.outcome = FixOutcome::kLidarOnly;
  ++counters_.lidar_only_fixes;
  fixes_.push_back(rec);
  if (latest_ && !(fix.t_s > latest_->t_s)) return;
  InsState s;
  s.t_s = fix.t_s;
  s.p_T_B_m = p_B;
  s.q_T_B = last.q_T_B;
  lidar_only_ = s;
  lidar_only_std_m_ = std::sqrt(R_T.trace());
  ++sequence_;
  FusedPose p = make_pose(fix.t_s, p_B, last.q_T_B, Eigen::Vector3d::Zero(),
                          rec.std_m.cwiseAbs2().asDiagonal().toDenseMatrix(),
                          held_rad * held_rad * Eigen::Matrix3d::Identity());
  p.status = kStatusLidarOnly | kStatusLidarFixFresh | kStatusDegraded | (units_moved_ ? kStatusRigFault : 0u) |
             (target_watch_.disturbed_mask() ? kStatusTargetDisturbed : 0u);
  p.targets_disturbed = target_watch_.disturbed_mask();
  p.fix_age_s = 0;
  latest_ = p;
  poses_.push_back(p);
  ++counters_.poses;
}

void Localizer::take_poses(std::vector<FusedPose>& out) {
  out.insert(out.end(), poses_.begin(), poses_.end());
  poses_.clear();
}

void Localizer::take_fixes(std::vector<FixRecord>& out) {
  out.insert(out.end(), fixes_.begin(), fixes_.end());
  fixes_.clear();
}

void Localizer::take_ins(std::vector<InsRecord>& out) {
  out.insert(out.end(), ins_.begin(), ins_.end());
  ins_.clear();
}

bool Localizer::select_target(int target_id) {
  if (target_id == 0) {
    selected_index_ = -1;
    return true;
  }
  for (size_t i = 0; i < targets_.size(); ++i)
    if (targets_.id(static_cast<int>(i)) == target_id) {
      selected_index_ = static_cast<int>(i);
      return true;
    }
  return false;
}

int Localizer::selected_target_id() const {
  return selected_index_ < 0 ? 0 : targets_.id(selected_index_);
}

void Localizer::reinitialise() {
  // What describes the machine's state starts over; what describes the outputs (counters, the
  // sequence the controller watches, poses not yet taken) and the device clocks goes on.
  LocalizerCounters counters = counters_;
  const uint64_t sequence = sequence_;
  std::vector<FusedPose> poses = std::move(poses_);
  std::vector<FixRecord> fixes = std::move(fixes_);
  std::vector<InsRecord> ins = std::move(ins_);
  const SensorClock imu_clock = imu_clock_, ins_clock = ins_clock_;
  const double last_ins_s = last_ins_s_, last_imu_s = last_imu_s_;
  const int selected = selected_index_;
  const uint32_t units_moved = units_moved_;
  const TargetWatch watch = target_watch_;
  *this = Localizer(given_);
  ++counters.reinitialisations;
  counters_ = counters;
  sequence_ = sequence;
  poses_ = std::move(poses);
  fixes_ = std::move(fixes);
  ins_ = std::move(ins);
  imu_clock_ = imu_clock;
  ins_clock_ = ins_clock;
  last_ins_s_ = last_ins_s;
  last_imu_s_ = last_imu_s;
  selected_index_ = selected;
  units_moved_ = units_moved;  // the rig did not change
  target_watch_ = watch;       // nor did the target: only an acknowledgement clears it
}

}  // namespace rhpos::fusion
