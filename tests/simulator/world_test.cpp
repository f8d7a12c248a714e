// The ray caster, the rings-on-target closed form against the simulated units, truth.csv.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "drivers/lidar/packet.hpp"
#include "fusion/frames.hpp"
#include "tools/simulator/lidar_sim.hpp"
#include "tools/simulator/target_geometry.hpp"
#include "tools/simulator/trajectory.hpp"
#include "tools/simulator/truth.hpp"
#include "tools/simulator/world.hpp"

namespace rhpos::sim {
namespace {

TEST(RayCast, HitsTheSphereAtTheKnownRange) {
  World w(TunnelShape{}, 7);
  w.add_target({0, 0, 0}, 0.15, 1, -kNever, kNever);
  // From 5 m along +Y, straight at the centre: the near surface is 5 - 0.15 away.
  const Hit h = w.cast({0, 5, 0}, {0, -1, 0}, 0.0);
  EXPECT_EQ(h.material, Material::kTarget);
  EXPECT_EQ(h.object, 0);
  EXPECT_NEAR(h.range_m, 4.85, 1e-9);
  // Off-centre by 0.09 m: chord geometry gives 5 - sqrt(0.15^2 - 0.09^2) = 4.88.
  const Hit off = w.cast({0.09, 5, 0}, {0, -1, 0}, 0.0);
  EXPECT_EQ(off.material, Material::kTarget);
  EXPECT_NEAR(off.range_m, 5.0 - 0.12, 1e-9);
  // A slanted ray from a unit-like place, aimed at the centre.
  const Eigen::Vector3d o(0.8, 6.2, -1.25);
  const Eigen::Vector3d d = (-o).normalized();
  EXPECT_NEAR(w.cast(o, d, 0.0).range_m, o.norm() - 0.15, 1e-9);
  // Past the sphere's edge the ray goes on to the tunnel.
  const Hit miss = w.cast({0.16, 5, 0}, {0, -1, 0}, 0.0);
  EXPECT_NE(miss.material, Material::kTarget);
}

TEST(RayCast, TargetTakenDownIsGone) {
  World w(TunnelShape{}, 7);
  w.add_target({0, 0, 0}, 0.15, 1, -kNever, 10.0);
  EXPECT_EQ(w.cast({0, 5, 0}, {0, -1, 0}, 9.9).material, Material::kTarget);
  EXPECT_NE(w.cast({0, 5, 0}, {0, -1, 0}, 10.0).material, Material::kTarget);
}

TEST(RayCast, TunnelSurfacesWithRelief) {
  TunnelShape shape;
  World w(shape, 3);
  // Straight down to the flat floor.
  const Hit floor = w.cast({0.3, 4, -1}, {0, 0, -1}, 0);
  EXPECT_EQ(floor.material, Material::kFloor);
  EXPECT_NEAR(floor.range_m, -1 - shape.floor_z(), 1e-9);
  // Straight at the right wall: the surface is at most bolt_proud in front of and relief + 1 cm behind the plane.
  for (double y = 0.03; y < 3; y += 0.137) {
    const Hit h = w.cast({0, y, -1.0}, {1, 0, 0}, 0);
    EXPECT_GE(h.range_m, shape.wall_x() - shape.bolt_proud_m - 1e-9);
    EXPECT_LE(h.range_m, shape.wall_x() + 0.01 + shape.relief_m + 1e-9);
  }
  // The roof is rough: not every ray sees the same depth.
  double lo = 1e9, hi = -1e9;
  for (double x = -1.9; x < 1.9; x += 0.0173) {
    const double r = w.cast({x, 2.33, -1}, {0, 0, 1}, 0).range_m;
    lo = std::min(lo, r);
    hi = std::max(hi, r);
  }
  EXPECT_GT(hi - lo, 0.01);
}

TEST(RayCast, BoxesAndCylinders) {
  const MachineBody body = MachineBody::ebz200s();
  // Straight down from the centre unit onto the roof plate (top at z = 0.85).
  EXPECT_NEAR(body.cast({0, -3.1, 1.05}, {0, 0, -1}), 0.2, 1e-9);
  EXPECT_EQ(body.cast({0, -3.1, 1.05}, {0, 0, 1}), kNever);
  World w(TunnelShape{}, 1);
  w.axial_cylinders.push_back({2.0, 0.0, 0.4, Material::kDuct});
  const Hit duct = w.cast({0, 3, 0}, {1, 0, 0}, 0);
  EXPECT_EQ(duct.material, Material::kDuct);
  EXPECT_NEAR(duct.range_m, 1.6, 1e-9);
}

/// One static unit looking at the target from a distance; all the dust and noise off.
struct StaticUnit {
  World world{TunnelShape{}, 5};
  MachineBody body;  // empty: no self-returns
  std::shared_ptr<Trajectory> trajectory;
  config::LidarUnit unit;
  Eigen::Isometry3d T_B_L = Eigen::Isometry3d::Identity();

