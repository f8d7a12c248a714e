#pragma once
/// What goes out to the Modbus and CAN outputs, and when: the publication policy, in one place.
/// rhposd's ESKF thread runs it on CLOCK_MONOTONIC; `rhpos replay` runs it on the recorded receive
/// times, so a replay shows what the outputs carried.
///
/// - Every pose the inputs produce is published (the newest of a batch), and right after a fix the
///   newest pose goes out at once, not at the next INS sample, while the INS talks.
/// - When nothing comes at all, the outputs must not keep showing the last pose as it was: past the
///   INS timeout it is republished at the INS rate, flagged degraded and no longer valid or fresh,
///   its fix age growing, so the heartbeat (the sequence) keeps advancing and the status tells the
///   truth.
/// - A pose published while the LiDAR input is in dispute (two senders on one unit's port) is never
///   fused valid, whatever the filter thinks of its fixes.
/// - Nor is a pose that describes a moment older than `valid_max_age_s` when it goes out: a fix read
///   while the INS is late is applied to the last INS sample, and the controller, which has no pose
///   time, would take that old position for the present one.

#include <cstddef>
#include <cstdint>

#include "fusion/localizer/localizer_params.hpp"
#include "fusion/pose.hpp"

namespace rhpos::fusion {

class Publication {
 public:
  /// `sequence_base`: the first pose published gets sequence_base + 1 (the heartbeat carries on
  /// across a restart of the pipeline).
  explicit Publication(const PublicationParams& params, uint64_t sequence_base = 0);

  /// Whether a pose right after a fix goes out now: only while the INS talks (when it is silent the
  /// localizer's own LiDAR-only poses are published instead).
  bool wants_fix_pose(int64_t now_ns) const { return now_ns - last_fresh_ns_ <= ins_silence_ns_; }
  /// Publishes the pose read right after a fix (see wants_fix_pose).
  void on_fix_pose(const FusedPose& pose, int64_t now_ns, bool lidar_in_dispute);
  /// Publishes the newest of the poses the inputs produced since the last call.
  void on_new_pose(const FusedPose& newest, int64_t now_ns, bool lidar_in_dispute);
  /// Nothing new: republishes the last pose as stale when one is due. True when it did.
  bool on_idle(int64_t now_ns);
  /// When on_idle publishes next if nothing comes (INT64_MAX before the first pose).
  int64_t next_stale_ns() const;

  bool any() const { return any_; }
  /// The pose last published, with its sequence: what the outputs carry now.
  const FusedPose& published() const { return published_; }
  uint64_t sequence() const { return sequence_; }
  int64_t stale_period_ns() const { return stale_period_ns_; }
  /// Poses that went out not valid, though the filter called them valid, because they were too old.
  uint64_t aged() const { return aged_; }

 private:
  void publish(const FusedPose& pose, int64_t now_ns, bool lidar_in_dispute);

  int64_t ins_silence_ns_;
  double valid_max_age_s_;
  int64_t stale_period_ns_;
  uint64_t sequence_;
  FusedPose last_;       ///< the last pose the inputs gave, as published (before any stale copy)
  FusedPose published_;  ///< what went out last: last_ or a stale copy of it
  bool any_ = false;
  int64_t last_fresh_ns_ = INT64_MIN / 2;  ///< when the inputs last produced a pose
  int64_t last_publish_ns_ = 0;
  uint64_t aged_ = 0;
};

/// outputs.csv, as rhposd's black box and `rhpos replay` write it: the header and one row (no
/// newline; returns what snprintf returns).
inline constexpr const char* kOutputsCsvHeader =
    "t_out,sequence,t,x,y,z,yaw,pitch,roll,std_x,std_y,std_z,status,target_id,fix_age";
int format_output_row(char* buf, size_t size, double t_out_s, const FusedPose& pose);

}  // namespace rhpos::fusion
