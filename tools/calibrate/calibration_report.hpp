#pragma once
/// What `rhpos calibrate` prints and writes: the configuration fragment with each value's 1-sigma,
/// the report (estimates against the configured rig, relative poses, residuals per station and
/// unit, observability warnings), the comparison with a simulated run's rig-truth.yaml, and the
/// residual plot.

#include <optional>
#include <string>

#include "config/rig_fragment.hpp"
#include "tools/calibrate/rig_adjustment.hpp"

namespace rhpos::calib {

/// The result as a fragment of rhposd.yaml: lidar.units[] and ins.rotation_deg.
config::RigFragment result_fragment(const AdjustmentInput& input, const AdjustmentResult& result);

/// Per parameter: the error against a known rig (a simulated run's truth) and error / 1-sigma.
struct TruthComparison {
  struct Row {
    std::string parameter;
    double error = 0, sigma = 0;  ///< m or degree
    bool angle = false;
  };
  std::vector<Row> rows;
  double worst_position_m = 0, worst_rotation_deg = 0, worst_normalised = 0;
};
TruthComparison compare_with_truth(const AdjustmentInput& input, const AdjustmentResult& result,
                                   const config::RigFragment& truth);

std::string format_report(const AdjustmentInput& input, const AdjustmentResult& result,
                          const std::optional<TruthComparison>& truth);

/// Residuals per station, a panel of each unit's centre residual (mm) and one of each unit's
/// residual over its 1-sigma, stations left out marked. PNG or SVG by the extension.
bool save_residual_plot(const AdjustmentInput& input, const AdjustmentResult& result, const std::string& path,
                        std::string& error);

}  // namespace rhpos::calib
