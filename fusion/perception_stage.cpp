#include "fusion/perception_stage.hpp"

#include <algorithm>
#include <cmath>

#include "fusion/frames.hpp"

namespace rhpos::fusion {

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

}  // namespace

InsState MotionPrior::at(double t_s) const {
  const double dt = t_s - state.t_s;
  InsState s = state;
  s.t_s = t_s;
  s.p_T_B_m += state.v_T_mps * dt;
  const Eigen::Vector3d turn = angular_rate_B_radps * dt;
  const double angle = turn.norm();
  if (angle > 1e-12) s.q_T_B = (state.q_T_B * Eigen::Quaterniond(Eigen::AngleAxisd(angle, turn / angle))).normalized();
  return s;
}

PerceptionStage::PerceptionStage(const config::Config& config)
    : target_(config.target), params_(config.perception), tracker_(config.perception) {
  units_.resize(config.lidar.units.size());
  for (const auto& u : config.lidar.units) {
    const auto& r = u.extrinsics.rotation_deg;
    T_B_L_.push_back(T_B_S_from_extrinsics(vec3(u.extrinsics.position_m), {r.yaw, r.pitch, r.roll}));
  }
  scans_.reserve(units_.size());
}

const perception::TargetFix* PerceptionStage::on_revolution(perception::Revolution& revolution,
                                                             const MotionPrior& prior) {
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
  double t_ref = -1e300;
  for (size_t i = 0; i < units_.size(); ++i) {
    UnitSlot& u = units_[i];
    if (!u.fresh || u.revolution.points.empty() || t_trigger - u.revolution.t_end_s > kFrameJoinS) continue;
    scans_.push_back({&u.revolution, T_B_L_[i]});
    t_ref = std::max(t_ref, u.revolution.t_end_s);
    u.fresh = false;
  }
  if (scans_.empty()) return nullptr;
  // Extraction brings every point to the end of the newest revolution (its fix time); the
  // attitude, the motion and the prediction are taken at that same instant, or a turn at 15
  // degree/s would turn the predicted centre by the half revolution between them.
  const double t_frame = t_ref;

  perception::TargetFrame frame;
  frame.units = scans_;
  const double lag_s = t_frame - prior.state.t_s;
  const bool recent = prior.valid && lag_s <= kMaxPriorExtrapolationS && lag_s >= -kMaxPriorLagS;
  Eigen::Vector3d v_T = Eigen::Vector3d::Zero();
  if (recent) {
    const InsState est = prior.at(t_frame);
    frame.R_T_B = est.q_T_B.toRotationMatrix();
    v_T = est.v_T_mps;
    perception::BodyMotion motion;
    motion.velocity_B_mps = frame.R_T_B.transpose() * v_T;
    motion.angular_rate_B_radps = prior.angular_rate_B_radps;
    motion.trajectory = std::span<const perception::PoseSample>(prior.recent.data(), prior.recent_count);
    frame.motion = motion;
    // Where the target should be. Once located, from the fused estimate and the survey: a track
    // born while the target was hidden may follow a look-alike, the survey does not. Before the
    // first fix, from the track (the INS alone may be tens of centimetres off), else the survey
    // (a look-alike such as a helmet near the machine is metres off).
    if (use_tracker() && !prior.located) frame.predicted_c_B_m = tracker_.predict(t_frame, frame.R_T_B, v_T);
    if (!frame.predicted_c_B_m) frame.predicted_c_B_m = frame.R_T_B.transpose() * (prior.target_T_m - est.p_T_B_m);
    // Before the first fix the INS alone predicts the target, as well as its start-up uncertainty
    // allows (about the 99 % radius of three axes): a look-alike beyond it is not the target.
    frame.prediction_gate_m = params_.tracking_gate_m + (prior.located ? kPredictionGateSigmas : kAcquireGateStds) *
                                                            prior.position_std_m;
  } else {
    ++counters_.frames_without_prior;
    if (prior.valid) frame.R_T_B = prior.state.q_T_B.toRotationMatrix();
  }
  perception::extract_target(frame, target_, params_, workspace_, fix_);
  if (!fix_.valid) {
    const size_t r = static_cast<size_t>(fix_.reason);
    if (r < counters_.no_fix_reason.size()) ++counters_.no_fix_reason[r];
    return nullptr;
  }
  ++counters_.fixes_found;
  if (use_tracker() && !tracker_.update(fix_, frame.R_T_B, v_T)) {
    ++counters_.fixes_inconsistent;
    return nullptr;
  }
  return &fix_;
}

}  // namespace rhpos::fusion
