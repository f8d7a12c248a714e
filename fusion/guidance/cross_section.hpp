#pragma once
/// The designed cross-section of the roadway (docs/guidance.md): a closed outline in the plane
/// across the axis, in (lateral, vertical) metres from the axis point, right and up positive.
/// Pure. A rectangle and a segmental arch are outlines built from their dimensions.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "fusion/guidance/alignment.hpp"

namespace rhpos::fusion::guidance {

enum class SectionShape { kNone, kRectangle, kArch, kPolygon };
const char* to_string(SectionShape shape);

/// The cross-section as the configuration gives it.
struct SectionSpec {
  SectionShape shape = SectionShape::kNone;
  double width_m = 0;        ///< rectangle, arch: wall to wall
  double height_m = 0;       ///< rectangle: floor to roof
  double wall_height_m = 0;  ///< arch: floor to the springing line
  double rise_m = 0;         ///< arch: springing line to the crown
  double floor_m = 0;        ///< rectangle, arch: the floor's height above the axis (negative: below)
  std::vector<Eigen::Vector2d> points_m;  ///< polygon: (lateral, vertical) in order, closed implicitly
};

class CrossSection {
 public:
  /// The outline of `spec`; on an error (a dimension not positive, a polygon of fewer than three
  /// points, one that crosses itself or encloses nothing) nothing, with `error` naming it.
  static std::optional<CrossSection> build(const SectionSpec& spec, DesignError& error);

  /// Signed distance of (lateral, vertical) from the outline: positive outside (overbreak),
  /// negative inside (underbreak, rock still to cut). NaN for a NaN point.
  double signed_distance_m(const Eigen::Vector2d& point_m) const;
  const std::vector<Eigen::Vector2d>& outline_m() const { return outline_m_; }

 private:
  CrossSection() = default;  // build() is the only way to one
  std::vector<Eigen::Vector2d> outline_m_;
};

}  // namespace rhpos::fusion::guidance
