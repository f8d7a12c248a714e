#include "tools/replay/replay_files.hpp"

#include <algorithm>
#include <cstdio>
#include <initializer_list>
#include <stdexcept>
#include <utility>

namespace rhpos::replay {

namespace {

/// A pose's columns (poses.csv, outputs.csv), between `before` and `after`.
std::vector<Column> pose_columns(std::vector<Column> before, std::vector<Column> after = {},
                                 const char* status_meaning =
                                     "status bits: 0 fused valid, 1 fix fresh, 2 INS ok, 3 degraded, 4 dead reckoning, "
                                     "5 LiDAR only, 6 initialising, 7 re-anchored") {
  std::vector<Column> c = std::move(before);
  for (const Column& p : std::initializer_list<Column>{{"t", "s", "time the pose describes"},
                                                       {"x", "m", "reference point in T"},
                                                       {"y", "m", "reference point in T"},
                                                       {"z", "m", "reference point in T"},
                                                       {"yaw", "deg", "attitude of B in T"},
                                                       {"pitch", "deg", "attitude of B in T"},
                                                       {"roll", "deg", "attitude of B in T"},
                                                       {"std_x", "m", "standard deviation of x"},
                                                       {"std_y", "m", "standard deviation of y"},
                                                       {"std_z", "m", "standard deviation of z"},
                                                       {"status", "-", status_meaning}})
    c.push_back(p);
  c.insert(c.end(), after.begin(), after.end());
  return c;
}

}  // namespace

const std::vector<ReplayFile>& replay_files() {
  // Times are the host clock of the recording (CLOCK_MONOTONIC, as lidar.pcap and ins.log); positions
  // are of the machine's reference point in the tunnel frame T, attitudes of B relative to T
  // (frames.md).
  static const std::vector<ReplayFile> files = {
      {"poses.csv", "every pose fusion published, at the INS rate", pose_columns({})},
      {"outputs.csv",
       "what the Modbus and CAN outputs carried: every pose the publication policy put out, stale copies included",
       pose_columns({{"t_out", "s", "when it went out: the receive time of the input that made it, or of the stale tick"},
                     {"sequence", "-", "the output sequence (Modbus heartbeat, CAN sequence)"}},
                    {{"target_id", "-", "the surveyed target the pose refers to"},
                     {"fix_age", "s", "age of the last applied fix at t_out, -1 when none"}},
                    "status bits, as poses.csv; a stale copy is degraded and never valid")},
      {"fixes.csv",
       "every LiDAR fix perception handed to fusion, with its outcome",
       {{"t", "s", "time the fix describes"},
        {"x", "m", "LiDAR-only reference point in T"},
        {"y", "m", "LiDAR-only reference point in T"},
        {"z", "m", "LiDAR-only reference point in T"},
        {"yaw", "deg", "attitude of B in T used for the fix"},
        {"pitch", "deg", "attitude of B in T used for the fix"},
        {"roll", "deg", "attitude of B in T used for the fix"},
        {"std_x", "m", "std of x fusion used (T axes)"},
        {"std_y", "m", "std of y fusion used (T axes)"},
        {"std_z", "m", "std of z fusion used (T axes)"},
        {"status", "-",
         "outcome: accepted, rejected_gate, too_old, in_future, bad_covariance or lidar_only"},
        {"nis", "-", "normalised innovation squared of the fix"},
        {"target_id", "-", "the surveyed target (survey.targets)"},
        {"range_m", "m", "distance body origin to the sphere centre"},
        {"method", "-", "fit: paper-algebraic, fixed-radius or fixed-radius-msac"},
        {"rings", "-", "LiDAR rings on the target"},
        {"points", "-", "points of the fit"},
        {"t_applied", "s", "time the fix reached the filter"},
        {"c_x", "m", "sphere centre in B"},
        {"c_y", "m", "sphere centre in B"},
        {"c_z", "m", "sphere centre in B"},
        {"fix_std_x", "m", "perception's std of c_x"},
        {"fix_std_y", "m", "perception's std of c_y"},
        {"fix_std_z", "m", "perception's std of c_z"},
        {"crlb_m", "m", "known-radius Cramer-Rao bound of the fit's points (method.md)"}}},
      {"frames.csv",
       "every frame the perception stage ran",
       {{"t", "s", "end of the revolution that completed the frame"},
        {"result", "-",
         "fix, tracker_refused, units_disagree (withheld: a unit disagreed with the others), or the no-fix "
         "reason: no_points, no_ring_arcs, no_cluster, fit_failed, no_sphere, look_alike, "
         "outside_prediction_gate, no_scans"}}},
      {"ins.csv",
       "every INS sample alone, as a position of the reference point",
       {{"t", "s", "time of the sample"},
        {"x", "m", "reference point in T from the INS alone"},
        {"y", "m", "reference point in T from the INS alone"},
        {"z", "m", "reference point in T from the INS alone"},
        {"yaw", "deg", "INS attitude of B in T"},
        {"pitch", "deg", "INS attitude of B in T"},
        {"roll", "deg", "INS attitude of B in T"},
        {"mode", "-", "INS mode code, hexadecimal (the $GPFPD status field, formats.md)"}}},
      {"guidance.csv",
       "guidance against the design (design:, boom:; docs/guidance.md) on every output row; no rows without either",
       {{"t_out", "s", "when it went out, as outputs.csv"},
        {"sequence", "-", "the pose's output sequence"},
        {"t", "s", "time the pose describes"},
        {"status", "-",
         "guidance bits: 0 valid, 1 beyond the design, 2 head valid, 3 boom stale, 4 boom out of range, 5 design "
         "configured, 6 boom configured, 7 no cross-section, 8 head beyond the design, 9 boom rate not known"},
        {"chainage", "m", "the reference point's chainage along the design axis"},
        {"lateral", "m", "its offset from the axis, right positive"},
        {"vertical", "m", "its height above the axis's elevation"},
        {"heading_dev", "deg", "the body's heading minus the axis's bearing, positive heading right"},
        {"pitch_dev", "deg", "the body's pitch minus the axis's grade angle"},
        {"pred_lateral", "m", "lateral offset predicted design.advance_m ahead on the current heading"},
        {"pred_vertical", "m", "vertical offset predicted design.advance_m ahead"},
        {"std_chainage", "m", "standard deviation of chainage"},
        {"std_lateral", "m", "standard deviation of lateral"},
        {"std_vertical", "m", "standard deviation of vertical"},
        {"std_heading_dev", "deg", "standard deviation of heading_dev"},
        {"std_pitch_dev", "deg", "standard deviation of pitch_dev"},
        {"head_x", "m", "the cutting head's centre in T"},
        {"head_y", "m", "the cutting head's centre in T"},
        {"head_z", "m", "the cutting head's centre in T"},
        {"head_chainage", "m", "the head centre's chainage"},
        {"head_lateral", "m", "the head centre's lateral offset"},
        {"head_vertical", "m", "the head centre's vertical offset"},
        {"head_profile_distance", "m", "the head's edge from the design profile, positive outside (overbreak)"},
        {"std_head_x", "m", "standard deviation of head_x"},
        {"std_head_y", "m", "standard deviation of head_y"},
        {"std_head_z", "m", "standard deviation of head_z"},
        {"std_head_lateral", "m", "standard deviation of head_lateral"},
        {"std_head_vertical", "m", "standard deviation of head_vertical"},
        {"std_head_profile_distance", "m", "standard deviation of head_profile_distance"},
        {"boom_age", "s", "age of the boom reading used, -1 when none"}}},
      {"summary.json", "the replay's counters: poses, fixes, frames, INS lines, datagrams, no-fix reasons", {}},
  };
  return files;
}

const ReplayFile& replay_file(const std::string& name) {
  const auto& all = replay_files();
  const auto it = std::find_if(all.begin(), all.end(), [&](const ReplayFile& f) { return name == f.name; });
  if (it == all.end()) throw std::logic_error("no replay file " + name);
  return *it;
}

std::string csv_header(const ReplayFile& f) {
  std::string out;
  for (const auto& c : f.columns) {
    if (!out.empty()) out += ',';
    out += c.name;
  }
  return out;
}

std::string replay_files_text() {
  std::string out = "files written into --out DIR (times on the recording's host clock, positions of the reference\n"
                    "point in the tunnel frame T, attitudes of B in T):\n";
  for (const auto& f : replay_files()) {
    out += "  " + std::string(f.name) + ": " + f.content + "\n";
    for (const auto& c : f.columns) {
      char line[512];
      std::snprintf(line, sizeof line, "    %-10s %-4s %s\n", c.name, c.unit, c.meaning);
      out += line;
    }
  }
  return out;
}

}  // namespace rhpos::replay
