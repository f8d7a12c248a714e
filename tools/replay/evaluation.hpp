#pragma once
/// `rhpos evaluate`: scores what `rhpos replay` produced (poses.csv, fixes.csv, frames.csv, ins.csv)
/// against the run's truth.csv; nothing of the pipeline is run again. The paper's Table 1 (mean
/// Hausdorff distance, eq. 30, in the Y-X plane, the Y-Z plane and 3-D, for LiDAR-only, INS-only and
/// fused), the time-aligned ATE, the fixes against the truth and the Cramer-Rao bound, and the
/// honesty of the stated uncertainties, with report.md and the JSON of cli.md.
///
/// JSON (evaluation_json), besides the trajectory members below:
/// - `perception.<mode>` (mode: the replay's perception mode), over the fixes of fixes.csv, each
///   against the truth at its own time and the nearest surveyed target:
///   `fix_error_cm.{median,p95}` 3-D error of the centre c_B; `fix_error_cm.by_distance[]` per 2 m bin
///   of horizontal distance reference point to target (`range_m` the centre: 1, 3, 5, ...) with
///   `fixes, median, p95, crlb_median, ratio_median` (median error / own bound) and
///   `error_over_std_rms{x,y,z}`; `by_rings[]` the same per ring class (`rings`: "1-2", "3-4", "5+",
///   the rings of the fit); `crlb_ratio_median`; `detection_rate` = detected / eligible_frames, an
///   eligible frame (frames.csv) one with >= 2 true rings on a target (truth labelling of
///   lidar.pcap, truth_labels.hpp), detected when its fix reached fusion and is not false;
///   `false_fixes` = `fixes_off_target` (> 10 cm from the true target) + `fixes_while_hidden` (fewer
///   than 2 true rings in its frame, not already off target); `frames`, `eligible_frames`,
///   `detected`, `fixes`, `frame_results{}` (frames.csv results counted).
/// - `fix_error_over_std_rms.{x,y,z}`: per T axis, RMS over the fixes of (LiDAR-only reference point
///   - true reference point) / the std fusion used for the fix (fixes.csv std_*); 1 is honest, above
///   1 the fix claims more than it has. Also `.by_distance[]` and `.by_rings[]`, and `.fixes`.
/// - `good_fixes_refused`: among fixes whose reference point is within 3 cm and within 3 std on every
///   axis of the truth (`good_fixes`), the fraction fusion refused with its gate (rejected_gate).
/// - `valid_pose.{poses, max_error_cm, over_3sigma_fraction, error_over_std_rms{x,y,z}}`: over the
///   poses flagged fused valid (status bit 0): largest 3-D error, fraction with |error| > 3 std on
///   any axis, per-axis RMS of error / std (NEES-like, 1 is honest).
/// - `availability`: among the poses with a fix found (frames.csv fix or tracker_refused, or a row of
///   fixes.csv) within 0.3 s before them (`availability_poses`), the fraction flagged fused valid.
/// - `fused_over_lidar_xyz`: fused / LiDAR-only 3-D mean Hausdorff; `ate_rmse_cm.fused`.

#include <functional>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "tools/replay/trajectory_metrics.hpp"
#include "config/json.hpp"
#ifdef RHPOS_HAVE_PLOT
#include "tools/plot/plot.hpp"
#endif

#include "tools/replay/guidance_evaluation.hpp"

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
  std::vector<Eigen::Vector3d> fused_std_m;  ///< poses.csv std_x,y,z of each fused_path pose
};

/// Reads RUN_DIR/truth.csv and REPLAY_DIR/{poses,fixes,ins}.csv (and summary.json when present).
/// The fused track starts at the filter's first fix (fixes.csv's first accepted row; before it
/// the pose is the INS alone), or at the first pose no longer initialising if that is earlier. False with `error` naming the file and the problem.
bool evaluate_trajectories(const std::string& run_dir, const std::string& replay_dir, TrajectoryEvaluation& out,
                           std::string& error);

/// The trajectory part of the evaluation JSON: mean_hausdorff_cm, ate_rmse_cm, max_error_cm,
/// output_rate_hz, fixes_rejected and a few more, as members (no surrounding braces).
json::Value trajectory_json(const TrajectoryEvaluation& e);

/// A plot like the paper's Fig. 5: true path, LiDAR fixes and fused output in the Y-X and Y-Z views,
/// then the fused error (pose minus the truth at its time) on X, Y and Z against time inside the
/// band of +-3 stated std (poses.csv std_*) around zero. PNG or SVG by the extension of `path`
/// (plot.hpp). False with `error` when it cannot be written (or plotting is not built in).
bool write_fig5_plot(const TrajectoryEvaluation& e, const std::string& path, std::string& error);
#ifdef RHPOS_HAVE_PLOT
/// The panels write_fig5_plot draws, top to bottom.
std::vector<plot::Figure> fig5_panels(const TrajectoryEvaluation& e);
#endif

