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
constexpr int kWritableEnd = 104;    ///< writes go to [kCommandFirst, kWritableEnd) but kCommandCount
constexpr int kHoldingCount = 104;   ///< holding registers 0..103
}  // namespace reg

constexpr float kTestFloatValue = 123.456f;
constexpr int32_t kTestInt32Value = 0x01020304;
constexpr uint16_t kMapVersionValue = 1;
/// Integer value of a pose field that is NaN: the most negative value of the type (max for unsigned).
constexpr int32_t kInvalidInt32 = INT32_MIN;
constexpr int16_t kInvalidInt16 = INT16_MIN;

using ReadBlock = std::array<uint16_t, reg::kReadCount>;

/// The register image of `pose`; `have_pose` false gives the image before the first pose
/// (every pose register 0, status 0, fix age "none"; the test registers are always set).
ReadBlock encode_pose(const fusion::FusedPose& pose, bool have_pose, config::FloatWordOrder order);

/// Helpers for 32-bit values in a register image (also used by tests to read one back).
void put_u32(uint16_t* regs, uint32_t value, config::FloatWordOrder order);
uint32_t get_u32(const uint16_t* regs, config::FloatWordOrder order);
void put_f32(uint16_t* regs, float value, config::FloatWordOrder order);
float get_f32(const uint16_t* regs, config::FloatWordOrder order);

/// A command written by the controller, handed to the daemon.
struct Command {
  enum class Kind : uint8_t { kSelectTarget, kReinitialise, kAcknowledgeTargets };
  Kind kind = Kind::kSelectTarget;
  int target_id = 0;  ///< kSelectTarget: the surveyed id, 0 automatic
};

/// Outcome of validating a write of `values` starting at `address`.
struct WriteCheck {
  enum class Result : uint8_t { kOk, kIllegalAddress, kIllegalValue };
  Result result = Result::kOk;
  std::string reason;              ///< for the log when not kOk
  std::vector<Command> commands;   ///< when kOk, in register order
};

/// Validates a controller's write. Only [kCommandFirst, kWritableEnd) is writable; a target id must be
/// 0 or one of `target_ids`; the re-initialise register takes 0 (nothing) or 1 (request).
WriteCheck check_write(int address, const std::vector<uint16_t>& values, const std::vector<int>& target_ids,
                       bool writes_enabled);

}  // namespace rhpos::modbus
