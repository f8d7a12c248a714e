#include "tools/simulator/lidar_sim.hpp"

#include <algorithm>
#include <cmath>

namespace rhpos::sim {

uint8_t reflectivity_of(Material m, double target_reflectivity, Random& rng) {
  double base = 40, spread = 15;
  switch (m) {
    case Material::kRock: base = 35; spread = 15; break;
    case Material::kMesh: base = 60; spread = 20; break;
    case Material::kBoltPlate: base = 90; spread = 20; break;
    case Material::kFloor: base = 45; spread = 10; break;
    case Material::kFace: base = 30; spread = 15; break;
    case Material::kDuct: base = 110; spread = 20; break;
    case Material::kCable: base = 15; spread = 5; break;
    case Material::kTarget: base = target_reflectivity; spread = 6; break;
    case Material::kWire: base = 50; spread = 10; break;
    case Material::kPerson: base = 70; spread = 40; break;  // reflective stripes on dark cloth
    case Material::kHelmet: base = 120; spread = 30; break;
    case Material::kLookAlike: base = 55; spread = 15; break;
    case Material::kMachine: base = 40; spread = 20; break;
    case Material::kNone: return 0;
  }
  return static_cast<uint8_t>(std::clamp(base + rng.uniform(-spread, spread), 1.0, 255.0));
}

UnitSimulator::UnitSimulator(const config::LidarUnit& unit, int unit_index, const Eigen::Isometry3d& T_B_L,
                             const World& world, const MachineBody& body, const Trajectory& trajectory,
                             const LidarNoise& noise, Random rng, double phase_deg, double rotation_hz)
    : unit_(unit),
      unit_index_(unit_index),
      T_B_L_(T_B_L),
      world_(world),
      body_(body),
      trajectory_(trajectory),
      noise_(noise),
      rng_(rng),
      phase_deg_(phase_deg),
      rotation_hz_(rotation_hz),
      profile_(lidar::timing_profile(unit.profile)) {
  for (int i = 0; i < lidar::kLasers; ++i) {
    elevation_deg_[i] = unit.elevation_deg.size() == lidar::kLasers ? unit.elevation_deg[i]
                                                                     : lidar::kStandardElevationDeg[i];
    sin_e_[i] = std::sin(elevation_deg_[i] * fusion::kDegToRad);
    cos_e_[i] = std::cos(elevation_deg_[i] * fusion::kDegToRad);
  }
  packet_interval_s_ = profile_.packet_interval_us() * 1e-6;
  const double step_rad = 2.0 * M_PI * rotation_hz_ * profile_.channel_step_us * 1e-6;
  sin_step_ = std::sin(step_rad);
  cos_step_ = std::cos(step_rad);
}

double UnitSimulator::azimuth_deg_at(double t_s) const {
  const double a = std::fmod(phase_deg_ + 360.0 * rotation_hz_ * t_s, 360.0);
  return a < 0 ? a + 360.0 : a;
}

double UnitSimulator::next_receive_time_s() const {
  return (static_cast<double>(packet_index_) + 1.0) * packet_interval_s_ + noise_.latency_s;
}

void UnitSimulator::next_packet(uint8_t payload[lidar::kPacketBytes], double device_clock_offset_s) {
  lidar::RawPacket packet;
  packet.return_mode = lidar::kReturnModeStrongest;
  const double t0 = static_cast<double>(packet_index_) * packet_interval_s_;
  const double device_s = std::fmod(t0 + device_clock_offset_s, 3600.0);
  packet.device_time_us = static_cast<uint32_t>(std::llround(device_s * 1e6)) % 3600000000u;
  const Eigen::Isometry3d& T_B_L = t0 >= knock_at_s_ ? T_B_L_knocked_ : T_B_L_;
  const Eigen::Matrix3d R_B_L = T_B_L.linear();
  const Eigen::Vector3d o_B = T_B_L.translation();
  for (int b = 0; b < lidar::kBlocksPerPacket; ++b) {
    lidar::RawBlock& block = packet.blocks[b];
    const double t_block = t0 + lidar::record_time_offset_us(profile_, b, 0, packet.return_mode) * 1e-6;
    double raw_az = std::fmod(azimuth_deg_at(t_block) - unit_.azimuth_offset_deg + 720.0, 360.0);
    block.azimuth_cdeg = static_cast<uint16_t>(std::lround(raw_az * 100.0) % lidar::kAzimuthCdegPerTurn);
    for (int f = 0; f < lidar::kFiringsPerBlock; ++f) {
      const int first_record = f * lidar::kLasers;
      const double t_fire = t0 + lidar::record_time_offset_us(profile_, b, first_record, packet.return_mode) * 1e-6;
      // The unit's true pose at this firing: motion during the sweep is in the cloud.
      const BodyPose pose = trajectory_.at(t_fire);
      bool blind = false;
      for (const auto& [a, b] : target_blind_s) blind = blind || (t_fire >= a && t_fire < b);
      const Eigen::Isometry3d T_T_L = pose.T_T_B * T_B_L;
      const Eigen::Matrix3d R_T_L = T_T_L.linear();
      const Eigen::Vector3d o_T = T_T_L.translation();
      // The lasers of one firing are a channel step apart in time: their azimuths advance by a constant
      // angle, so sin and cos follow by rotation from the first one.
      const double t_first_rec = t0 + lidar::record_time_offset_us(profile_, b, first_record, packet.return_mode) * 1e-6;
      const double w0 = azimuth_deg_at(t_first_rec) * fusion::kDegToRad;
      double sin_w = std::sin(w0), cos_w = std::cos(w0);
      for (int ch = 0; ch < lidar::kLasers; ++ch) {
        const int rec = first_record + ch;
        const double t_rec = t_first_rec + ch * profile_.channel_step_us * 1e-6;
        const double az = azimuth_deg_at(t_rec);
        if (ch > 0) {
          const double s = sin_w * cos_step_ + cos_w * sin_step_;
          cos_w = cos_w * cos_step_ - sin_w * sin_step_;
          sin_w = s;
        }
        const Eigen::Vector3d d_L(cos_e_[ch] * sin_w, cos_e_[ch] * cos_w, sin_e_[ch]);
        Hit hit = world_.cast(o_T, R_T_L * d_L, t_fire);
        const double self = body_.cast(o_B, R_B_L * d_L);
        if (self < hit.range_m) hit = {self, Material::kMachine, -1};
        if (blind && (hit.material == Material::kTarget || hit.material == Material::kWire)) hit = {};
        double range = hit.range_m;
        Material material = hit.material;
        const double u = rng_.uniform();
        if (u < noise_.dust_dropout) {
          range = kNever;
          material = Material::kNone;
        } else if (u < noise_.dust_dropout + noise_.dust_spurious) {
          const double r = rng_.uniform(noise_.min_range_m, noise_.dust_spurious_max_m);
          if (r < range) {
            range = r;
            material = Material::kNone;
          }
        }
        if (range < kNever) range += rng_.normal(noise_.range_noise_m);
        if (!(range >= noise_.min_range_m && range <= noise_.max_range_m)) range = 0;
        lidar::RawRecord& r = block.records[rec];
        if (range > 0) {
          const double raw = (range - unit_.distance_offset_m) / lidar::kDistanceUnitM;
          r.distance_2mm = static_cast<uint16_t>(std::clamp<long>(std::lround(raw), 1, 65535));
          r.reflectivity = material == Material::kNone ? static_cast<uint8_t>(rng_.uniform(3, 15))
                                                       : reflectivity_of(material, noise_.target_reflectivity, rng_);
          ++returns_;
        } else {
          r.distance_2mm = 0;
          r.reflectivity = 0;
        }
        if (capture)
          capture->push_back({t_rec, unit_index_, ch, az, elevation_deg_[ch], range,
                              range > 0 ? material : Material::kNone,
                              range > 0 && material != Material::kNone ? hit.object : -1});
      }
    }
  }
  lidar::encode_packet(packet, payload);
  ++packet_index_;
}

}  // namespace rhpos::sim
