#pragma once
/// Perception against truth on a recorded run (formats.md): lidar.pcap through the LiDAR decoder into
/// revolutions, ins.log through the sentence decoder into attitude (interpolated to each frame's
/// time), truth.csv for the true target centre. One frame per revolution of the first unit, with the
/// latest revolution of every unit. Per fix: the 3-D centre error, the known-radius Cramer-Rao bound
/// of its own points (method.md: F = sum n n^T / sigma^2, bound sqrt(trace F^-1)) and their ratio,
/// binned by the horizontal distance from the output reference point to the target (the paper's and
/// the simulator's distance). Detection counts the frames in which at least two rings hit the target
/// (truth: points within 5 cm of the true surface); a false fix is one more than 10 cm from every
/// surveyed target centre.
///
/// Refined mode runs as the daemon would before fusion converges: the tracker's own prediction when
/// it holds a track, else the centre predicted from the INS position and the survey, with a gate for
/// the INS position error; the paper mode has neither.

#include <map>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "perception/target_fix.hpp"
#include "perception/target_params.hpp"

namespace rhpos::evaluate {

/// The files of a recorded run.
struct RunFolder {
  std::string dir;
  std::string lidar_pcap() const { return dir + "/lidar.pcap"; }
  std::string ins_log() const { return dir + "/ins.log"; }
  std::string config_yaml() const { return dir + "/config.yaml"; }
  std::string truth_csv() const { return dir + "/truth.csv"; }
};

struct PerceptionEvalOptions {
  double false_fix_m = 0.10;      ///< farther than this from every target: a false fix
  double truth_surface_m = 0.05;  ///< a point this close to the true sphere is on the target
  int min_truth_rings = 2;        ///< frames where the target is visible enough to be found
  double ins_prior_gate_m = 1.5;  ///< accepted distance from the INS-predicted centre
  double range_noise_m = 0;       ///< 0: the run's configured perception.range_noise_m
};

struct FixRecord {
  double t_s = 0;
  double distance_m = 0;  ///< horizontal, reference point to target
  int truth_rings = 0;
  bool valid = false;
  double error_cm = 0;
  double crlb_cm = 0;
  int points = 0;
  int rings = 0;
  perception::FixMethod method = perception::FixMethod::kNone;
  perception::NoFixReason reason = perception::NoFixReason::kNone;
  std::string detail;
  double free_radius_m = 0, chi2_per_dof = 0;
  int prediction = 0;               ///< 0 none, 1 the tracker's, 2 from the INS position
  double prediction_error_cm = 0;   ///< distance of the prediction from the true centre
};

struct DistanceBin {
  double range_m = 0;  ///< bin centre: 3, 5, 7, 9, ... (width 2 m)
  int fixes = 0;
  double median_cm = 0, p95_cm = 0, crlb_median_cm = 0, ratio_median = 0;
};

struct ModeReport {
  perception::PerceptionMode mode = perception::PerceptionMode::kRefined;
  int frames = 0;
  int eligible_frames = 0;    ///< at least min_truth_rings rings on the target
  int detected = 0;           ///< eligible frames with a correct fix
  int fixes = 0;              ///< valid fixes in all frames
  int false_fixes = 0;
  int fixes_while_hidden = 0; ///< valid fixes in frames with fewer rings on the target than needed
  double detection_rate = 0;
  double median_cm = 0, p95_cm = 0, crlb_ratio_median = 0;
  double mean_frame_ms = 0;   ///< extraction time per frame on the thread's CPU clock
  std::vector<DistanceBin> bins;
  std::map<std::string, int> no_fix_reasons;
  std::vector<FixRecord> records;  ///< one per frame, valid or not
};

struct PerceptionReport {
  std::string run_dir;
  double range_noise_m = 0;
  std::vector<ModeReport> modes;
};

/// Runs every mode in `modes` over the run. False with `error` naming the file and what was wrong.
bool evaluate_perception(const RunFolder& run, std::span<const perception::PerceptionMode> modes,
                         const PerceptionEvalOptions& options, PerceptionReport& out, std::string& error);

/// Both modes with the default options.
bool evaluate_perception(const RunFolder& run, PerceptionReport& out, std::string& error);

/// `"perception": {"<mode>": {...}}`: a member to place in a JSON object (cli.md shape, plus counts).
std::string perception_json_member(const PerceptionReport& report);
/// The whole JSON object `{"perception": ...}`.
std::string to_json(const PerceptionReport& report);
/// One CSV row per frame and mode: t_s,mode,valid,error_cm,crlb_cm,distance_m,truth_rings,points,
/// rings,method,reason,detail.
std::string perception_frames_csv(const PerceptionReport& report);
/// A Markdown section: both modes side by side, per distance bin.
std::string perception_report_md(const PerceptionReport& report);

const char* mode_name(perception::PerceptionMode mode);

}  // namespace rhpos::evaluate
