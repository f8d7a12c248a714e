#pragma once
/// `rhpos inspect`: what a recorded run holds, per unit (packets, revolutions, points), and how many
/// laser lines and points land on each surveyed target per revolution against distance, measured in
/// the decoded cloud (drivers/lidar) and by the closed form (target_geometry.hpp). The target's place
/// in each unit frame comes from truth.csv (simulated runs) and the configured extrinsics.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace rhpos::sim {

struct InspectUnit {
  std::string name;
  int port = 0;
  uint64_t packets = 0, revolutions = 0, points = 0, bad_packets = 0;
  std::string finding;  ///< profile mismatch, if any
};

/// One revolution of one unit against one target.
struct TargetRevolution {
  int unit = 0;
  uint64_t revolution = 0;
  double t_s = 0;            ///< middle of the revolution, host clock
  int target_id = 0;
  double distance_m = 0;     ///< unit origin to target centre
  int rings = 0;             ///< distinct lasers with a point on the sphere
  int points = 0;
  int expected_rings = 0;    ///< closed form
  double expected_points = 0;
};

struct InspectResult {
  std::vector<InspectUnit> units;
  bool has_truth = false;
  std::vector<TargetRevolution> targets;
  uint64_t skipped_datagrams = 0;
};

/// Reads RUN_DIR/config.yaml, lidar.pcap and (when present) truth.csv. `tolerance_m` is how far from
/// the sphere's surface a point may lie and still count as on the target. False with `error` when
/// the folder cannot be read. `on_progress`, when given, is called now and then with the seconds of
/// the capture read so far.
bool inspect_run(const std::string& run_dir, InspectResult& out, std::string& error, double tolerance_m = 0.06,
                 const std::function<void(double done_s)>& on_progress = {});

/// The table: units, then rings and points on target per unit in distance bins of `bin_m`.
std::string format_inspect_table(const InspectResult& r, double bin_m = 0.5);
/// One CSV row per target revolution: unit,revolution,t_s,target_id,distance_m,rings,points,expected_rings,expected_points
std::string format_inspect_csv(const InspectResult& r);
/// Two panels (rings and points on target against distance, measured per unit and closed form), PNG
/// or SVG by the extension of `path` (tools/plot/plot.hpp).
bool write_inspect_plot(const InspectResult& r, const std::string& path, std::string& error);

}  // namespace rhpos::sim
