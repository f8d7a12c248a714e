#pragma once
/// `rhpos evaluate`: the paper's Table 1 (mean Hausdorff distance, eq. 30, in the Y-X plane, the
/// Y-Z plane and 3-D, for LiDAR-only, INS-only and fused) and the time-aligned ATE of a replay
/// against the run's truth.csv, with report.md and the JSON of cli.md.

#include <string>

#include "tools/replay/trajectory_metrics.hpp"

namespace rhpos::replay {

struct TrackFigures {
  double hausdorff_yx_m = 0, hausdorff_yz_m = 0, hausdorff_xyz_m = 0;
  AteResult ate;
  size_t points = 0;
};

struct TrajectoryEvaluation {
  TrackFigures lidar, ins, fused;
  double output_rate_hz = 0;
  double max_pose_interval_s = 0;
  double max_pose_age_s = 0;   ///< from the replay's summary.json
  long fixes_rejected = 0;     ///< idem
  long fixes_accepted = 0;
  std::string mode, perception;
  TimedPath truth_path, lidar_path, ins_path, fused_path;  ///< what the figures were computed on
};

/// Reads RUN_DIR/truth.csv and REPLAY_DIR/{poses,fixes,ins}.csv (and summary.json when present).
/// The fused track starts at the first pose that is no longer initialising (before it, it is the
/// INS alone). False with `error` naming the file and the problem.
bool evaluate_trajectories(const std::string& run_dir, const std::string& replay_dir, TrajectoryEvaluation& out,
                           std::string& error);

/// The trajectory part of the evaluation JSON: mean_hausdorff_cm, ate_rmse_cm, max_error_cm,
/// output_rate_hz, fixes_rejected and a few more, as members (no surrounding braces).
std::string trajectory_json_members(const TrajectoryEvaluation& e);

/// A plot like the paper's Fig. 5: true path, LiDAR fixes and fused output in the Y-X and Y-Z views.
/// False with `error` when the PNG cannot be written (or plotting is not built in).
bool write_fig5_png(const TrajectoryEvaluation& e, const std::string& path, std::string& error);

/// Table 1 and the ATE as Markdown, with the paper's figures beside ours.
std::string trajectory_report_md(const TrajectoryEvaluation& e);

}  // namespace rhpos::replay
