// The register image of a pose: scalings, saturation, NaN, word order, write validation.

#include "drivers/modbus/register_map.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace rhpos::modbus {
namespace {

using config::FloatWordOrder;

int32_t i32(const ReadBlock& r, int at, FloatWordOrder o) { return static_cast<int32_t>(get_u32(&r[static_cast<size_t>(at)], o)); }
int16_t i16(const ReadBlock& r, int at) { return static_cast<int16_t>(r[static_cast<size_t>(at)]); }

TEST(ModbusRegisterMap, TestRegistersHaveTheDocumentedBytes) {
  const auto abcd = encode_pose({}, false, FloatWordOrder::kAbcd);
  // 123.456f is 0x42F6E979: ABCD sends 0x42F6 first, CDAB 0xE979 first.
  EXPECT_EQ(abcd[reg::kTestFloat], 0x42F6);
  EXPECT_EQ(abcd[reg::kTestFloat + 1], 0xE979);
  EXPECT_EQ(abcd[reg::kTestInt32], 0x0102);
  EXPECT_EQ(abcd[reg::kTestInt32 + 1], 0x0304);
  EXPECT_EQ(abcd[reg::kWordOrder], 0);
  const auto cdab = encode_pose({}, false, FloatWordOrder::kCdab);
  EXPECT_EQ(cdab[reg::kTestFloat], 0xE979);
  EXPECT_EQ(cdab[reg::kTestFloat + 1], 0x42F6);
  EXPECT_EQ(cdab[reg::kTestInt32], 0x0304);
  EXPECT_EQ(cdab[reg::kWordOrder], 1);
  EXPECT_EQ(cdab[reg::kMapVersion], kMapVersionValue);
}

TEST(ModbusRegisterMap, NoPoseYetReadsZeroAndNoFix) {
  const auto r = encode_pose({}, false, FloatWordOrder::kAbcd);
  EXPECT_EQ(r[reg::kStatus], 0);
  EXPECT_EQ(get_u32(&r[reg::kFixAgeMs], FloatWordOrder::kAbcd), 0xFFFFFFFFu);
  EXPECT_EQ(get_f32(&r[reg::kFixAgeS], FloatWordOrder::kAbcd), -1.0f);
  EXPECT_EQ(i32(r, reg::kXmm, FloatWordOrder::kAbcd), 0);
}

TEST(ModbusRegisterMap, ScalesRoundsAndSaturates) {
  fusion::FusedPose p;
  p.x_m = -0.0004;     // rounds to 0 mm
  p.y_m = 1e7;         // beyond int32 mm: saturates
  p.z_m = std::numeric_limits<double>::quiet_NaN();
  p.yaw_deg = 190.0;   // wraps to -170
  p.pitch_deg = 400.0; // beyond int16 0.01 deg: saturates
  p.roll_deg = -0.005; // rounds away from zero to -1 cdeg
  p.vx_mps = 40.0;     // beyond int16 mm/s
  p.std_x_m = 70.0;    // beyond uint16 mm
  p.std_y_m = std::numeric_limits<double>::quiet_NaN();
  p.target_id = 300;   // status byte shows 255, the full id has its register
  p.status = 0xFFFFFFFF;
  p.fix_age_s = -1;
  p.sequence = 0x1'0000'0005ull;  // heartbeat wraps at 32 bits
  for (auto o : {FloatWordOrder::kAbcd, FloatWordOrder::kCdab}) {
    const auto r = encode_pose(p, true, o);
    EXPECT_EQ(i32(r, reg::kXmm, o), 0);
    EXPECT_EQ(i32(r, reg::kYmm, o), std::numeric_limits<int32_t>::max());
    EXPECT_EQ(i32(r, reg::kZmm, o), kInvalidInt32);
    EXPECT_TRUE(std::isnan(get_f32(&r[reg::kXm + 4], o)));
    EXPECT_EQ(i16(r, reg::kYawCdeg), -17000);
    EXPECT_NEAR(get_f32(&r[reg::kYawDeg], o), -170.0f, 1e-4);
    EXPECT_EQ(i16(r, reg::kPitchCdeg), 32767);
    EXPECT_EQ(i16(r, reg::kRollCdeg), -1);
    EXPECT_EQ(i16(r, reg::kVxMmps), 32767);
    EXPECT_EQ(r[reg::kStdXmm], 65535);
    EXPECT_EQ(r[reg::kStdYmm], 65535);
    EXPECT_EQ(r[reg::kStatus], 0x7F | (255 << 8));
    EXPECT_EQ(r[reg::kTargetId], 300);
    EXPECT_EQ(get_u32(&r[reg::kFixAgeMs], o), 0xFFFFFFFFu);
    EXPECT_EQ(get_u32(&r[reg::kHeartbeat], o), 5u);
  }
}

TEST(ModbusRegisterMap, WriteValidation) {
  const std::vector<int> ids = {1, 4};
  auto ok = check_write(reg::kSelectTarget, {4}, ids, true);
  ASSERT_EQ(ok.result, WriteCheck::Result::kOk);
  ASSERT_EQ(ok.commands.size(), 1u);
  EXPECT_EQ(ok.commands[0].target_id, 4);
  EXPECT_EQ(check_write(reg::kSelectTarget, {0}, ids, true).commands.at(0).target_id, 0);
  EXPECT_EQ(check_write(reg::kSelectTarget, {2}, ids, true).result, WriteCheck::Result::kIllegalValue);
  EXPECT_NE(check_write(reg::kSelectTarget, {2}, ids, true).reason.find("target id 2"), std::string::npos);
  auto both = check_write(reg::kSelectTarget, {1, 1}, ids, true);
  ASSERT_EQ(both.commands.size(), 2u);
  EXPECT_EQ(both.commands[1].kind, Command::Kind::kReinitialise);
  EXPECT_TRUE(check_write(reg::kReinitialise, {0}, ids, true).commands.empty());
  EXPECT_EQ(check_write(reg::kReinitialise, {2}, ids, true).result, WriteCheck::Result::kIllegalValue);
  // One bad value refuses the whole write: nothing is applied.
  auto mixed = check_write(reg::kSelectTarget, {1, 9}, ids, true);
  EXPECT_EQ(mixed.result, WriteCheck::Result::kIllegalValue);
  EXPECT_TRUE(mixed.commands.empty());
  EXPECT_EQ(check_write(reg::kCommandCount, {1}, ids, true).result, WriteCheck::Result::kIllegalAddress);
  EXPECT_EQ(check_write(reg::kSelectTarget, {1, 0, 0}, ids, true).result, WriteCheck::Result::kIllegalAddress);
  EXPECT_EQ(check_write(0, {1}, ids, true).result, WriteCheck::Result::kIllegalAddress);
  EXPECT_EQ(check_write(reg::kSelectTarget, {1}, ids, false).result, WriteCheck::Result::kIllegalAddress);
}

}  // namespace
}  // namespace rhpos::modbus
