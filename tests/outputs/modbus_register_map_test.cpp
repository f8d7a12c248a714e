// The register image of a pose: scalings, saturation, NaN, word order, write validation.

#include "drivers/modbus/register_map.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <numbers>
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

TEST(ModbusRegisterMap, BoomReadingsAreWrittenWholeWithinTheBoomsTravel) {
  const std::vector<int> ids = {1};
  fusion::guidance::BoomParams boom;
  boom.enabled = true;
  boom.slew_limit_deg = 40;
  boom.lift_min_deg = -20;
  boom.lift_max_deg = 35;
  boom.stroke_max_m = 0.6;
  auto u16 = [](int v) { return static_cast<uint16_t>(static_cast<int16_t>(v)); };
  auto ok = check_write(reg::kBoomSlewCdeg, {u16(-1250), u16(2000), 450}, ids, true, &boom);
  ASSERT_EQ(ok.result, WriteCheck::Result::kOk) << ok.reason;
  ASSERT_EQ(ok.commands.size(), 1u);
  EXPECT_EQ(ok.commands[0].kind, Command::Kind::kBoom);
  EXPECT_NEAR(ok.commands[0].boom.slew_rad, -12.5 * std::numbers::pi / 180, 1e-12);
  EXPECT_NEAR(ok.commands[0].boom.lift_rad, 20.0 * std::numbers::pi / 180, 1e-12);
  EXPECT_NEAR(ok.commands[0].boom.stroke_m, 0.45, 1e-12);
  // A part of a reading, or one with the reserved registers before it, is refused by address.
  for (auto [address, values] : std::vector<std::pair<int, std::vector<uint16_t>>>{
           {reg::kBoomSlewCdeg, {0}}, {reg::kBoomLiftCdeg, {0, 0}}, {reg::kBoomSlewCdeg, {0, 0}}, {105, {0}},
           {reg::kAcknowledgeTargets, {0, 0}}, {reg::kBoomSlewCdeg, {0, 0, 0, 0}}}) {
    const auto c = check_write(address, values, ids, true, &boom);
    EXPECT_EQ(c.result, WriteCheck::Result::kIllegalAddress) << address << " x" << values.size();
    EXPECT_TRUE(c.commands.empty());
  }
  EXPECT_NE(check_write(reg::kBoomLiftCdeg, {0, 0}, ids, true, &boom).reason.find("written whole"), std::string::npos);
  // Outside the travel: refused by value, naming the register and the range.
  auto wide = check_write(reg::kBoomSlewCdeg, {u16(4100), 0, 0}, ids, true, &boom);
  EXPECT_EQ(wide.result, WriteCheck::Result::kIllegalValue);
  EXPECT_NE(wide.reason.find("slew 41.00 deg written to register 110"), std::string::npos) << wide.reason;
  EXPECT_EQ(check_write(reg::kBoomSlewCdeg, {0, u16(-2100), 0}, ids, true, &boom).result, WriteCheck::Result::kIllegalValue);
  auto far = check_write(reg::kBoomSlewCdeg, {0, 0, 601}, ids, true, &boom);
  EXPECT_EQ(far.result, WriteCheck::Result::kIllegalValue);
  EXPECT_NE(far.reason.find("boom.stroke_max_m"), std::string::npos) << far.reason;
  // No boom configured: the block is not writable.
  auto none = check_write(reg::kBoomSlewCdeg, {0, 0, 0}, ids, true, nullptr);
  EXPECT_EQ(none.result, WriteCheck::Result::kIllegalAddress);
  EXPECT_NE(none.reason.find("boom.enabled"), std::string::npos);
}