/// Table 1 and the ATE as Markdown, with the paper's figures beside ours.
std::string trajectory_report_md(const TrajectoryEvaluation& e);

struct EvaluationOptions {
  double false_fix_m = 0.10;            ///< a fix farther than this from the true target is false
  double truth_surface_m = 0.05;        ///< a point this close to the true sphere is on the target
  int min_truth_rings = 2;              ///< frames with fewer true rings: the target is hidden
  double frame_join_s = 0.12;           ///< revolutions of a frame end this close before its trigger
  double good_fix_m = 0.03;             ///< a good fix: reference point this close to the truth ...
  double good_fix_sigmas = 3.0;         ///< ... and within this many std on every axis
  double pose_sigmas = 3.0;             ///< valid_pose.over_3sigma_fraction threshold
  double availability_window_s = 0.3;   ///< a fix found this recently makes a pose expected valid
  /// Optional: told how far into the run (seconds of truth.csv, of its length) the scoring is.
  std::function<void(double done_s, double total_s)> on_progress;
};

/// RMS of error / std per axis over `samples`.
struct AxisRms {
  double x = 0, y = 0, z = 0;
  size_t samples = 0;
};

/// One fix of fixes.csv against the truth.
struct ScoredFix {
  double t_s = 0;
  std::string outcome;     ///< fixes.csv status: accepted, rejected_gate, ...
  int rings = 0, points = 0;
  int truth_rings = 0;     ///< in the fix's frame
  double distance_m = 0;   ///< horizontal, true reference point to the nearest target
  double error_m = 0;      ///< 3-D, centre c_B against the true centre in B
  double crlb_m = 0;       ///< fixes.csv crlb_m
  Eigen::Vector3d error_T_m = Eigen::Vector3d::Zero();  ///< reference point minus truth, T axes
  Eigen::Vector3d std_T_m = Eigen::Vector3d::Zero();    ///< the std fusion used
  bool off_target = false, hidden = false;
};

/// Fixes of one range bin or ring class.
struct FixGroup {
  double range_m = 0;   ///< by distance: bin centre
  std::string rings;    ///< by rings: "1-2", "3-4", "5+"
  int fixes = 0;
  double median_cm = 0, p95_cm = 0, crlb_median_cm = 0, ratio_median = 0;
  AxisRms error_over_std;
};

struct FixFigures {
  std::string mode;  ///< perception mode of the replay
  int frames = 0, eligible_frames = 0, detected = 0;
  int fixes = 0, fixes_scored = 0, fixes_off_target = 0, fixes_while_hidden = 0, false_fixes = 0;
  double detection_rate = 0, median_cm = 0, p95_cm = 0, crlb_ratio_median = 0;
  std::vector<FixGroup> by_distance, by_rings;
  AxisRms error_over_std;
  int good_fixes = 0, good_fixes_refused_count = 0;
  double good_fixes_refused = 0;
  std::map<std::string, int> frame_results;
  std::map<std::string, int> missed_results;  ///< eligible frames without a correct fix, by result
  std::vector<ScoredFix> scored;
};

struct ValidPoseFigures {
  /// "outputs.csv": what the outputs carried, each against the truth when it went out; "poses.csv"
  /// (a replay without outputs.csv): the localizer's poses against the truth at their own times.
  std::string scored_on;
  size_t poses = 0;  ///< flagged fused valid, inside the truth
  double max_error_m = 0, over_3sigma_fraction = 0;
  AxisRms error_over_std;
  size_t availability_poses = 0;
  double availability = 0;
};

struct Evaluation {
  TrajectoryEvaluation trajectory;
  FixFigures fixes;
  ValidPoseFigures valid_pose;
  GuidanceEvaluation guidance;  ///< present for a run with guidance-truth.csv (a curved roadway)
};

/// The whole evaluation of a replay: RUN_DIR/{truth.csv,config.yaml,lidar.pcap} and
/// REPLAY_DIR/{poses,fixes,frames,ins}.csv. False with `error` naming the file and the problem.
bool evaluate_replay(const std::string& run_dir, const std::string& replay_dir, const EvaluationOptions& options,
                     Evaluation& out, std::string& error);

/// The JSON object of `rhpos evaluate --json` (cli.md names, the members documented above).
std::string evaluation_json(const Evaluation& e);
/// The fix and pose figures as Markdown (after trajectory_report_md in report.md).
std::string fix_report_md(const Evaluation& e);

/// A scalar figure of an evaluation, for the sweep: `worst_is_max` for error-like figures (the
/// worst world has the largest value), false for rates (detection, availability: the smallest).
struct HeadlineFigure {
  std::string name;  ///< JSON path, e.g. "valid_pose.max_error_cm"
  double value = 0;
  bool worst_is_max = true;
};
std::vector<HeadlineFigure> headline_figures(const Evaluation& e);

}  // namespace rhpos::replay
