// The register image of a pose: scalings, saturation, NaN, word order, write validation.

#include "drivers/modbus/register_map.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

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
    EXPECT_EQ(r[reg::kStatus], 0xFF | (255 << 8));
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
  // Register 103 acknowledges a disturbed target; 102 between it and 101 stays read only.
  auto ack = check_write(reg::kAcknowledgeTargets, {1}, ids, true);
  ASSERT_EQ(ack.result, WriteCheck::Result::kOk);
  ASSERT_EQ(ack.commands.size(), 1u);
  EXPECT_EQ(ack.commands[0].kind, Command::Kind::kAcknowledgeTargets);
  EXPECT_TRUE(check_write(reg::kAcknowledgeTargets, {0}, ids, true).commands.empty());
  EXPECT_EQ(check_write(reg::kAcknowledgeTargets, {2}, ids, true).result, WriteCheck::Result::kIllegalValue);
  EXPECT_NE(check_write(reg::kAcknowledgeTargets, {2}, ids, true).reason.find("register 103"), std::string::npos);
  EXPECT_EQ(check_write(reg::kReinitialise, {0, 0, 1}, ids, true).result, WriteCheck::Result::kIllegalAddress);
  EXPECT_EQ(check_write(reg::kAcknowledgeTargets, {1, 1}, ids, true).result, WriteCheck::Result::kIllegalAddress);
}


/// One CSV line split on commas outside double quotes.
std::vector<std::string> csv_fields(const std::string& line) {
  std::vector<std::string> out(1);
  bool quoted = false;
  for (char ch : line) {
    if (ch == '"') quoted = !quoted;
    else if (ch == ',' && !quoted) out.emplace_back();
    else out.back() += ch;
  }
  return out;
}

TEST(ModbusRegisterMap, DocumentedCsvAgreesWithTheEncoder) {
  fusion::FusedPose p;
  p.x_m = 12.345;
  p.y_m = -678.901;
  p.z_m = 0.25;
  p.yaw_deg = 45.67;
  p.pitch_deg = -2.5;
  p.roll_deg = 3.21;
  p.vx_mps = -0.5;
  p.vy_mps = 0.123;
  p.vz_mps = 0.002;
  p.std_x_m = 0.004;
  p.std_y_m = 0.012;
  p.std_z_m = 1.5;
  p.status = fusion::kStatusFusedValid | fusion::kStatusDegraded;
  p.target_id = 2;
  p.fix_age_s = 0.321;
  p.sequence = 777;
  p.units_moved = 0b100;  // unit 2 flagged moved
  p.targets_disturbed = 0b10;  // the second surveyed target
  const std::map<std::string, double> fields = {
      {"x_m", p.x_m}, {"y_m", p.y_m}, {"z_m", p.z_m}, {"yaw_deg", p.yaw_deg}, {"pitch_deg", p.pitch_deg},
      {"roll_deg", p.roll_deg}, {"vx_mps", p.vx_mps}, {"vy_mps", p.vy_mps}, {"vz_mps", p.vz_mps},
      {"std_x_m", p.std_x_m}, {"std_y_m", p.std_y_m}, {"std_z_m", p.std_z_m},
      {"status", static_cast<double>(p.status | (2u << 8))}, {"fix_age_s", p.fix_age_s},
      {"sequence", 777.0}, {"target_id", 2.0}, {"units_moved", 4.0},
      {"targets_disturbed", 2.0}};
  for (auto order : {FloatWordOrder::kAbcd, FloatWordOrder::kCdab}) {
    const auto r = encode_pose(p, true, order);
    std::ifstream in(std::string(RHPOS_SOURCE_DIR) + "/docs/modbus-registers.csv");
    ASSERT_TRUE(in.good());
    std::string line;
    std::getline(in, line);
    EXPECT_EQ(line, "address,registers,name,type,scale,unit,access,field,description");
    int rows = 0, checked = 0;
    std::vector<bool> covered(reg::kHoldingCount, false);
    while (std::getline(in, line)) {
      const auto f = csv_fields(line);
      ASSERT_EQ(f.size(), 9u) << line;
      const int address = std::stoi(f[0]), count = std::stoi(f[1]);
      const std::string type = f[3];
      const double scale = std::stod(f[4]);
      ASSERT_EQ(count, (type == "int16" || type == "uint16") ? 1 : 2) << line;
      for (int a = address; a < address + count; ++a) {
        ASSERT_LT(a, reg::kHoldingCount) << line;
        EXPECT_FALSE(covered[static_cast<size_t>(a)]) << "register " << a << " listed twice";
        covered[static_cast<size_t>(a)] = true;
      }
      ++rows;
      if (address >= reg::kReadCount) {
        EXPECT_NE(f[6].find("read"), std::string::npos);
        continue;
      }
      const uint16_t* at = &r[static_cast<size_t>(address)];
      double value = 0;
      if (type == "int16") value = static_cast<int16_t>(at[0]);
      else if (type == "uint16") value = at[0];
      else if (type == "int32") value = static_cast<int32_t>(get_u32(at, order));
      else if (type == "uint32") value = get_u32(at, order);
      else if (type == "float32") value = get_f32(at, order);
      else FAIL() << "unknown type " << type;
      value *= scale;
      if (f[2] == "test_float") {
        EXPECT_NEAR(value, 123.456, 1e-5);
      } else if (f[2] == "test_int32") {
        EXPECT_EQ(value, 16909060);
      } else if (f[2] == "word_order") {
        EXPECT_EQ(value, order == FloatWordOrder::kAbcd ? 0 : 1);
      }
      if (f[7].empty()) continue;
      ASSERT_TRUE(fields.count(f[7])) << "unknown pose field " << f[7];
      EXPECT_NEAR(value, fields.at(f[7]), type == "float32" ? 1e-4 : scale / 2 + 1e-9) << line;
      ++checked;
    }
    EXPECT_EQ(rows, 39);
    EXPECT_EQ(checked, 31);
    for (int a : {reg::kXmm, reg::kStatus, reg::kHeartbeat, reg::kTestFloat, reg::kWordOrder, reg::kSelectTarget,
                  reg::kReinitialise, reg::kCommandCount})
      EXPECT_TRUE(covered[static_cast<size_t>(a)]) << "register " << a << " not documented";
  }
}

}  // namespace
}  // namespace rhpos::modbus
