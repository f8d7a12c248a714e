#pragma once
/// The perception half of the pipeline: complete revolutions of the units go in, target fixes come
/// out. It needs one thing from the navigation filter, the body's estimated motion (MotionPrior).
/// rhposd runs it on its perception thread with the prior the ESKF thread last published; `rhpos
/// replay` and `rhpos evaluate` run it inline with the prior of that moment. Either way the same
/// code decides. Above the extraction stages (perception/target_extraction.hpp), below fusion.

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "perception/scan.hpp"
#include "perception/stage/motion_prior.hpp"
#include "perception/stage/perception_stage_params.hpp"
#include "perception/stage/unit_agreement.hpp"
#include "perception/target_extraction.hpp"
#include "perception/target_fix.hpp"
#include "perception/target_tracker.hpp"

namespace rhpos::perception {

struct PerceptionCounters {
  uint64_t revolutions = 0, revolutions_bad_unit = 0, frames = 0;
  uint64_t fixes_found = 0;          ///< valid extractions
  uint64_t fixes_inconsistent = 0;   ///< valid extractions the target tracker refused
  uint64_t frames_without_prior = 0; ///< frames run without motion (no recent estimate)
  std::array<uint64_t, kNoFixReasonCount> no_fix_reason{};  ///< by NoFixReason
  /// Valid fixes withheld because a unit disagreed with the others (it may have moved: its points
  /// are in the fix) until it is flagged and left out, or agrees again.
  uint64_t fixes_units_disagree = 0;
  uint64_t units_flagged_moved = 0;  ///< units flagged moved (each once)
  uint64_t companions_found = 0;     ///< frames in which a second target was found as well (target_pairs)
};

class PerceptionStage {
 public:
  explicit PerceptionStage(const PerceptionStageParams& params);

  /// Takes a complete revolution of one unit (swapped in: the caller gets an old buffer back to
  /// reuse). Returns the fix of the frame it completes, or nullptr (no frame, or no fix; the
  /// counters say why). The pointer stays valid until the next call.
  const TargetFix* on_revolution(Revolution& revolution, const MotionPrior& prior);
  /// Starts over as constructed (the controller re-initialised the filter): no unit's revolution
  /// and no track is kept. The counters and the rig check (a moved unit stays moved) go on.
  void restart();
  /// The end time of the revolution that triggered the last frame (when its fix reached fusion).
  double last_trigger_s() const { return last_trigger_s_; }

  const PerceptionCounters& counters() const { return counters_; }
  /// The configured unit of each scan of the last frame (TargetFix::units is by scan).
  const std::vector<int>& scan_units() const { return scan_units_; }
  /// Each unit's agreement with the others (rig health).
  const UnitAgreement& unit_agreement() const { return agreement_; }

 private:
  struct UnitSlot {
    Revolution revolution;
    bool fresh = false;
  };
  /// Counts the frame's result and passes a valid fix through the track of target slot `track`.
  const TargetFix* finish_frame(const TargetFrame& frame, const Eigen::Vector3d& v_T,
                                            size_t track);
  size_t tracker_slot(int target_index) const;
  bool use_tracker() const {
    return params_.mode == PerceptionMode::kRefined && params_.tracking;
  }

  TargetModel target_;
  TargetParams params_;
  std::vector<UnitSlot> units_;
  std::vector<int> scan_units_;  ///< the configured unit of each scan of the frame
  std::vector<Eigen::Isometry3d> T_B_L_;
  std::vector<UnitScan> scans_;
  ExtractionWorkspace workspace_;
  TargetFix fix_;
  TargetFix other_fix_;  ///< a further target's attempt, swapped into fix_ when it gives one
  TargetSighting companion_;  ///< a second target's centre in this frame (target_pairs)
  /// One track per surveyed target (index kMaxTargets-1 and beyond share the last).
  std::vector<TargetTracker> trackers_;
  double last_trigger_s_ = -1e300;
  double last_unit0_s_ = -1e300;
  PerceptionCounters counters_;
  UnitAgreement agreement_;
};

}  // namespace rhpos::perception
