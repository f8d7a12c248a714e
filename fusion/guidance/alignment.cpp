#include "fusion/guidance/alignment.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <cstdio>
#include <limits>

namespace rhpos::fusion::guidance {
namespace {

constexpr double kPi = std::numbers::pi;
/// Curvature continuity at a clothoid's ends, 1/m: about the difference of radii of 1000 m and
/// 1001 m.
constexpr double kCurvatureTolerance = 1e-6;
/// The tightest radius a roadway is designed with here; tighter is a typing error.
constexpr double kMinRadius_m = 1.0;
/// The longest and the shortest element, and the closest profile points: beyond these it is a
/// typing error (and a clothoid's integration stays bounded, its curvature change finite).
constexpr double kMaxElementLength_m = 5000.0;
constexpr double kMinElementLength_m = 1e-3;
constexpr double kMinProfileSpacing_m = 1e-3;
/// The steepest grade of a profile: 100 % (45 degree).
constexpr double kMaxGrade = 1.0;

Eigen::Vector2d tangent(double bearing_rad) { return {std::sin(bearing_rad), std::cos(bearing_rad)}; }
Eigen::Vector2d right_normal(double bearing_rad) { return {std::cos(bearing_rad), -std::sin(bearing_rad)}; }

double curvature_of(double radius_m) { return radius_m == 0 ? 0.0 : 1.0 / radius_m; }

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::string radius_text(double curvature) {
  char buf[48];
  if (curvature == 0) return "straight";
  std::snprintf(buf, sizeof buf, "radius %g m", 1.0 / curvature);
  return buf;
}

// Five-point Gauss-Legendre nodes and weights on [-1, 1].
constexpr std::array<double, 5> kNode = {0.0, -0.5384693101056831, 0.5384693101056831, -0.9061798459386640,
                                         0.9061798459386640};
constexpr std::array<double, 5> kWeight = {0.5688888888888889, 0.4786286704993665, 0.4786286704993665,
                                           0.2369268850561891, 0.2369268850561891};

}  // namespace

const char* to_string(ElementKind kind) {
  switch (kind) {
    case ElementKind::kLine: return "line";
    case ElementKind::kArc: return "arc";
    case ElementKind::kClothoid: return "clothoid";
  }
  return "?";
}

std::optional<HorizontalAlignment> HorizontalAlignment::build(const Eigen::Vector2d& start_m, double start_bearing_rad,
                                                              double start_chainage_m,
                                                              const std::vector<ElementSpec>& elements,
                                                              DesignError& error) {
  if (elements.empty()) {
    error = {0, true, "no elements", "at least one line, arc or clothoid"};
    return std::nullopt;
  }
  if (!start_m.allFinite() || !std::isfinite(start_bearing_rad) || !std::isfinite(start_chainage_m)) {
    error = {0, true, "a start point, bearing or chainage that is not a number", "finite numbers"};
    return std::nullopt;
  }
  HorizontalAlignment a;
  a.start_chainage_m_ = start_chainage_m;
  Eigen::Vector2d p = start_m;
  double bearing = start_bearing_rad, s0 = 0;
  for (size_t i = 0; i < elements.size(); ++i) {
    const ElementSpec& spec = elements[i];
    const std::string kind = spec.kind == ElementKind::kArc ? "an arc" : std::string("a ") + to_string(spec.kind);
    if (!(spec.length_m >= kMinElementLength_m) || !(spec.length_m <= kMaxElementLength_m)) {
      error = {i, false, kind + " of length " + num(spec.length_m) + " m",
               "a length of " + num(kMinElementLength_m) + " to " + num(kMaxElementLength_m) + " m"};
      return std::nullopt;
    }
    Element e{spec.kind, s0, spec.length_m, 0, 0, p, bearing};
    auto check_radius = [&](double r, const char* which) {
      if (!std::isfinite(r) || (r != 0 && std::abs(r) < kMinRadius_m)) {
        error = {i, false, kind + " with " + which + " " + num(r) + " m",
                 "a radius of at least " + num(kMinRadius_m) + " m either way (positive curves right)" +
                     (spec.kind == ElementKind::kClothoid ? ", or 0 for a straight end" : "")};
        return false;
      }
      return true;
    };
    switch (spec.kind) {
      case ElementKind::kLine: break;
      case ElementKind::kArc:
        if (!check_radius(spec.radius_m, "radius")) return std::nullopt;
        if (spec.radius_m == 0) {
          error = {i, false, "an arc of radius 0", "a radius (a straight element is a line)"};
          return std::nullopt;
        }
        e.k0 = e.k1 = curvature_of(spec.radius_m);
        break;
      case ElementKind::kClothoid:
        if (!check_radius(spec.start_radius_m, "start radius") || !check_radius(spec.end_radius_m, "end radius"))
          return std::nullopt;
        e.k0 = curvature_of(spec.start_radius_m);
        e.k1 = curvature_of(spec.end_radius_m);
        if (std::abs(e.k0 - e.k1) < kCurvatureTolerance) {
          error = {i, false, "a clothoid from " + radius_text(e.k0) + " to the same",
                   "start and end radii that differ (else a line or an arc)"};
          return std::nullopt;
        }
        break;
    }
    // One element turns at most a full circle, counting both ways of a clothoid through straight:
    // beyond that it is a typing error, and the clothoid's integration (pieces of at most 0.05 rad)
    // stays bounded.
    const double turn_rad = e.k0 * e.k1 >= 0 ? 0.5 * std::abs(e.k0 + e.k1) * e.length_m
                                             : e.length_m * (e.k0 * e.k0 + e.k1 * e.k1) / (2.0 * std::abs(e.k1 - e.k0));
    if (!(turn_rad <= 2 * kPi)) {
      error = {i, false, kind + " turning " + num(turn_rad * 180 / kPi) + " degree", "at most 360 degree per element"};
      return std::nullopt;
    }
    // A value that belongs to another kind of element is a mistyped kind, not a detail.
    const bool stray = (spec.kind != ElementKind::kArc && spec.radius_m != 0) ||
                       (spec.kind != ElementKind::kClothoid && (spec.start_radius_m != 0 || spec.end_radius_m != 0));
    if (stray) {
      error = {i, false, kind + " with " + (spec.radius_m != 0 ? "radius_m" : "start_radius_m or end_radius_m") + " set",
               spec.kind == ElementKind::kLine ? std::string("no radius on a line (a curve is an arc or a clothoid)")
                                               : std::string("only the radii of its own kind")};
      return std::nullopt;
    }
    // A clothoid is the transition between its neighbours: its ends carry on their curvature.
    if (i > 0) {
      const Element& prev = a.elements_.back();
      const bool joins_clothoid = spec.kind == ElementKind::kClothoid || prev.kind == ElementKind::kClothoid;
      if (joins_clothoid && std::abs(prev.k1 - e.k0) > kCurvatureTolerance) {
        error = {i, false,
                 kind + " starting " + radius_text(e.k0) + " after the " + to_string(prev.kind) + " before it, ending " +
                     radius_text(prev.k1),
                 "a clothoid to continue the curvature of the elements it joins"};
        return std::nullopt;
      }
    }
    a.elements_.push_back(e);
    const PlanPoint end = a.element_at(e, e.length_m);
    if (!end.p_m.allFinite() || !std::isfinite(end.bearing_rad)) {
      error = {i, false, kind + " whose end is not a number", "finite lengths and radii"};
      return std::nullopt;
    }
    p = end.p_m;
    bearing = end.bearing_rad;
    s0 += e.length_m;
  }
  a.total_length_m_ = s0;
  return a;
}

PlanPoint HorizontalAlignment::element_at(const Element& e, double s_m) const {
  PlanPoint out;
  const double dk = (e.k1 - e.k0) / e.length_m;  // curvature change per metre (clothoid)
  out.curvature_per_m = e.k0 + dk * s_m;
  out.bearing_rad = e.bearing0_rad + e.k0 * s_m + 0.5 * dk * s_m * s_m;
  switch (e.kind) {
    case ElementKind::kLine: out.p_m = e.p0_m + s_m * tangent(e.bearing0_rad); break;
    case ElementKind::kArc:
      out.p_m = e.p0_m + Eigen::Vector2d(std::cos(e.bearing0_rad) - std::cos(out.bearing_rad),
                                         std::sin(out.bearing_rad) - std::sin(e.bearing0_rad)) /
                             e.k0;
      break;
    case ElementKind::kClothoid: {
      // The clothoid's position has no closed form (Fresnel integrals): Gauss-Legendre over pieces
      // short enough in length and in turn that the error is far below a micrometre.
      const double turn = std::abs(e.k0) * s_m + 0.5 * std::abs(dk) * s_m * s_m;  // bounds the bearing's change
      const int pieces = std::max(1, static_cast<int>(std::ceil(std::max(s_m / 5.0, turn / 0.05))));
      const double h = s_m / pieces;
      Eigen::Vector2d sum = Eigen::Vector2d::Zero();
      for (int j = 0; j < pieces; ++j) {
        const double mid = (j + 0.5) * h;
        for (size_t q = 0; q < kNode.size(); ++q) {
          const double u = mid + 0.5 * h * kNode[q];
          sum += kWeight[q] * tangent(e.bearing0_rad + e.k0 * u + 0.5 * dk * u * u);
        }
      }
      out.p_m = e.p0_m + 0.5 * h * sum;
      break;
    }
  }
  return out;
}

PlanPoint HorizontalAlignment::at(double chainage_m) const {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  if (!std::isfinite(chainage_m)) return {Eigen::Vector2d(kNaN, kNaN), kNaN, kNaN};
  const double s = chainage_m - start_chainage_m_;
  if (s < 0) {
    const Element& first = elements_.front();
    return {first.p0_m + s * tangent(first.bearing0_rad), first.bearing0_rad, 0.0};
  }
  if (s > total_length_m_) {
    const Element& last = elements_.back();
    PlanPoint end = element_at(last, last.length_m);
    end.p_m += (s - total_length_m_) * tangent(end.bearing_rad);
    end.curvature_per_m = 0;
    return end;
  }
  // The element that holds s: the last one starting at or before it.
  auto it = std::upper_bound(elements_.begin(), elements_.end(), s, [](double v, const Element& e) { return v < e.s0_m; });
  const Element& e = *std::prev(it);
  return element_at(e, std::min(s - e.s0_m, e.length_m));
}

double HorizontalAlignment::element_nearest_s(const Element& e, const Eigen::Vector2d& p_m) const {
  switch (e.kind) {
    case ElementKind::kLine: return std::clamp((p_m - e.p0_m).dot(tangent(e.bearing0_rad)), 0.0, e.length_m);
    case ElementKind::kArc: {
      const Eigen::Vector2d centre = e.p0_m + right_normal(e.bearing0_rad) / e.k0;
      const Eigen::Vector2d d = p_m - centre;
      if (d.norm() < 1e-12) return 0.0;
      const double sign = e.k0 > 0 ? 1.0 : -1.0;
      const Eigen::Vector2d u = d.normalized();
      const double bearing = std::atan2(sign * u.y(), -sign * u.x());
      // The turn from the start, tried one revolution either way: the one on the arc, else the
      // nearer end.
      double best_s = 0, best_d = std::numeric_limits<double>::infinity();
      const double turn = std::remainder(bearing - e.bearing0_rad, 2 * kPi);
      for (double wrap : {-2 * kPi, 0.0, 2 * kPi}) {
        const double s = std::clamp((turn + wrap) / e.k0, 0.0, e.length_m);
        const double dist = (element_at(e, s).p_m - p_m).norm();
        if (dist < best_d) best_d = dist, best_s = s;
      }
      return best_s;
    }
    case ElementKind::kClothoid: {
      // A coarse scan for the basin, then Newton on (p - c(s)) . t(s) = 0.
      constexpr int kScan = 32;
      double s = 0, best_d = std::numeric_limits<double>::infinity();
      for (int j = 0; j <= kScan; ++j) {
        const double sj = e.length_m * j / kScan;
        const double dist = (element_at(e, sj).p_m - p_m).norm();
        if (dist < best_d) best_d = dist, s = sj;
      }
      for (int it = 0; it < 30; ++it) {
        const PlanPoint c = element_at(e, s);
        const Eigen::Vector2d r = p_m - c.p_m;
        const double g = r.dot(tangent(c.bearing_rad));
        const double dg = -1.0 + c.curvature_per_m * r.dot(right_normal(c.bearing_rad));
        if (!(std::abs(dg) > 1e-12)) break;
        const double next = std::clamp(s - g / dg, 0.0, e.length_m);
        const double step = next - s;
        s = next;
        if (std::abs(step) < 1e-11) break;
      }
      return s;
    }
  }
  return 0.0;
}

StationOffset HorizontalAlignment::station_offset(const Eigen::Vector2d& p_m) const {
  if (!p_m.allFinite()) {
    constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
    return {kNaN, kNaN, kNaN, kNaN, true};
  }
  double best_s = 0, best_d = std::numeric_limits<double>::infinity();
  for (const Element& e : elements_) {
    const double s = element_nearest_s(e, p_m);
    const double dist = (element_at(e, s).p_m - p_m).norm();
    if (dist < best_d) best_d = dist, best_s = e.s0_m + s;
  }
  StationOffset out;
  // Before the start or past the end the nearest point is an end: measure on its tangent.
  const PlanPoint first = at(start_chainage_m_), last = at(end_chainage_m());
  const double before_m = (p_m - first.p_m).dot(tangent(first.bearing_rad));
  const double after_m = (p_m - last.p_m).dot(tangent(last.bearing_rad));
  if (best_s <= 1e-9 && before_m < 0) {
    best_s = before_m;
    out.beyond_ends = true;
  } else if (best_s >= total_length_m_ - 1e-9 && after_m > 0) {
    best_s = total_length_m_ + after_m;
    out.beyond_ends = true;
  }
  const PlanPoint axis = at(start_chainage_m_ + best_s);
  out.chainage_m = start_chainage_m_ + best_s;
  out.offset_m = (p_m - axis.p_m).dot(right_normal(axis.bearing_rad));
  out.axis_bearing_rad = axis.bearing_rad;
  out.axis_curvature_per_m = axis.curvature_per_m;
  return out;
}

Eigen::Vector2d HorizontalAlignment::position(double chainage_m, double offset_m) const {
  const PlanPoint axis = at(chainage_m);
  return axis.p_m + offset_m * right_normal(axis.bearing_rad);
}

std::optional<VerticalProfile> VerticalProfile::build(const std::vector<ProfilePoint>& points, DesignError& error) {
  if (points.size() < 2) {
    error = {0, true, std::to_string(points.size()) + " points", "at least two"};
    return std::nullopt;
  }
  for (size_t i = 0; i < points.size(); ++i) {
    const ProfilePoint& p = points[i];
    if (!std::isfinite(p.chainage_m) || !std::isfinite(p.elevation_m) || !std::isfinite(p.curve_length_m)) {
      error = {i, false, "a chainage, elevation or curve length that is not a number", "finite numbers"};
      return std::nullopt;
    }
    if (p.curve_length_m < 0) {
      error = {i, false, "curve length " + num(p.curve_length_m) + " m", "0 or more"};
      return std::nullopt;
    }
    if ((i == 0 || i + 1 == points.size()) && p.curve_length_m != 0) {
      error = {i, false,
               "a vertical curve of " + num(p.curve_length_m) + " m on the " + (i == 0 ? "first" : "last") + " point",
               "none there (curve length 0)"};
      return std::nullopt;
    }
    if (i > 0) {
      const ProfilePoint& q = points[i - 1];
      if (!(p.chainage_m >= q.chainage_m + kMinProfileSpacing_m)) {
        error = {i, false, "chainage " + num(p.chainage_m) + " m after " + num(q.chainage_m) + " m",
                 "chainages increasing, at least " + num(kMinProfileSpacing_m) + " m apart"};
        return std::nullopt;
      }
      const double grade = (p.elevation_m - q.elevation_m) / (p.chainage_m - q.chainage_m);
      if (!(std::abs(grade) <= kMaxGrade)) {
        error = {i, false, "a grade of " + num(100 * grade) + " % from the point before", "at most 100 % either way"};
        return std::nullopt;
      }
      if (q.chainage_m + 0.5 * q.curve_length_m > p.chainage_m - 0.5 * p.curve_length_m + 1e-9) {
        error = {i, false, "a vertical curve overlapping the one of the point before",
                 "half of each curve's length to fit between the two chainages"};
        return std::nullopt;
      }
    }
  }
  VerticalProfile v;
  v.points_ = points;
  for (size_t i = 0; i + 1 < points.size(); ++i)
    v.grades_.push_back((points[i + 1].elevation_m - points[i].elevation_m) / (points[i + 1].chainage_m - points[i].chainage_m));
  return v;
}

double VerticalProfile::elevation_m(double chainage_m) const {
  // Inside a vertical curve: the parabola from its start, the grade changing linearly along it.
  for (size_t i = 1; i + 1 < points_.size(); ++i) {
    const ProfilePoint& p = points_[i];
    const double half = 0.5 * p.curve_length_m;
    if (half > 0 && std::abs(chainage_m - p.chainage_m) <= half) {
      const double g_in = grades_[i - 1], g_out = grades_[i];
      const double x = chainage_m - (p.chainage_m - half);
      return p.elevation_m - g_in * half + g_in * x + (g_out - g_in) * x * x / (2.0 * p.curve_length_m);
    }
  }
  // On a tangent grade (the end grades extended beyond the ends).
  size_t i = 0;
  while (i + 2 < points_.size() && chainage_m > points_[i + 1].chainage_m) ++i;
  return points_[i].elevation_m + grades_[i] * (chainage_m - points_[i].chainage_m);
}

double VerticalProfile::grade(double chainage_m) const {
  for (size_t i = 1; i + 1 < points_.size(); ++i) {
    const ProfilePoint& p = points_[i];
    const double half = 0.5 * p.curve_length_m;
    if (half > 0 && std::abs(chainage_m - p.chainage_m) <= half) {
      const double x = chainage_m - (p.chainage_m - half);
      return grades_[i - 1] + (grades_[i] - grades_[i - 1]) * x / p.curve_length_m;
    }
  }
  size_t i = 0;
  while (i + 2 < points_.size() && chainage_m > points_[i + 1].chainage_m) ++i;
  return grades_[i];
}

}  // namespace rhpos::fusion::guidance
