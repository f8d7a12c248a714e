#pragma once
/// One simulated 16-line unit: spins at its own phase, fires each laser on the configured timing
/// profile (drivers/lidar/packet.hpp), casts every ray from the unit's true pose at that instant and
/// writes Velodyne-compatible data packets. Single return (strongest).

#include <array>
#include <cstdint>
#include <utility>
#include <vector>

#include "config/config.hpp"
#include "drivers/lidar/packet.hpp"
#include "tools/simulator/random.hpp"
#include "tools/simulator/trajectory.hpp"
#include "tools/simulator/world.hpp"

namespace rhpos::sim {

struct LidarNoise {
  double range_noise_m = 0.02;
  double max_range_m = 50;
  double min_range_m = 0.3;
  double dust_dropout = 0.02;
  double dust_spurious = 0.002;
  double dust_spurious_max_m = 2.5;
  double target_reflectivity = 20;
  double latency_s = 0.0003;
};

/// What was cast for one record, for tests and inspection (kept only when asked for).
struct CastRecord {
  double t_s = 0;            ///< firing time (simulation clock, t = 0 at the run's start)
  int unit = 0;
  int laser = 0;
  double azimuth_deg = 0;    ///< true azimuth of the ray in the unit frame
  double elevation_deg = 0;
  double range_m = 0;        ///< the range the unit measured (noise and dust included), 0: no return
  Material material = Material::kNone;
  int object = -1;
};

class UnitSimulator {
 public:
  /// `T_B_L` is the unit's true mounting; `phase_deg` its azimuth at t = 0; `rotation_hz` its rate.
  UnitSimulator(const config::LidarUnit& unit, int unit_index, const Eigen::Isometry3d& T_B_L, const World& world,
                const MachineBody& body, const Trajectory& trajectory, const LidarNoise& noise, Random rng,
                double phase_deg, double rotation_hz);

  /// Receive time of the next packet on the simulation clock (after its last firing, plus latency).
  double next_receive_time_s() const;
  /// Builds the next packet. `device_clock_offset_s` is added to the firing time for the device time
  /// stamp (microseconds past the hour).
  void next_packet(uint8_t payload[lidar::kPacketBytes], double device_clock_offset_s);

  uint64_t packets() const { return packet_index_; }
  uint64_t returns() const { return returns_; }
  const config::LidarUnit& unit() const { return unit_; }
  /// When set, every record's cast is appended here.
  std::vector<CastRecord>* capture = nullptr;
  /// Intervals [start, end) in which this unit sees nothing of any target: rays that would hit a target
  /// or its wire return nothing (a cover or mud on the window toward the target); dust still acts.
  std::vector<std::pair<double, double>> target_blind_s;
  /// From `at_s` on, the unit sits at `T_B_L_after` instead (a rock knocked it); its configured
  /// extrinsics stay what they were.
  void knock(double at_s, const Eigen::Isometry3d& T_B_L_after) {
    knock_at_s_ = at_s;
    T_B_L_knocked_ = T_B_L_after;
  }

 private:
  double azimuth_deg_at(double t_s) const;

  config::LidarUnit unit_;
  int unit_index_;
  Eigen::Isometry3d T_B_L_;
  double knock_at_s_ = 1e300;
  Eigen::Isometry3d T_B_L_knocked_ = Eigen::Isometry3d::Identity();
  const World& world_;
  const MachineBody& body_;
  const Trajectory& trajectory_;
  LidarNoise noise_;
  Random rng_;
  double phase_deg_, rotation_hz_;
  const lidar::TimingProfile& profile_;
  std::array<double, lidar::kLasers> elevation_deg_{};
  std::array<double, lidar::kLasers> sin_e_{}, cos_e_{};
  double packet_interval_s_;
  double sin_step_ = 0, cos_step_ = 1;  ///< azimuth advance between two lasers of one firing
  uint64_t packet_index_ = 0;
  uint64_t returns_ = 0;
};

/// Reflectivity byte of a material (dust-covered: the target is as dull as the rock).
uint8_t reflectivity_of(Material m, double target_reflectivity, Random& rng);

}  // namespace rhpos::sim
