// The cross-section's signed distance, the boom's kinematics and the guidance record rhposd
// publishes (fusion/guidance/guide.hpp), against figures worked by hand, and the stds it states
// against the spread of the figures when its inputs are drawn from the stated noise.
#include "fusion/guidance/boom.hpp"
#include "fusion/guidance/cross_section.hpp"
#include "fusion/guidance/guide.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include <gtest/gtest.h>

#include "fusion/frames.hpp"

namespace rhpos::fusion::guidance {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

CrossSection must_build(const SectionSpec& spec) {
  DesignError error;
  auto c = CrossSection::build(spec, error);
  if (!c) throw std::runtime_error("the section does not build: " + error.found);
  return *c;
}

SectionSpec rectangle(double width, double height, double floor) {
  SectionSpec s;
  s.shape = SectionShape::kRectangle;
  s.width_m = width;
  s.height_m = height;
  s.floor_m = floor;
  return s;
}

SectionSpec arch(double width, double wall, double rise, double floor) {
  SectionSpec s;
  s.shape = SectionShape::kArch;
  s.width_m = width;
  s.wall_height_m = wall;
  s.rise_m = rise;
  s.floor_m = floor;
  return s;
}

TEST(GuidanceSection, RectangleDistancesByHand) {
  const CrossSection c = must_build(rectangle(5, 4, -1));  // walls at +-2.5, floor -1, roof 3
  EXPECT_NEAR(c.signed_distance_m({0, 0}), -1.0, 1e-12);      // 1 m above the floor, inside
  EXPECT_NEAR(c.signed_distance_m({2.0, 1.0}), -0.5, 1e-12);  // half a metre from the right wall
  EXPECT_NEAR(c.signed_distance_m({3.0, 1.0}), 0.5, 1e-12);   // half a metre beyond it: overbreak
  EXPECT_NEAR(c.signed_distance_m({-2.5, 1.0}), 0.0, 1e-12);  // on the left wall
  EXPECT_NEAR(c.signed_distance_m({3.5, 3.5}), std::hypot(1.0, 0.5), 1e-12);  // beyond the roof's corner
  EXPECT_TRUE(std::isnan(c.signed_distance_m({std::nan(""), 0})));
}

TEST(GuidanceSection, ArchDistancesByHand) {
  // A semicircle of radius 3 on walls 2 m high: its centre at (0, 2), the crown at 5.
  const CrossSection half = must_build(arch(6, 2, 3, 0));
  EXPECT_NEAR(half.signed_distance_m({0, 5.5}), 0.5, 1e-5);   // above the crown
  EXPECT_NEAR(half.signed_distance_m({0, 4.0}), -1.0, 1e-5);  // 1 m below it
  EXPECT_NEAR(half.signed_distance_m({0, 0.5}), -0.5, 1e-12); // the floor is nearest
  EXPECT_NEAR(half.signed_distance_m({3.2 * std::cos(0.6), 2 + 3.2 * std::sin(0.6)}), 0.2, 1e-5);
  EXPECT_NEAR(half.signed_distance_m({2.9 * std::cos(2.0), 2 + 2.9 * std::sin(2.0)}), -0.1, 1e-5);
  // A segmental arch: 6 m wide, 1 m rise: radius (9 + 1) / 2 = 5, its centre 4 m below the crown.
  const CrossSection seg = must_build(arch(6, 2, 1, -0.5));  // springing at 1.5, crown at 2.5
  const Eigen::Vector2d centre(0, 2.5 - 5);
  const double a = 80 * kDeg;
  EXPECT_NEAR(seg.signed_distance_m(centre + 5.3 * Eigen::Vector2d(std::cos(a), std::sin(a))), 0.3, 1e-5);
  EXPECT_NEAR(seg.signed_distance_m({3.4, 1.0}), 0.4, 1e-12);  // beyond the right wall, below the springing
}

TEST(GuidanceSection, BadOutlinesNameWhatIsWrong) {
  DesignError e;
  EXPECT_FALSE(CrossSection::build(rectangle(0, 4, 0), e));
  EXPECT_NE(e.found.find("width_m"), std::string::npos) << e.found;
  EXPECT_FALSE(CrossSection::build(arch(6, 2, 3.5, 0), e));  // rise beyond half the width
  EXPECT_NE(e.found.find("rise_m"), std::string::npos) << e.found;
  EXPECT_NE(e.expected.find("semicircle"), std::string::npos) << e.expected;
  SectionSpec bow;
  bow.shape = SectionShape::kPolygon;
  bow.points_m = {{-1, 0}, {1, 0}, {-1, 2}, {1, 2}};  // a bow tie: edges 1 and 3 cross
  EXPECT_FALSE(CrossSection::build(bow, e));
  EXPECT_EQ(e.index, 1u);
  EXPECT_FALSE(e.whole_list);
  EXPECT_NE(e.found.find("meets edge 3"), std::string::npos) << e.found;
  bow.points_m = {{-1, 0}, {1, 0}};
  EXPECT_FALSE(CrossSection::build(bow, e));
  EXPECT_TRUE(e.whole_list);
  bow.points_m = {{-1, 0}, {1, 0}, {std::nan(""), 2}};
  EXPECT_FALSE(CrossSection::build(bow, e));
  EXPECT_EQ(e.index, 2u);
  // A polygon as given: a square 4 m wide, the axis 1 m above its floor, either winding.
  bow.points_m = {{-2, -1}, {-2, 3}, {2, 3}, {2, -1}};
  const CrossSection square = must_build(bow);
  EXPECT_NEAR(square.signed_distance_m({0, 0}), -1.0, 1e-12);
  EXPECT_NEAR(square.signed_distance_m({0, 3.25}), 0.25, 1e-12);
}

BoomTrack track(const BoomReading& r, double t_s) {
  BoomTrack b;
  b.take({r, t_s});
  return b;
}

BoomParams boom() {
  BoomParams b;
  b.enabled = true;
  b.slew_pivot_m = {0, 2, 0.5};
  b.lift_pivot_m = {0, 0.5, 0.3};
  b.arm_length_m = 5;
  b.stroke_max_m = 0.8;
  b.head_radius_m = 0.5;
  b.slew_limit_deg = 45;
  b.lift_min_deg = -30;
  b.lift_max_deg = 45;
  b.angle_sigma_deg = 0.05;
  b.stroke_sigma_m = 0.002;
  b.max_age_s = 0.5;
  return b;
}

TEST(GuidanceBoom, HeadCentreByHand) {
  const BoomParams b = boom();
  Eigen::Vector3d h = head_centre_B(b, {0, 0, 0});
  EXPECT_NEAR((h - Eigen::Vector3d(0, 2 + 0.5 + 5, 0.8)).norm(), 0, 1e-12);
  // Slewed 90 degree right: the lift pivot and the arm point along +X.
  h = head_centre_B(b, {90 * kDeg, 0, 0.2});
  EXPECT_NEAR((h - Eigen::Vector3d(0.5 + 5.2, 2, 0.8)).norm(), 0, 1e-12);
  // Lifted 30 degree: the arm rises by sin 30 of its length.
  h = head_centre_B(b, {0, 30 * kDeg, 0});
  EXPECT_NEAR((h - Eigen::Vector3d(0, 2.5 + 5 * std::cos(30 * kDeg), 0.8 + 2.5)).norm(), 0, 1e-12);
  // Slewed 30 degree left and lifted: the horizontal reach turns with the slew.
  h = head_centre_B(b, {-30 * kDeg, 20 * kDeg, 0});
  const double reach = 0.5 + 5 * std::cos(20 * kDeg);
  EXPECT_NEAR((h - Eigen::Vector3d(-reach * 0.5, 2 + reach * std::cos(30 * kDeg), 0.8 + 5 * std::sin(20 * kDeg))).norm(),
              0, 1e-12);
}

DesignParams straight_design() {
  DesignParams d;
  d.enabled = true;
  d.start_x_m = 0;
  d.start_y_m = -10;
  d.start_chainage_m = 100;
  d.horizontal = {{ElementKind::kLine, 200, 0, 0, 0}};
  d.vertical = {{100, 0, 0}, {300, 2, 0}};  // a 1 % rise
  d.section = rectangle(6, 4, -1);
  return d;
}

FusedPose valid_pose() {
  FusedPose p;
  p.t_s = 10;
  p.sequence = 7;
  p.x_m = 0.1;
  p.y_m = 0;
  p.z_m = 0.2;
  p.std_x_m = p.std_y_m = p.std_z_m = 0.01;
  p.status = kStatusFusedValid | kStatusInsOk | kStatusLidarFixFresh;
  return p;
}

Guide must_build(const DesignParams& d, const BoomParams& b) {
  std::string error;
  auto g = Guide::build(d, b, Eigen::Vector3d(0, 0, 0), 0.03, error);
  if (!g) throw std::runtime_error("the guide does not build: " + error);
  return *g;
}

TEST(GuidanceHead, HeadAgainstTheDesignByHand) {
  const Guide guide = must_build(straight_design(), boom());
  FusedPose pose = valid_pose();
  const BoomTrack reading = track({0, 0, 0}, 10.0);  // read at the pose's time
  GuidanceOutput g = guide.evaluate(pose, &reading, 10.0);
  EXPECT_EQ(g.status & (kGuidanceValid | kGuidanceHeadValid | kGuidanceConfigured | kGuidanceBoomConfigured),
            kGuidanceValid | kGuidanceHeadValid | kGuidanceConfigured | kGuidanceBoomConfigured);
  EXPECT_NEAR(g.point.chainage_m, 110, 1e-9);
  EXPECT_NEAR(g.point.lateral_offset_m, 0.1, 1e-9);
  EXPECT_NEAR(g.point.vertical_offset_m, 0.2 - 0.1, 1e-9);  // the axis 0.1 m up at chainage 110
  // The head 7.5 m ahead of the point and 0.8 m above it.
  EXPECT_NEAR(g.head_y_m, 7.5, 1e-9);
  EXPECT_NEAR(g.head_chainage_m, 117.5, 1e-9);
  EXPECT_NEAR(g.head_lateral_m, 0.1, 1e-9);
  EXPECT_NEAR(g.head_vertical_m, 1.0 - 0.175, 1e-9);
  // The floor 1 m below the axis is the nearest part of the outline (the roof is 2.175 m above
  // the head): the head's edge (its centre + 0.5 m) is 1.325 m inside.
  EXPECT_NEAR(g.head_profile_distance_m, 0.5 - (0.825 + 1.0), 1e-9);
  EXPECT_NEAR(g.boom_age_s, 0.0, 1e-12);

  // Yawed 10 degree (toward -X): the head swings left of the axis, the heading deviation negative.
  pose.yaw_deg = 10;
  g = guide.evaluate(pose, &reading, 10.0);
  EXPECT_NEAR(g.head_x_m, 0.1 - 7.5 * std::sin(10 * kDeg), 1e-9);
  EXPECT_NEAR(g.head_lateral_m, 0.1 - 7.5 * std::sin(10 * kDeg), 1e-9);
  EXPECT_NEAR(g.point.heading_deviation_rad, -10 * kDeg, 1e-12);
  // The head slewed right onto the right wall: 3 m from the axis less its radius.
  pose.yaw_deg = 0;
  const BoomTrack right = track({20 * kDeg, 0, 0}, 10.0);
  g = guide.evaluate(pose, &right, 10.0);
  const double lateral = 0.1 + 5.5 * std::sin(20 * kDeg), ahead = 2 + 5.5 * std::cos(20 * kDeg);
  EXPECT_NEAR(g.head_lateral_m, lateral, 1e-9);
  EXPECT_NEAR(g.head_chainage_m, 110 + ahead, 1e-9);
  EXPECT_NEAR(g.head_vertical_m, 1.0 - 0.01 * (10 + ahead), 1e-9);
  // The right wall (3 m) is nearer than the roof: the head's edge is 3 - lateral - 0.5 m inside.
  EXPECT_NEAR(g.head_profile_distance_m, lateral + 0.5 - 3.0, 1e-9);
}

TEST(GuidanceHead, ThePosesOwnAttitudeStdOverridesTheConfiguredOne) {
  // On a straight axis the heading deviation's std is the yaw's std itself: the configured 0.03
  // degree for a pose without one, the pose's own when it carries it.
  const Guide guide = must_build(straight_design(), boom());
  FusedPose pose = valid_pose();
  GuidanceOutput g = guide.evaluate(pose, nullptr, 10.0);
  EXPECT_NEAR(g.point.heading_deviation_std_rad, 0.03 * kDeg, 1e-9);
  EXPECT_NEAR(g.point.pitch_deviation_std_rad, 0.03 * kDeg, 1e-9);
  pose.yaw_std_deg = 0.08;
  pose.pitch_std_deg = 0.005;
  g = guide.evaluate(pose, nullptr, 10.0);
  EXPECT_NEAR(g.point.heading_deviation_std_rad, 0.08 * kDeg, 1e-9);
  EXPECT_NEAR(g.point.pitch_deviation_std_rad, 0.005 * kDeg, 1e-9);
  // The head 7.5 m ahead moves sideways by 7.5 m x the yaw's error: its lateral std grows with it.
  const BoomTrack reading = track({0, 0, 0}, 10.0);
  pose.yaw_std_deg = 0;
  const double configured = guide.evaluate(pose, &reading, 10.0).head_lateral_std_m;
  pose.yaw_std_deg = 0.3;
  const double own = guide.evaluate(pose, &reading, 10.0).head_lateral_std_m;
  EXPECT_GT(own, configured);
  EXPECT_GT(own, 7.0 * 0.3 * kDeg);
}

TEST(GuidanceHead, StaleOrOutOfRangeBoomReadingsGiveNoHead) {
  const Guide guide = must_build(straight_design(), boom());
  const FusedPose pose = valid_pose();
  GuidanceOutput g = guide.evaluate(pose, nullptr, 10.0);
  EXPECT_TRUE(g.status & kGuidanceBoomStale);
  EXPECT_FALSE(g.status & kGuidanceHeadValid);
  EXPECT_TRUE(std::isnan(g.head_x_m));
  EXPECT_TRUE(g.status & kGuidanceValid);  // the machine's own guidance stands
  const BoomTrack old = track({0, 0, 0}, 9.0);
  g = guide.evaluate(pose, &old, 10.0);
  EXPECT_TRUE(g.status & kGuidanceBoomStale);
  EXPECT_NEAR(g.boom_age_s, 1.0, 1e-12);
  const BoomTrack wild = track({50 * kDeg, 0, 0}, 9.95);
  g = guide.evaluate(pose, &wild, 10.0);
  EXPECT_TRUE(g.status & kGuidanceBoomOutOfRange);
  EXPECT_TRUE(std::isnan(g.head_profile_distance_m));
  const BoomTrack nan = track({std::nan(""), 0, 0}, 9.95);
  g = guide.evaluate(pose, &nan, 10.0);
  EXPECT_TRUE(g.status & kGuidanceBoomOutOfRange);
  // A pose that is not valid: figures, but no valid bit on either.
  FusedPose dead = pose;
  dead.status = kStatusDeadReckoning | kStatusDegraded;
  const BoomTrack fresh = track({0, 0, 0}, 9.95);
  g = guide.evaluate(dead, &fresh, 10.0);
  EXPECT_FALSE(g.status & (kGuidanceValid | kGuidanceHeadValid));
  EXPECT_TRUE(std::isfinite(g.head_profile_distance_m));
  // Beyond the design's end: no valid bit either.
  FusedPose far = pose;
  far.y_m = 400;
  g = guide.evaluate(far, &fresh, 10.0);
  EXPECT_TRUE(g.status & kGuidanceBeyondDesign);
  EXPECT_FALSE(g.status & (kGuidanceValid | kGuidanceHeadValid));
}

// The stated head stds against the spread of the head when the pose, the attitude and the boom
// are drawn from the noise the guide assumes.
TEST(GuidanceHead, HeadStdsMatchTheirSpread) {
  DesignParams d = straight_design();
  d.horizontal = {{ElementKind::kLine, 5, 0, 0, 0}, {ElementKind::kClothoid, 20, 0, 0, 40},
                  {ElementKind::kArc, 60, 40, 0, 0}};
  const BoomParams b = boom();
  const Guide guide = must_build(d, b);
  FusedPose pose = valid_pose();
  pose.std_x_m = 0.012;
  pose.std_y_m = 0.02;
  pose.std_z_m = 0.008;
  pose.cov_xy_m2 = 0.5 * 0.012 * 0.02;
  pose.y_m = 20;
  pose.yaw_deg = -8;
  pose.pitch_deg = 1;
  pose.roll_deg = 2;
  const BoomTrack reading = track({20 * kDeg, 25 * kDeg, 0.4}, 10.0);  // read at the pose's time
  const GuidanceOutput stated = guide.evaluate(pose, &reading, 10.0);
  ASSERT_TRUE(stated.status & kGuidanceHeadValid);
  BoomParams exact = b;
  exact.angle_sigma_deg = 0;
  exact.stroke_sigma_m = 0;
  std::string error;
  const Guide noiseless = *Guide::build(d, exact, Eigen::Vector3d(0, 0, 0), 0.0, error);
  std::mt19937 rng(5);
  std::normal_distribution<double> n01;
  Eigen::Matrix3d cov;
  cov << 0.012 * 0.012, pose.cov_xy_m2, 0, pose.cov_xy_m2, 0.02 * 0.02, 0, 0, 0, 0.008 * 0.008;
  const Eigen::Matrix3d L = cov.llt().matrixL();
  constexpr int kDraws = 4000;
  double s_lat = 0, s_vert = 0, s_prof = 0, s_x = 0, s_ch = 0;
  for (int i = 0; i < kDraws; ++i) {
    FusedPose p = pose;
    const Eigen::Vector3d dp = L * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    p.x_m += dp.x();
    p.y_m += dp.y();
    p.z_m += dp.z();
    p.yaw_deg += 0.03 * n01(rng);
    p.pitch_deg += 0.03 * n01(rng);
    p.roll_deg += 0.03 * n01(rng);
    BoomTrack r = reading;
    r.newest.reading.slew_rad += 0.05 * kDeg * n01(rng);
    r.newest.reading.lift_rad += 0.05 * kDeg * n01(rng);
    r.newest.reading.stroke_m += 0.002 * n01(rng);
    const GuidanceOutput g = noiseless.evaluate(p, &r, 10.0);
    s_lat += std::pow(g.head_lateral_m - stated.head_lateral_m, 2);
    s_vert += std::pow(g.head_vertical_m - stated.head_vertical_m, 2);
    s_prof += std::pow(g.head_profile_distance_m - stated.head_profile_distance_m, 2);
    s_x += std::pow(g.head_x_m - stated.head_x_m, 2);
    s_ch += std::pow(g.head_chainage_m - stated.head_chainage_m, 2);
  }
  // 4000 draws: a sample std within about 3 % of the true one (2 sigma); 8 % allows for the
  // geometry's curvature over the spread.
  EXPECT_NEAR(std::sqrt(s_lat / kDraws) / stated.head_lateral_std_m, 1.0, 0.08);
  EXPECT_NEAR(std::sqrt(s_vert / kDraws) / stated.head_vertical_std_m, 1.0, 0.08);
  EXPECT_NEAR(std::sqrt(s_prof / kDraws) / stated.head_profile_distance_std_m, 1.0, 0.08);
  EXPECT_NEAR(std::sqrt(s_x / kDraws) / stated.head_std_x_m, 1.0, 0.08);
  EXPECT_NEAR(std::sqrt(s_ch / kDraws) / stated.head_chainage_std_m, 1.0, 0.08);
  // The boom's and the attitude's noise add to the pose's: 0.05 degree on a 5.5 m boom alone is
  // about 5 mm.
  const GuidanceOutput pose_only = noiseless.evaluate(pose, &reading, 10.0);
  EXPECT_GT(stated.head_std_x_m, pose_only.head_std_x_m + 0.001);
  EXPECT_GT(stated.head_std_z_m, pose_only.head_std_z_m + 0.001);
}

// The boom slews 10 deg/s: the head is placed where the rate of the last two readings puts it at
// the pose's time, and its std grows with the span it was carried over.
TEST(GuidanceHead, TheHeadIsCarriedToThePosesTimeAtTheBoomsRate) {
  const Guide guide = must_build(straight_design(), boom());
  const FusedPose pose = valid_pose();  // t = 10 s
  BoomTrack moving;
  moving.take({{9.5 * kDeg, 0, 0}, 9.92});
  moving.take({{10.0 * kDeg, 0, 0}, 9.97});  // 0.5 deg in 50 ms
  const GuidanceOutput g = guide.evaluate(pose, &moving, 10.0);
  ASSERT_TRUE(g.status & kGuidanceHeadValid);
  const Eigen::Vector3d expected = head_centre_B(boom(), {10.3 * kDeg, 0, 0}) + Eigen::Vector3d(0.1, 0, 0.2);
  EXPECT_NEAR(g.head_x_m, expected.x(), 1e-9);
  EXPECT_NEAR(g.head_y_m, expected.y(), 1e-9);
  // Read at the pose's time, the same angle has the plain reading's std.
  const BoomTrack now = track({10.3 * kDeg, 0, 0}, 10.0);
  const GuidanceOutput at_once = guide.evaluate(pose, &now, 10.0);
  EXPECT_NEAR(at_once.head_x_m, g.head_x_m, 1e-9);
  EXPECT_GT(g.head_std_x_m, at_once.head_std_x_m);
}

// The stated std of a carried head against its spread: readings of a boom slewing at a constant
// 10 deg/s drawn with the stated noise, carried 30 ms past the newest (the acceleration bound off).
TEST(GuidanceHead, ACarriedHeadsStdMatchesItsSpread) {
  BoomParams b = boom();
  b.max_angular_accel_deg_s2 = 0;
  b.stroke_sigma_m = 0;
  std::string build_error;
  const Guide guide = *Guide::build(straight_design(), b, Eigen::Vector3d(0, 0, 0), 0.0, build_error);
  FusedPose pose = valid_pose();
  pose.std_x_m = pose.std_y_m = pose.std_z_m = 1e-6;
  std::string error;
  std::mt19937 rng(11);
  std::normal_distribution<double> n01;
  const double sigma = 0.05 * kDeg, rate = 10 * kDeg;
  auto slew_at = [&](double t) { return 5 * kDeg + rate * (t - 9.9); };
  const GuidanceOutput exact = [&] {
    const BoomTrack t = track({slew_at(10.0), 0, 0}, 10.0);
    BoomParams quiet = b;
    quiet.angle_sigma_deg = 0;
    return must_build(straight_design(), quiet).evaluate(pose, &t, 10.0);
  }();
  double stated = 0, s2 = 0;
  constexpr int kDraws = 4000;
  for (int i = 0; i < kDraws; ++i) {
    BoomTrack t;
    t.take({{slew_at(9.92) + sigma * n01(rng), 0, 0}, 9.92});
    t.take({{slew_at(9.97) + sigma * n01(rng), 0, 0}, 9.97});
    const GuidanceOutput g = guide.evaluate(pose, &t, 10.0);
    ASSERT_TRUE(g.status & kGuidanceHeadValid);
    stated = g.head_std_x_m;
    s2 += std::pow(g.head_x_m - exact.head_x_m, 2);
  }
  // 4000 draws: the sample std within about 2.5 % (2 sigma) of the true one.
  const double spread = std::sqrt(s2 / kDraws);
  EXPECT_GT(spread / stated, 0.95);
  EXPECT_LT(spread / stated, 1.05);
}

TEST(GuidanceHead, AHeadThatCannotBePlacedAtThePosesTimeIsNotValid) {
  const Guide guide = must_build(straight_design(), boom());
  const FusedPose pose = valid_pose();
  // One reading 40 ms old: no rate, the boom may have moved.
  BoomTrack one = track({10 * kDeg, 0, 0}, 9.96);
  GuidanceOutput g = guide.evaluate(pose, &one, 10.0);
  EXPECT_TRUE(g.status & kGuidanceBoomNoRate);
  EXPECT_FALSE(g.status & kGuidanceHeadValid);
  // Two writes 2 ms apart (coalesced): no rate between them.
  one.take({{10.4 * kDeg, 0, 0}, 9.962});
  EXPECT_EQ(one.count, 1);
  EXPECT_FALSE(guide.evaluate(pose, &one, 10.0).status & kGuidanceHeadValid);
  // Readings out of step: 5 degree in 20 ms is no boom's rate.
  BoomTrack jump;
  jump.take({{5 * kDeg, 0, 0}, 9.94});
  jump.take({{10 * kDeg, 0, 0}, 9.96});
  g = guide.evaluate(pose, &jump, 10.0);
  EXPECT_TRUE(g.status & kGuidanceBoomNoRate);
  EXPECT_FALSE(g.status & kGuidanceHeadValid);
  // Carried past the slew stop (45 degree): it stands at the stop.
  BoomTrack stop;
  stop.take({{43 * kDeg, 0, 0}, 9.8});
  stop.take({{44.9 * kDeg, 0, 0}, 9.9});
  g = guide.evaluate(pose, &stop, 10.0);
  const Eigen::Vector3d at_stop = head_centre_B(boom(), {45 * kDeg, 0, 0}) + Eigen::Vector3d(0.1, 0, 0.2);
  EXPECT_NEAR(g.head_x_m, at_stop.x(), 1e-9);
  // A refused reading outside the travel: the last good one no longer holds.
  BoomTrack refused = track({10 * kDeg, 0, 0}, 10.0);
  refused.take({{}, 10.0, true});
  g = guide.evaluate(pose, &refused, 10.0);
  EXPECT_TRUE(g.status & kGuidanceBoomOutOfRange);
  EXPECT_FALSE(g.status & kGuidanceHeadValid);
  // The first good reading after a refused one has no rate: the refused one is no place to start.
  refused.take({{0.3 * kDeg, 0, 0.01}, 10.0 + 0.05});
  EXPECT_EQ(refused.count, 1);
  g = guide.evaluate(pose, &refused, 10.0 + 0.05 + 0.03);
  EXPECT_TRUE(g.status & kGuidanceBoomNoRate);
  EXPECT_FALSE(g.status & kGuidanceHeadValid);
  // Writes every 4 ms: each run of readings within 10 ms is one, and the rate spans two runs.
  BoomTrack fast;
  for (int i = 0; i <= 10; ++i) fast.take({{(5 + 0.04 * i) * kDeg, 0, 0}, 9.96 + 0.004 * i});
  EXPECT_EQ(fast.count, 2);
  EXPECT_GE(fast.newest.t_s - fast.previous.t_s, 0.01 - 1e-12);
  EXPECT_TRUE(guide.evaluate(pose, &fast, 10.0).status & kGuidanceHeadValid);
  // A reading stamped a little after `now` is fresh; 50 ms after is not.
  EXPECT_TRUE(guide.evaluate(pose, &one, 9.96 - 0.002).status & kGuidanceBoomNoRate);
  EXPECT_TRUE(guide.evaluate(pose, &one, 9.96 - 0.05).status & kGuidanceBoomStale);
}

TEST(GuidanceHead, AHeadBeyondTheDesignIsNotValid) {
  DesignParams d = straight_design();
  d.horizontal = {{ElementKind::kLine, 15, 0, 0, 0}};  // chainage 100..115, y -10..5
  const Guide guide = must_build(d, boom());
  FusedPose pose = valid_pose();  // the point at chainage 110, the head 7.5 m ahead: 117.5
  const BoomTrack now = track({0, 0, 0}, 10.0);
  const GuidanceOutput g = guide.evaluate(pose, &now, 10.0);
  EXPECT_TRUE(g.status & kGuidanceValid);
  EXPECT_TRUE(g.status & kGuidanceHeadBeyondDesign);
  EXPECT_FALSE(g.status & kGuidanceHeadValid);
}

// guidance.csv's rows carry as many fields as its header names, NaN where a figure is not known.
TEST(GuidanceHead, AGuidanceRowHasAFieldForEveryColumn) {
  const Guide guide = must_build(straight_design(), boom());
  const BoomTrack now = track({0, 0, 0}, 10.0);
  for (const GuidanceOutput& g : {guide.evaluate(valid_pose(), &now, 10.0), guide.evaluate(valid_pose(), nullptr, 10.0)}) {
    char row[1024];
    ASSERT_LT(format_guidance_row(row, sizeof row, 10.0, g), static_cast<int>(sizeof row));
    const std::string header = kGuidanceCsvHeader, text = row;
    EXPECT_EQ(std::count(text.begin(), text.end(), ','), std::count(header.begin(), header.end(), ',')) << text;
  }
}

TEST(GuidanceHead, NoDesignGivesTheHeadInTheTunnelFrameOnly) {
  DesignParams d;
  const Guide guide = must_build(d, boom());
  const BoomTrack reading = track({0, 0, 0}, 10.0);
  const GuidanceOutput g = guide.evaluate(valid_pose(), &reading, 10.0);
  EXPECT_FALSE(g.status & kGuidanceConfigured);
  EXPECT_TRUE(g.status & kGuidanceHeadValid);
  EXPECT_NEAR(g.head_y_m, 7.5, 1e-9);
  EXPECT_TRUE(std::isnan(g.head_chainage_m));
  EXPECT_TRUE(std::isnan(g.point.chainage_m));
}

}  // namespace
}  // namespace rhpos::fusion::guidance
