#pragma once
/// `rhpos sweep`: N simulated worlds (scenario, seeds K..K+N-1) through simulate -> replay ->
/// evaluate, in-process, and for every headline figure of the evaluation (headline_figures) its
/// median, 90th percentile and worst over the worlds, with the seed of the worst world.
///
/// "Worst" is the largest value for error-like figures and the smallest for rates (detection_rate,
/// availability, output_rate_hz); `p90` is the value 90 % of the worlds are at least as good as (the
/// 90th percentile for error-like figures, the 10th for rates). Nearest-rank percentiles.

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "fusion/filter_params.hpp"
#include "perception/target_params.hpp"
#include "tools/replay/evaluation.hpp"

namespace rhpos::replay {

struct SweepOptions {
  int worlds = 0;
  double seconds = 0;               ///< simulated duration per world; 0: the scenario's default
  std::string out_dir = "sweep";    ///< worlds.csv (and sweep.json if asked) go here
  uint64_t first_seed = 1;
  std::string scenario = "random";
  std::string rig_path;             ///< empty: the simulator's default rig
  std::vector<std::string> assignments;  ///< KEY=VALUE scenario parameters for every world (not random)
  std::optional<fusion::FilterMode> mode;
  std::optional<perception::PerceptionMode> perception;
  bool keep = false;                ///< keep each world's run and replay folders (DIR/world-<seed>)
  std::function<void(const std::string&)> progress;  ///< one line per step
  /// The worlds done so far (fractions for a world's simulate, replay, evaluate steps), of `worlds`.
  std::function<void(double worlds_done, int worlds)> on_progress;
};

struct SweepWorld {
  uint64_t seed = 0;
  bool ok = false;
  std::string error;              ///< why the world has no figures
  double wall_s = 0;
  std::vector<HeadlineFigure> figures;
};

struct SweepFigure {
  std::string name;
  bool worst_is_max = true;
  double median = 0, p90 = 0, worst = 0;
  uint64_t worst_seed = 0;
  int worlds = 0;                 ///< worlds with a finite value
};

struct SweepResult {
  std::string scenario;
  double seconds = 0;
  std::vector<SweepWorld> worlds;
  std::vector<SweepFigure> figures;
  int failed = 0;
};

/// Runs the sweep; writes DIR/worlds.csv (one row per world). False with `error` for what stops the
/// whole sweep (unknown scenario, bad rig, a folder that cannot be made); a world that fails is
/// recorded with its error and the sweep goes on.
bool run_sweep(const SweepOptions& options, SweepResult& out, std::string& error);

/// The statistics of each figure over the worlds that have it.
std::vector<SweepFigure> summarize_worlds(const std::vector<SweepWorld>& worlds);

/// `{"scenario", "seconds", "worlds", "failed", "figures": {"<name>": {"median", "p90", "worst",
/// "worst_seed", "worst_is": "max"|"min", "worlds"}}}`.
std::string sweep_json(const SweepResult& r);
/// worlds.csv: seed,ok,wall_s,<figure names...>,error.
std::string sweep_worlds_csv(const SweepResult& r);
/// A text table of the figures.
std::string sweep_text(const SweepResult& r);

}  // namespace rhpos::replay
