#pragma once
/// The daemon's health: a snapshot of every counter, turned into the one-line summary (log,
/// systemd STATUS=, `rhpos status`) and into JSON (`rhpos status --json`).

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "fusion/ins_plausibility_params.hpp"
#include "fusion/pose.hpp"

namespace rhpos::daemon {

struct UnitHealth {
  std::string name;
  double packets_per_s = 0;
  uint64_t packets = 0;
  uint64_t errors = 0;          ///< bad payloads, flags, azimuth jumps, ... (driver counters)
  uint64_t revolutions = 0;
  uint64_t revolutions_dropped = 0;  ///< skipped by perception to take a newer one, or refused when full
  bool quiet = false;           ///< no packet within the unit's silence timeout
  uint64_t foreign_packets = 0; ///< datagrams from a sender other than the unit's source, dropped
  std::string last_foreign_sender;  ///< "address:port" of the newest of them ("" when none)
  uint64_t sender_conflicts = 0;    ///< times two device clocks were seen on the unit's port
  bool sender_conflict = false;     ///< one is going on now (fused validity withdrawn)
  bool profile_mismatch = false;    ///< the recent packets do not fit the unit's timing profile
  // Rig health (perception/stage/unit_agreement.hpp).
  bool moved = false;               ///< flagged moved: left out of the fixes until rhposd restarts
  bool disagreeing = false;         ///< its own sphere centre disagrees with the other units' now
  double disagreement_m = -1;       ///< the last mean disagreement, -1: never compared
  uint64_t comparisons = 0;         ///< frames in which it could be compared with another unit
  int fix_rings = -1, fix_points = -1;  ///< its scan lines and points in the newest fix, -1: no fix yet
};

/// What the newest fix says of the target itself (perception).
struct SphereQuality {
  bool have_fix = false;
  double radius_m = 0;             ///< the known radius the fix used
  double free_radius_m = 0;        ///< the free-radius fit of the same points, 0: not observable
  double free_radius_sigma_m = 0;  ///< its standard deviation
  uint64_t frames = 0, fixes = 0;  ///< frames assembled, and valid fixes among them
};

/// The black box (daemon/black_box.hpp).
struct RecordingHealth {
  bool enabled = false;  ///< recording.enabled
  std::string folder;    ///< the run folder being written, "" when none (paused, failed, off)
  std::string error;     ///< the last reason it could not record, "" when none
  bool paused = false;   ///< no room on the disk (recording.min_free_mib), nothing of its own left to delete
  uint64_t bytes_total = 0;      ///< all its folders on disk now
  uint64_t folders = 0;          ///< run folders begun
  uint64_t folders_deleted = 0;  ///< the oldest, deleted to keep the ring within its bounds
  uint64_t dropped = 0;          ///< inputs refused by a full queue, or while paused or failed
  uint64_t write_errors = 0;
  uint64_t datagrams = 0, sentences = 0, commands = 0, outputs = 0;  ///< written
};

struct Health {
  double uptime_s = 0;
  /// The rates below (packets, INS, fixes, poses) are measured: false until the first sampling
  /// interval has passed, when they read 0 without meaning it (the status then shows them as null).
  bool rates_measured = false;
  std::vector<UnitHealth> units;
  double ins_rate_hz = 0;
  uint64_t ins_samples = 0;
  uint64_t ins_errors = 0;      ///< bad checksums, malformed sentences, device errors
  bool ins_lost = false;
  /// Samples refused as implausible, by fusion::InsRefusal (docs/faults.md, INS plausibility).
  std::array<uint64_t, fusion::kInsRefusalCount> ins_refused{};
  uint64_t ins_steps_accepted = 0;  ///< persistent INS steps confirmed by the fixes and taken up
  uint64_t ins_out_of_order = 0;    ///< samples not newer than the last on the device's clock: dropped
  uint64_t ins_restarts = 0;        ///< new tracks after a silence, taken up as INS jumps
  uint64_t ins_clock_resets = 0;    ///< the device clock re-seeded against the host's
  uint64_t ins_time_outliers = 0;   ///< lone device times not believed (stamped on receipt)
  int selected_target = 0;          ///< the controller's target (Modbus 100), 0: automatic
  uint64_t reinitialisations = 0;   ///< filter restarts the controller requested (Modbus 101)
  std::vector<int> targets_disturbed;       ///< ids of the surveyed targets flagged disturbed now
  uint64_t targets_flagged_disturbed = 0;   ///< targets flagged since start
  /// Two targets in one frame (fusion.target_pair_heading): offered, taken, refused by the gate.
  uint64_t target_pairs = 0, target_pairs_accepted = 0, target_pairs_rejected = 0;
  uint64_t target_acknowledgements = 0;     ///< acknowledged by the controller (Modbus 103)
  uint64_t fixes_superseded = 0;    ///< fixes of revolutions received before a re-initialisation, dropped
  double fix_rate_hz = 0;
  uint64_t fixes = 0;
  uint64_t fixes_rejected = 0;
  uint64_t fixes_units_disagree = 0;   ///< withheld: a unit disagreed with the others (it may have moved)
  SphereQuality sphere;
  uint64_t fixes_rejected_motion = 0;  ///< of them, full mode: motion since the last accepted fix contradicts the INS's
  uint64_t fixes_rejected_uninformative = 0;  ///< of them, a fix whose own std passes 0.2 m (locates no sphere)
  double last_fix_age_s = -1;   ///< -1: no fix yet
  uint64_t poses = 0;
  uint64_t poses_aged = 0;      ///< published not valid: the moment they described was past fusion.valid_max_pose_age_s
  double pose_rate_hz = 0;
  fusion::FusedPose pose;
  uint64_t modbus_requests = 0;
  int modbus_clients = 0;
  uint64_t modbus_errors = 0;
  uint64_t modbus_refused = 0;    ///< connections refused for want of a slot (max_clients, per address)
  uint64_t modbus_evicted = 0;    ///< connections closed to give a listed controller its slot
  bool modbus_enabled = false;
  uint64_t can_frames = 0;
  uint64_t can_errors = 0;
  bool can_enabled = false;
  uint64_t ins_dropped = 0;       ///< INS samples refused by a full queue
  uint64_t fixes_dropped = 0;     ///< fixes refused by a full queue to the fusion thread
  uint64_t data_path_allocations = 0;  ///< counted only when a malloc hook is linked
  std::string realtime = "off";   ///< "granted", "partial", "not granted" or "off"
  uint64_t reloads_accepted = 0;  ///< SIGHUPs whose file was applied (or found unchanged)
  uint64_t reloads_refused = 0;   ///< SIGHUPs refused: the running configuration kept
  std::string last_reload = "none";  ///< "accepted: ..." or "refused: ..." (why), "none" before any
  RecordingHealth recording;
};

/// "fused", "dead-reckoning", "lidar-only", "initialising", "degraded" or "no pose".
std::string filter_mode_name(uint32_t status_bits, uint64_t poses);

/// One line, for the log and STATUS= (no newline).
std::string format_health_line(const Health& health);

/// One JSON object (no newline); field names follow Health.
std::string format_health_json(const Health& health);

}  // namespace rhpos::daemon
