#include "drivers/modbus/register_map.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>

namespace rhpos::modbus {
namespace {

using config::FloatWordOrder;

/// Rounds and saturates to the integer type; NaN becomes `invalid`.
template <class T>
T scaled(double value, double scale, T invalid) {
  if (std::isnan(value)) return invalid;
  const double x = std::round(value * scale);
  if (x <= static_cast<double>(std::numeric_limits<T>::min())) return std::numeric_limits<T>::min();
  if (x >= static_cast<double>(std::numeric_limits<T>::max())) return std::numeric_limits<T>::max();
  return static_cast<T>(x);
}

/// Angle wrapped to [-180, 180) so yaw always fits int16 0.01 deg.
double wrap_deg(double a) {
  if (!std::isfinite(a)) return a;
  a = std::fmod(a + 180.0, 360.0);
  if (a < 0) a += 360.0;
  return a - 180.0;
}

uint16_t u16(int16_t v) { return static_cast<uint16_t>(v); }

}  // namespace

void put_u32(uint16_t* regs, uint32_t value, FloatWordOrder order) {
  const auto hi = static_cast<uint16_t>(value >> 16), lo = static_cast<uint16_t>(value & 0xFFFF);
  regs[0] = order == FloatWordOrder::kAbcd ? hi : lo;
  regs[1] = order == FloatWordOrder::kAbcd ? lo : hi;
}

uint32_t get_u32(const uint16_t* regs, FloatWordOrder order) {
  const uint32_t first = regs[0], second = regs[1];
  return order == FloatWordOrder::kAbcd ? (first << 16) | second : (second << 16) | first;
}

void put_f32(uint16_t* regs, float value, FloatWordOrder order) {
  put_u32(regs, std::bit_cast<uint32_t>(value), order);
}

float get_f32(const uint16_t* regs, FloatWordOrder order) { return std::bit_cast<float>(get_u32(regs, order)); }

ReadBlock encode_pose(const fusion::FusedPose& p, bool have_pose, FloatWordOrder order) {
  ReadBlock r{};
  auto i32 = [&](int at, int32_t v) { put_u32(&r[static_cast<size_t>(at)], static_cast<uint32_t>(v), order); };
  auto f32 = [&](int at, double v) { put_f32(&r[static_cast<size_t>(at)], static_cast<float>(v), order); };
  auto at = [&](int a) -> uint16_t& { return r[static_cast<size_t>(a)]; };

  f32(reg::kTestFloat, kTestFloatValue);
  i32(reg::kTestInt32, kTestInt32Value);
  at(reg::kMapVersion) = kMapVersionValue;
  at(reg::kWordOrder) = order == FloatWordOrder::kAbcd ? 0 : 1;
  if (!have_pose) {
    put_u32(&at(reg::kFixAgeMs), 0xFFFFFFFFu, order);
    f32(reg::kFixAgeS, -1.0);
    return r;
  }

  const double xyz[3] = {p.x_m, p.y_m, p.z_m};
  const double ypr[3] = {wrap_deg(p.yaw_deg), p.pitch_deg, p.roll_deg};
  const double vel[3] = {p.vx_mps, p.vy_mps, p.vz_mps};
  const double sd[3] = {p.std_x_m, p.std_y_m, p.std_z_m};
  for (int k = 0; k < 3; ++k) {
    i32(reg::kXmm + 2 * k, scaled<int32_t>(xyz[k], 1000.0, kInvalidInt32));
    at(reg::kYawCdeg + k) = u16(scaled<int16_t>(ypr[k], 100.0, kInvalidInt16));
    at(reg::kVxMmps + k) = u16(scaled<int16_t>(vel[k], 1000.0, kInvalidInt16));
    at(reg::kStdXmm + k) = scaled<uint16_t>(sd[k], 1000.0, std::numeric_limits<uint16_t>::max());
    f32(reg::kXm + 2 * k, xyz[k]);
    f32(reg::kYawDeg + 2 * k, ypr[k]);
    f32(reg::kVxMps + 2 * k, vel[k]);
    f32(reg::kStdXm + 2 * k, sd[k]);
  }
  const auto target = static_cast<uint16_t>(std::clamp(p.target_id, 0, 65535));
  at(reg::kStatus) = static_cast<uint16_t>((p.status & 0xFFu) | (std::min<uint16_t>(target, 255) << 8));
  at(reg::kTargetId) = target;
  at(reg::kUnitsMoved) = static_cast<uint16_t>(p.units_moved & 0xFFFFu);
  at(reg::kTargetsDisturbed) = static_cast<uint16_t>(p.targets_disturbed & 0xFFFFu);
  const bool no_fix = !(p.fix_age_s >= 0);
  const uint32_t age_ms = no_fix ? 0xFFFFFFFFu
                                 : static_cast<uint32_t>(std::min(std::round(p.fix_age_s * 1000.0), 4294967294.0));
  put_u32(&at(reg::kFixAgeMs), age_ms, order);
  f32(reg::kFixAgeS, no_fix ? -1.0 : p.fix_age_s);
  put_u32(&at(reg::kHeartbeat), static_cast<uint32_t>(p.sequence), order);
  return r;
}

WriteCheck check_write(int address, const std::vector<uint16_t>& values, const std::vector<int>& target_ids,
                       bool writes_enabled) {
  WriteCheck c;
  const int end = address + static_cast<int>(values.size());
  if (!writes_enabled) {
    c.result = WriteCheck::Result::kIllegalAddress;
    c.reason = "writes are disabled (outputs.modbus.writes_enabled: false)";
    return c;
  }
  const bool over_counter = address <= reg::kCommandCount && end > reg::kCommandCount;
  if (values.empty() || address < reg::kCommandFirst || end > reg::kWritableEnd || over_counter) {
    c.result = WriteCheck::Result::kIllegalAddress;
    c.reason = "write to registers " + std::to_string(address) + ".." + std::to_string(end - 1) +
               "; writable are 100, 101 and 103 (102 is the read-only command count)";
    return c;
  }
  for (size_t i = 0; i < values.size(); ++i) {
    const int a = address + static_cast<int>(i);
    const uint16_t v = values[i];
    if (a == reg::kSelectTarget) {
      if (v != 0 && std::find(target_ids.begin(), target_ids.end(), static_cast<int>(v)) == target_ids.end()) {
        c.result = WriteCheck::Result::kIllegalValue;
        c.reason = "target id " + std::to_string(v) + " written to register " + std::to_string(a) +
                   " is not surveyed; expected 0 (automatic) or a surveyed target id";
        c.commands.clear();
        return c;
      }
      c.commands.push_back({Command::Kind::kSelectTarget, v});
    } else if (a == reg::kReinitialise) {
      if (v > 1) {
        c.result = WriteCheck::Result::kIllegalValue;
        c.reason = "value " + std::to_string(v) + " written to register " + std::to_string(a) +
                   "; expected 1 (re-initialise) or 0 (nothing)";
        c.commands.clear();
        return c;
      }
      if (v == 1) c.commands.push_back({Command::Kind::kReinitialise, 0});
    } else if (a == reg::kAcknowledgeTargets) {
      if (v > 1) {
        c.result = WriteCheck::Result::kIllegalValue;
        c.reason = "value " + std::to_string(v) + " written to register " + std::to_string(a) +
                   "; expected 1 (the disturbed target was seen to) or 0 (nothing)";
        c.commands.clear();
        return c;
      }
      if (v == 1) c.commands.push_back({Command::Kind::kAcknowledgeTargets, 0});
    }
  }
  return c;
}

}  // namespace rhpos::modbus
