#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <sstream>
#include <vector>

#include "config/loader.hpp"
#include "config/schema.hpp"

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
        BadCase{"out-of-range.yaml", 1, "out-of-range.yaml:11: ins.baud: found '300', expected an integer in 9600..921600"},
        BadCase{"unknown-key.yaml", 1,
                "unknown-key.yaml:11: fusion.gate_chi: found unknown key 'gate_chi', expected a known key (did you mean 'gate_chi2'?)"},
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
  EXPECT_EQ(r.errors.size(), 2u) << text;
  EXPECT_NE(text.find("two-errors.yaml:2: survey.tunnel.azimuth_deg: found '400', expected a number in 0..360 deg"),
            std::string::npos) << text;
  EXPECT_NE(text.find("two-errors.yaml:10: lidar.units[0].profil: found unknown key 'profil', expected a known key (did you mean 'profile'?)"),
            std::string::npos) << text;
  // Sorted by line, as --check prints them.
  EXPECT_LT(text.find("two-errors.yaml:2:"), text.find("two-errors.yaml:10:")) << text;
}

TEST(Config, MissingFileIsAnErrorNotAThrow) {
  const auto r = load_config_file("/nonexistent/rhpos.yaml");
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_NE(format_errors(r.errors, "x").find("no readable file at '/nonexistent/rhpos.yaml'"), std::string::npos);
}

namespace {
const char* kSections[] = {"target", "ins", "body", "perception", "fusion", "outputs", "logging", "realtime", "status"};

/// The smallest valid file: every section, empty ones as {} (but those in `without`), the LiDAR
/// units last so a test can append a unit.
std::string minimal(std::initializer_list<std::string> without = {}) {
  std::string text =
      "survey:\n"
      "  tunnel: {azimuth_deg: 270, grade_deg: 0, cross_fall_deg: 0}\n"
      "  targets: [{id: 1, latitude_deg: 34, longitude_deg: 108, altitude_m: 400}]\n";
  for (const char* s : kSections)
    if (std::find(without.begin(), without.end(), s) == without.end()) text += std::string(s) + ": {}\n";
  return text + "lidar:\n  units:\n    - {name: a, port: 2368, source_address: 127.0.0.1}\n";
}

int lines(const std::string& text) { return static_cast<int>(std::count(text.begin(), text.end(), '\n')); }
}  // namespace

TEST(Config, CrossFieldChecksCatchDuplicatePorts) {
  const std::string text = minimal() + "    - {name: b, port: 2368, source_address: 127.0.0.1}\n";
  const auto r = load_config_text(text, "dup");
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_NE(format_errors(r.errors, "dup").find("lidar.units[1].port: found port 2368 already used by lidar.units[0]"),
            std::string::npos) << format_errors(r.errors, "dup");
}

TEST(Config, ASourceAddressIsRequiredAndMustBeIPv4) {
  const std::string all = minimal();
  const std::string head = all.substr(0, all.rfind("    - {name: a"));
  const auto missing = load_config_text(head + "    - {name: a, port: 2368}\n", "src");
  ASSERT_EQ(missing.errors.size(), 1u) << format_errors(missing.errors, "src");
  EXPECT_EQ(format_error(missing.errors[0], "src"),
            "src:" + std::to_string(lines(head) + 1) +
                ": lidar.units[0].source_address: found the key missing, expected a string");
  const auto name = load_config_text(head + "    - {name: a, port: 2368, source_address: lidar-left}\n", "src");
  ASSERT_EQ(name.errors.size(), 1u) << format_errors(name.errors, "src");
  EXPECT_NE(format_error(name.errors[0], "src").find("lidar.units[0].source_address: found 'lidar-left', expected "
                                                       "the unit's IPv4 address"),
            std::string::npos)
      << format_error(name.errors[0], "src");
  const auto ok = load_config_text(
      head + "    - {name: a, port: 2368, source_address: 192.168.1.201, source_port: 2368}\n", "src");
  ASSERT_TRUE(ok.ok()) << format_errors(ok.errors, "src");
  EXPECT_EQ(ok.config.lidar.units[0].source_address, "192.168.1.201");
  EXPECT_EQ(ok.config.lidar.units[0].source_port, 2368);
}

TEST(Config, WrongSectionShapesAreErrors) {
  const auto r = load_config_text("survey: 5\nlidar: [1, 2]\n", "shape");
  ASSERT_EQ(r.errors.size(), 3u) << format_errors(r.errors, "shape");
  EXPECT_EQ(r.errors[0].path, "survey");
  EXPECT_EQ(r.errors[0].expected, "a map");
  EXPECT_EQ(r.errors[1].path, "lidar");
  EXPECT_NE(r.errors[2].found.find("section(s) target, ins, body"), std::string::npos) << r.errors[2].found;
}

