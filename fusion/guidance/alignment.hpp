#pragma once
/// The designed roadway's axis: its horizontal alignment as a chain of lines, circular arcs and
/// clothoids, and its vertical profile as grades joined by parabolic vertical curves, both in the
/// tunnel frame T (docs/frames.md; docs/guidance.md). Pure geometry: no configuration, no I/O.
///
/// Plan conventions: a bearing is measured in T's XY plane from +Y toward +X (clockwise seen from
/// above), so bearing 0 runs along the surveyed tunnel axis; curvature is positive for a curve to
/// the right (the bearing grows with chainage); a lateral offset is positive to the right of the
/// axis, looking along increasing chainage.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace rhpos::fusion::guidance {

enum class ElementKind { kLine, kArc, kClothoid };
const char* to_string(ElementKind kind);

/// What is wrong with a design: the element (or profile point) at fault, counted from 0, or the
/// whole list (`whole_list`: none, too few, the start), what it holds and what was expected.
struct DesignError {
  size_t index = 0;
  bool whole_list = false;
  std::string found, expected;
};

/// One element of the horizontal alignment as the design gives it. Radii are signed (positive:
/// curving right); 0 stands for an infinite radius (straight), as at a clothoid's tangent end.
struct ElementSpec {
  ElementKind kind = ElementKind::kLine;
  double length_m = 0;
  double radius_m = 0;        ///< arc
  double start_radius_m = 0;  ///< clothoid, at its start (0: straight)
  double end_radius_m = 0;    ///< clothoid, at its end (0: straight)
};

/// A point of the axis in plan.
struct PlanPoint {
  Eigen::Vector2d p_m = Eigen::Vector2d::Zero();  ///< x, y in T
  double bearing_rad = 0;
  double curvature_per_m = 0;
};

/// A point's station and offset against the horizontal alignment.
struct StationOffset {
  double chainage_m = 0;
  double offset_m = 0;           ///< from the axis, right positive
  double axis_bearing_rad = 0;   ///< the axis's bearing at that chainage
  double axis_curvature_per_m = 0;
  bool beyond_ends = false;      ///< before the start or past the end: measured on the end tangent extended
};

class HorizontalAlignment {
 public:
  /// Builds the chain from its start point (x, y in T), start bearing and start chainage. On an
  /// error (a length not positive, a radius too tight, a clothoid whose end radii do not continue
  /// its neighbours') returns nothing and `error` says which element and what was expected.
  static std::optional<HorizontalAlignment> build(const Eigen::Vector2d& start_m, double start_bearing_rad,
                                                  double start_chainage_m, const std::vector<ElementSpec>& elements,
                                                  DesignError& error);

  double start_chainage_m() const { return start_chainage_m_; }
  double end_chainage_m() const { return start_chainage_m_ + total_length_m_; }
  size_t element_count() const { return elements_.size(); }
  /// Chainage at which element `i` starts.
  double element_start_chainage_m(size_t i) const { return start_chainage_m_ + elements_.at(i).s0_m; }

  /// The axis at a chainage; beyond the ends, on the end tangent extended (NaN for a NaN chainage).
  PlanPoint at(double chainage_m) const;
  /// The nearest point of the axis to `p_m` (x, y in T): its chainage, the offset, the axis's
  /// bearing there. Exact for lines and arcs; clothoids by Newton's method to 1e-9 m. A point that
  /// is not finite gets NaN and beyond_ends.
  StationOffset station_offset(const Eigen::Vector2d& p_m) const;
  /// The plan position of (chainage, offset): the inverse of station_offset.
  Eigen::Vector2d position(double chainage_m, double offset_m) const;

 private:
  HorizontalAlignment() = default;  // build() is the only way to one
  struct Element {
    ElementKind kind;
    double s0_m, length_m;   ///< start along the chain, length
    double k0, k1;           ///< curvature at the start and the end, 1/m
    Eigen::Vector2d p0_m;    ///< start point
    double bearing0_rad;
  };
  PlanPoint element_at(const Element& e, double s_m) const;
  double element_nearest_s(const Element& e, const Eigen::Vector2d& p_m) const;

  std::vector<Element> elements_;
  double start_chainage_m_ = 0, total_length_m_ = 0;
};

/// A point of the vertical profile: a vertical point of intersection (chainage, elevation in T's
/// z) with the length of the symmetric parabolic vertical curve centred on it (0: a plain change
/// of grade; the first and the last point have none).
struct ProfilePoint {
  double chainage_m = 0;
  double elevation_m = 0;
  double curve_length_m = 0;
};

class VerticalProfile {
 public:
  /// At least two points, chainages increasing, curves that do not overlap their neighbours; on
  /// an error returns nothing and `error` says which point and what was expected.
  static std::optional<VerticalProfile> build(const std::vector<ProfilePoint>& points, DesignError& error);

  /// The axis's elevation and grade (rise per metre) at a chainage; beyond the ends, on the end
  /// grades extended.
  double elevation_m(double chainage_m) const;
  double grade(double chainage_m) const;

 private:
  VerticalProfile() = default;  // build() is the only way to one
  std::vector<ProfilePoint> points_;
  std::vector<double> grades_;  ///< between point i and i + 1
};

}  // namespace rhpos::fusion::guidance
