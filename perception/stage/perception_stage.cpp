#include "perception/stage/perception_stage.hpp"

#include <algorithm>
#include <bit>
#include <cmath>

namespace rhpos::perception {

namespace {

/// A revolution of another unit joins the frame when it ended this close to the trigger.
constexpr double kFrameJoinS = 0.12;
/// Without revolutions from the first unit for this long, any unit triggers frames.
constexpr double kTriggerSilenceS = 0.3;
/// Two frames are at least this far apart (a unit's revolution is 0.1 s).
constexpr double kMinFrameIntervalS = 0.05;
/// The prior may be moved this far forward (past the newest INS sample, or LiDAR-only fix) ...
constexpr double kMaxPriorExtrapolationS = 0.25;
/// ... and this far back (the frame time lies half a revolution before its last packet).
constexpr double kMaxPriorLagS = 0.5;
/// Once located, a fix must lie within the tracking gate plus this many position standard
/// deviations of where the estimate puts the target: while the target is hidden, a helmet or a
/// second sphere metres away must not take its place.
constexpr double kPredictionGateSigmas = 3.0;
/// Before it, times the 3-D standard deviation of the INS-only estimate.
constexpr double kAcquireGateStds = 2.0;
/// A surveyed target other than the active one is tried when it lies within max_range_m plus this
/// of the body origin (the units sit a few metres from it).
constexpr double kInViewMargin_m = 4.0;
/// A target this much nearer than the active one takes the frame as soon as the active one gives
/// no fix.
constexpr double kNearerM = 1.0;

}  // namespace

PerceptionStage::PerceptionStage(const PerceptionStageParams& params)
    : target_(params.target), params_(params.perception), T_B_L_(params.T_B_L),
      trackers_(MotionPrior::kMaxTargets, TargetTracker(params.perception)),
      agreement_(params.perception, params.T_B_L.size()) {
  units_.resize(params.T_B_L.size());
  scans_.reserve(units_.size());
  scan_units_.reserve(units_.size());
}

void PerceptionStage::restart() {
  const PerceptionCounters kept = counters_;
  UnitAgreement rig = agreement_;
  *this = PerceptionStage(PerceptionStageParams{target_, params_, T_B_L_});
  counters_ = kept;
  agreement_ = std::move(rig);
}

const TargetFix* PerceptionStage::on_revolution(Revolution& revolution, const MotionPrior& prior) {
  ++counters_.revolutions;
  if (revolution.unit < 0 || static_cast<size_t>(revolution.unit) >= units_.size()) {
    ++counters_.revolutions_bad_unit;
    return nullptr;
  }
  const int trigger_unit = revolution.unit;
  UnitSlot& slot = units_[static_cast<size_t>(trigger_unit)];
  std::swap(slot.revolution, revolution);
  slot.fresh = true;
  const double t_trigger = slot.revolution.t_end_s;
  if (trigger_unit == 0) last_unit0_s_ = t_trigger;
  // The first unit is the frame clock; any unit takes over when it falls silent.
  if (trigger_unit != 0 && t_trigger - last_unit0_s_ < kTriggerSilenceS) return nullptr;
  if (t_trigger - last_trigger_s_ < kMinFrameIntervalS) return nullptr;
  last_trigger_s_ = t_trigger;
  ++counters_.frames;

  scans_.clear();
  scan_units_.clear();
  double t_ref = -1e300;
  for (size_t i = 0; i < units_.size(); ++i) {
    UnitSlot& u = units_[i];
    if (!u.fresh || u.revolution.points.empty() || t_trigger - u.revolution.t_end_s > kFrameJoinS) continue;
    if (agreement_.moved(static_cast<int>(i))) continue;  // its extrinsics no longer hold
    scans_.push_back({&u.revolution, T_B_L_[i]});
    scan_units_.push_back(static_cast<int>(i));
    t_ref = std::max(t_ref, u.revolution.t_end_s);
    u.fresh = false;
  }
  if (scans_.empty()) return nullptr;
  // Extraction brings every point to the end of the newest revolution (its fix time); the
  // attitude, the motion and the prediction are taken at that same instant, or a turn at 15
  // degree/s would turn the predicted centre by the half revolution between them.
  const double t_frame = t_ref;

  TargetFrame frame;
  frame.units = scans_;
  const double lag_s = t_frame - prior.t_s;
  const bool recent = prior.valid && lag_s <= kMaxPriorExtrapolationS && lag_s >= -kMaxPriorLagS;
  Eigen::Vector3d v_T = Eigen::Vector3d::Zero();
  if (!recent) {
    ++counters_.frames_without_prior;
    if (prior.valid) frame.R_T_B = prior.state().q_T_B.toRotationMatrix();
    extract_target(frame, target_, params_, workspace_, fix_);
    fix_.companion = TargetSighting{};  // no prediction: no second target is looked for
    return finish_frame(frame, v_T, 0);
  }
  const BodyState est = prior.at(t_frame);
  frame.R_T_B = est.q_T_B.toRotationMatrix();
  v_T = est.v_T_mps;
  BodyMotion motion;
  motion.velocity_B_mps = frame.R_T_B.transpose() * v_T;
  motion.angular_rate_B_radps = prior.angular_rate();
  motion.trajectory = std::span<const PoseSample>(prior.recent.data(), prior.recent_count);
  frame.motion = motion;
  // Before the first fix the INS alone predicts the target, as well as its start-up uncertainty
  // allows (about the 99 % radius of three axes): a look-alike beyond it is not the target.
  frame.prediction_gate_m =
      params_.tracking_gate_m + (prior.located ? kPredictionGateSigmas : kAcquireGateStds) * prior.position_std_m;
  // Each surveyed target in view is predicted and gated in turn, the active one first: after the
  // active target is taken down the next one must be found where it hangs, not refused as being
  // outside the active one's gate. The active target's fix is the frame's fix; another target's
  // only by the handover rules below; with none, the frame reports the active target's result.
  // With target_pairs (refined mode with tracking) a later target in view is tried as well, for
  // the pair's direction (the companion of the fix).
  const size_t count = prior.target_count > 0 ? std::min(prior.target_count, MotionPrior::kMaxTargets) : 1;
  bool have_first = false;
  bool have_fix = false;
  const size_t first_track = prior.target_count > 0 ? tracker_slot(prior.target_index[0]) : 0;
  size_t fix_track = 0;
  Eigen::Vector3d fix_survey_c_B = Eigen::Vector3d::Zero();
  Eigen::Vector3d first_survey_c_B = Eigen::Vector3d::Zero();
  companion_.valid = false;
  for (size_t k = 0; k < count; ++k) {
    const Eigen::Vector3d target_T = vector(prior.target_count > 0 ? prior.targets_T_m[k] : prior.target_T_m);
    const size_t track = prior.target_count > 0 ? tracker_slot(prior.target_index[k]) : 0;
    const Eigen::Vector3d survey_c_B = frame.R_T_B.transpose() * (target_T - est.p_T_B_m);
    // A target farther than the units reach cannot be in this frame.
    if (k > 0 && survey_c_B.norm() > params_.max_range_m + kInViewMargin_m) continue;
    // Where the target should be: from the estimate and the survey, before the first fix too. A
    // track may be born on a look-alike (the target hidden, or seen by one unit only); predicting
    // from it kept perception on the look-alike that fusion refused, frame after frame, while the
    // target was in view. The survey is off by the INS's error only, which the tracking pass and
    // the gate allow for, and the candidate nearest to it wins.
    frame.predicted_c_B_m = survey_c_B;
    if (k == 0) first_survey_c_B = survey_c_B;
    TargetFix& out = have_first ? other_fix_ : fix_;
    extract_target(frame, target_, params_, workspace_, out);
    if (!have_first) {
      have_first = true;
      if (fix_.valid) {
        have_fix = true;
        fix_track = track;
        fix_survey_c_B = survey_c_B;
        if (!params_.target_pairs || !use_tracker()) break;
      }
      continue;
    }
    if (!other_fix_.valid) continue;
    if (!have_fix) {
      // A farther target (fewer rings on it) takes the frame only once the active one's track is
      // lost (taken down, out of reach): a frame that missed it is no reason for a handover, each
      // of which re-anchors a target on the estimate with the error of one fix. A target clearly
      // nearer takes it in any frame the active one gave no fix.
      const double wait_s = survey_c_B.norm() + kNearerM < first_survey_c_B.norm() ? 0.0 : params_.track_lost_s;
      if (use_tracker() && !trackers_[first_track].lost(t_frame, wait_s)) continue;
      std::swap(fix_, other_fix_);
      have_fix = true;
      fix_track = track;
      fix_survey_c_B = survey_c_B;
      if (!params_.target_pairs || !use_tracker()) break;
      continue;
    }
    // The companion must be another sphere: a gate wider than the targets' spacing could find the
    // fix's own sphere again. Its centre must lie nearer its own prediction than the fix's.
    const Eigen::Vector3d c = other_fix_.c_B_m;
    if (!((c - survey_c_B).norm() < (c - fix_survey_c_B).norm())) continue;
    if (!trackers_[track].update(other_fix_, frame.R_T_B, v_T)) continue;
    companion_ = {true, other_fix_.c_B_m, other_fix_.cov_B_m2};
    break;
  }
  const TargetFix* out = finish_frame(frame, v_T, have_fix ? fix_track : 0);
  if (out) {
    fix_.companion = companion_;
    if (companion_.valid) ++counters_.companions_found;
  }
  return out;
}

size_t PerceptionStage::tracker_slot(int target_index) const {
  if (target_index < 0) return 0;
  return std::min(static_cast<size_t>(target_index), trackers_.size() - 1);
}

const TargetFix* PerceptionStage::finish_frame(const TargetFrame& frame, const Eigen::Vector3d& v_T,
                                               size_t track) {
  if (!fix_.valid) {
    const size_t r = static_cast<size_t>(fix_.reason);
    if (r < counters_.no_fix_reason.size()) ++counters_.no_fix_reason[r];
    return nullptr;
  }
  ++counters_.fixes_found;
  if (use_tracker() && !trackers_[track].update(fix_, frame.R_T_B, v_T)) {
    ++counters_.fixes_inconsistent;
    return nullptr;
  }
  // A unit that disagrees with the others has its points in this fix: withheld until the unit
  // agrees again or is flagged moved and left out of the next frames.
  const uint32_t moved_before = agreement_.moved_mask();
  agreement_.check(fix_, scan_units_);
  fix_.units_moved = agreement_.moved_mask();
  const uint32_t newly = fix_.units_moved & ~moved_before;
  counters_.units_flagged_moved += static_cast<uint64_t>(std::popcount(newly));
  bool withhold = newly != 0;  // this fix still carries the unit just flagged
  for (const UnitAgreementStatus& st : agreement_.status()) withhold = withhold || (st.compared_now && st.disagreeing);
  if (withhold) {
    ++counters_.fixes_units_disagree;
    return nullptr;
  }
  return &fix_;
}

}  // namespace rhpos::perception