TEST(Config, BaudThatCannotCarryTheSentencesIsAnError) {
  // 100 Hz of $GPFPD + $GTIMU: 215 bytes x 10 bits x 100 / 0.85 = 252 941 baud.
  const std::string kMinimal = minimal({"ins"});
  const auto r = load_config_text(std::string(kMinimal) + "ins:\n  baud: 115200\n  expected_rate_hz: 100\n", "baud");
  ASSERT_EQ(r.errors.size(), 1u) << format_errors(r.errors, "baud");
  EXPECT_EQ(format_error(r.errors[0], "baud"),
            "baud:" + std::to_string(lines(kMinimal) + 2) + ": ins.baud: found 115200, which cannot carry 100 Hz of $GPFPD + $GTIMU (215 bytes a sample, 8N1, "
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
  EXPECT_TRUE(load_config_text(minimal(), "defaults").ok());
}

/// The design section (docs/guidance.md): a continuous design loads; one that breaks names the
/// element by its path, with what it holds and what was expected.
TEST(Config, TheCrossSectionAndTheBoomAreChecked) {
  const std::string design = minimal() +
                             "design:\n  enabled: true\n  horizontal: [{type: line, length_m: 50}]\n"
                             "  vertical: [{chainage_m: 0, elevation_m: 0}, {chainage_m: 50, elevation_m: 0}]\n";
  const auto arch = load_config_text(design + "  cross_section: {shape: arch, width_m: 5, wall_height_m: 2.4, rise_m: 1.2}\n",
                                     "arch");
  ASSERT_TRUE(arch.ok()) << format_errors(arch.errors, "arch");
  EXPECT_EQ(arch.config.design.section.shape, rhpos::fusion::guidance::SectionShape::kArch);
  EXPECT_DOUBLE_EQ(arch.config.design.section.rise_m, 1.2);
  // A rise beyond half the width is no segmental arch.
  const auto tall = load_config_text(design + "  cross_section: {shape: arch, width_m: 5, wall_height_m: 2.4, rise_m: 2.6}\n",
                                     "tall");
  ASSERT_EQ(tall.errors.size(), 1u) << format_errors(tall.errors, "tall");
  EXPECT_EQ(tall.errors[0].path, "design.cross_section");
  EXPECT_NE(tall.errors[0].found.find("rise_m 2.6 m"), std::string::npos) << tall.errors[0].found;
  // A polygon that crosses itself: the edge at fault is named.
  const auto bow = load_config_text(design + "  cross_section:\n    shape: polygon\n    points:\n"
                                             "      - {lateral_m: -1, vertical_m: 0}\n      - {lateral_m: 1, vertical_m: 0}\n"
                                             "      - {lateral_m: -1, vertical_m: 2}\n      - {lateral_m: 1, vertical_m: 2}\n",
                                    "bow");
  ASSERT_EQ(bow.errors.size(), 1u) << format_errors(bow.errors, "bow");
  EXPECT_EQ(bow.errors[0].path, "design.cross_section.points[1]");
  EXPECT_NE(bow.errors[0].found.find("meets edge 3"), std::string::npos);
  // The boom: a lift range that is none, an arm of no length.
  const auto boom = load_config_text(minimal() + "boom:\n  enabled: true\n  lift_min_deg: 10\n  lift_max_deg: 5\n", "boom");
  ASSERT_EQ(boom.errors.size(), 2u) << format_errors(boom.errors, "boom");
  EXPECT_EQ(boom.errors[0].path, "boom.lift_max_deg");
  EXPECT_EQ(boom.errors[1].path, "boom.arm_length_m");
  const auto good = load_config_text(minimal() + "boom:\n  enabled: true\n  slew_pivot_m: [0, 2.6, 0.2]\n  arm_length_m: 4.2\n"
                                                 "  lift_min_deg: -25\n  lift_max_deg: 40\n  slew_limit_deg: 40\n",
                                     "good");
  ASSERT_TRUE(good.ok()) << format_errors(good.errors, "good");
  EXPECT_DOUBLE_EQ(good.config.boom.slew_pivot_m[1], 2.6);
  EXPECT_DOUBLE_EQ(good.config.boom.max_age_s, 0.25);
}

TEST(Config, ADesignIsCheckedElementByElement) {
  const std::string head = minimal() +
                           "design:\n  enabled: true\n  start_bearing_deg: 2\n  start_chainage_m: 1200\n"
                           "  vertical:\n    - {chainage_m: 1200, elevation_m: -2.9}\n"
                           "    - {chainage_m: 1300, elevation_m: -1.9, curve_length_m: 40}\n"
                           "    - {chainage_m: 1500, elevation_m: -2.9}\n  horizontal:\n";
  const auto ok = load_config_text(head +
                                       "    - {type: line, length_m: 20}\n"
                                       "    - {type: clothoid, length_m: 30, start_radius_m: 0, end_radius_m: 120}\n"
                                       "    - {type: arc, length_m: 40, radius_m: 120}\n",
                                   "design");
  ASSERT_TRUE(ok.ok()) << format_errors(ok.errors, "design");
  ASSERT_EQ(ok.config.design.horizontal.size(), 3u);
  EXPECT_EQ(ok.config.design.horizontal[1].kind, rhpos::fusion::guidance::ElementKind::kClothoid);
  EXPECT_DOUBLE_EQ(ok.config.design.horizontal[2].radius_m, 120);
  EXPECT_DOUBLE_EQ(ok.config.design.vertical[1].curve_length_m, 40);
  const auto bad = load_config_text(head +
                                        "    - {type: line, length_m: 20}\n"
                                        "    - {type: clothoid, length_m: 30, start_radius_m: 0, end_radius_m: 120}\n"
                                        "    - {type: arc, length_m: 40, radius_m: 100}\n",
                                    "design");
  ASSERT_EQ(bad.errors.size(), 1u) << format_errors(bad.errors, "design");
  EXPECT_EQ(format_error(bad.errors[0], "design"),
            "design:" + std::to_string(lines(head) + 3) + ": design.horizontal[2]: found an arc starting radius 100 m after "
            "the clothoid before it, ending radius 120 m, expected a clothoid to continue the curvature of the elements "
            "it joins");
  // The checks see the numbers as they print: chainages 1e-10 m apart print alike, so they are
  // refused on the first load too, not only when the printed file is loaded again.
  const auto close = load_config_text(minimal() + "design:\n  enabled: true\n  horizontal: [{type: line, length_m: 5}]\n"
                                                  "  vertical: [{chainage_m: 100, elevation_m: 0}, {chainage_m: 100.0000000001, elevation_m: 0}]\n",
                                      "close");
  ASSERT_EQ(close.errors.size(), 1u) << format_errors(close.errors, "close");
  EXPECT_EQ(close.errors[0].path, "design.vertical[1]");
  // The fuzzer's design seed loads, prints and loads again to the same values.
  const auto seed = load_config_file(std::string(RHPOS_SOURCE_DIR) + "/tests/config/bad/design-valid.yaml");
  ASSERT_TRUE(seed.ok()) << format_errors(seed.errors, "seed");
  const std::string dumped = dump_config(seed.config);
  const auto again = load_config_text(dumped, "again");
  ASSERT_TRUE(again.ok()) << format_errors(again.errors, "again");
  EXPECT_EQ(dump_config(again.config), dumped);
  EXPECT_EQ(again.config.design.horizontal.size(), 7u);
  // Without a design, or with one switched off, nothing is asked of it.
  EXPECT_TRUE(load_config_text(minimal() + "design:\n  enabled: false\n", "off").ok());
  const auto no_profile = load_config_text(minimal() + "design:\n  enabled: true\n  horizontal: [{type: line, length_m: 5}]\n", "np");
  ASSERT_EQ(no_profile.errors.size(), 1u) << format_errors(no_profile.errors, "np");
  EXPECT_EQ(no_profile.errors[0].path, "design.vertical");
  EXPECT_EQ(no_profile.errors[0].found, "0 points");
}

TEST(Config, DuplicateKeysAreErrors) {
  const std::string base = minimal({"fusion"});
  const int n = lines(base);
  const std::string text = base +
                           "fusion:\n"
                           "  gate_chi2: 7.81\n"
                           "  gate_chi2: 11.34\n"
                           "fusion:\n"
                           "  mode: paper\n";
  const auto r = load_config_text(text, "dup");
  const std::string out = format_errors(r.errors, "dup");
  ASSERT_EQ(r.errors.size(), 2u) << out;
  auto at = [&](int k) { return "dup:" + std::to_string(n + k) + ": "; };
  EXPECT_EQ(format_error(r.errors[0], "dup"),
            at(3) + "fusion.gate_chi2: found key 'gate_chi2' a second time (first on line " + std::to_string(n + 2) +
                "), expected each key once in a map");
  EXPECT_EQ(format_error(r.errors[1], "dup"),
            at(4) + "fusion: found key 'fusion' a second time (first on line " + std::to_string(n + 1) +
                "), expected each key once in a map");
  // In a list entry too.
  const auto l = load_config_text(minimal() + "    - {name: b, port: 3368, source_address: 127.0.0.1, port: 4368}\n", "list");
  ASSERT_EQ(l.errors.size(), 1u) << format_errors(l.errors, "list");
  EXPECT_EQ(l.errors[0].path, "lidar.units[1].port");
  EXPECT_EQ(l.errors[0].line, lines(minimal()) + 1);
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
  const auto r = load_config_text(minimal() + "    - {name: a, port: 3368, source_address: 127.0.0.1}\n", "names");
  ASSERT_EQ(r.errors.size(), 1u) << format_errors(r.errors, "names");
  EXPECT_EQ(format_error(r.errors[0], "names"),
            "names:" + std::to_string(lines(minimal()) + 1) + ": lidar.units[1].name: found name 'a' used twice, expected a name of its own per unit");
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

TEST(Config, ModbusAllowListsTakeAddressesAndNetworksAndNameTheBadEntry) {
  const std::string head = minimal({"outputs"}) + "outputs:\n  modbus:\n";
  const auto good = load_config_text(head + "    readers: [10.0.0.5, 10.0.1.0/24]\n    writers: [10.0.0.5]\n"
                                            "    max_clients_per_address: 2\n", "good");
  ASSERT_TRUE(good.ok()) << format_errors(good.errors, "good");
  EXPECT_EQ(good.config.outputs.modbus.readers, (std::vector<std::string>{"10.0.0.5", "10.0.1.0/24"}));
  EXPECT_EQ(good.config.outputs.modbus.writers, (std::vector<std::string>{"10.0.0.5"}));
  EXPECT_EQ(good.config.outputs.modbus.max_clients_per_address, 2);
  // The lists survive a dump and a reload.
  const auto again = load_config_text(dump_config(good.config), "dump");
  ASSERT_TRUE(again.ok()) << format_errors(again.errors, "dump");
  EXPECT_EQ(again.config.outputs.modbus.readers, good.config.outputs.modbus.readers);

  const auto bad_list = load_config_text(head + "    readers: [10.0.0.5, 10.0.1.7/24, plc.local, 10.0.0.0/33]\n", "bad");
  const std::string text = format_errors(bad_list.errors, "bad");
  ASSERT_EQ(bad_list.errors.size(), 3u) << text;
  EXPECT_NE(text.find("outputs.modbus.readers[1]: found '10.0.1.7/24' (host bits set below the /24 prefix)"),
            std::string::npos) << text;
  EXPECT_NE(text.find("readers[2]: found 'plc.local' (not a dotted IPv4 address), expected an IPv4 address"),
            std::string::npos) << text;
  EXPECT_NE(text.find("readers[3]: found '10.0.0.0/33'"), std::string::npos) << text;

  const auto not_list = load_config_text(head + "    writers: 10.0.0.5\n", "scalar");
  ASSERT_EQ(not_list.errors.size(), 1u);
  EXPECT_NE(format_errors(not_list.errors, "s").find("writers: found '10.0.0.5', expected a list of at most 64 strings"),
            std::string::npos) << format_errors(not_list.errors, "s");

  const auto over = load_config_text(head + "    max_clients: 4\n    max_clients_per_address: 5\n", "over");
  ASSERT_EQ(over.errors.size(), 1u);
  EXPECT_NE(format_errors(over.errors, "o").find("max_clients_per_address: found 5, more than max_clients (4)"),
            std::string::npos) << format_errors(over.errors, "o");
}

// ---- Strict rules: the configuration is a trust boundary (docs/faults.md, Security) ----

namespace {
/// A folder of its own under the system's temporary folder, removed with everything in it.
struct TempDir {
  std::filesystem::path path;
  TempDir() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "rhpos-config-test.XXXXXX").string();
    if (mkdtemp(tmpl.data())) path = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    if (!path.empty()) std::filesystem::remove_all(path, ec);
  }
};

std::string joined(const LoadResult& r) { return format_errors(r.errors, "f"); }
}  // namespace

