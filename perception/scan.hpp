#pragma once
/// Point and revolution types: what a LiDAR driver produces and perception consumes.
/// Coordinates are in the unit frame `L` (frames.md): X right, Y forward, Z up.

#include <cstdint>
#include <vector>

namespace rhpos::perception {

struct LidarPoint {
  float x_m = 0, y_m = 0, z_m = 0;  ///< unit frame L
  float range_m = 0;
  float azimuth_deg = 0;  ///< clockwise from +Y seen from above, 0-360
  uint8_t ring = 0;       ///< laser id 0-15 (formats.md order)
  uint8_t reflectivity = 0;
  uint8_t return_index = 0;  ///< 0 strongest/only, 1 second return in dual mode
  double t_s = 0;            ///< point time on the daemon clock (formats.md timing model)
};

/// One full turn of one unit, cut at the unit's configured cut angle.
struct Revolution {
  int unit = 0;             ///< index into the configured unit list
  uint64_t index = 0;       ///< revolution counter of this unit
  double t_start_s = 0;     ///< time of the first point
  double t_end_s = 0;       ///< time of the last point
  std::vector<LidarPoint> points;
};

}  // namespace rhpos::perception
