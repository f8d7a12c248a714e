#pragma once
/// Guidance of a replay (guidance.csv) against the simulated truth (guidance-truth.csv, a curved
/// roadway's run): each figure's error on the rows flagged valid, and whether its stated std is
/// honest. Part of `rhpos evaluate` (its JSON member `guidance`, report.md's guidance section).

#include <string>
#include <vector>

namespace rhpos::replay {

/// One figure: its error against the truth at the pose's time.
struct GuidanceFigure {
  std::string name;          ///< guidance.csv column
  std::string unit;          ///< "m" or "deg"
  size_t samples = 0;
  double rms = 0, max_abs = 0;
  double error_over_std_rms = 0;
  double over_3sigma_fraction = 0;
};

struct GuidanceEvaluation {
  bool present = false;      ///< the run has guidance-truth.csv and the replay guidance.csv
  size_t rows = 0, valid_rows = 0, head_valid_rows = 0;
  std::vector<GuidanceFigure> figures;  ///< the point's on valid rows, the head's on head-valid rows
  double head_position_rms_m = 0;       ///< 3-D RMS of the head centre's error
};

/// Scores REPLAY_DIR/guidance.csv against RUN_DIR/guidance-truth.csv; `out.present` false (and
/// true returned) when either file is missing. False with `error` naming the file and line.
bool evaluate_guidance(const std::string& run_dir, const std::string& replay_dir, GuidanceEvaluation& out,
                       std::string& error);

std::string guidance_report_md(const GuidanceEvaluation& g);

}  // namespace rhpos::replay
