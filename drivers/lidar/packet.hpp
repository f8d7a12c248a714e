#pragma once
/// The LiDAR data packet (GUL50 / GU family, Velodyne-compatible), formats.md.
///
/// Protocol notes for a maintainer:
/// - UDP payload 1206 bytes: 12 blocks of 100 bytes, then a uint32 LE device time stamp (us) at 1200,
///   the return mode byte at 1204 (0x37 strongest, 0x38 last, 0x39 dual) and a product id at 1205.
/// - A block: flag bytes FF EE, azimuth uint16 LE in 0.01 degree (0-35999), 32 records of
///   (distance uint16 LE in 2 mm, reflectivity uint8). Records 0-15 are firing sequence 0 of lasers
///   0-15, records 16-31 firing sequence 1 of the same lasers. Distance 0 means no return.
/// - Dual return: blocks come in pairs with the same azimuth (even block: last, odd block: strongest,
///   as on the VLP-16); both blocks of a pair were fired at the same time.
/// - The product id byte is not trustworthy (a VLP-16 capture says 0x21, the HDL-32 id); the timing
///   profile comes from configuration and is checked against the packet stream (decoder.hpp).

#include <array>
#include <cstddef>
#include <cstdint>

#include "config/config.hpp"

namespace rhpos::lidar {

constexpr size_t kPacketBytes = 1206;
constexpr int kBlocksPerPacket = 12;
constexpr int kBlockBytes = 100;
constexpr int kRecordsPerBlock = 32;
constexpr int kLasers = 16;
constexpr int kFiringsPerBlock = kRecordsPerBlock / kLasers;
constexpr uint8_t kFlagByte0 = 0xFF;
constexpr uint8_t kFlagByte1 = 0xEE;
constexpr uint16_t kAzimuthCdegPerTurn = 36000;
constexpr double kDistanceUnitM = 0.002;
constexpr size_t kDeviceTimeOffset = 1200;
constexpr size_t kReturnModeOffset = 1204;
constexpr size_t kProductIdOffset = 1205;

constexpr uint8_t kReturnModeStrongest = 0x37;
constexpr uint8_t kReturnModeLast = 0x38;
constexpr uint8_t kReturnModeDual = 0x39;

/// The standard elevation of each laser id, degree (formats.md).
constexpr std::array<double, kLasers> kStandardElevationDeg = {-15, 1, -13, 3, -11, 5, -9, 7,
                                                               -7,  9, -5, 11, -3, 13, -1, 15};

/// Firing timing of one unit model (formats.md table).
struct TimingProfile {
  const char* name;
  double firing_sequence_us;  ///< one firing of all 16 lasers, and the gap to the next
  double channel_step_us;     ///< between consecutive lasers of one firing
  /// Device-clock interval between two single-return packets: 12 blocks of 2 firing sequences.
  double packet_interval_us() const { return kBlocksPerPacket * kFiringsPerBlock * firing_sequence_us; }
  /// Azimuth step between consecutive blocks at `rotation_hz`, degree.
  double block_step_deg(double rotation_hz) const {
    return 360.0 * rotation_hz * kFiringsPerBlock * firing_sequence_us * 1e-6;
  }
};

/// vlp16: 55.296 us / 2.304 us (VLP-16 manual, ros-drivers velodyne rawdata.cc);
/// gu16: 51 us / 3 us (public GUJ120 driver timing model).
const TimingProfile& timing_profile(config::LidarProfile profile);
/// "gu16" or "vlp16"; returns false for any other name.
bool parse_profile_name(const char* name, config::LidarProfile& out);

struct RawRecord {
  uint16_t distance_2mm = 0;  ///< 0: no return
  uint8_t reflectivity = 0;
};

struct RawBlock {
  uint16_t azimuth_cdeg = 0;  ///< 0-35999
  std::array<RawRecord, kRecordsPerBlock> records{};
};

/// One data packet, fields as on the wire (no corrections applied).
struct RawPacket {
  std::array<RawBlock, kBlocksPerPacket> blocks{};
  uint32_t device_time_us = 0;
  uint8_t return_mode = kReturnModeStrongest;
  uint8_t product_id = 0x22;  ///< VLP-16 id; decoders ignore it
};

enum class PacketError : uint8_t {
  kNone,
  kWrongSize,           ///< payload is not 1206 bytes
  kBadFlag,             ///< a block does not start with FF EE
  kAzimuthOutOfRange,   ///< a block azimuth >= 36000
};

/// A short name of the error: "wrong payload size", ...
const char* to_string(PacketError e);

/// Checks a payload's size, flag bytes and block azimuths without copying it.
PacketError check_packet(const uint8_t* data, size_t size, int* bad_block = nullptr);

/// Read access to a checked payload in place (what the decoder's hot path uses).
struct PacketView {
  const uint8_t* data;
  uint16_t azimuth_cdeg(int block) const {
    const uint8_t* p = data + block * kBlockBytes + 2;
    return static_cast<uint16_t>(p[0] | (p[1] << 8));
  }
  const uint8_t* record(int block, int k) const { return data + block * kBlockBytes + 4 + 3 * k; }
  static uint16_t distance_2mm(const uint8_t* record) { return static_cast<uint16_t>(record[0] | (record[1] << 8)); }
  static uint8_t reflectivity(const uint8_t* record) { return record[2]; }
  uint32_t device_time_us() const {
    const uint8_t* t = data + kDeviceTimeOffset;
    return static_cast<uint32_t>(t[0]) | (static_cast<uint32_t>(t[1]) << 8) | (static_cast<uint32_t>(t[2]) << 16) |
           (static_cast<uint32_t>(t[3]) << 24);
  }
  uint8_t return_mode() const { return data[kReturnModeOffset]; }
};

/// Parses one UDP payload. On an error `out` is left partly filled and must not be used;
/// `bad_block` (if given) receives the index of the offending block for kBadFlag / kAzimuthOutOfRange.
PacketError parse_packet(const uint8_t* data, size_t size, RawPacket& out, int* bad_block = nullptr);

/// The inverse of parse_packet: writes the 1206-byte payload (azimuths are written as given).
void encode_packet(const RawPacket& packet, uint8_t out[kPacketBytes]);

/// Index of the firing time of block `block` in a packet (dual: the two blocks of a pair share one).
inline int firing_block_index(int block, uint8_t return_mode) {
  return return_mode == kReturnModeDual ? block / 2 : block;
}

/// Time of record `record` (0-31) of block `block` after the first record of the packet, us.
/// Dual-return packets hold 6 firing times of 2 blocks each.
double record_time_offset_us(const TimingProfile& profile, int block, int record, uint8_t return_mode);

/// Fraction of the block-to-block azimuth step at which record `record` (0-31) fired:
/// (channel * step + firing * sequence) / (2 * sequence).
double record_azimuth_fraction(const TimingProfile& profile, int record);

/// Interpolated azimuth of a record, 0.01 degree in [0, 36000):
/// block_azimuth + d_azimuth * record_azimuth_fraction, wrapped.
/// `d_azimuth_cdeg` is the step to the next block of a different firing time (>= 0 after unwrapping).
double record_azimuth_cdeg(const TimingProfile& profile, double block_azimuth_cdeg, double d_azimuth_cdeg,
                           int record);

/// Step from azimuth `from` to azimuth `to` going clockwise, 0.01 degree in [0, 36000).
inline int azimuth_step_cdeg(int from_cdeg, int to_cdeg) {
  int d = to_cdeg - from_cdeg;
  if (d < 0) d += kAzimuthCdegPerTurn;
  return d;
}

/// A point of the unit frame L (frames.md, formats.md): azimuth w clockwise from +Y seen from above,
/// elevation e up from the XY plane.
struct UnitFramePoint {
  double x_m, y_m, z_m;
};
/// x = r cos e sin w, y = r cos e cos w, z = r sin e.
UnitFramePoint unit_frame_point(double range_m, double elevation_deg, double azimuth_deg);

}  // namespace rhpos::lidar
