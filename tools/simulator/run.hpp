#pragma once
/// Runs a simulation set-up: every unit's packets and the INS sentences merged in receive-time order,
/// written as a recorded-run folder (formats.md) and/or played live (UDP to 127.0.0.1 on each unit's
/// port, INS sentences into a pseudo-terminal) in real time. Deterministic: the files depend only on
/// the scenario, its parameters, the rig and the seed.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "tools/simulator/ins_sim.hpp"
#include "tools/simulator/lidar_sim.hpp"
#include "tools/simulator/scenario.hpp"
#include "tools/simulator/truth.hpp"

namespace rhpos::sim {

struct RunOptions {
  std::string out_dir;      ///< the run folder; empty: write no files (live only)
  bool live = false;
  std::string pty_link;     ///< live: also make this path a symlink to the pseudo-terminal
  uint64_t seed = 1;
  std::string rig_source;   ///< where the rig configuration came from, for the manifest
  std::vector<CastRecord>* capture = nullptr;  ///< tests: every record cast
  /// Live: called with the pseudo-terminal's path once it exists (before the first sentence).
  std::function<void(const std::string&)> on_pty_ready;
  /// Called now and then with the simulated time done and the run's length, seconds.
  std::function<void(double done_s, double total_s)> on_progress;
};

struct UnitSummary {
  std::string name;
  int port = 0;
  uint64_t packets = 0;
  uint64_t returns = 0;
};

struct RunSummary {
  std::vector<UnitSummary> units;
  uint64_t ins_sentences = 0;
  uint64_t truth_rows = 0;
  uint64_t udp_send_errors = 0;   ///< live: datagrams the kernel refused
  uint64_t pty_dropped = 0;       ///< live: sentences not written because the pty was full
  double duration_s = 0;
  std::string pty_path;
  std::vector<std::string> files;  ///< the paths written into the run folder, in order
};

/// Everything of the run; false with `error` (a file that cannot be written, a socket or pty that
/// cannot be opened) when it could not complete.
bool simulate_run(const Scenario& scenario, const SimulationSetup& setup, const RunOptions& options,
                  RunSummary& summary, std::string& error);

/// The LiDAR noise and INS error parameters of a scenario.
LidarNoise lidar_noise_from(const ScenarioParams& p);
InsErrorParams ins_errors_from(const ScenarioParams& p);

/// The truth of a set-up at simulation time t (reference point and attitude; t_s on the host clock).
TruthRow truth_at(const SimulationSetup& setup, double t_s);

}  // namespace rhpos::sim