TEST(ConfigStrict, AFileAboveOneMebibyteIsRefusedWithItsSize) {
  TempDir dir;
  ASSERT_FALSE(dir.path.empty());
  const auto big = dir.path / "big.yaml";
  {
    // A valid start and 100 MiB of comments: only the size is wrong.
    std::ofstream out(big, std::ios::binary);
    out << minimal();
    const std::string comment = "# " + std::string(1021, 'x') + "\n";
    for (int i = 0; i < 100 * 1024; ++i) out << comment;
  }
  const auto size = std::filesystem::file_size(big);
  ASSERT_GT(size, 100u << 20);
  const auto r = load_config_file(big.string());
  ASSERT_EQ(r.errors.size(), 1u) << joined(r);
  EXPECT_EQ(r.errors[0].found, "a file of " + std::to_string(size) + " bytes (100 MiB)");
  EXPECT_NE(r.errors[0].expected.find("at most 1048576 bytes (1 MiB)"), std::string::npos) << r.errors[0].expected;
  // The same through the text entry point, one byte over the limit; at the limit the size is no objection.
  std::string text = minimal();
  text.resize(InputLimits::kMaxBytes + 1, '\n');
  const auto over = load_config_text(text, "t");
  ASSERT_EQ(over.errors.size(), 1u) << joined(over);
  EXPECT_NE(over.errors[0].found.find("1048577 bytes"), std::string::npos);
  text.resize(InputLimits::kMaxBytes);
  EXPECT_TRUE(load_config_text(text, "t").ok()) << joined(load_config_text(text, "t"));
}

