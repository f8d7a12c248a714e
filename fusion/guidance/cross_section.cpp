#include "fusion/guidance/cross_section.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace rhpos::fusion::guidance {
namespace {

constexpr double kMinDimension_m = 0.01;
/// An arch is drawn as chords whose sagitta stays below this: far below the 0.1 mm the geometry
/// promises.
constexpr double kMaxSagitta_m = 1e-5;

std::string metres(double x) {
  char b[48];
  std::snprintf(b, sizeof b, "%.6g m", x);
  return b;
}

double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

/// Whether segments ab and cd share a point (collinear overlaps included).
bool segments_meet(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c,
                   const Eigen::Vector2d& d) {
  const double d1 = cross(b - a, c - a), d2 = cross(b - a, d - a), d3 = cross(d - c, a - c), d4 = cross(d - c, b - c);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0))) return true;
  auto on = [](const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& r, double side) {
    return side == 0 && std::min(p.x(), q.x()) <= r.x() && r.x() <= std::max(p.x(), q.x()) &&
           std::min(p.y(), q.y()) <= r.y() && r.y() <= std::max(p.y(), q.y());
  };
  return on(a, b, c, d1) || on(a, b, d, d2) || on(c, d, a, d3) || on(c, d, b, d4);
}

double segment_distance(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (a + t * ab - p).norm();
}

}  // namespace

const char* to_string(SectionShape shape) {
  switch (shape) {
    case SectionShape::kNone: return "none";
    case SectionShape::kRectangle: return "rectangle";
    case SectionShape::kArch: return "arch";
    case SectionShape::kPolygon: return "polygon";
  }
  return "?";
}

std::optional<CrossSection> CrossSection::build(const SectionSpec& s, DesignError& error) {
  error = {};
  auto fail = [&](size_t index, bool whole, std::string found, std::string expected) {
    error = {index, whole, std::move(found), std::move(expected)};
    return std::nullopt;
  };
  auto positive = [&](double x, const char* what) {
    return std::isfinite(x) && x >= kMinDimension_m && x <= 1000.0 ? std::string() : std::string(what);
  };
  CrossSection c;
  if (s.shape == SectionShape::kNone) return fail(0, true, "no cross-section", "a rectangle, an arch or a polygon");
  if (s.shape == SectionShape::kRectangle || s.shape == SectionShape::kArch) {
    const double h = s.shape == SectionShape::kRectangle ? s.height_m : s.wall_height_m;
    const char* h_name = s.shape == SectionShape::kRectangle ? "height_m" : "wall_height_m";
    for (const std::string& bad : {positive(s.width_m, "width_m"), positive(h, h_name)})
      if (!bad.empty())
        return fail(0, true, bad + " " + metres(bad == "width_m" ? s.width_m : h), "0.01 m to 1000 m");
    if (!std::isfinite(s.floor_m) || std::abs(s.floor_m) > 1000.0)
      return fail(0, true, "floor_m " + metres(s.floor_m), "within 1000 m of the axis");
    const double half = s.width_m / 2, top = s.floor_m + h;
    c.outline_m_ = {{-half, s.floor_m}, {half, s.floor_m}, {half, top}};
    if (s.shape == SectionShape::kRectangle) {
      c.outline_m_.push_back({-half, top});
    } else {
      if (!positive(s.rise_m, "rise_m").empty() || s.rise_m > half + 1e-12)
        return fail(0, true, "rise_m " + metres(s.rise_m),
                    "0.01 m up to half the width (" + metres(half) + "): a segmental arch, a semicircle at most");
      const double radius = (half * half + s.rise_m * s.rise_m) / (2 * s.rise_m);
      const Eigen::Vector2d centre(0, top + s.rise_m - radius);
      const double a0 = std::atan2(top - centre.y(), half);  // the right springing, from the centre
      const double span = std::numbers::pi - 2 * a0;
      const double step = 2 * std::acos(1 - kMaxSagitta_m / radius);
      const int n = std::clamp(static_cast<int>(std::ceil(span / step)), 2, 100000);
      for (int i = 1; i < n; ++i) {
        const double a = a0 + span * i / n;
        c.outline_m_.push_back(centre + radius * Eigen::Vector2d(std::cos(a), std::sin(a)));
      }
      c.outline_m_.push_back({-half, top});
    }
    return c;
  }
  // A polygon as given: finite points within reach, no two edges meeting but neighbours at their
  // shared corner, an area.
  const auto& pts = s.points_m;
  if (pts.size() < 3 || pts.size() > 256)
    return fail(0, true, std::to_string(pts.size()) + " points", "3 to 256 points of the outline");
  for (size_t i = 0; i < pts.size(); ++i)
    if (!pts[i].allFinite() || pts[i].cwiseAbs().maxCoeff() > 1000.0)
      return fail(i, false, "a point at (" + metres(pts[i].x()) + ", " + metres(pts[i].y()) + ")",
                  "finite, within 1000 m of the axis");
  const size_t n = pts.size();
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d& a = pts[i];
    const Eigen::Vector2d& b = pts[(i + 1) % n];
    if ((b - a).norm() < 1e-3)
      return fail(i, false, "an edge of " + metres((b - a).norm()) + " to the next point", "edges of 1 mm or more");
    for (size_t j = i + 2; j < n; ++j) {
      if (i == 0 && j == n - 1) continue;  // neighbours through the closing edge
      if (segments_meet(a, b, pts[j], pts[(j + 1) % n]))
        return fail(i, false, "an edge that meets edge " + std::to_string(j), "an outline that does not cross itself");
    }
  }
  double area2 = 0;
  for (size_t i = 0; i < n; ++i) area2 += cross(pts[i], pts[(i + 1) % n]);
  if (std::abs(area2) / 2 < 1e-4) return fail(0, true, "an outline enclosing no area", "a closed outline");
  c.outline_m_ = pts;
  return c;
}

double CrossSection::signed_distance_m(const Eigen::Vector2d& p) const {
  if (!p.allFinite()) return std::numeric_limits<double>::quiet_NaN();
  double best = std::numeric_limits<double>::infinity();
  bool inside = false;
  const size_t n = outline_m_.size();
  for (size_t i = 0, j = n - 1; i < n; j = i++) {
    const Eigen::Vector2d& a = outline_m_[j];
    const Eigen::Vector2d& b = outline_m_[i];
    best = std::min(best, segment_distance(p, a, b));
    // Crossing number: a ray to +x from p crosses edge ab.
    if ((a.y() > p.y()) != (b.y() > p.y()) && p.x() < a.x() + (p.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y()))
      inside = !inside;
  }
  return inside ? -best : best;
}

}  // namespace rhpos::fusion::guidance
