#pragma once
/// Scenarios named after the paper's tests, their parameters, and the simulation set-up they make:
/// the world, the machine's trajectory and the run's configuration.
///
/// Distances of the stop-and-go scenarios are horizontal (in the tunnel's XY plane) from the output
/// reference point to the target centre, as the paper measures them with plumb lines on a floor grid.
///
/// Scenarios: static-grid, ins-static, s-curve, cutting, target-handover, commissioning (the machine
/// standing at surveyed stations, docs/commissioning.md), curved-roadway (a drive into a clothoid
/// and an arc of a designed roadway with the boom cutting, docs/guidance.md), and `random` (a whole world
/// drawn from a seed: make_random_scenario, docs/random-worlds.md). Every parameter has a default per
/// scenario (for `random`: its drawn value) and can be overridden (`--set key=value`, or a scenario
/// file of `key: value` lines); `all()` lists them with their meaning.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "config/config.hpp"
#include "fusion/frames.hpp"
#include "tools/simulator/trajectory.hpp"
#include "tools/simulator/world.hpp"

namespace rhpos::sim {

struct Param {
  std::string key;
  double value = 0;
  std::string doc;
};

/// An ordered set of numeric parameters (booleans are 0/1).
class ScenarioParams {
 public:
  void define(const std::string& key, double value, const std::string& doc);
  /// A scenario's own default for a defined key (its meaning unchanged); throws std::out_of_range
  /// for an undefined one (a programming error).
  void set_default(const std::string& key, double value);
  /// The value of a defined key; throws std::out_of_range for an undefined one (a programming error).
  double get(const std::string& key) const;
  bool has(const std::string& key) const;
  bool flag(const std::string& key) const { return get(key) != 0; }
  /// Sets a defined key from text; false with `error` naming the key or the value when either is wrong.
  bool set(const std::string& key, const std::string& value_text, std::string& error);
  /// Applies "key=value".
  bool set_assignment(const std::string& assignment, std::string& error);
  /// Applies a scenario file: one `key: value` per line, '#' comments; every error is reported.
  bool load_file(const std::string& path, std::string& error);
  const std::vector<Param>& all() const { return params_; }

 private:
  Param* find(const std::string& key);
  std::vector<Param> params_;
};

struct Scenario {
  std::string name;
  ScenarioParams params;
};

/// The rig used without --config: config/ebz200s-paper-rig.yaml of the working directory when it
/// exists, else the one of the source tree the tool was built from.
std::string default_rig_path();

/// The known scenario names, in the order of the paper (`random` is not among them: it needs a seed).
const std::vector<std::string>& scenario_names();
/// The scenario's default parameters; false (with `error` listing the names) for an unknown name, and
/// for `random`, which make_random_scenario makes.
bool make_scenario(const std::string& name, Scenario& out, std::string& error);
/// The parameters every scenario shares, at their defaults (sensors, tunnel, clutter, INS errors).
void define_common_parameters(ScenarioParams& p);

/// The `random` scenario: every world parameter drawn from the distributions of docs/random-worlds.md
/// with `seed` (the same seed and duration give the same parameters, configuration and files). Draws
/// that cannot make a sensible run (the target under the machine, a unit outside the tunnel, a
/// look-alike blocking the line of sight) are redrawn deterministically; this never fails on a draw.
/// `paper_rig` is the rig whose units are jittered (config/ebz200s-paper-rig.yaml); `rig_out` is the
/// run's configuration as a commissioning engineer writes it (random_world_config). Pass both to
/// build_setup and simulate_run as for any scenario:
///   Scenario sc; config::Config cfg; SimulationSetup setup;
///   make_random_scenario(seed, 60, paper, sc, cfg, error) && build_setup(sc, cfg, seed, setup, error)
///     && simulate_run(sc, setup, options_with_the_same_seed, summary, error);
/// False with `error` only when `paper_rig` has no unit or surveys no target, or duration_s <= 0.
bool make_random_scenario(uint64_t seed, double duration_s, const config::Config& paper_rig, Scenario& out,
                          config::Config& rig_out, std::string& error);
/// The same for 60 s on the rig of default_rig_path(); false with `error` when that file cannot be read.
bool make_random_scenario(uint64_t seed, Scenario& out, config::Config& rig_out, std::string& error);
/// A random world's configuration from its parameters (call again after overriding any): defaults
/// everywhere except the survey, the machine (reference point, body mask, INS lever arm and mounting)
/// of `paper_rig`, the units kept with their drawn (true) mountings, the target radius, the range
/// noise and the INS protocol, rate and use_imu. False with `error` when no unit is kept.
bool random_world_config(const ScenarioParams& p, const config::Config& paper_rig, config::Config& out,
                         std::string& error);

/// Everything the generators need, made from a scenario, a rig and a seed.
struct SimulationSetup {
  config::Config config;  ///< the run's complete daemon configuration
  fusion::TunnelFrame tunnel;
  World world;
  MachineBody body;
  std::shared_ptr<Trajectory> trajectory;
  std::vector<Eigen::Isometry3d> true_T_B_L;  ///< per unit: the true mounting (configured + the rig errors)
  std::vector<config::Extrinsics> true_units;  ///< the same as position and eq. 2 angles
  config::Extrinsics true_ins;  ///< the INS's true mounting (configured + ins_mount_error_deg)
  /// Commissioning: the intervals (simulation time, s) the machine stands still at a station.
  struct StationWindow {
    double t_start_s = 0, t_end_s = 0;
  };
  std::vector<StationWindow> stations;
  /// A curved roadway: the boom's true motion, and how the machine reports it (boom.csv).
  std::optional<BoomCycle> boom_cycle;
  double boom_rate_hz = 20, boom_angle_noise_deg = 0.05, boom_stroke_noise_m = 0.002;
  double duration_s = 0;
  double start_time_s = 0;  ///< host clock of t = 0 (seconds since the Unix epoch)
  std::vector<std::string> notes;  ///< run-specific changes made to the rig, for the manifest and the user
};

/// Builds the set-up. `rig` is the configuration of the machine (units, INS, survey); the run's
/// configuration is the rig with what the scenario needs (an extra surveyed target, an INS baud rate
/// that carries the sentences). False with `error` when the parameters cannot make a run.
bool build_setup(const Scenario& scenario, const config::Config& rig, uint64_t seed, SimulationSetup& out,
                 std::string& error);

/// The floor pose whose reference point `ref_B_m` lies at horizontal distance `distance_m` from the
/// target at the tunnel origin, on its +Y side: the body origin's y is solved for, x and attitude given.
FloorPose floor_pose_at_distance(double distance_m, double x_m, double yaw_deg, double pitch_deg, double roll_deg,
                                 const Eigen::Vector3d& ref_B_m, const ContactGeometry& contact, double floor_z_m);

}  // namespace rhpos::sim