TEST(ConfigStrict, ListsAreBoundedWhileParsing) {
  // 10^6 entries do not fit in 1 MiB (two bytes each at the least): the size limit refuses them first.
  std::string million = minimal() + "extra: [";
  for (int i = 0; i < 1000000; ++i) million += "0,";
  million += "0]\n";
  const auto r = load_config_text(million, "m");
  ASSERT_EQ(r.errors.size(), 1u) << joined(r);
  EXPECT_NE(r.errors[0].found.find("a configuration of 2"), std::string::npos) << r.errors[0].found;
  // 400 000 entries within the size limit: refused by the list bound at the 257th entry, before
  // any node tree is built (no "unknown key" error: the schema never saw the file).
  std::string many = minimal({"body"}) + "body:\n  reference_point_m: [";
  for (int i = 0; i < 400000; ++i) many += "0,";
  many += "0]\n";
  ASSERT_LT(many.size(), InputLimits::kMaxBytes);
  const auto l = load_config_text(many, "l");
  ASSERT_EQ(l.errors.size(), 1u) << joined(l);
  EXPECT_EQ(l.errors[0].path, "body.reference_point_m");
  EXPECT_EQ(l.errors[0].line, lines(minimal({"body"})) + 2);
  EXPECT_NE(l.errors[0].found.find("a list of more than 256 entries"), std::string::npos) << l.errors[0].found;
  // Within the parse bound the schema's own count applies: 65 targets are refused as such.
  std::string targets = "survey:\n  tunnel: {azimuth_deg: 270, grade_deg: 0, cross_fall_deg: 0}\n  targets:\n";
  for (int i = 1; i <= 65; ++i)
    targets += "    - {id: " + std::to_string(i) + ", latitude_deg: 34, longitude_deg: 108, altitude_m: 400}\n";
  const std::string rest = minimal();
  const auto t = load_config_text(targets + rest.substr(rest.find("target:")), "t");
  ASSERT_EQ(t.errors.size(), 1u) << joined(t);
  EXPECT_EQ(format_error(t.errors[0], "t"), "t:4: survey.targets: found a list of 65, expected a list of 1..64 entries");
  // Nine LiDAR units: at most eight.
  std::string units = minimal();
  for (int i = 1; i <= 8; ++i) units += "    - {name: u" + std::to_string(i) + ", port: " + std::to_string(3000 + i) + ", source_address: 127.0.0.1}\n";
  const auto u = load_config_text(units, "u");
  ASSERT_EQ(u.errors.size(), 1u) << joined(u);
  EXPECT_EQ(u.errors[0].expected, "a list of 1..8 entries");
}

