#pragma once
/// `rhpos replay`: a recorded run (formats.md) through the perception stage and the localizer, the
/// two stages the daemon runs, single-threaded and deterministic. Events are merged in time order: INS sentences by
/// their receive time, LiDAR revolutions at the receive time of the datagram that completed them.

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "fusion/filter_params.hpp"
#include "fusion/localizer/localizer.hpp"
#include "perception/stage/perception_stage.hpp"
#include "perception/target_params.hpp"

namespace rhpos::replay {

struct ReplayOptions {
  std::string run_dir;
  std::string out_dir;
  std::optional<fusion::FilterMode> mode;                 ///< overrides the run's configuration
  std::optional<perception::PerceptionMode> perception;  ///< idem
  /// Called now and then with the run time replayed so far and the run's length, seconds.
  std::function<void(double done_s, double total_s)> on_progress;
};

struct ReplaySummary {
  fusion::LocalizerCounters counters;
  perception::PerceptionCounters perception_counters;
  uint32_t units_moved = 0;  ///< bit u: unit u flagged moved by the end of the run
  uint32_t targets_disturbed = 0;  ///< bit k: survey target k flagged disturbed at the end of the run
  uint64_t ins_lines = 0, ins_used = 0, ins_bad = 0;
  uint64_t lidar_datagrams = 0, lidar_bad_packets = 0;
  uint64_t poses = 0, fixes = 0, frames = 0;
  uint64_t outputs = 0;  ///< outputs.csv rows: what the Modbus and CAN outputs carried
  uint64_t outputs_aged = 0;  ///< of them, not valid because they described a moment too old
  uint64_t guidance_rows = 0;  ///< guidance.csv rows (one per output with design: or boom: configured)
  uint64_t commands = 0, commands_refused = 0;  ///< commands.csv rows applied, and ids not surveyed
  double first_t_s = 0, last_t_s = 0;
  double max_pose_age_s = 0;     ///< publication time minus the time the pose describes
  double max_pose_interval_s = 0;
  std::string mode, perception;
  std::vector<std::string> files;  ///< the paths written, in order
};

/// Runs the replay and writes into out_dir (created when missing; columns and units in
/// tools/replay/replay_files.hpp):
/// - poses.csv  `t,x,y,z,yaw,pitch,roll,std_x,std_y,std_z,status`: every published pose (status bits
///   of fusion/pose.hpp);
/// - outputs.csv `t_out,sequence,t,x,...,status,target_id,fix_age`: what the Modbus and CAN outputs
///   carried, by the daemon's publication policy (fusion/localizer/publication.hpp) on the recorded receive times;
/// - fixes.csv  `t,x,y,z,yaw,pitch,roll,std_x,std_y,std_z,status,nis,target_id,range_m,method,rings,
///   points,t_applied,c_x,c_y,c_z,fix_std_x,fix_std_y,fix_std_z,crlb_m`: every fix perception handed to
///   fusion (fusion::FixRecord): the LiDAR-only reference point in T with the std fusion used (std_*),
///   the fix outcome (`status`: accepted, rejected_gate, ...), the centre in the body frame (c_*), its
///   std from perception's covariance (fix_std_*, body axes) and the known-radius Cramer-Rao bound of
///   its points (crlb_m, method.md);
/// - frames.csv `t,result`: one row per frame the perception stage ran, t the end of the revolution
///   that completed it, result `fix` (handed to fusion), `tracker_refused` (found, refused by the
///   target tracker) or the no-fix reason (no_points, no_ring_arcs, no_cluster, fit_failed,
///   no_sphere, look_alike, outside_prediction_gate, no_scans);
/// - ins.csv    `t,x,y,z,yaw,pitch,roll,mode`: the INS alone as the reference point;
/// - summary.json.
/// False with `error` naming the file and the problem.
bool run_replay(const ReplayOptions& options, ReplaySummary& summary, std::string& error);

/// The summary as JSON (what summary.json holds).
std::string summary_json(const ReplaySummary& s);

const char* outcome_name(fusion::FixOutcome o);
/// frames.csv's result of a frame, from the perception stage's counters before and after it.
const char* frame_result(const perception::PerceptionCounters& before, const perception::PerceptionCounters& after);

}  // namespace rhpos::replay
