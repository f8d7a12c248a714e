#include "drivers/can/frame_codec.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <limits>

#include "fusion/frames.hpp"

namespace rhpos::can {
namespace {

/// Byte 6 the cycle's alive counter, byte 7 the CRC, in each of `n` frames.
void seal(Frame* frames, size_t n, uint8_t alive) {
  for (size_t k = 0; k < n; ++k) {
    frames[k].data[6] = alive;
    frames[k].data[7] = frame_crc(frames[k].id, frames[k].data);
  }
}

/// Whether `n` frames carry consecutive ids from `first_id`, 8 bytes, one alive counter and good CRCs.
bool intact(const Frame* frames, size_t n, uint32_t first_id) {
  for (size_t k = 0; k < n; ++k) {
    const Frame& f = frames[k];
    if (f.id != first_id + k || f.len != 8 || f.data[6] != frames[0].data[6] || f.data[7] != frame_crc(f.id, f.data))
      return false;
  }
  return true;
}

/// Rounds `value * scale` into a `bits`-wide two's-complement (or unsigned) field, saturating;
/// NaN gives the invalid code.
uint32_t field(double value, double scale, int bits, bool is_signed) {
  const double lo = is_signed ? -std::ldexp(1.0, bits - 1) : 0.0;
  const double hi = is_signed ? std::ldexp(1.0, bits - 1) - 1 : std::ldexp(1.0, bits) - 1;
  const uint32_t mask = bits == 32 ? 0xFFFFFFFFu : (1u << bits) - 1;
  if (std::isnan(value)) return static_cast<uint32_t>(static_cast<int64_t>(is_signed ? lo : hi)) & mask;
  double x = std::round(value * scale);
  if (x < lo) x = lo;
  if (x > hi) x = hi;
  return static_cast<uint32_t>(static_cast<int64_t>(x)) & mask;
}

void put(std::array<uint8_t, 8>& d, int start_byte, int bytes, uint32_t v) {
  for (int i = 0; i < bytes; ++i) d[static_cast<size_t>(start_byte + i)] = static_cast<uint8_t>(v >> (8 * i));
}

uint32_t get(const std::array<uint8_t, 8>& d, int start_byte, int bytes) {
  uint32_t v = 0;
  for (int i = 0; i < bytes; ++i) v |= static_cast<uint32_t>(d[static_cast<size_t>(start_byte + i)]) << (8 * i);
  return v;
}

int32_t sign_extend(uint32_t v, int bits) {
  const uint32_t m = 1u << (bits - 1);
  return static_cast<int32_t>((v ^ m) - m);
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A signed field read back; NaN for the invalid code (the most negative raw value).
double signed_value(uint32_t raw, int bits, double scale) {
  const int32_t v = sign_extend(raw, bits);
  return static_cast<int64_t>(v) == -(int64_t{1} << (bits - 1)) ? kNaN : v / scale;
}

/// An unsigned field read back; NaN for the invalid code (the maximum raw value).
double unsigned_value(uint32_t raw, int bits, double scale) {
  return raw == (bits == 32 ? 0xFFFFFFFFu : (1u << bits) - 1) ? kNaN : raw / scale;
}

/// The largest of the known values, NaN when none is: without a cross-section the profile
/// distance's std is unknown, yet the head's lateral and vertical stds still bound its place.
double largest_known(std::initializer_list<double> values) {
  double m = kNaN;
  for (const double v : values)
    if (!std::isnan(v) && !(v <= m)) m = v;
  return m;
}

double wrap_deg(double a) {
  if (!std::isfinite(a)) return a;
  a = std::fmod(a + 180.0, 360.0);
  if (a < 0) a += 360.0;
  return a - 180.0;
}

}  // namespace

uint8_t crc8_j1850(const uint8_t* data, size_t length) {
  uint8_t crc = 0xFF;
  for (size_t i = 0; i < length; ++i) {
    crc ^= data[i];
    for (int k = 0; k < 8; ++k) crc = (crc & 0x80) ? static_cast<uint8_t>((crc << 1) ^ 0x1D) : static_cast<uint8_t>(crc << 1);
  }
  return crc ^ 0xFF;
}

uint8_t frame_crc(uint32_t id, const std::array<uint8_t, 8>& data) {
  uint8_t buf[9] = {static_cast<uint8_t>(id & 0xFF), static_cast<uint8_t>((id >> 8) & 0xFF)};
  for (int i = 0; i < 7; ++i) buf[2 + i] = data[static_cast<size_t>(i)];
  return crc8_j1850(buf, sizeof buf);
}

Cycle encode_cycle(const fusion::FusedPose& p, uint32_t base_id, uint8_t alive, bool fd) {
  Cycle c{};
  for (uint32_t k = 0; k < kFrameCount; ++k) {
    c[k].id = base_id + k;
    c[k].fd = fd;
  }
  auto& pos = c[kPosition].data;
  put(pos, 0, 3, field(p.x_m, 1000, 24, true));
  put(pos, 3, 3, field(p.y_m, 1000, 24, true));
  auto& att = c[kAttitude].data;
  put(att, 0, 2, field(wrap_deg(p.yaw_deg), 100, 16, true));
  put(att, 2, 2, field(p.pitch_deg, 100, 16, true));
  put(att, 4, 2, field(p.roll_deg, 100, 16, true));
  auto& hs = c[kHeightStatus].data;
  put(hs, 0, 3, field(p.z_m, 1000, 24, true));
  hs[3] = static_cast<uint8_t>(p.status & 0xFF);
  put(hs, 4, 2, static_cast<uint32_t>(p.target_id < 0 ? 0 : (p.target_id > 65535 ? 65535 : p.target_id)));
  auto& vel = c[kVelocity].data;
  put(vel, 0, 2, field(p.vx_mps, 1000, 16, true));
  put(vel, 2, 2, field(p.vy_mps, 1000, 16, true));
  put(vel, 4, 2, field(p.vz_mps, 1000, 16, true));
  auto& sd = c[kStdDev].data;
  put(sd, 0, 2, field(p.std_x_m, 1000, 16, false));
  put(sd, 2, 2, field(p.std_y_m, 1000, 16, false));
  put(sd, 4, 2, field(p.std_z_m, 1000, 16, false));
  auto& info = c[kInfo].data;
  put(info, 0, 4, static_cast<uint32_t>(p.sequence));
  // 65535 means "no fix"; a real age saturates one below it.
  put(info, 4, 2, p.fix_age_s >= 0 ? std::min<uint32_t>(field(p.fix_age_s, 100, 16, false), 65534) : 65535);
  auto& rig = c[kRigHealth].data;
  put(rig, 0, 2, p.units_moved & 0xFFFFu);
  put(rig, 2, 2, p.targets_disturbed & 0xFFFFu);
  rig[4] = static_cast<uint8_t>((p.status >> 8) & 0xFF);
  seal(c.data(), c.size(), alive);
  return c;
}

std::optional<DecodedCycle> decode_cycle(const Cycle& c, uint32_t base_id) {
  DecodedCycle d;
  d.alive = c[0].data[6];
  if (!intact(c.data(), c.size(), base_id)) return std::nullopt;
  const auto& pos = c[kPosition].data;
  d.x_m = sign_extend(get(pos, 0, 3), 24) / 1000.0;
  d.y_m = sign_extend(get(pos, 3, 3), 24) / 1000.0;
  const auto& att = c[kAttitude].data;
  d.yaw_deg = sign_extend(get(att, 0, 2), 16) / 100.0;
  d.pitch_deg = sign_extend(get(att, 2, 2), 16) / 100.0;
  d.roll_deg = sign_extend(get(att, 4, 2), 16) / 100.0;
  const auto& hs = c[kHeightStatus].data;
  d.z_m = sign_extend(get(hs, 0, 3), 24) / 1000.0;
  d.status = hs[3];
  d.target_id = static_cast<int>(get(hs, 4, 2));
  const auto& vel = c[kVelocity].data;
  d.vx_mps = sign_extend(get(vel, 0, 2), 16) / 1000.0;
  d.vy_mps = sign_extend(get(vel, 2, 2), 16) / 1000.0;
  d.vz_mps = sign_extend(get(vel, 4, 2), 16) / 1000.0;
  const auto& sd = c[kStdDev].data;
  d.std_x_m = get(sd, 0, 2) / 1000.0;
  d.std_y_m = get(sd, 2, 2) / 1000.0;
  d.std_z_m = get(sd, 4, 2) / 1000.0;
  const auto& info = c[kInfo].data;
  d.heartbeat = get(info, 0, 4);
  const uint32_t age = get(info, 4, 2);
  d.fix_age_s = age == 65535 ? -1.0 : age / 100.0;
  const auto& rig = c[kRigHealth].data;
  d.units_moved = get(rig, 0, 2);
  d.targets_disturbed = get(rig, 2, 2);
  d.status |= static_cast<uint32_t>(rig[4]) << 8;
  return d;
}

GuidanceCycle encode_guidance_cycle(const fusion::guidance::GuidanceOutput& g, uint32_t base_id, uint8_t alive,
                                    bool fd) {
  GuidanceCycle c{};
  for (uint32_t k = 0; k < kGuidanceFrameCount; ++k) {
    c[k].id = base_id + kFrameCount + k;
    c[k].fd = fd;
  }
  const fusion::guidance::Guidance& p = g.point;
  auto& gd = c[guidance_index(kGuidance)].data;
  put(gd, 0, 4, field(p.chainage_m, 1000, 32, true));
  put(gd, 4, 2, field(p.lateral_offset_m, 1000, 16, true));
  auto& ang = c[guidance_index(kGuidanceAngles)].data;
  put(ang, 0, 2, field(p.vertical_offset_m, 1000, 16, true));
  put(ang, 2, 2, field(p.heading_deviation_rad * fusion::kRadToDeg, 1000, 16, true));
  put(ang, 4, 2, field(p.pitch_deviation_rad * fusion::kRadToDeg, 1000, 16, true));
  auto& st = c[guidance_index(kGuidanceStatus)].data;
  st[0] = static_cast<uint8_t>(g.status & 0xFF);
  put(st, 1, 2, field(p.predicted_lateral_offset_m, 1000, 16, true));
  put(st, 3, 2, field(p.predicted_vertical_offset_m, 1000, 16, true));
  st[5] = static_cast<uint8_t>(field(largest_known({p.lateral_std_m, p.vertical_std_m}), 500, 8, false));
  auto& head = c[guidance_index(kHead)].data;
  put(head, 0, 2, field(g.head_lateral_m, 1000, 16, true));
  put(head, 2, 2, field(g.head_vertical_m, 1000, 16, true));
  put(head, 4, 2, field(g.head_profile_distance_m, 1000, 16, true));
  auto& hc = c[guidance_index(kHeadChainage)].data;
  put(hc, 0, 4, field(g.head_chainage_m, 1000, 32, true));
  put(hc, 4, 2,
      field(largest_known({g.head_lateral_std_m, g.head_vertical_std_m, g.head_profile_distance_std_m}), 1000, 16,
            false));
  seal(c.data(), c.size(), alive);
  return c;
}

std::optional<DecodedGuidance> decode_guidance_cycle(const GuidanceCycle& c, uint32_t base_id) {
  DecodedGuidance d;
  d.alive = c[0].data[6];
  if (!intact(c.data(), c.size(), base_id + kFrameCount)) return std::nullopt;
  const auto& gd = c[guidance_index(kGuidance)].data;
  d.chainage_m = signed_value(get(gd, 0, 4), 32, 1000);
  d.lateral_offset_m = signed_value(get(gd, 4, 2), 16, 1000);
  const auto& ang = c[guidance_index(kGuidanceAngles)].data;
  d.vertical_offset_m = signed_value(get(ang, 0, 2), 16, 1000);
  d.heading_deviation_deg = signed_value(get(ang, 2, 2), 16, 1000);
  d.pitch_deviation_deg = signed_value(get(ang, 4, 2), 16, 1000);
  const auto& st = c[guidance_index(kGuidanceStatus)].data;
  d.status = st[0];
  d.predicted_lateral_offset_m = signed_value(get(st, 1, 2), 16, 1000);
  d.predicted_vertical_offset_m = signed_value(get(st, 3, 2), 16, 1000);
  d.std_offset_m = unsigned_value(st[5], 8, 500);
  const auto& head = c[guidance_index(kHead)].data;
  d.head_lateral_m = signed_value(get(head, 0, 2), 16, 1000);
  d.head_vertical_m = signed_value(get(head, 2, 2), 16, 1000);
  d.head_profile_distance_m = signed_value(get(head, 4, 2), 16, 1000);
  const auto& hc = c[guidance_index(kHeadChainage)].data;
  d.head_chainage_m = signed_value(get(hc, 0, 4), 32, 1000);
  d.head_std_m = unsigned_value(get(hc, 4, 2), 16, 1000);
  return d;
}

}  // namespace rhpos::can