TEST(ConfigStrict, AliasesDepthAndSecondDocumentsAreRefused) {
  const auto alias = load_config_text(minimal({"body"}) + "body:\n  reference_point_m: &p [0, 0, 0]\n  again: *p\n", "a");
  ASSERT_EQ(alias.errors.size(), 1u) << joined(alias);
  EXPECT_EQ(alias.errors[0].path, "body.again");
  EXPECT_NE(alias.errors[0].found.find("an alias"), std::string::npos);
  std::string deep = minimal() + "deep: ";
  for (int i = 0; i < 40; ++i) deep += "[";
  for (int i = 0; i < 40; ++i) deep += "]";
  const auto d = load_config_text(deep + "\n", "d");
  ASSERT_EQ(d.errors.size(), 1u) << joined(d);
  EXPECT_NE(d.errors[0].found.find("nested more than 16 deep"), std::string::npos) << d.errors[0].found;
  const auto two = load_config_text(minimal() + "---\n" + minimal(), "two");
  ASSERT_EQ(two.errors.size(), 1u) << joined(two);
  EXPECT_NE(two.errors[0].found.find("a second YAML document"), std::string::npos);
}

TEST(ConfigStrict, AKeyWithoutAValueIsAnErrorNotItsDefault) {
  const std::string base = minimal({"outputs"});
  const auto r = load_config_text(base + "outputs:\n  modbus:\n    writes_enabled:\n    port: 1502\n", "v");
  ASSERT_EQ(r.errors.size(), 1u) << joined(r);
  EXPECT_EQ(format_error(r.errors[0], "v"), "v:" + std::to_string(lines(base) + 3) +
                                                ": outputs.modbus.writes_enabled: found the key without a value, "
                                                "expected true or false");
  // null and ~ are no value either; an empty map of a section stays allowed (its defaults).
  EXPECT_EQ(load_config_text(base + "outputs:\n  modbus: {port: ~}\n", "v").errors.size(), 1u);
  EXPECT_EQ(load_config_text(base + "outputs:\n  modbus: {port: null}\n", "v").errors.size(), 1u);
  const auto section = load_config_text(base + "outputs:\n", "v");
  ASSERT_EQ(section.errors.size(), 1u) << joined(section);
  EXPECT_EQ(section.errors[0].path, "outputs");
  EXPECT_EQ(section.errors[0].found, "the key without a value");
  EXPECT_TRUE(load_config_text(base + "outputs: {}\n", "v").ok());
}

