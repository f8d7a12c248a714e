#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "config/loader.hpp"

using namespace rhpos::config;

namespace {
std::string bad(const std::string& name) { return std::string(RHPOS_SOURCE_DIR) + "/tests/config/bad/" + name; }
std::string rig() { return std::string(RHPOS_SOURCE_DIR) + "/config/ebz200s-paper-rig.yaml"; }
}  // namespace

TEST(Config, PaperRigLoadsWithTheRigsValues) {
  const auto r = load_config_file(rig());
  ASSERT_TRUE(r.ok()) << format_errors(r.errors, rig());
  const Config& c = r.config;
  EXPECT_DOUBLE_EQ(c.survey.tunnel.azimuth_deg, 270.13);
  EXPECT_DOUBLE_EQ(c.survey.tunnel.cross_fall_deg, 0.25);
  ASSERT_EQ(c.survey.targets.size(), 1u);
  EXPECT_DOUBLE_EQ(c.survey.targets[0].latitude_deg, 34.2641234);
  ASSERT_EQ(c.lidar.units.size(), 3u);
  EXPECT_EQ(c.lidar.units[0].name, "left");
  EXPECT_EQ(c.lidar.units[1].port, 3368);
  EXPECT_EQ(c.lidar.units[2].port, 4368);
  EXPECT_DOUBLE_EQ(c.lidar.units[0].extrinsics.rotation_deg.yaw, 180.0);
  EXPECT_DOUBLE_EQ(c.lidar.units[1].extrinsics.position_m[1], -3.10);
  EXPECT_EQ(c.ins.protocol, InsProtocol::kGpfpd);
  EXPECT_DOUBLE_EQ(c.target.radius_m, 0.15);
  EXPECT_EQ(c.outputs.can.base_id, 0x300u);
  EXPECT_EQ(c.perception.body_mask_count, 1);
  EXPECT_DOUBLE_EQ(c.perception.body_mask[0].max_m[2], 0.85);
}

TEST(Config, DefaultsFillWhatTheFileLeavesOut) {
  const auto r = load_config_file(bad("minimal-valid.yaml"));
  ASSERT_TRUE(r.ok()) << format_errors(r.errors, "minimal");
  EXPECT_EQ(r.config.lidar.units[0].profile, LidarProfile::kGu16);
  EXPECT_DOUBLE_EQ(r.config.perception.wall_gate_m, 0.3);  // the paper's value
  EXPECT_DOUBLE_EQ(r.config.fusion.gate_chi2, 11.34);
  EXPECT_EQ(r.config.outputs.modbus.port, 502);
}

TEST(Config, DumpLoadsBackToTheSameValues) {
  const auto r = load_config_file(rig());
  ASSERT_TRUE(r.ok());
  const std::string text = dump_config(r.config);
  const auto again = load_config_text(text, "dump");
  ASSERT_TRUE(again.ok()) << format_errors(again.errors, "dump") << text;
  EXPECT_EQ(dump_config(again.config), text);
  EXPECT_EQ(again.config.lidar.units[2].extrinsics.rotation_deg.pitch, 10.667);
}

struct BadCase {
  const char* file;
  size_t errors;
  const char* message;  // a line of the formatted output must contain this
};

class BrokenConfig : public ::testing::TestWithParam<BadCase> {};

TEST_P(BrokenConfig, NamesPathLineFoundAndExpected) {
  const BadCase& c = GetParam();
  const auto r = load_config_file(bad(c.file));
  ASSERT_EQ(r.errors.size(), c.errors) << format_errors(r.errors, c.file);
  const std::string text = format_errors(r.errors, c.file);
  EXPECT_NE(text.find(c.message), std::string::npos) << text;
  for (const auto& e : r.errors) {
    EXPECT_GT(e.line, 0) << format_error(e, c.file);
    EXPECT_FALSE(e.found.empty());
    EXPECT_FALSE(e.expected.empty());
  }
}

INSTANTIATE_TEST_SUITE_P(
    Files, BrokenConfig,
    ::testing::Values(
        BadCase{"missing-key.yaml", 1,
                "missing-key.yaml:3: survey.tunnel.grade_deg: found the key missing, expected a number in -45..45 deg"},
        BadCase{"wrong-type.yaml", 1,
                "wrong-type.yaml:8: lidar.units[0].port: found 'twenty', expected an integer in 1..65535"},
        BadCase{"out-of-range.yaml", 1, "out-of-range.yaml:10: ins.baud: found '300', expected an integer in 9600..921600"},
        BadCase{"unknown-key.yaml", 1,
                "unknown-key.yaml:10: fusion.gate_chi: found unknown key 'gate_chi', expected a known key (did you mean 'gate_chi2'?)"},
        BadCase{"syntax-error.yaml", 1, "syntax-error.yaml:3: found a YAML syntax error"},
        BadCase{"two-errors.yaml", 2, "two-errors.yaml:2: survey.tunnel.azimuth_deg: found '400', expected a number in 0..360 deg"}),
    [](const auto& info) {
      std::string n = info.param.file;
      n = n.substr(0, n.find('.'));
      for (auto& ch : n) if (ch == '-') ch = '_';
      return n;
    });

