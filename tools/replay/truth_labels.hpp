#pragma once
/// Ground-truth labelling of a simulated run for the evaluation: which (unit, ring) pairs of each
/// revolution in lidar.pcap hit a surveyed target. The raw decoded points (the LiDAR decoder only,
/// none of the perception pipeline) are placed in the tunnel frame with the true body pose of
/// truth.csv at each point's own time and the configured mounting; a point within `surface_m` of a
/// target's true sphere is on it, and a ring counts with at least two such points.

#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "config/config.hpp"
#include "tools/simulator/truth.hpp"

namespace rhpos::replay {

/// The surveyed target centres in T (the first is the tunnel origin), as the configuration gives them.
std::vector<Eigen::Vector3d> surveyed_targets_T(const config::Config& config);

struct RevolutionLabel {
  int unit = 0;
  double t_end_s = 0;
  std::vector<int> rings_on_target;  ///< per surveyed target
};

/// Every revolution of `pcap_path`, labelled, in order of end time. False with `error` naming the file.
/// `on_revolution` (optional) is told each revolution's end time as it is labelled: the progress of
/// the longest step of an evaluation.
bool label_revolutions(const config::Config& config, const std::string& pcap_path, const sim::TruthTrack& truth,
                       double surface_m, std::vector<RevolutionLabel>& out, std::string& error,
                       const std::function<void(double t_end_s)>& on_revolution = {});

/// The true rings of a frame completed at `t_trigger_s` (frames.csv): per target, the rings of each
/// unit's latest revolution that ended within `join_s` before the trigger, summed over the units; the
/// most of any target.
int frame_truth_rings(const std::vector<RevolutionLabel>& labels_by_end_time, size_t unit_count, double t_trigger_s,
                      double join_s);

}  // namespace rhpos::replay
