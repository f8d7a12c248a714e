#pragma once
/// The Modbus register map of the published pose (docs/modbus.md, docs/modbus-registers.csv).
/// Pure: turns one FusedPose into the register image a single read is answered from, and validates
/// what a controller writes. Addresses are 0-based protocol addresses (PLC "40001" is address 0).
///
/// 32-bit values (int32, uint32, float32) span two registers; `FloatWordOrder` picks which word comes
/// first and applies to every 32-bit value. Within a register the bytes are big-endian (Modbus).

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "config/config.hpp"
#include "fusion/guidance/guide.hpp"
#include "fusion/pose.hpp"

namespace rhpos::modbus {

/// Read block: served identically as holding registers (FC 03) and input registers (FC 04).
namespace reg {
constexpr int kXmm = 0;            ///< int32 mm
constexpr int kYmm = 2;            ///< int32 mm
constexpr int kZmm = 4;            ///< int32 mm
constexpr int kYawCdeg = 6;        ///< int16 0.01 deg
constexpr int kPitchCdeg = 7;      ///< int16 0.01 deg
constexpr int kRollCdeg = 8;       ///< int16 0.01 deg
constexpr int kVxMmps = 9;         ///< int16 mm/s
constexpr int kVyMmps = 10;        ///< int16 mm/s
constexpr int kVzMmps = 11;        ///< int16 mm/s
constexpr int kStdXmm = 12;        ///< uint16 mm
constexpr int kStdYmm = 13;        ///< uint16 mm
constexpr int kStdZmm = 14;        ///< uint16 mm
constexpr int kStatus = 15;        ///< uint16 bits 0-6 PoseStatusBits, bits 8-15 target id (255: see kTargetId)
constexpr int kFixAgeMs = 16;      ///< uint32 ms, 0xFFFFFFFF: no fix yet
constexpr int kHeartbeat = 18;     ///< uint32, +1 per published pose
constexpr int kTargetId = 20;      ///< uint16 surveyed target id
constexpr int kUnitsMoved = 21;    ///< uint16 bit u: LiDAR unit u flagged moved (left out of the fixes)
constexpr int kTargetsDisturbed = 22;  ///< uint16 bit k: survey target k flagged disturbed
constexpr int kXm = 32;            ///< float32 m (then y, z at 34, 36)
constexpr int kYawDeg = 38;        ///< float32 deg (then pitch, roll at 40, 42)
constexpr int kVxMps = 44;         ///< float32 m/s (then vy, vz at 46, 48)
constexpr int kStdXm = 50;         ///< float32 m (then std y, std z at 52, 54)
constexpr int kFixAgeS = 56;       ///< float32 s, -1: no fix yet
constexpr int kTestFloat = 60;     ///< float32 always kTestFloatValue
constexpr int kTestInt32 = 62;     ///< int32 always kTestInt32Value
constexpr int kMapVersion = 64;    ///< uint16 kMapVersionValue
constexpr int kWordOrder = 65;     ///< uint16 0: ABCD (high word first), 1: CDAB
constexpr int kReadCount = 66;     ///< registers 0..65; reserved ones read 0

/// Command block (holding registers only): read back, written by the controller.
constexpr int kSelectTarget = 100;   ///< uint16 target id to use; 0: automatic
constexpr int kReinitialise = 101;   ///< uint16 write 1 to re-initialise the filter; reads 0
constexpr int kCommandCount = 102;   ///< uint16 accepted commands, wraps; read only
constexpr int kAcknowledgeTargets = 103;  ///< uint16 write 1: a disturbed target was seen to; reads 0
constexpr int kCommandFirst = 100;
/// Boom block (holding registers only), written by the cutting controller as one write of all
/// three (FC 16 or 23 at 110, count 3): the boom's angles and stroke as the machine reads them.
constexpr int kBoomSlewCdeg = 110;   ///< int16 0.01 deg, positive swinging the head right
constexpr int kBoomLiftCdeg = 111;   ///< int16 0.01 deg, positive raising it
constexpr int kBoomStrokeMm = 112;   ///< uint16 mm of telescopic stroke
constexpr int kWritableEnd = 113;    ///< writes go to [kCommandFirst, kWritableEnd) but kCommandCount and 104..109
constexpr int kHoldingCount = 113;   ///< holding registers 0..112 (reserved ones read 0)

/// Guidance block (docs/guidance.md), served identically as holding and input registers; a read
/// lies wholly in it or wholly in the pose's block. Lengths int32 mm, angles int16 0.001 deg,
/// stds uint16 mm or 0.001 deg; a figure not known reads the invalid value.
constexpr int kGuidanceFirst = 200;
constexpr int kGuidanceStatus = 200;       ///< uint16 GuidanceStatusBits
constexpr int kBoomAgeMs = 201;            ///< uint16 ms, 65535: none or older
constexpr int kGuidanceSequence = 202;     ///< uint32, the pose's heartbeat it was computed on
constexpr int kChainageMm = 204;           ///< int32 mm (then lateral, vertical offset at 206, 208)
constexpr int kHeadingDevMdeg = 210;       ///< int16 0.001 deg (then the pitch deviation at 211)
constexpr int kPredLateralMm = 212;        ///< int32 mm (then the predicted vertical offset at 214)
constexpr int kStdChainageMm = 216;        ///< uint16 mm: chainage, lateral, vertical at 216..218
constexpr int kStdHeadingDevMdeg = 219;    ///< uint16 0.001 deg: heading, pitch deviation at 219, 220
constexpr int kStdPredLateralMm = 221;     ///< uint16 mm: predicted lateral, vertical at 221, 222
constexpr int kHeadXmm = 224;              ///< int32 mm: the head's centre in T, x, y, z at 224..229
constexpr int kHeadChainageMm = 230;       ///< int32 mm: its chainage, lateral, vertical offset at 230..235
constexpr int kHeadProfileMm = 236;        ///< int32 mm: its edge from the design profile, positive overbreak
constexpr int kStdHeadXmm = 238;           ///< uint16 mm: head x, y, z at 238..240
constexpr int kStdHeadLateralMm = 241;     ///< uint16 mm: head lateral, vertical, profile distance, chainage at 241..244
constexpr int kGuidanceEnd = 245;          ///< registers 200..244
constexpr int kGuidanceCount = kGuidanceEnd - kGuidanceFirst;
}  // namespace reg

constexpr float kTestFloatValue = 123.456f;
constexpr int32_t kTestInt32Value = 0x01020304;
constexpr uint16_t kMapVersionValue = 1;
/// Integer value of a pose field that is NaN: the most negative value of the type (max for unsigned).
constexpr int32_t kInvalidInt32 = INT32_MIN;
constexpr int16_t kInvalidInt16 = INT16_MIN;

using ReadBlock = std::array<uint16_t, reg::kReadCount>;
using GuidanceBlock = std::array<uint16_t, reg::kGuidanceCount>;

/// The register image of `pose`; `have_pose` false gives the image before the first pose
/// (every pose register 0, status 0, fix age "none"; the test registers are always set).
ReadBlock encode_pose(const fusion::FusedPose& pose, bool have_pose, config::FloatWordOrder order);

/// The guidance block's image of `g` (index 0 is register 200); `have` false: before the first
/// pose (status 0, every figure invalid).
GuidanceBlock encode_guidance(const fusion::guidance::GuidanceOutput& g, bool have, config::FloatWordOrder order);

/// Helpers for 32-bit values in a register image (also used by tests to read one back).
void put_u32(uint16_t* regs, uint32_t value, config::FloatWordOrder order);
uint32_t get_u32(const uint16_t* regs, config::FloatWordOrder order);
void put_f32(uint16_t* regs, float value, config::FloatWordOrder order);
float get_f32(const uint16_t* regs, config::FloatWordOrder order);

/// A command written by the controller, handed to the daemon.
struct Command {
  /// kBoomOutOfRange: the controller wrote a reading outside the boom's travel (refused); the head
  /// is not where the last good reading says.
  enum class Kind : uint8_t { kSelectTarget, kReinitialise, kAcknowledgeTargets, kBoom, kBoomOutOfRange };
  Kind kind = Kind::kSelectTarget;
  int target_id = 0;  ///< kSelectTarget: the surveyed id, 0 automatic
  fusion::guidance::BoomReading boom;  ///< kBoom: the reading written to 110..112
};

/// Outcome of validating a write of `values` starting at `address`.
struct WriteCheck {
  enum class Result : uint8_t { kOk, kIllegalAddress, kIllegalValue };
  Result result = Result::kOk;
  std::string reason;              ///< for the log when not kOk
  std::vector<Command> commands;   ///< when kOk, in register order
  bool boom_out_of_range = false;  ///< refused: a boom reading outside the travel
};

/// Validates a controller's write. Only 100, 101, 103 and the boom block 110..112 are writable; a
/// target id must be 0 or one of `target_ids`; the re-initialise register takes 0 (nothing) or 1
/// (request); the boom block is written whole, in one write, only with `boom` configured
/// (nullptr: none), its values within the boom's travel.
WriteCheck check_write(int address, const std::vector<uint16_t>& values, const std::vector<int>& target_ids,
                       bool writes_enabled, const fusion::guidance::BoomParams* boom = nullptr);

}  // namespace rhpos::modbus
