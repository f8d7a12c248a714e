#pragma once
// A rotating unit seen from its packets: consecutive data packets of a given profile and rate,
// every record at a range that depends on laser and azimuth (so tests can predict each point).

#include <cmath>
#include <cstdint>
#include <vector>

#include "drivers/lidar/packet.hpp"

namespace rhpos::lidar::testing {

struct SyntheticStream {
  TimingProfile profile;
  double rotation_hz = 10.0;
  double azimuth_cdeg = 0;     ///< of the next packet's first block
  double device_us = 1000000;  ///< of the next packet
  double host_s = 100.0;
  double latency_s = 0.0002;   ///< receive time after the packet's last firing
  uint8_t return_mode = kReturnModeStrongest;

  static double range_m(int laser, double azimuth_cdeg) { return 5.0 + 0.25 * laser + azimuth_cdeg * 1e-5; }
  double block_step_cdeg() const { return rotation_hz * 36000.0 * kFiringsPerBlock * profile.firing_sequence_us * 1e-6; }
  double packet_interval_us() const {
    return profile.packet_interval_us() * (return_mode == kReturnModeDual ? 0.5 : 1.0);
  }

  /// The next packet; `t_recv_s` is its receive time on the host clock.
  std::vector<uint8_t> next(double& t_recv_s) {
    RawPacket p;
    p.return_mode = return_mode;
    p.device_time_us = static_cast<uint32_t>(std::llround(device_us) % (3600LL * 1000000LL));
    const bool dual = return_mode == kReturnModeDual;
    for (int b = 0; b < kBlocksPerPacket; ++b) {
      const int firing = dual ? b / 2 : b;
      const double az = std::fmod(azimuth_cdeg + firing * block_step_cdeg(), 36000.0);
      p.blocks[b].azimuth_cdeg = static_cast<uint16_t>(std::lround(az) % 36000);
      for (int k = 0; k < kRecordsPerBlock; ++k) {
        double r = range_m(k % kLasers, az);
        if (dual && b % 2 == 0) r += 1.0;  // last return: 1 m behind the strongest
        p.blocks[b].records[k].distance_2mm = static_cast<uint16_t>(std::lround(r / kDistanceUnitM));
        p.blocks[b].records[k].reflectivity = static_cast<uint8_t>(k);
      }
    }
    const int firings = dual ? kBlocksPerPacket / 2 : kBlocksPerPacket;
    azimuth_cdeg = std::fmod(azimuth_cdeg + firings * block_step_cdeg(), 36000.0);
    const double interval_us = packet_interval_us();
    t_recv_s = host_s + interval_us * 1e-6 + latency_s;
    host_s += interval_us * 1e-6;
    device_us += interval_us;
    std::vector<uint8_t> wire(kPacketBytes);
    encode_packet(p, wire.data());
    return wire;
  }
};

}  // namespace rhpos::lidar::testing