TEST(Config, BothErrorsOfOneFileAreReported) {
  const auto r = load_config_file(bad("two-errors.yaml"));
  const std::string text = format_errors(r.errors, "two-errors.yaml");
  EXPECT_NE(text.find("two-errors.yaml:9: lidar.units[0].profil: found unknown key 'profil', expected a known key (did you mean 'profile'?)"),
            std::string::npos) << text;
}

TEST(Config, MissingFileIsAnErrorNotAThrow) {
  const auto r = load_config_file("/nonexistent/rhpos.yaml");
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_NE(format_errors(r.errors, "x").find("no readable file at '/nonexistent/rhpos.yaml'"), std::string::npos);
}

TEST(Config, CrossFieldChecksCatchDuplicatePorts) {
  const std::string text = R"(
survey:
  tunnel: {azimuth_deg: 270, grade_deg: 0, cross_fall_deg: 0}
  targets: [{id: 1, latitude_deg: 34, longitude_deg: 108, altitude_m: 400}]
lidar:
  units:
    - {name: a, port: 2368}
    - {name: b, port: 2368}
)";
  const auto r = load_config_text(text, "dup");
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_NE(format_errors(r.errors, "dup").find("lidar.units[1].port: found port 2368 already used by lidar.units[0]"),
            std::string::npos) << format_errors(r.errors, "dup");
}

TEST(Config, WrongSectionShapesAreErrors) {
  const auto r = load_config_text("survey: 5\nlidar: [1, 2]\n", "shape");
  ASSERT_EQ(r.errors.size(), 2u) << format_errors(r.errors, "shape");
  EXPECT_EQ(r.errors[0].path, "survey");
  EXPECT_EQ(r.errors[0].expected, "a map");
  EXPECT_EQ(r.errors[1].path, "lidar");
}

namespace {
const char* kMinimal = R"(survey:
  tunnel: {azimuth_deg: 270, grade_deg: 0, cross_fall_deg: 0}
  targets: [{id: 1, latitude_deg: 34, longitude_deg: 108, altitude_m: 400}]
lidar:
  units:
    - {name: a, port: 2368}
)";
}  // namespace

TEST(Config, BaudThatCannotCarryTheSentencesIsAnError) {
  // 100 Hz of $GPFPD + $GTIMU: 215 bytes x 10 bits x 100 / 0.85 = 252 941 baud.
  const auto r = load_config_text(std::string(kMinimal) + "ins:\n  baud: 115200\n  expected_rate_hz: 100\n", "baud");
  ASSERT_EQ(r.errors.size(), 1u) << format_errors(r.errors, "baud");
  EXPECT_EQ(format_error(r.errors[0], "baud"),
            "baud:8: ins.baud: found 115200, which cannot carry 100 Hz of $GPFPD + $GTIMU (215 bytes a sample, 8N1, "
            "15 % of the line kept free), expected at least 252942 baud (460800), or ins.expected_rate_hz at most 45 Hz");
  // The same line at 45 Hz, or 460800 at 100 Hz, is enough.
  EXPECT_TRUE(load_config_text(std::string(kMinimal) + "ins:\n  baud: 115200\n  expected_rate_hz: 45\n", "b").ok());
  EXPECT_TRUE(load_config_text(std::string(kMinimal) + "ins:\n  baud: 460800\n  expected_rate_hz: 100\n", "b").ok());
  // NMEA: 165 bytes a sample, 59 Hz on 115200; 60 Hz is too much.
  EXPECT_TRUE(load_config_text(std::string(kMinimal) + "ins:\n  baud: 115200\n  protocol: nmea\n  expected_rate_hz: 59\n", "b").ok());
  const auto nmea = load_config_text(std::string(kMinimal) + "ins:\n  baud: 115200\n  protocol: nmea\n  expected_rate_hz: 60\n", "b");
  ASSERT_EQ(nmea.errors.size(), 1u);
  EXPECT_NE(nmea.errors[0].found.find("GGA + PASHR (165"), std::string::npos) << nmea.errors[0].found;
  // Over Modbus TCP there is no serial line to fill.
  EXPECT_TRUE(load_config_text(std::string(kMinimal) + "ins:\n  baud: 9600\n  transport: modbus_tcp\n", "b").ok());
  // The defaults carry the default rate.
  EXPECT_TRUE(load_config_text(kMinimal, "defaults").ok());
}

TEST(Config, DuplicateKeysAreErrors) {
  const std::string text = std::string(kMinimal) +
                           "fusion:\n"
                           "  gate_chi2: 7.81\n"
                           "  gate_chi2: 11.34\n"
                           "fusion:\n"
                           "  mode: paper\n";
  const auto r = load_config_text(text, "dup");
  const std::string out = format_errors(r.errors, "dup");
  ASSERT_EQ(r.errors.size(), 2u) << out;
  EXPECT_EQ(format_error(r.errors[0], "dup"),
            "dup:9: fusion.gate_chi2: found key 'gate_chi2' a second time (first on line 8), expected each key once in a map");
  EXPECT_EQ(format_error(r.errors[1], "dup"),
            "dup:10: fusion: found key 'fusion' a second time (first on line 7), expected each key once in a map");
  // In a list entry too.
  const auto l = load_config_text(std::string(kMinimal) + "    - {name: b, port: 3368, port: 4368}\n", "list");
  ASSERT_EQ(l.errors.size(), 1u) << format_errors(l.errors, "list");
  EXPECT_EQ(l.errors[0].path, "lidar.units[1].port");
  EXPECT_EQ(l.errors[0].line, 7);
}

