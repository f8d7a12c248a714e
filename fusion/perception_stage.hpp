#pragma once
/// The perception half of the pipeline: complete revolutions of the units go in, target fixes come
/// out. It needs one thing from fusion, the body's estimated motion (MotionPrior), for the range
/// gate's tunnel axes, motion compensation and the tracking gate. The daemon runs it on its own
/// thread with the prior the filter thread last published; `rhpos replay` runs it inline with the
/// prior of that moment. Either way the same code decides.

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "fusion/ins_track.hpp"
#include "fusion/localizer_params.hpp"
#include "perception/scan.hpp"
#include "perception/target_extraction.hpp"
#include "perception/target_fix.hpp"
#include "perception/target_tracker.hpp"

namespace rhpos::fusion {

/// The fused estimate of the body at one instant, as perception uses it.
struct MotionPrior {
  bool valid = false;   ///< an estimate exists (at least one INS sample)
  bool located = false; ///< a fix was accepted (the position is then centimetre-good)
  InsState state;       ///< body origin, attitude and velocity in T at state.t_s (corrected)
  Eigen::Vector3d angular_rate_B_radps = Eigen::Vector3d::Zero();
  double position_std_m = 1e9;  ///< 3-D standard deviation of state.p_T_B_m
  Eigen::Vector3d target_T_m = Eigen::Vector3d::Zero();  ///< the active target
  /// Every surveyed target the fix chain knows (survey + anchor), active first: after a target is
  /// taken down the next one must be predicted and gated too, or its fixes are refused.
  static constexpr size_t kMaxTargets = 8;
  std::array<Eigen::Vector3d, kMaxTargets> targets_T_m{};
  std::array<int, kMaxTargets> target_index{};  ///< survey index of each entry (trackers are per target)
  size_t target_count = 0;                      ///< 0: only target_T_m is known
  /// The navigation solution's recent poses, oldest first, for de-skewing each point at its own
  /// time. Positions are integrated from the reported velocity (the reported position is rounded
  /// to about a centimetre; its velocity to a millimetre per second), relative to the newest.
  static constexpr size_t kRecentPoses = 48;
  std::array<perception::PoseSample, kRecentPoses> recent{};
  size_t recent_count = 0;

  /// The state moved to t with the velocity and the turn rate (t a fraction of a second away).
  InsState at(double t_s) const;
};

struct PerceptionCounters {
  uint64_t revolutions = 0, revolutions_bad_unit = 0, frames = 0;
  uint64_t fixes_found = 0;          ///< valid extractions
  uint64_t fixes_inconsistent = 0;   ///< valid extractions the target tracker refused
  uint64_t frames_without_prior = 0; ///< frames run without motion (no recent estimate)
  std::array<uint64_t, 8> no_fix_reason{};  ///< by perception::NoFixReason
};

class PerceptionStage {
 public:
  explicit PerceptionStage(const PerceptionStageParams& params);

  /// Takes a complete revolution of one unit (swapped in: the caller gets an old buffer back to
  /// reuse). Returns the fix of the frame it completes, or nullptr (no frame, or no fix; the
  /// counters say why). The pointer stays valid until the next call.
  const perception::TargetFix* on_revolution(perception::Revolution& revolution, const MotionPrior& prior);
  /// The end time of the revolution that triggered the last frame (when its fix reached fusion).
  double last_trigger_s() const { return last_trigger_s_; }

  const PerceptionCounters& counters() const { return counters_; }

 private:
  struct UnitSlot {
    perception::Revolution revolution;
    bool fresh = false;
  };
  /// Counts the frame's result and passes a valid fix through the track of target slot `track`.
  const perception::TargetFix* finish_frame(const perception::TargetFrame& frame, const Eigen::Vector3d& v_T,
                                            size_t track);
  size_t tracker_slot(int target_index) const;
  bool use_tracker() const {
    return params_.mode == perception::PerceptionMode::kRefined && params_.tracking;
  }

  perception::TargetModel target_;
  perception::TargetParams params_;
  std::vector<UnitSlot> units_;
  std::vector<Eigen::Isometry3d> T_B_L_;
  std::vector<perception::UnitScan> scans_;
  perception::ExtractionWorkspace workspace_;
  perception::TargetFix fix_;
  perception::TargetFix other_fix_;  ///< a further target's attempt, swapped into fix_ when it gives one
  /// One track per surveyed target (index kMaxTargets-1 and beyond share the last).
  std::vector<perception::TargetTracker> trackers_;
  double last_trigger_s_ = -1e300;
  double last_unit0_s_ = -1e300;
  PerceptionCounters counters_;
};

}  // namespace rhpos::fusion