  StaticUnit(double body_y_m, double pitch_deg, config::LidarProfile profile) {
    world.add_target({0, 0, 0}, 0.15, 1, -kNever, kNever);
    const FloorPose pose{0, body_y_m, 0, 0, 0};
    trajectory = std::make_shared<Trajectory>(std::make_shared<KeyframePath>(std::vector<KeyframePath::Key>{{0, pose}}),
                                              ContactGeometry{}, Vibration{}, world.shape().floor_z());
    unit.name = std::string(1, 'u');
    unit.profile = profile;
    T_B_L = fusion::T_B_S_from_extrinsics({0, -3.0, 1.0}, {180, pitch_deg, 0});
  }
};

TEST(RayCast, ArchedRoofIsTheCircularSegment) {
  TunnelShape shape;
  shape.width_m = 5.0;
  shape.height_m = 3.6;
  shape.roof_above_target_m = 0.45;
  shape.arch_rise_m = 0.6;
  shape.mesh = false;
  shape.bolts = false;
  shape.relief_m = 0;  // the rock then lies exactly 1 cm behind the arch's surface, along its normal
  shape.face_y_m = 1e4;  // every upward ray meets the roof
  shape.back_y_m = -1e4;
  World w(shape, 5);
  // The circle through the wall tops and the crown: R = (2.5^2 + 0.6^2) / 1.2, centre R below the crown.
  const double R = (2.5 * 2.5 + 0.6 * 0.6) / 1.2, zc = 0.45 - R;
  EXPECT_NEAR(shape.arch_radius_m(), R, 1e-12);
  EXPECT_NEAR(shape.roof_z_at(0), 0.45, 1e-12);
  EXPECT_NEAR(shape.roof_z_at(2.5), shape.wall_top_z(), 1e-12);
  EXPECT_NEAR(shape.wall_top_z(), 0.45 - 0.6, 1e-12);
  auto expected = [&](const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
    // Far root of |(x, z - zc)| = R along the ray, plus the 1 cm rock depth over the incidence cosine.
    const double a = d.x() * d.x() + d.z() * d.z(), b = o.x() * d.x() + (o.z() - zc) * d.z();
    const double c = o.x() * o.x() + (o.z() - zc) * (o.z() - zc) - R * R;
    const double t = (-b + std::sqrt(b * b - a * c)) / a;
    const Eigen::Vector3d p = o + t * d;
    const double cos_incidence = std::abs(d.dot(Eigen::Vector3d(p.x(), 0, p.z() - zc) / R));
    return t + 0.01 / std::max(cos_incidence, 0.1);
  };
  // Straight up across the tunnel: the roof is lower toward the walls.
  for (double x = -2.45; x <= 2.45; x += 0.173) {
    const Eigen::Vector3d o(x, 3.3, -1.0), d(0, 0, 1);
    const Hit h = w.cast(o, d, 0);
    EXPECT_EQ(h.material, Material::kRock) << x;
    EXPECT_NEAR(h.range_m, expected(o, d), 1e-9) << x;
    EXPECT_NEAR(h.range_m - 0.01 / ((shape.roof_z_at(x) - zc) / R), shape.roof_z_at(x) + 1.0, 1e-9) << x;
  }
  // Sideways above the spring line: the arch, short of the wall; below it: the wall plane.
  const Eigen::Vector3d high(0, 2.0, 0.0), low(0, 2.0, -1.0), right(1, 0, 0);
  EXPECT_NEAR(w.cast(high, right, 0).range_m, expected(high, right), 1e-9);
  EXPECT_LT(w.cast(high, right, 0).range_m, 2.5);
  EXPECT_NEAR(w.cast(low, right, 0).range_m, 2.5 + 0.01, 1e-9);  // meshed wall height: rock 1 cm behind
  // Slanted rays from a unit-like place, up, back and sideways: on the circle, or the floor or open back.
  int on_arch = 0;
  for (double az = 0; az < 2 * M_PI; az += 0.31)
    for (double el = 0.05; el < 1.5; el += 0.17) {
      const Eigen::Vector3d o(0.7, 5.0, -1.3);
      const Eigen::Vector3d d(std::cos(el) * std::sin(az), std::cos(el) * std::cos(az), std::sin(el));
      const Hit h = w.cast(o, d, 0);
      const Eigen::Vector3d p = o + (h.range_m < kNever ? h.range_m : 0) * d;
      if (h.range_m < kNever && p.z() > shape.wall_top_z() + 0.02) {
        ++on_arch;
        EXPECT_NEAR(h.range_m, expected(o, d), 1e-9) << az << " " << el;
      }
    }
  EXPECT_GT(on_arch, 50);
  // A flat roof is unchanged: straight up hits z = roof_above_target.
  TunnelShape flat = shape;
  flat.arch_rise_m = 0;
  EXPECT_NEAR(World(flat, 5).cast({2.0, 3.3, -1.0}, {0, 0, 1}, 0).range_m, 1.45 + 0.01, 1e-9);
}

TEST(RingsOnTarget, SimulatedRevolutionsMatchTheClosedForm) {
  LidarNoise quiet;
  quiet.range_noise_m = 0;
  quiet.dust_dropout = 0;
  quiet.dust_spurious = 0;
  int compared = 0;
  for (auto profile : {config::LidarProfile::kGu16, config::LidarProfile::kVlp16}) {
    for (double body_y : {6.5, 7.7, 9.0, 10.4, 12.0, 14.5}) {
      for (double pitch : {9.333, 10.0, 10.667}) {
        StaticUnit s(body_y, pitch, profile);
        std::vector<CastRecord> cast;
        UnitSimulator sim(s.unit, 0, s.T_B_L, s.world, s.body, *s.trajectory, quiet, Random(3), 123.4, 10.0);
        sim.capture = &cast;
        uint8_t payload[lidar::kPacketBytes];
        while (sim.next_receive_time_s() < 0.1) sim.next_packet(payload, 0);  // one revolution
        const Eigen::Isometry3d T_T_L = s.trajectory->at(0).T_T_B * s.T_B_L;
        const Eigen::Vector3d c_L = T_T_L.inverse() * Eigen::Vector3d::Zero();
        std::array<double, 16> elevation{};
        for (int k = 0; k < 16; ++k) elevation[k] = lidar::kStandardElevationDeg[k];
        const auto& prof = lidar::timing_profile(profile);
        const double step = 360.0 * 10.0 * prof.firing_sequence_us * 1e-6;
        const TargetCoverage cov = expected_coverage(c_L, 0.15, elevation, step);
        std::array<int, 16> hits{};
        for (const auto& r : cast)
          if (r.material == Material::kTarget) ++hits[r.laser];
        const double alpha = std::asin(0.15 / c_L.norm()) * fusion::kRadToDeg;
        const double ec = std::asin(c_L.z() / c_L.norm()) * fusion::kRadToDeg;
        for (int k = 0; k < 16; ++k) {
          // A laser within a hair of the sphere's rim may or may not catch it between two firings.
          if (std::abs(std::abs(elevation[k] - ec) - alpha) < 0.02) continue;
          if (cov.half_width_deg[k] > 0 && cov.half_width_deg[k] < step) continue;
          const double expected = 2 * cov.half_width_deg[k] / step;
          EXPECT_NEAR(hits[k], expected, 1.0) << "laser " << k << " at " << c_L.norm() << " m";
          EXPECT_EQ(hits[k] > 0, cov.half_width_deg[k] > 0) << "laser " << k << " at " << c_L.norm() << " m";
          ++compared;
        }
      }
    }
  }
  EXPECT_GT(compared, 500);
}

TEST(RingsOnTarget, ClosedFormAtTheRigsDesignDistances) {
  std::array<double, 16> e{};
  for (int k = 0; k < 16; ++k) e[k] = lidar::kStandardElevationDeg[k];
  // A target straight ahead at elevation 0: alpha = asin(0.15 / d). At 4 m (2.15 deg) the lasers at
  // -1 and +1 hit; at 9 m (0.95 deg) one laser sits 1 deg away: none.
  EXPECT_EQ(expected_coverage({0, 4, 0}, 0.15, e, 0.2).rings, 2);
  EXPECT_EQ(expected_coverage({0, 9, 0}, 0.15, e, 0.2).rings, 0);
  // At elevation 1 deg the +1 laser passes through the centre: W = alpha, 2 alpha / step points.
  const double d = 8.0, alpha = std::asin(0.15 / d) * fusion::kRadToDeg;
  const Eigen::Vector3d c(0, d * std::cos(1 * fusion::kDegToRad), d * std::sin(1 * fusion::kDegToRad));
  const TargetCoverage cov = expected_coverage(c, 0.15, e, 0.2);
  EXPECT_EQ(cov.rings, 1);
  EXPECT_NEAR(cov.half_width_deg[1], alpha / std::cos(1 * fusion::kDegToRad), 1e-3);
}

TEST(Truth, ReadsInterpolatesAndRejects) {
  const auto path = std::filesystem::temp_directory_path() / "rhpos_truth_test.csv";
  {
    std::ofstream out(path);
    out << kTruthHeader << "\n";
    out << format_truth_row({10.0, 1, 2, 3, 179, 0, 0}) << "\n";
    out << format_truth_row({10.1, 2, 4, 3, -179, 1, 0}) << "\n";
  }
  TruthTrack t;
  std::string error;
  ASSERT_TRUE(t.load(path.string(), error)) << error;
  TruthRow r;
  ASSERT_TRUE(t.at(10.05, r));
  EXPECT_NEAR(r.x_m, 1.5, 1e-9);
  EXPECT_NEAR(r.y_m, 3.0, 1e-9);
  EXPECT_NEAR(std::abs(r.yaw_deg), 180.0, 1e-9);  // the short way round
  EXPECT_NEAR(r.pitch_deg, 0.5, 1e-9);
  EXPECT_FALSE(t.at(10.2, r));
  {
    std::ofstream out(path);
    out << kTruthHeader << "\n1,2,3\n";
  }
  EXPECT_FALSE(t.load(path.string(), error));
  EXPECT_NE(error.find(":2:"), std::string::npos) << error;
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace rhpos::sim