TEST(Config, ErrorsComeInTheOrderOfTheFile) {
  // The unknown key (line 2) is found after the map's fields are read (line 4): sorted by line.
  const auto r = load_config_text("survey:\n  tunel: {}\n  tunnel:\n    azimuth_deg: 400\n", "order");
  const std::string out = format_errors(r.errors, "order");
  ASSERT_GE(r.errors.size(), 3u) << out;
  for (size_t i = 1; i < r.errors.size(); ++i)
    if (r.errors[i].line > 0) {
      EXPECT_LE(r.errors[i - 1].line, r.errors[i].line) << out;
    }
  auto index_of = [&](const std::string& path) {
    for (size_t i = 0; i < r.errors.size(); ++i)
      if (r.errors[i].path == path) return static_cast<int>(i);
    return -1;
  };
  const int unknown = index_of("survey.tunel"), range = index_of("survey.tunnel.azimuth_deg");
  ASSERT_GE(unknown, 0) << out;
  ASSERT_GE(range, 0) << out;
  EXPECT_LT(unknown, range) << out;
  EXPECT_EQ(r.errors[static_cast<size_t>(unknown)].line, 2);
  EXPECT_EQ(r.errors[static_cast<size_t>(range)].line, 4);
}

TEST(Config, CrossFieldErrorsNameTheirLine) {
  const auto r = load_config_text(std::string(kMinimal) + "    - {name: a, port: 3368}\n", "names");
  ASSERT_EQ(r.errors.size(), 1u) << format_errors(r.errors, "names");
  EXPECT_EQ(format_error(r.errors[0], "names"),
            "names:7: lidar.units[1].name: found name 'a' used twice, expected a name of its own per unit");
}

TEST(Config, DumpShowsEachKeysRangeAndUnit) {
  const auto r = load_config_file(rig());
  ASSERT_TRUE(r.ok());
  const std::string text = dump_config(r.config);
  auto line_with = [&](const std::string& start) {
    const size_t at = text.find(start);
    if (at == std::string::npos) return std::string("(no line starting '" + start + "')");
    return text.substr(at, text.find('\n', at) - at);
  };
  EXPECT_NE(line_with("    azimuth_deg: 270.13").find("[0..360 deg]"), std::string::npos) << line_with("    azimuth_deg");
  EXPECT_NE(line_with("  baud: 460800").find("[9600..921600]"), std::string::npos) << line_with("  baud");
  EXPECT_NE(line_with("  expected_rate_hz: 100").find("[1..1000 Hz]"), std::string::npos);
  EXPECT_NE(line_with("  protocol: gpfpd").find("[gpfpd|nmea]"), std::string::npos);
  EXPECT_NE(line_with("  flip_pitch: false").find("[true|false]"), std::string::npos);
  EXPECT_NE(line_with("  reference_point_m:").find("[3 values, each -50..50 m]"), std::string::npos)
      << line_with("  reference_point_m:");
  EXPECT_NE(line_with("      elevation_deg: []").find("[0..16 values, each -30..30 deg]"), std::string::npos)
      << line_with("      elevation_deg:");
}

TEST(Config, InsPlausibilityLimitsAreReadAndRangeChecked) {
  const auto rig_r = load_config_file(rig());
  ASSERT_TRUE(rig_r.ok());
  EXPECT_TRUE(rig_r.config.ins.plausibility.enabled);
  EXPECT_DOUBLE_EQ(rig_r.config.ins.plausibility.max_speed_mps, 1.0);
  EXPECT_DOUBLE_EQ(rig_r.config.ins.plausibility.max_angular_rate_dps, 60.0);
  const auto set = load_config_text(std::string(kMinimal) +
                                        "ins:\n  plausibility:\n    max_speed_mps: 0.5\n    step_confirm_s: 1.5\n",
                                    "set");
  ASSERT_TRUE(set.ok()) << format_errors(set.errors, "set");
  EXPECT_DOUBLE_EQ(set.config.ins.plausibility.max_speed_mps, 0.5);
  EXPECT_DOUBLE_EQ(set.config.ins.plausibility.step_confirm_s, 1.5);
  EXPECT_DOUBLE_EQ(set.config.ins.plausibility.max_acceleration_mps2, 15.0);  // the default stays
  const auto bad = load_config_text(std::string(kMinimal) + "ins:\n  plausibility:\n    max_speed_mps: 0\n", "bad");
  ASSERT_EQ(bad.errors.size(), 1u) << format_errors(bad.errors, "bad");
  EXPECT_EQ(format_error(bad.errors[0], "bad"),
            "bad:9: ins.plausibility.max_speed_mps: found '0', expected a number in 0.01..20 m/s");
}
