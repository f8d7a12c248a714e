#include "fusion/guidance/alignment.hpp"
#include "fusion/guidance/guidance.hpp"

#include <cmath>
#include <random>
#include <stdexcept>

#include <gtest/gtest.h>

namespace rhpos::fusion::guidance {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

HorizontalAlignment must_build(const Eigen::Vector2d& start, double bearing_rad, double chainage,
                               const std::vector<ElementSpec>& elements) {
  DesignError error;
  auto a = HorizontalAlignment::build(start, bearing_rad, chainage, elements, error);
  if (!a) throw std::runtime_error("the design does not build: " + error.found);  // gtest reports it
  return *a;
}

ElementSpec line(double length) { return {ElementKind::kLine, length, 0, 0, 0}; }
ElementSpec arc(double length, double radius) { return {ElementKind::kArc, length, radius, 0, 0}; }
ElementSpec clothoid(double length, double r0, double r1) { return {ElementKind::kClothoid, length, 0, r0, r1}; }

// A line from (1, 2) on bearing 30 degree: every point and its station by hand.
TEST(GuidanceAlignment, LineIsExact) {
  const HorizontalAlignment a = must_build({1, 2}, 30 * kDeg, 100, {line(80)});
  const PlanPoint p = a.at(140);  // 40 m along
  EXPECT_NEAR(p.p_m.x(), 1 + 40 * 0.5, 1e-12);
  EXPECT_NEAR(p.p_m.y(), 2 + 40 * std::sqrt(3.0) / 2, 1e-12);
  // 3 m to the left of chainage 140: the left normal of bearing 30 is (-cos 30, sin 30).
  const Eigen::Vector2d q = p.p_m + 3.0 * Eigen::Vector2d(-std::sqrt(3.0) / 2, 0.5);
  const StationOffset so = a.station_offset(q);
  EXPECT_NEAR(so.chainage_m, 140, 1e-12);
  EXPECT_NEAR(so.offset_m, -3, 1e-12);
  EXPECT_NEAR(so.axis_bearing_rad, 30 * kDeg, 1e-15);
  EXPECT_FALSE(so.beyond_ends);
  // Behind the start: on the start tangent, chainage below the start.
  const StationOffset behind = a.station_offset(Eigen::Vector2d(1, 2) - 5 * Eigen::Vector2d(0.5, std::sqrt(3.0) / 2));
  EXPECT_TRUE(behind.beyond_ends);
  EXPECT_NEAR(behind.chainage_m, 95, 1e-12);
  EXPECT_NEAR(behind.offset_m, 0, 1e-12);
}

// A quarter circle of radius 50 m to the right from the origin along +Y ends at (50, 50) heading
// along +X; a point 45 m from its centre, half-way round, is 5 m right of chainage 25 pi.
TEST(GuidanceAlignment, ArcIsExact) {
  const double R = 50;
  const HorizontalAlignment a = must_build({0, 0}, 0, 0, {arc(R * kPi / 2, R)});
  const PlanPoint end = a.at(R * kPi / 2);
  EXPECT_NEAR(end.p_m.x(), 50, 1e-11);
  EXPECT_NEAR(end.p_m.y(), 50, 1e-11);
  EXPECT_NEAR(end.bearing_rad, kPi / 2, 1e-14);
  EXPECT_NEAR(end.curvature_per_m, 1 / R, 1e-15);
  const Eigen::Vector2d centre(50, 0);
  const Eigen::Vector2d q = centre + 45.0 * Eigen::Vector2d(-std::sqrt(0.5), std::sqrt(0.5));
  const StationOffset so = a.station_offset(q);
  EXPECT_NEAR(so.chainage_m, R * kPi / 4, 1e-11);
  EXPECT_NEAR(so.offset_m, 5, 1e-11);
  EXPECT_NEAR(so.axis_bearing_rad, kPi / 4, 1e-13);
  // A left-hand arc mirrors it.
  const HorizontalAlignment left = must_build({0, 0}, 0, 0, {arc(R * kPi / 2, -R)});
  EXPECT_NEAR(left.at(R * kPi / 2).p_m.x(), -50, 1e-11);
  const StationOffset so_left = left.station_offset({-q.x(), q.y()});
  EXPECT_NEAR(so_left.chainage_m, R * kPi / 4, 1e-11);
  EXPECT_NEAR(so_left.offset_m, -5, 1e-11);
}

// A clothoid from straight to R = 100 m over L = 50 m (A^2 = R L = 5000 m^2): the end point by the
// clothoid's series, x = L - L^5/(40 A^4) + L^9/(3456 A^8) - L^13/(599040 A^12) along the start
// tangent and y = L^3/(6 A^2) - L^7/(336 A^6) + L^11/(42240 A^10) across it, and the end bearing
// L / (2 R) (the transition-curve formulas of road design).
TEST(GuidanceAlignment, ClothoidMatchesItsSeries) {
  const double R = 100, L = 50, A2 = R * L;
  const HorizontalAlignment a = must_build({0, 0}, 0, 0, {clothoid(L, 0, R)});
  const double along = L - std::pow(L, 5) / (40 * A2 * A2) + std::pow(L, 9) / (3456 * std::pow(A2, 4)) -
                       std::pow(L, 13) / (599040 * std::pow(A2, 6));
  const double across = std::pow(L, 3) / (6 * A2) - std::pow(L, 7) / (336 * std::pow(A2, 3)) +
                        std::pow(L, 11) / (42240 * std::pow(A2, 5));
  const PlanPoint end = a.at(L);
  EXPECT_NEAR(end.p_m.y(), along, 1e-7);
  EXPECT_NEAR(end.p_m.x(), across, 1e-7);
  EXPECT_NEAR(end.p_m.x(), 4.1481, 1e-4);  // the worked figures
  EXPECT_NEAR(end.p_m.y(), 49.6884, 1e-4);
  EXPECT_NEAR(end.bearing_rad, L / (2 * R), 1e-14);
  EXPECT_NEAR(end.curvature_per_m, 1 / R, 1e-15);
}

// A roadway: line, clothoid in, arc, clothoid out, line, and a left-hand reverse curve after it.
std::vector<ElementSpec> curved_roadway() {
  return {line(20), clothoid(30, 0, 120), arc(40, 120), clothoid(30, 120, 0), line(15),
          clothoid(25, 0, -80), arc(20, -80), clothoid(25, -80, 0), line(10)};
}

TEST(GuidanceAlignment, ElementsJoinWithoutAStepInPositionOrBearing) {
  const HorizontalAlignment a = must_build({0.4, -2}, 3 * kDeg, 1000, curved_roadway());
  ASSERT_EQ(a.element_count(), 9u);
  for (size_t i = 1; i < a.element_count(); ++i) {
    const double b = a.element_start_chainage_m(i);
    const PlanPoint before = a.at(b - 1e-9), after = a.at(b + 1e-9);
    EXPECT_LT((before.p_m - after.p_m).norm(), 1e-4) << "boundary " << i;
    EXPECT_LT(std::abs(before.bearing_rad - after.bearing_rad), 1e-8) << "boundary " << i;
  }
}

// Offset -> position -> offset, over the whole roadway and 4 m either side: within 0.1 um (the
// issue asks 0.1 mm).
TEST(GuidanceAlignment, StationAndOffsetRoundTrip) {
  const HorizontalAlignment a = must_build({0.4, -2}, 3 * kDeg, 1000, curved_roadway());
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> chainage(a.start_chainage_m(), a.end_chainage_m());
  std::uniform_real_distribution<double> offset(-4, 4);
  double worst_chainage = 0, worst_offset = 0;
  for (int k = 0; k < 2000; ++k) {
    const double c = chainage(rng), o = offset(rng);
    const StationOffset so = a.station_offset(a.position(c, o));
    worst_chainage = std::max(worst_chainage, std::abs(so.chainage_m - c));
    worst_offset = std::max(worst_offset, std::abs(so.offset_m - o));
  }
  EXPECT_LT(worst_chainage, 1e-7);
  EXPECT_LT(worst_offset, 1e-7);
}

// Past the end, on the end tangent; a point that is not a number gets NaN, not a chainage.
TEST(GuidanceAlignment, BeyondTheEndAndNotANumber) {
  const HorizontalAlignment a = must_build({0, 0}, 0, 0, {line(10), arc(50 * kPi / 2, 50)});
  const PlanPoint end = a.at(a.end_chainage_m());
  const StationOffset past = a.station_offset(end.p_m + 3.0 * Eigen::Vector2d(1, 0) + Eigen::Vector2d(0, 0.5));
  EXPECT_TRUE(past.beyond_ends);
  EXPECT_NEAR(past.chainage_m, a.end_chainage_m() + 3.0, 1e-9);
  EXPECT_NEAR(past.offset_m, -0.5, 1e-9);  // +Y is left of an axis heading +X
  const StationOffset nan = a.station_offset({std::nan(""), 0});
  EXPECT_TRUE(std::isnan(nan.chainage_m));
  EXPECT_TRUE(nan.beyond_ends);
  EXPECT_TRUE(std::isnan(a.at(std::nan("")).p_m.x()));
}

TEST(GuidanceAlignment, ADesignThatBreaksNamesTheElement) {
  DesignError error;
  EXPECT_FALSE(HorizontalAlignment::build({0, 0}, 0, 0, {line(20), clothoid(30, 0, 120), arc(40, 100)}, error));
  EXPECT_EQ(error.index, 2u);
  EXPECT_EQ(error.found, "an arc starting radius 100 m after the clothoid before it, ending radius 120 m");
  EXPECT_NE(error.expected.find("continue the curvature"), std::string::npos) << error.expected;
  EXPECT_FALSE(HorizontalAlignment::build({0, 0}, 0, 0, {line(20), arc(0, 100)}, error));
  EXPECT_EQ(error.index, 1u);
  EXPECT_EQ(error.found, "an arc of length 0 m");
  EXPECT_FALSE(HorizontalAlignment::build({0, 0}, 0, 0, {{ElementKind::kLine, 1e-320, 0, 0, 0}}, error));
  EXPECT_EQ(error.found, "a line of length 9.99989e-321 m");
  EXPECT_FALSE(HorizontalAlignment::build({0, 0}, 0, 0, {{ElementKind::kLine, 20, 300, 0, 0}}, error));
  EXPECT_EQ(error.found, "a line with radius_m set");
  EXPECT_FALSE(HorizontalAlignment::build({0, 0}, 0, 0, {arc(10, 0.2)}, error));
  EXPECT_EQ(error.found, "an arc with radius 0.2 m");
  EXPECT_FALSE(HorizontalAlignment::build({0, 0}, 0, 0, {}, error));
  EXPECT_EQ(error.found, "no elements");
  EXPECT_TRUE(error.whole_list);
  EXPECT_FALSE(HorizontalAlignment::build({0, 0}, 0, 0, {line(5), arc(400, 50)}, error));
  EXPECT_EQ(error.index, 1u);
  EXPECT_EQ(error.found, "an arc turning 458.366 degree");
  // A clothoid through straight counts both ways: from 1 m right to 1 m left over 5 km it would
  // wind about 200 times.
  EXPECT_FALSE(HorizontalAlignment::build({0, 0}, 0, 0, {clothoid(5000, 1, -1)}, error));
  EXPECT_NE(error.found.find("a clothoid turning"), std::string::npos) << error.found;
  EXPECT_TRUE(HorizontalAlignment::build({0, 0}, 0, 0, {clothoid(40, 100, -100)}, error)) << error.found;
}

// Grades of +2 % and -1 % meeting at chainage 500, elevation 100, on a 100 m parabolic curve:
// the curve starts at 450 (elevation 99) and ends at 550 (99.5); at the intersection's chainage the
// axis lies (g2 - g1) L / 8 = 0.375 m below it, at 475 at 99 + 0.5 - 0.03 x 25^2 / 200.
TEST(GuidanceAlignment, VerticalCurveByHand) {
  DesignError error;
  const auto v = VerticalProfile::build({{400, 98, 0}, {500, 100, 100}, {600, 99, 0}}, error);
  ASSERT_TRUE(v) << error.found;
  EXPECT_NEAR(v->elevation_m(420), 98.4, 1e-12);
  EXPECT_NEAR(v->elevation_m(450), 99.0, 1e-12);
  EXPECT_NEAR(v->elevation_m(475), 99.40625, 1e-12);
  EXPECT_NEAR(v->elevation_m(500), 99.625, 1e-12);
  EXPECT_NEAR(v->elevation_m(550), 99.5, 1e-12);
  EXPECT_NEAR(v->elevation_m(580), 99.2, 1e-12);
  EXPECT_NEAR(v->grade(500), 0.005, 1e-12);
  EXPECT_NEAR(v->grade(440), 0.02, 1e-12);
  EXPECT_NEAR(v->grade(560), -0.01, 1e-12);
  // Continuous where the curve meets its grades, and beyond the ends on the end grades.
  EXPECT_NEAR(v->elevation_m(450 - 1e-9), v->elevation_m(450 + 1e-9), 1e-8);
  EXPECT_NEAR(v->elevation_m(550 - 1e-9), v->elevation_m(550 + 1e-9), 1e-8);
  EXPECT_NEAR(v->elevation_m(390), 97.8, 1e-12);
  EXPECT_NEAR(v->elevation_m(610), 98.9, 1e-12);
}

TEST(GuidanceAlignment, AProfileThatBreaksNamesThePoint) {
  DesignError error;
  EXPECT_FALSE(VerticalProfile::build({{0, 0, 0}, {100, 1, 80}, {150, 0, 40}, {300, 2, 0}}, error));
  EXPECT_EQ(error.index, 2u);
  EXPECT_EQ(error.found, "a vertical curve overlapping the one of the point before");
  EXPECT_FALSE(VerticalProfile::build({{0, 0, 0}, {0, 1, 0}}, error));
  EXPECT_EQ(error.index, 1u);
  EXPECT_EQ(error.found, "chainage 0 m after 0 m");
  EXPECT_FALSE(VerticalProfile::build({{0, 0, 0}, {10, 11, 0}}, error));
  EXPECT_EQ(error.found, "a grade of 110 % from the point before");
  EXPECT_FALSE(VerticalProfile::build({{0, 0, 10}, {100, 1, 0}}, error));
  EXPECT_EQ(error.index, 0u);
  EXPECT_EQ(error.found, "a vertical curve of 10 m on the first point");
}

VerticalProfile flat_profile(double elevation_m) {
  DesignError error;
  auto v = VerticalProfile::build({{0, elevation_m, 0}, {10000, elevation_m, 0}}, error);
  if (!v) throw std::runtime_error(error.found);
  return *v;
}

// A straight axis along +Y from chainage 100 at z -2.9: the published point 0.3 m right and 0.4 m
// above it, the body heading 2 degree right of the axis (eq. 2 yaw -2) and pitched up 1 degree.
// After 1 m on that heading it is sin 2 cos 1 further right and sin 1 higher; the stds are the
// pose's own, the predicted lateral one with the heading's std over the metre added.
TEST(Guidance, OnAStraightAxisByHand) {
  const HorizontalAlignment plan = must_build({0, 0}, 0, 100, {line(200)});
  const VerticalProfile profile = flat_profile(-2.9);
  GuidancePose pose;
  pose.p_T_m = {0.3, 12, -2.5};
  pose.yaw_rad = -2 * kDeg;
  pose.pitch_rad = 1 * kDeg;
  pose.cov_p_m2 = Eigen::Vector3d(0.01 * 0.01, 0.02 * 0.02, 0.03 * 0.03).asDiagonal();
  pose.yaw_std_rad = 0.001;
  pose.pitch_std_rad = 0.002;
  const Guidance g = guide(plan, profile, pose, 1.0);
  EXPECT_NEAR(g.chainage_m, 112, 1e-9);
  EXPECT_NEAR(g.lateral_offset_m, 0.3, 1e-9);
  EXPECT_NEAR(g.vertical_offset_m, 0.4, 1e-9);
  EXPECT_NEAR(g.heading_deviation_rad, 2 * kDeg, 1e-12);
  EXPECT_NEAR(g.pitch_deviation_rad, 1 * kDeg, 1e-12);
  EXPECT_NEAR(g.predicted_lateral_offset_m, 0.3 + std::sin(2 * kDeg) * std::cos(1 * kDeg), 1e-9);
  EXPECT_NEAR(g.predicted_vertical_offset_m, 0.4 + std::sin(1 * kDeg), 1e-9);
  EXPECT_NEAR(g.chainage_std_m, 0.02, 1e-6);
  EXPECT_NEAR(g.lateral_std_m, 0.01, 1e-6);
  EXPECT_NEAR(g.vertical_std_m, 0.03, 1e-6);
  EXPECT_NEAR(g.heading_deviation_std_rad, 0.001, 1e-7);
  EXPECT_NEAR(g.pitch_deviation_std_rad, 0.002, 1e-7);
  const double yaw_part = std::cos(2 * kDeg) * std::cos(1 * kDeg) * 0.001;
  EXPECT_NEAR(g.predicted_lateral_std_m, std::sqrt(0.01 * 0.01 + yaw_part * yaw_part), 1e-6);
  EXPECT_FALSE(g.beyond_design);
}

// On a right-hand arc of 50 m, on the axis and along it: no offset, no deviation; 2 m ahead on the
// tangent the axis has curved away to the right, so the machine is R - sqrt(R^2 + 4) left of it.
TEST(Guidance, OnAnArcTheTangentLeavesTheAxis) {
  const double R = 50;
  const HorizontalAlignment plan = must_build({0, 0}, 0, 0, {arc(R * kPi / 2, R)});
  const VerticalProfile profile = flat_profile(0);
  const PlanPoint mid = plan.at(R * kPi / 4);
  GuidancePose pose;
  pose.p_T_m = {mid.p_m.x(), mid.p_m.y(), 0};
  pose.yaw_rad = -mid.bearing_rad;
  const Guidance g = guide(plan, profile, pose, 2.0);
  EXPECT_NEAR(g.lateral_offset_m, 0, 1e-9);
  EXPECT_NEAR(g.heading_deviation_rad, 0, 1e-12);
  EXPECT_NEAR(g.predicted_lateral_offset_m, R - std::sqrt(R * R + 4), 1e-9);
  EXPECT_EQ(g.lateral_std_m, 0);  // no covariance given, none made up
}

}  // namespace
}  // namespace rhpos::fusion::guidance
