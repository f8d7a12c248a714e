#pragma once
/// `rhpos replay`: a recorded run (formats.md) through fusion::Localizer, the same code the daemon
/// runs, single-threaded and deterministic. Events are merged in time order: INS sentences by
/// their receive time, LiDAR revolutions at the receive time of the datagram that completed them.

#include <cstdint>
#include <optional>
#include <string>

#include "fusion/filter_params.hpp"
#include "fusion/localizer.hpp"
#include "perception/target_params.hpp"

namespace rhpos::replay {

struct ReplayOptions {
  std::string run_dir;
  std::string out_dir;
  std::optional<fusion::FilterMode> mode;                 ///< overrides the run's configuration
  std::optional<perception::PerceptionMode> perception;  ///< idem
};

struct ReplaySummary {
  fusion::LocalizerCounters counters;
  uint64_t ins_lines = 0, ins_used = 0, ins_bad = 0;
  uint64_t lidar_datagrams = 0, lidar_bad_packets = 0;
  uint64_t poses = 0, fixes = 0;
  double first_t_s = 0, last_t_s = 0;
  double max_pose_age_s = 0;     ///< publication time minus the time the pose describes
  double max_pose_interval_s = 0;
  std::string mode, perception;
};

/// Runs the replay and writes poses.csv, fixes.csv, ins.csv and summary.json into out_dir
/// (created when missing). False with `error` naming the file and the problem.
bool run_replay(const ReplayOptions& options, ReplaySummary& summary, std::string& error);

/// The summary as JSON (what summary.json holds).
std::string summary_json(const ReplaySummary& s);

const char* mode_name(fusion::FilterMode m);
const char* perception_name(perception::PerceptionMode m);
const char* outcome_name(fusion::FixOutcome o);

}  // namespace rhpos::replay
