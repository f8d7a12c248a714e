#pragma once
/// The designed roadway as the configuration gives it (`design:`, docs/guidance.md): the
/// horizontal alignment's start and elements, the vertical profile's points, the cross-section.

#include <vector>

#include "fusion/guidance/alignment.hpp"
#include "fusion/guidance/cross_section.hpp"

namespace rhpos::fusion::guidance {

struct DesignParams {
  bool enabled = false;            ///< guidance against the design; off: no design configured
  double start_x_m = 0;            ///< the axis's start in the tunnel frame T
  double start_y_m = 0;
  double start_bearing_deg = 0;    ///< in T, from +Y toward +X (0: along the surveyed tunnel axis)
  double start_chainage_m = 0;
  double advance_m = 1.0;          ///< the offsets are also predicted this far ahead on the current heading
  std::vector<ElementSpec> horizontal;
  std::vector<ProfilePoint> vertical;
  SectionSpec section;             ///< the designed cross-section (shape none: no profile distance)
};

}  // namespace rhpos::fusion::guidance
