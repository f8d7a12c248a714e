#pragma once
/// A commissioning run read into the adjustment's observations (docs/commissioning.md): the
/// surveyor's STATIONS.csv, and over each station the INS attitude and every unit's own
/// known-radius sphere centre, found by the daemon's extraction (perception/target_extraction.hpp)
/// on that unit's revolutions alone and averaged.

#include <functional>
#include <string>
#include <vector>

#include "config/config.hpp"
#include "tools/calibrate/rig_adjustment.hpp"

namespace rhpos::calib {

/// One line of STATIONS.csv: `t_start,t_end,x,y,z[,yaw_deg,pitch_deg]`, times on the run's clock
/// (the capture's, as truth.csv), the reference point in T (m), the body's heading and pitch
/// relative to T (eq. 2, degree) where surveyed.
struct StationRow {
  int line = 0;
  double t_start_s = 0, t_end_s = 0;
  double x_m = 0, y_m = 0, z_m = 0;
  std::optional<double> yaw_deg, pitch_deg;
};

/// Reads and checks STATIONS.csv (at most 100 stations, 1 MB): the header, 5 or 7 numbers a row,
/// start before end, stations not overlapping. False with `error` naming the line and what was
/// expected; nothing is kept then.
bool read_stations(const std::string& path, std::vector<StationRow>& out, std::string& error);

struct GatherOptions {
  std::string run_dir;
  std::string stations_csv;
  /// Called now and then with the capture time read so far and the run's length, seconds.
  std::function<void(double done_s, double total_s)> on_progress;
};

struct GatherSummary {
  config::Config config;  ///< the run's configuration (the nominal rig)
  std::vector<StationRow> stations;
  std::vector<uint64_t> revolutions, fixes;  ///< per unit, inside the stations
};

/// Reads the run and the stations into `out` (nominal rig, reference point, observations) with the
/// default noise model. False with `error` naming the file and the problem.
bool gather_observations(const GatherOptions& options, AdjustmentInput& out, GatherSummary& summary,
                         std::string& error);

}  // namespace rhpos::calib
