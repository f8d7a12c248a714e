#include "drivers/modbus/register_map.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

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

GuidanceBlock encode_guidance(const fusion::guidance::GuidanceOutput& g, bool have, FloatWordOrder order) {
  GuidanceBlock r{};
  auto at = [&](int a) -> uint16_t& { return r[static_cast<size_t>(a - reg::kGuidanceFirst)]; };
  auto mm32 = [&](int a, double m) { put_u32(&at(a), static_cast<uint32_t>(scaled<int32_t>(m, 1000.0, kInvalidInt32)), order); };
  auto mdeg16 = [&](int a, double rad) { at(a) = u16(scaled<int16_t>(rad * 180.0 / std::numbers::pi, 1000.0, kInvalidInt16)); };
  constexpr uint16_t kNone = std::numeric_limits<uint16_t>::max();
  auto std16 = [&](int a, double v, double scale) { at(a) = scaled<uint16_t>(v, scale, kNone); };
  if (!have) {
    for (int a : {reg::kChainageMm, reg::kChainageMm + 2, reg::kChainageMm + 4, reg::kPredLateralMm, reg::kPredLateralMm + 2,
                  reg::kHeadXmm, reg::kHeadXmm + 2, reg::kHeadXmm + 4, reg::kHeadChainageMm, reg::kHeadChainageMm + 2,
                  reg::kHeadChainageMm + 4, reg::kHeadProfileMm})
      mm32(a, std::nan(""));
    for (int a = reg::kHeadingDevMdeg; a <= reg::kHeadingDevMdeg + 1; ++a) at(a) = u16(kInvalidInt16);
    for (int a = reg::kStdChainageMm; a <= reg::kStdPredLateralMm + 1; ++a) at(a) = kNone;
    for (int a = reg::kStdHeadXmm; a < reg::kGuidanceEnd; ++a) at(a) = kNone;
    at(reg::kBoomAgeMs) = kNone;
    return r;
  }
  const fusion::guidance::Guidance& p = g.point;
  at(reg::kGuidanceStatus) = static_cast<uint16_t>(g.status & 0xFFFFu);
  at(reg::kBoomAgeMs) = g.boom_age_s >= 0 ? scaled<uint16_t>(g.boom_age_s, 1000.0, kNone) : kNone;
  put_u32(&at(reg::kGuidanceSequence), static_cast<uint32_t>(g.sequence), order);
  mm32(reg::kChainageMm, p.chainage_m);
  mm32(reg::kChainageMm + 2, p.lateral_offset_m);
  mm32(reg::kChainageMm + 4, p.vertical_offset_m);
  mdeg16(reg::kHeadingDevMdeg, p.heading_deviation_rad);
  mdeg16(reg::kHeadingDevMdeg + 1, p.pitch_deviation_rad);
  mm32(reg::kPredLateralMm, p.predicted_lateral_offset_m);
  mm32(reg::kPredLateralMm + 2, p.predicted_vertical_offset_m);
  std16(reg::kStdChainageMm, p.chainage_std_m, 1000.0);
  std16(reg::kStdChainageMm + 1, p.lateral_std_m, 1000.0);
  std16(reg::kStdChainageMm + 2, p.vertical_std_m, 1000.0);
  std16(reg::kStdHeadingDevMdeg, p.heading_deviation_std_rad * 180.0 / std::numbers::pi, 1000.0);
  std16(reg::kStdHeadingDevMdeg + 1, p.pitch_deviation_std_rad * 180.0 / std::numbers::pi, 1000.0);
  std16(reg::kStdPredLateralMm, p.predicted_lateral_std_m, 1000.0);
  std16(reg::kStdPredLateralMm + 1, p.predicted_vertical_std_m, 1000.0);
  mm32(reg::kHeadXmm, g.head_x_m);
  mm32(reg::kHeadXmm + 2, g.head_y_m);
  mm32(reg::kHeadXmm + 4, g.head_z_m);
  mm32(reg::kHeadChainageMm, g.head_chainage_m);
  mm32(reg::kHeadChainageMm + 2, g.head_lateral_m);
  mm32(reg::kHeadChainageMm + 4, g.head_vertical_m);
  mm32(reg::kHeadProfileMm, g.head_profile_distance_m);
  std16(reg::kStdHeadXmm, g.head_std_x_m, 1000.0);
  std16(reg::kStdHeadXmm + 1, g.head_std_y_m, 1000.0);
  std16(reg::kStdHeadXmm + 2, g.head_std_z_m, 1000.0);
  std16(reg::kStdHeadLateralMm, g.head_lateral_std_m, 1000.0);
  std16(reg::kStdHeadLateralMm + 1, g.head_vertical_std_m, 1000.0);
  std16(reg::kStdHeadLateralMm + 2, g.head_profile_distance_std_m, 1000.0);
  std16(reg::kStdHeadLateralMm + 3, g.head_chainage_std_m, 1000.0);
  return r;
}

