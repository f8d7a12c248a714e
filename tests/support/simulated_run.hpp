#pragma once
/// What the whole-run tests share: a scenario simulated into a recorded-run folder, as `rhpos
/// simulate SCENARIO --seed N --out DIR [--set KEY=VALUE]...` writes it, and its replay through the
/// daemon's pipeline scored as `rhpos evaluate` scores it.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "config/loader.hpp"
#include "tools/replay/evaluation.hpp"
#include "tools/replay/replay.hpp"
#include "tools/simulator/run.hpp"
#include "tools/simulator/scenario.hpp"

namespace rhpos::test {

inline std::string paper_rig_path() { return std::string(RHPOS_SOURCE_DIR) + "/config/ebz200s-paper-rig.yaml"; }

/// The paper's rig (config/ebz200s-paper-rig.yaml); false with `error` when it does not load.
inline bool paper_rig(config::Config& out, std::string& error) {
  const auto rig = config::load_config_file(paper_rig_path());
  if (!rig.ok()) {
    error = config::format_errors(rig.errors, paper_rig_path());
    return false;
  }
  out = rig.config;
  return true;
}

/// `scenario` on the rig `cfg` with `seed`, written to `out_dir`.
inline bool simulate(const sim::Scenario& scenario, const config::Config& cfg, uint64_t seed,
                     const std::string& out_dir, std::string& error) {
  sim::SimulationSetup setup;
  if (!sim::build_setup(scenario, cfg, seed, setup, error)) return false;
  sim::RunOptions opt;
  opt.out_dir = out_dir;
  opt.seed = seed;
  opt.rig_source = "ebz200s-paper-rig.yaml";
  sim::RunSummary summary;
  return sim::simulate_run(scenario, setup, opt, summary, error);
}

/// A named scenario with parameter assignments (`KEY=VALUE`, as --set) on the paper's rig.
inline bool simulate_on_paper_rig(const std::string& name, const std::vector<std::string>& assignments,
                                  uint64_t seed, const std::string& out_dir, std::string& error) {
  config::Config rig;
  if (!paper_rig(rig, error)) return false;
  sim::Scenario sc;
  if (!sim::make_scenario(name, sc, error)) return false;
  for (const auto& a : assignments)
    if (!sc.params.set_assignment(a, error)) return false;
  return simulate(sc, rig, seed, out_dir, error);
}

/// `run_dir` replayed into `out_dir` (in `mode` when given) and its trajectories scored.
inline bool replay_and_evaluate(const std::string& run_dir, const std::string& out_dir,
                                std::optional<fusion::FilterMode> mode, replay::TrajectoryEvaluation& out,
                                std::string& error) {
  replay::ReplayOptions o;
  o.run_dir = run_dir;
  o.out_dir = out_dir;
  o.mode = mode;
  replay::ReplaySummary summary;
  return replay::run_replay(o, summary, error) && replay::evaluate_trajectories(run_dir, out_dir, out, error);
}

}  // namespace rhpos::test
