#include "drivers/can/frame_codec.hpp"

#include <algorithm>
#include <cmath>

namespace rhpos::can {
namespace {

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
  for (auto& f : c) {
    f.data[6] = alive;
    f.data[7] = frame_crc(f.id, f.data);
  }
  return c;
}

std::optional<DecodedCycle> decode_cycle(const Cycle& c, uint32_t base_id) {
  DecodedCycle d;
  d.alive = c[0].data[6];
  for (uint32_t k = 0; k < kFrameCount; ++k) {
    const auto& f = c[k];
    if (f.id != base_id + k || f.len != 8 || f.data[6] != d.alive || f.data[7] != frame_crc(f.id, f.data))
      return std::nullopt;
  }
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

}  // namespace rhpos::can