TEST(ConfigStrict, EverySectionIsRequiredAndAllMissingOnesAreListed) {
  const std::string text = minimal({"fusion", "status"});
  const auto r = load_config_text(text, "cut");
  ASSERT_EQ(r.errors.size(), 1u) << joined(r);
  EXPECT_EQ(format_error(r.errors[0], "cut"),
            "cut:" + std::to_string(lines(text)) +
                ": found the section(s) fusion, status missing, expected every section: survey, target, lidar, ins, "
                "body, perception, fusion, outputs, logging, realtime, status (an empty one as 'name: {}')");
  // The first half of the example rig, as a file caught while it is being written.
  std::ifstream in(rig());
  std::stringstream whole;
  whole << in.rdbuf();
  const std::string half = whole.str().substr(0, whole.str().size() / 2);
  const auto h = load_config_text(half, "half");
  ASSERT_FALSE(h.ok());
  EXPECT_NE(joined(h).find("section(s) fusion, outputs, logging, realtime, status missing"), std::string::npos) << joined(h);
}

TEST(ConfigStrict, ModbusWritesAreOffUnlessTheFileTurnsThemOn) {
  const auto r = load_config_text(minimal(), "w");
  ASSERT_TRUE(r.ok()) << joined(r);
  EXPECT_FALSE(r.config.outputs.modbus.writes_enabled);
  const auto on = load_config_text(minimal({"outputs"}) + "outputs:\n  modbus: {writes_enabled: true}\n", "w");
  ASSERT_TRUE(on.ok()) << joined(on);
  EXPECT_TRUE(on.config.outputs.modbus.writes_enabled);
}

TEST(ConfigStrict, TheStatusSocketPathFitsSunPath) {
  const std::string base = minimal({"status"});
  const std::string fits = "/" + std::string(106, 's');
  EXPECT_TRUE(load_config_text(base + "status: {socket_path: " + fits + "}\n", "s").ok());
  const auto r = load_config_text(base + "status: {socket_path: " + fits + "x}\n", "s");
  ASSERT_EQ(r.errors.size(), 1u) << joined(r);
  EXPECT_EQ(format_error(r.errors[0], "s"),
            "s:" + std::to_string(lines(base) + 1) +
                ": status.socket_path: found a path of 108 bytes, bound first at 108 bytes, expected 1..107 bytes "
                "(a unix socket address holds at most that: sun_path), its folder at most 90 (it is bound in a "
                "private folder beside it first, then renamed into place)");
  // A short name in a long folder: the path fits, the private folder it is bound in first does not.
  const auto deep = load_config_text(
      base + "status: {socket_path: /run/rhposd/" + std::string(85, 'd') + "/s.sock}\n", "s");
  ASSERT_EQ(deep.errors.size(), 1u) << joined(deep);
  EXPECT_NE(deep.errors[0].found.find("a path of 104 bytes, bound first at 114 bytes"), std::string::npos)
      << joined(deep);
  const auto tooLong = load_config_text(base + "status: {socket_path: /" + std::string(199, 'p') + "}\n", "s");
  EXPECT_EQ(tooLong.errors.size(), 1u) << joined(tooLong);
  EXPECT_EQ(load_config_text(base + "status: {socket_path: \"\"}\n", "s").errors.size(), 1u);
}

