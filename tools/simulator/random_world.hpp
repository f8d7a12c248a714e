#pragma once
/// The `random` scenario's motion from its parameters (make_random_scenario in scenario.hpp draws them;
/// docs/random-worlds.md lists every distribution). Used by build_setup and by the draw itself, which
/// checks the motion it drew against the tunnel and the target before keeping it.

#include <memory>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "tools/simulator/scenario.hpp"
#include "tools/simulator/trajectory.hpp"

namespace rhpos::sim {

/// The floor-pose path of a random world: an S-drive (`motion` 0) or stations (`motion` 1). The
/// intervals in which the machine cuts (and vibrates) are appended to `cutting_s`.
std::shared_ptr<PosePath> random_world_path(const ScenarioParams& p, const Eigen::Vector3d& ref_B_m,
                                            const ContactGeometry& contact, double floor_z_m,
                                            std::vector<std::pair<double, double>>& cutting_s);

}  // namespace rhpos::sim