WriteCheck check_write(int address, const std::vector<uint16_t>& values, const std::vector<int>& target_ids,
                       bool writes_enabled, const fusion::guidance::BoomParams* boom) {
  WriteCheck c;
  const int end = address + static_cast<int>(values.size());
  if (!writes_enabled) {
    c.result = WriteCheck::Result::kIllegalAddress;
    c.reason = "writes are disabled (outputs.modbus.writes_enabled: false)";
    return c;
  }
  const bool over_counter = address <= reg::kCommandCount && end > reg::kCommandCount;
  const bool over_reserved = address < reg::kBoomSlewCdeg && end > reg::kAcknowledgeTargets + 1;
  if (values.empty() || address < reg::kCommandFirst || end > reg::kWritableEnd || over_counter || over_reserved) {
    c.result = WriteCheck::Result::kIllegalAddress;
    c.reason = "write to registers " + std::to_string(address) + ".." + std::to_string(end - 1) +
               "; writable are 100, 101 and 103 (102 is the read-only command count) and the boom block 110..112";
    return c;
  }
  if (end > reg::kBoomSlewCdeg) {
    // A reading is three values of one moment: a part of one would pair a new angle with an old one.
    if (address != reg::kBoomSlewCdeg || values.size() != 3) {
      c.result = WriteCheck::Result::kIllegalAddress;
      c.reason = "write to registers " + std::to_string(address) + ".." + std::to_string(end - 1) +
                 "; the boom block is written whole: 3 registers from 110 (slew, lift, stroke)";
      return c;
    }
    if (!boom || !boom->enabled) {
      c.result = WriteCheck::Result::kIllegalAddress;
      c.reason = "write to the boom block 110..112, but no boom is configured (boom.enabled: false)";
      return c;
    }
    const double slew_deg = static_cast<int16_t>(values[0]) * 0.01, lift_deg = static_cast<int16_t>(values[1]) * 0.01;
    const double stroke_m = values[2] * 0.001;
    char bad[160] = "";
    if (std::abs(slew_deg) > boom->slew_limit_deg)
      std::snprintf(bad, sizeof bad, "slew %.2f deg written to register 110; expected within +-%.2f deg (boom.slew_limit_deg)",
                    slew_deg, boom->slew_limit_deg);
    else if (lift_deg < boom->lift_min_deg || lift_deg > boom->lift_max_deg)
      std::snprintf(bad, sizeof bad,
                    "lift %.2f deg written to register 111; expected %.2f to %.2f deg (boom.lift_min_deg, lift_max_deg)",
                    lift_deg, boom->lift_min_deg, boom->lift_max_deg);
    else if (stroke_m > boom->stroke_max_m)
      std::snprintf(bad, sizeof bad, "stroke %.3f m written to register 112; expected 0 to %.3f m (boom.stroke_max_m)",
                    stroke_m, boom->stroke_max_m);
    if (bad[0] != '\0') {
      c.result = WriteCheck::Result::kIllegalValue;
      c.reason = bad;
      c.boom_out_of_range = true;
      return c;
    }
    Command cmd;
    cmd.kind = Command::Kind::kBoom;
    cmd.boom = {slew_deg * std::numbers::pi / 180.0, lift_deg * std::numbers::pi / 180.0, stroke_m};
    c.commands.push_back(cmd);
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
      c.commands.push_back({Command::Kind::kSelectTarget, v, {}});
    } else if (a == reg::kReinitialise) {
      if (v > 1) {
        c.result = WriteCheck::Result::kIllegalValue;
        c.reason = "value " + std::to_string(v) + " written to register " + std::to_string(a) +
                   "; expected 1 (re-initialise) or 0 (nothing)";
        c.commands.clear();
        return c;
      }
      if (v == 1) c.commands.push_back({Command::Kind::kReinitialise, 0, {}});
    } else if (a == reg::kAcknowledgeTargets) {
      if (v > 1) {
        c.result = WriteCheck::Result::kIllegalValue;
        c.reason = "value " + std::to_string(v) + " written to register " + std::to_string(a) +
                   "; expected 1 (the disturbed target was seen to) or 0 (nothing)";
        c.commands.clear();
        return c;
      }
      if (v == 1) c.commands.push_back({Command::Kind::kAcknowledgeTargets, 0, {}});
    }
  }
  return c;
}

}  // namespace rhpos::modbus