TEST(ConfigStrict, ModbusUnitIdsZeroAnd255AreRefusedWithTheReason) {
  const std::string base = minimal({"outputs"});
  for (const char* id : {"0", "255", "248"}) {
    const auto r = load_config_text(base + "outputs:\n  modbus: {unit_id: " + id + "}\n", "u");
    ASSERT_EQ(r.errors.size(), 1u) << id << ": " << joined(r);
    EXPECT_EQ(r.errors[0].found, std::string("'") + id + "'");
    EXPECT_EQ(r.errors[0].expected,
              "an integer in 1..247 (0 is the broadcast address, which no server answers, and 248-255 are reserved "
              "by the Modbus specification)");
  }
  for (const char* id : {"1", "247"})
    EXPECT_TRUE(load_config_text(base + "outputs:\n  modbus: {unit_id: " + id + "}\n", "u").ok()) << id;
  const std::string noins = minimal({"ins"});
  EXPECT_EQ(load_config_text(noins + "ins:\n  modbus_tcp: {unit_id: 0}\n", "u").errors.size(), 1u);
  EXPECT_EQ(load_config_text(noins + "ins:\n  modbus_tcp: {unit_id: 255}\n", "u").errors.size(), 1u);
}

TEST(ConfigStrict, RunTimeFailuresAreFoundUpFront) {
  const std::string base = minimal({"outputs"});
  const auto addr = load_config_text(base + "outputs:\n  modbus: {address: 10.0.0.300}\n", "a");
  ASSERT_EQ(addr.errors.size(), 1u) << joined(addr);
  EXPECT_EQ(addr.errors[0].path, "outputs.modbus.address");
  const auto can = load_config_text(base + "outputs:\n  can: {interface: a-very-long-can-name}\n", "c");
  ASSERT_EQ(can.errors.size(), 1u) << joined(can);
  EXPECT_EQ(can.errors[0].expected, "at most 15 characters (IFNAMSIZ), or empty for no bus");
  const auto rtu = load_config_text(base + "outputs:\n  modbus: {rtu: {device: /dev/ttyUSB0}}\n", "r");
  ASSERT_EQ(rtu.errors.size(), 1u) << joined(rtu);
  EXPECT_EQ(rtu.errors[0].path, "outputs.modbus.rtu.device");
  const auto bind = load_config_text(minimal() + "    - {name: b, port: 3368, source_address: 127.0.0.1, bind_address: localhost}\n", "b");
  ASSERT_EQ(bind.errors.size(), 1u) << joined(bind);
  EXPECT_EQ(bind.errors[0].path, "lidar.units[1].bind_address");
}

TEST(ConfigStrict, EndpointChangesAreNamedAndTheAllowKeyIsRead) {
  const auto a = load_config_file(rig());
  ASSERT_TRUE(a.ok());
  Config b = a.config;
  EXPECT_TRUE(endpoint_changes(a.config, b).empty());
  b.logging.level = "debug";
  b.fusion.gate_chi2 = 7.81;
  EXPECT_TRUE(endpoint_changes(a.config, b).empty()) << "tuning is not an endpoint";
  b.outputs.modbus.port = 1502;
  b.status.socket_path = "/run/elsewhere.sock";
  b.lidar.units[2].bind_address = "10.0.0.2";
  b.outputs.modbus.writes_enabled = !a.config.outputs.modbus.writes_enabled;
  const auto changes = endpoint_changes(a.config, b);
  ASSERT_EQ(changes.size(), 4u);
  EXPECT_EQ(changes[0], "outputs.modbus.port: 502 -> 1502");
  EXPECT_EQ(changes[2], "status.socket_path: '/run/rhposd/status.sock' -> '/run/elsewhere.sock'");
  EXPECT_EQ(changes[3], "lidar.units[2].bind_address: '0.0.0.0' -> '10.0.0.2'");
  Config c = a.config;
  c.outputs.can.interface = "can1";
  c.ins.device = "/dev/rhpos-ins";
  c.lidar.units.pop_back();
  EXPECT_EQ(endpoint_changes(a.config, c).size(), 3u);
  // Who may talk to the daemon, and where it writes, are endpoints too.
  Config d = a.config;
  d.outputs.modbus.writers.push_back("10.0.0.99");
  d.outputs.modbus.readers.push_back("10.0.0.98");
  d.lidar.units[0].source_address = "10.0.0.97";
  d.lidar.units[1].source_port = 4000;
  d.recording.enabled = !a.config.recording.enabled;
  d.recording.directory = "/srv/elsewhere";
  const auto who = endpoint_changes(a.config, d);
  ASSERT_EQ(who.size(), 6u);
  for (const char* key : {"outputs.modbus.readers: ", "outputs.modbus.writers: ", "lidar.units[0].source_address: '",
                          "lidar.units[1].source_port: ", "recording.enabled: ", "recording.directory: '"})
    EXPECT_TRUE(std::any_of(who.begin(), who.end(), [&](const std::string& c) { return c.rfind(key, 0) == 0; }))
        << key << " not named";
  // The key that allows them: off by default, read from the file, printed by --check.
  EXPECT_FALSE(a.config.allow_reload_of_endpoints);
  const auto allowed = load_config_text(minimal() + "allow_reload_of_endpoints: true\n", "e");
  ASSERT_TRUE(allowed.ok()) << joined(allowed);
  EXPECT_TRUE(allowed.config.allow_reload_of_endpoints);
  EXPECT_NE(dump_config(allowed.config).find("allow_reload_of_endpoints: true"), std::string::npos);
}