TEST(ModbusRegisterMap, GuidanceBeforeTheFirstPoseReadsNotKnown) {
  const GuidanceBlock g = encode_guidance({}, false, FloatWordOrder::kAbcd);
  auto at = [&](int a) { return g[static_cast<size_t>(a - reg::kGuidanceFirst)]; };
  EXPECT_EQ(at(reg::kGuidanceStatus), 0);
  EXPECT_EQ(at(reg::kBoomAgeMs), 65535);
  EXPECT_EQ(static_cast<int32_t>(get_u32(&g[reg::kChainageMm - reg::kGuidanceFirst], FloatWordOrder::kAbcd)), INT32_MIN);
  EXPECT_EQ(static_cast<int32_t>(get_u32(&g[reg::kHeadProfileMm - reg::kGuidanceFirst], FloatWordOrder::kAbcd)), INT32_MIN);
  EXPECT_EQ(static_cast<int16_t>(at(reg::kHeadingDevMdeg)), INT16_MIN);
  EXPECT_EQ(at(reg::kStdHeadLateralMm), 65535);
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
  fusion::guidance::GuidanceOutput g;
  g.status = fusion::guidance::kGuidanceValid | fusion::guidance::kGuidanceConfigured;
  g.sequence = 777;
  g.boom_age_s = 0.042;
  g.point = {1234.5678, -0.0421, 0.0135, 0.5 * std::numbers::pi / 180, -0.25 * std::numbers::pi / 180, -0.061, 0.022,
             0.011, 0.012, 0.013, 0.02 * std::numbers::pi / 180, 0.03 * std::numbers::pi / 180, 0.014, 0.015, false};
  g.head_x_m = 1.234;
  g.head_y_m = 2345.678;
  g.head_z_m = -3.5;
  g.head_chainage_m = 1241.1;
  g.head_lateral_m = 1.25;
  g.head_vertical_m = 2.75;
  g.head_profile_distance_m = -0.035;
  g.head_std_x_m = 0.016;
  g.head_std_y_m = 0.017;
  g.head_std_z_m = 0.018;
  g.head_lateral_std_m = 0.019;
  g.head_vertical_std_m = 0.021;
  g.head_profile_distance_std_m = 0.022;
  g.head_chainage_std_m = 0.023;
  std::map<std::string, double> fields = {
      {"x_m", p.x_m}, {"y_m", p.y_m}, {"z_m", p.z_m}, {"yaw_deg", p.yaw_deg}, {"pitch_deg", p.pitch_deg},
      {"roll_deg", p.roll_deg}, {"vx_mps", p.vx_mps}, {"vy_mps", p.vy_mps}, {"vz_mps", p.vz_mps},
      {"std_x_m", p.std_x_m}, {"std_y_m", p.std_y_m}, {"std_z_m", p.std_z_m},
      {"status", static_cast<double>(p.status | (2u << 8))}, {"fix_age_s", p.fix_age_s},
      {"sequence", 777.0}, {"target_id", 2.0}, {"units_moved", 4.0},
      {"targets_disturbed", 2.0},
      {"guidance_status", static_cast<double>(g.status)}, {"boom_age_ms", 42.0}, {"guidance_sequence", 777.0},
      {"chainage_m", g.point.chainage_m}, {"lateral_offset_m", g.point.lateral_offset_m},
      {"vertical_offset_m", g.point.vertical_offset_m}, {"heading_deviation_deg", 0.5},
      {"pitch_deviation_deg", -0.25}, {"predicted_lateral_offset_m", g.point.predicted_lateral_offset_m},
      {"predicted_vertical_offset_m", g.point.predicted_vertical_offset_m}, {"chainage_std_m", 0.011},
      {"lateral_std_m", 0.012}, {"vertical_std_m", 0.013}, {"heading_deviation_std_deg", 0.02},
      {"pitch_deviation_std_deg", 0.03}, {"predicted_lateral_std_m", 0.014}, {"predicted_vertical_std_m", 0.015},
      {"head_x_m", g.head_x_m}, {"head_y_m", g.head_y_m}, {"head_z_m", g.head_z_m},
      {"head_chainage_m", g.head_chainage_m}, {"head_lateral_m", g.head_lateral_m},
      {"head_vertical_m", g.head_vertical_m}, {"head_profile_distance_m", g.head_profile_distance_m},
      {"head_std_x_m", g.head_std_x_m}, {"head_std_y_m", g.head_std_y_m}, {"head_std_z_m", g.head_std_z_m},
      {"head_lateral_std_m", g.head_lateral_std_m}, {"head_vertical_std_m", g.head_vertical_std_m},
      {"head_profile_distance_std_m", g.head_profile_distance_std_m}, {"head_chainage_std_m", g.head_chainage_std_m}};
  for (auto order : {FloatWordOrder::kAbcd, FloatWordOrder::kCdab}) {
    const auto pose_block = encode_pose(p, true, order);
    const auto guidance_block = encode_guidance(g, true, order);
    std::vector<uint16_t> r(reg::kGuidanceEnd, 0);
    std::copy(pose_block.begin(), pose_block.end(), r.begin());
    std::copy(guidance_block.begin(), guidance_block.end(), r.begin() + reg::kGuidanceFirst);
    std::ifstream in(std::string(RHPOS_SOURCE_DIR) + "/docs/modbus-registers.csv");
    ASSERT_TRUE(in.good());
    std::string line;
    std::getline(in, line);
    EXPECT_EQ(line, "address,registers,name,type,scale,unit,access,field,description");
    int rows = 0, checked = 0;
    std::vector<bool> covered(reg::kGuidanceEnd, false);
    while (std::getline(in, line)) {
      const auto f = csv_fields(line);
      ASSERT_EQ(f.size(), 9u) << line;
      const int address = std::stoi(f[0]), count = std::stoi(f[1]);
      const std::string type = f[3];
      const double scale = std::stod(f[4]);
      ASSERT_EQ(count, (type == "int16" || type == "uint16") ? 1 : 2) << line;
      for (int a = address; a < address + count; ++a) {
        ASSERT_LT(a, reg::kGuidanceEnd) << line;
        EXPECT_FALSE(covered[static_cast<size_t>(a)]) << "register " << a << " listed twice";
        covered[static_cast<size_t>(a)] = true;
      }
      ++rows;
      if (address >= reg::kReadCount && address < reg::kGuidanceFirst) {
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
    EXPECT_EQ(rows, 73);
    EXPECT_EQ(checked, 62);
    for (int a : {reg::kXmm, reg::kStatus, reg::kHeartbeat, reg::kTestFloat, reg::kWordOrder, reg::kSelectTarget,
                  reg::kReinitialise, reg::kCommandCount, reg::kBoomSlewCdeg, reg::kBoomStrokeMm, reg::kGuidanceStatus,
                  reg::kChainageMm, reg::kHeadProfileMm, reg::kGuidanceEnd - 1})
      EXPECT_TRUE(covered[static_cast<size_t>(a)]) << "register " << a << " not documented";
  }
}

}  // namespace
}  // namespace rhpos::modbus
