#pragma once
/// CAN frames of the published pose and guidance (docs/can.md, docs/rhpos.dbc). Pure: no sockets.
///
/// Every cycle sends seven classic 8-byte frames at ids base_id + 0..6 and, when guidance is
/// configured, five more at base_id + 7..11. Signals are little-endian (Intel, DBC "@1"); bytes 0-5
/// carry the payload, byte 6 the alive counter (the same in all frames of a cycle, +1 per cycle,
/// wrapping at 255) and byte 7 a CRC-8 SAE J1850 (polynomial 0x1D,
/// initial value 0xFF, final XOR 0xFF, not reflected) over the frame id's low byte, its high byte and
/// data bytes 0-6. A value that does not fit saturates; NaN is sent as the most negative value of a
/// signed signal (the maximum of an unsigned one).

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>

#include "fusion/guidance/guide.hpp"
#include "fusion/pose.hpp"

namespace rhpos::can {

struct Frame {
  uint32_t id = 0;   ///< 11-bit standard id
  uint8_t len = 8;   ///< data bytes
  bool fd = false;   ///< send as a CAN FD frame (bit-rate switch)
  std::array<uint8_t, 8> data{};
};

/// Frame ids relative to the configured base id.
enum FrameOffset : uint32_t {
  kPosition = 0,       ///< X, Y: int24 1 mm
  kAttitude = 1,       ///< Yaw, Pitch, Roll: int16 0.01 deg
  kHeightStatus = 2,   ///< Z: int24 1 mm; status bits 24-30; TargetId: uint16
  kVelocity = 3,       ///< Vx, Vy, Vz: int16 1 mm/s
  kStdDev = 4,         ///< StdX, StdY, StdZ: uint16 1 mm
  kInfo = 5,           ///< Heartbeat: uint32 (pose sequence); FixAge: uint16 10 ms (65535: no fix)
  kRigHealth = 6,      ///< UnitsMoved, TargetsDisturbed: uint16 masks; status bits 8-15
  kFrameCount = 7,
};

using Cycle = std::array<Frame, kFrameCount>;

/// Guidance frame ids relative to the base id, after the pose's seven; sent only when guidance is
/// configured. Lengths in 1 mm, angles in 0.001 deg.
enum GuidanceFrameOffset : uint32_t {
  kGuidance = 7,          ///< Chainage: int32; LateralOffset: int16
  kGuidanceAngles = 8,    ///< VerticalOffset, HeadingDeviation, PitchDeviation: int16
  kGuidanceStatus = 9,    ///< guidance status bits 0-7; PredictedLateral, PredictedVertical: int16; StdOffset: uint8 2 mm
  kHead = 10,             ///< HeadLateral, HeadVertical, HeadProfileDistance (positive: overbreak): int16
  kHeadChainage = 11,     ///< HeadChainage: int32; HeadStd: uint16
  kGuidanceFrameCount = 5,
};

/// Index k holds the frame at base_id + kFrameCount + k.
using GuidanceCycle = std::array<Frame, kGuidanceFrameCount>;

/// Frames per cycle with guidance: base_id + 0 .. base_id + 11.
inline constexpr uint32_t kFrameCountWithGuidance = static_cast<uint32_t>(kFrameCount) + kGuidanceFrameCount;

/// Where the frame at `offset` sits in a GuidanceCycle.
constexpr size_t guidance_index(GuidanceFrameOffset offset) { return static_cast<size_t>(offset) - kFrameCount; }

/// CRC-8 SAE J1850: poly 0x1D, init 0xFF, xorout 0xFF; check value of "123456789" is 0x4B.
uint8_t crc8_j1850(const uint8_t* data, size_t length);

/// The CRC byte of a frame: over id low, id high, data[0..6].
uint8_t frame_crc(uint32_t id, const std::array<uint8_t, 8>& data);

/// The seven frames of one cycle.
Cycle encode_cycle(const fusion::FusedPose& pose, uint32_t base_id, uint8_t alive, bool fd = false);

/// The pose fields as a receiver reads them back (scaled), for tests and for `rhpos` tools.
struct DecodedCycle {
  double x_m = 0, y_m = 0, z_m = 0;
  double yaw_deg = 0, pitch_deg = 0, roll_deg = 0;
  double vx_mps = 0, vy_mps = 0, vz_mps = 0;
  double std_x_m = 0, std_y_m = 0, std_z_m = 0;
  uint32_t status = 0;  ///< bits 0-7 from RHPOS_HeightStatus, 8-15 from RHPOS_RigHealth
  int target_id = 0;
  uint32_t units_moved = 0, targets_disturbed = 0;
  uint32_t heartbeat = 0;
  double fix_age_s = -1;
  uint8_t alive = 0;
};

/// Decodes a cycle; nullopt when a frame's id, length, CRC or alive counter disagrees.
std::optional<DecodedCycle> decode_cycle(const Cycle& frames, uint32_t base_id);

/// The five guidance frames of one cycle; `alive` is the one of the cycle's pose frames.
GuidanceCycle encode_guidance_cycle(const fusion::guidance::GuidanceOutput& guidance, uint32_t base_id, uint8_t alive,
                                    bool fd = false);

/// The guidance signals as a receiver reads them back (scaled), for tests and for `rhpos` tools.
/// NaN where the raw value is the invalid code: the most negative of a signed signal, the maximum
/// of a std (which a std that large also saturates to).
struct DecodedGuidance {
  uint32_t status = 0;  ///< fusion::guidance::GuidanceStatusBits 0-7
  double chainage_m = 0, lateral_offset_m = 0, vertical_offset_m = 0;
  double heading_deviation_deg = 0, pitch_deviation_deg = 0;
  double predicted_lateral_offset_m = 0, predicted_vertical_offset_m = 0;
  double std_offset_m = 0;  ///< the larger known of the lateral and vertical std, 2 mm steps, up to 0.508 m
  double head_lateral_m = 0, head_vertical_m = 0, head_profile_distance_m = 0, head_chainage_m = 0;
  double head_std_m = 0;    ///< the largest known of the head's lateral, vertical and profile-distance std
  uint8_t alive = 0;
};

/// Decodes the guidance frames; nullopt when a frame's id, length, CRC or alive counter disagrees.
std::optional<DecodedGuidance> decode_guidance_cycle(const GuidanceCycle& frames, uint32_t base_id);

}  // namespace rhpos::can