TEST(ConfigStrict, RunningOutOfMemoryWhileLoadingIsAnErrorNotAnAbort) {
  // In a child whose address space is capped just above what it uses, loading a large (valid-size)
  // file must fail with the loader's message; an abort or a crash ends the child by a signal.
  // Under an emulator (the arm64 tests under qemu-user) the cap applies to the emulator's own
  // address space, not the program's: the child cannot run out where the test expects.
  if (std::getenv("RHPOS_UNDER_EMULATOR")) GTEST_SKIP() << "address-space cap not meaningful under an emulator";
  // AddressSanitizer's allocator serves from its own reserved arenas and reports a failed
  // allocation itself: the cap cannot show the loader's own handling there.
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "address-space cap not meaningful under AddressSanitizer";
#endif
  std::string text = minimal() + "# ";
  text.resize(InputLimits::kMaxBytes - 2, 'x');
  text += "\n";
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    std::ifstream status("/proc/self/status");
    long vm_kib = 0;
    for (std::string line; std::getline(status, line);)
      if (line.rfind("VmSize:", 0) == 0) vm_kib = std::stol(line.substr(7));
    std::vector<void*> hog;
    hog.reserve(1 << 14);
    const rlimit cap{static_cast<rlim_t>(vm_kib + (64 << 10)) * 1024, static_cast<rlim_t>(vm_kib + (64 << 10)) * 1024};
    if (vm_kib == 0 || setrlimit(RLIMIT_AS, &cap) != 0) _exit(3);
    // Every byte under the cap taken, then 256 KiB given back: room for an error message, none for
    // the loader's copies of a 1 MiB text.
    while (hog.size() < hog.capacity())
      if (void* p = std::malloc(64 << 10)) hog.push_back(p);
      else break;
    for (int i = 0; i < 4 && !hog.empty(); ++i) {
      std::free(hog.back());
      hog.pop_back();
    }
    const auto r = load_config_text(text, "oom");
    const bool said = r.errors.size() == 1 && r.errors[0].found == "memory running out while loading the configuration";
    _exit(said ? 0 : r.ok() ? 2 : 1);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status)) << "the child ended by signal " << WTERMSIG(status);
  EXPECT_EQ(WEXITSTATUS(status), 0) << "1: another error, 2: loaded (the cap too high), 3: no cap set";
}

TEST(Config, InsPlausibilityLimitsAreReadAndRangeChecked) {
  const auto rig_r = load_config_file(rig());
  ASSERT_TRUE(rig_r.ok());
  EXPECT_TRUE(rig_r.config.ins.plausibility.enabled);
  EXPECT_DOUBLE_EQ(rig_r.config.ins.plausibility.max_speed_mps, 1.0);
  EXPECT_DOUBLE_EQ(rig_r.config.ins.plausibility.max_angular_rate_dps, 60.0);
  const auto set = load_config_text(minimal({"ins"}) +
                                        "ins:\n  plausibility:\n    max_speed_mps: 0.5\n    step_confirm_s: 1.5\n",
                                    "set");
  ASSERT_TRUE(set.ok()) << format_errors(set.errors, "set");
  EXPECT_DOUBLE_EQ(set.config.ins.plausibility.max_speed_mps, 0.5);
  EXPECT_DOUBLE_EQ(set.config.ins.plausibility.step_confirm_s, 1.5);
  EXPECT_DOUBLE_EQ(set.config.ins.plausibility.max_acceleration_mps2, 15.0);  // the default stays
  const auto bad = load_config_text(minimal({"ins"}) + "ins:\n  plausibility:\n    max_speed_mps: 0\n", "bad");
  ASSERT_EQ(bad.errors.size(), 1u) << format_errors(bad.errors, "bad");
  EXPECT_EQ(format_error(bad.errors[0], "bad"),
            "bad:" + std::to_string(lines(minimal({"ins"})) + 3) +
                ": ins.plausibility.max_speed_mps: found '0', expected a number in 0.01..20 m/s");
}
