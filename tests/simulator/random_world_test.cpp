// The random scenario: the same seed gives the same world and files, every drawn value lies in its
// documented range (docs/random-worlds.md), the configuration is a valid commissioning configuration,
// 2-unit, no-$GTIMU and NMEA worlds occur and run, a blinded unit sees nothing of the target, and the
// vibration's amplitude follows from its peak acceleration.
#include <unistd.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "config/loader.hpp"
#include "config/schema.hpp"
#include "tools/simulator/inspect.hpp"
#include "tools/simulator/run.hpp"
#include "tools/simulator/scenario.hpp"

namespace rhpos::sim {
namespace {

namespace fs = std::filesystem;

const config::Config& paper_rig() {
  static const config::Config rig = [] {
    const auto r = config::load_config_file(std::string(RHPOS_SOURCE_DIR) + "/config/ebz200s-paper-rig.yaml");
    EXPECT_TRUE(r.ok()) << config::format_errors(r.errors, "rig");
    return r.config;
  }();
  return rig;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

struct World {
  Scenario scenario;
  config::Config config;
};

World draw(uint64_t seed, double duration_s = 60) {
  World w;
  std::string error;
  EXPECT_TRUE(make_random_scenario(seed, duration_s, paper_rig(), w.scenario, w.config, error)) << error;
  return w;
}

/// Simulates a drawn world into `dir`; the setup is returned for its truth.
void run_world(const World& w, uint64_t seed, const fs::path& dir, SimulationSetup& setup,
               std::vector<CastRecord>* capture = nullptr) {
  std::string error;
  ASSERT_TRUE(build_setup(w.scenario, w.config, seed, setup, error)) << error;
  RunOptions opt;
  opt.out_dir = dir.string();
  opt.seed = seed;
  opt.rig_source = "ebz200s-paper-rig.yaml";
  opt.capture = capture;
  fs::remove_all(dir);
  RunSummary summary;
  ASSERT_TRUE(simulate_run(w.scenario, setup, opt, summary, error)) << error;
}

/// This process's temporary folders: named by its pid (parallel runs never meet), all removed
/// when the tests end, passed or failed.
std::string temp_prefix() { return "rhpos_random_" + std::to_string(::getpid()) + "_"; }
fs::path temp(const std::string& name) { return fs::temp_directory_path() / (temp_prefix() + name); }
class RemoveTemporaryFolders : public ::testing::Environment {
 public:
  void TearDown() override {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(fs::temp_directory_path(), ec))
      if (e.path().filename().string().rfind(temp_prefix(), 0) == 0) fs::remove_all(e.path(), ec);
  }
};
[[maybe_unused]] ::testing::Environment* const kRemoveTemporaryFolders =
    ::testing::AddGlobalTestEnvironment(new RemoveTemporaryFolders);

TEST(RandomWorld, SameSeedSameWorldAndFiles) {
  const World a = draw(11, 0.4), b = draw(11, 0.4);
  ASSERT_EQ(a.scenario.params.all().size(), b.scenario.params.all().size());
  for (size_t i = 0; i < a.scenario.params.all().size(); ++i) {
    EXPECT_EQ(a.scenario.params.all()[i].key, b.scenario.params.all()[i].key);
    EXPECT_EQ(a.scenario.params.all()[i].value, b.scenario.params.all()[i].value) << a.scenario.params.all()[i].key;
  }
  EXPECT_EQ(config::dump_config(a.config), config::dump_config(b.config));
  SimulationSetup sa, sb;
  run_world(a, 11, temp("same_a"), sa);
  run_world(b, 11, temp("same_b"), sb);
  for (const char* f : {"config.yaml", "lidar.pcap", "ins.log", "truth.csv", "manifest.yaml"}) {
    const std::string x = slurp(temp("same_a") / f), y = slurp(temp("same_b") / f);
    EXPECT_FALSE(x.empty()) << f;
    EXPECT_TRUE(x == y) << f << " differs between two runs of seed 11";
  }
  // The duration changes the run's length, not the world: the tunnel and the rig stay.
  const World longer = draw(11, 90);
  for (const char* k : {"tunnel_width_m", "tunnel_height_m", "target_radius_m", "unit_left_pitch_deg", "range_noise_m"})
    EXPECT_EQ(a.scenario.params.get(k), longer.scenario.params.get(k)) << k;
}

TEST(RandomWorld, DifferentSeedsDifferentWorlds) {
  std::set<double> widths;
  std::set<std::string> configs;
  for (uint64_t seed = 1; seed <= 30; ++seed) {
    const World w = draw(seed);
    widths.insert(w.scenario.params.get("tunnel_width_m"));
    configs.insert(config::dump_config(w.config));
  }
  EXPECT_EQ(widths.size(), 30u);
  EXPECT_EQ(configs.size(), 30u);
}

struct Range {
  const char* key;
  double lo, hi;
};

// The documented distributions (docs/random-worlds.md).
const Range kRanges[] = {
    {"tunnel_width_m", 4, 6},          {"tunnel_height_m", 3.2, 4.5},     {"roof_above_target_m", 0.35, 0.6},
    {"target_radius_m", 0.10, 0.20},   {"lookalike_scale", 0.8, 1.3},     {"lookalike_distance_m", 1, 3},
    {"cables", 0, 6},                  {"range_noise_m", 0.015, 0.035},   {"dust_dropout", 0, 0.10},
    {"dust_spurious", 0, 0.01},        {"ins_gm_sigma_mps2", 1e-4, 1e-3}, {"ins_gm_time_s", 10, 60},
    {"ins_accel_bias_e_mps2", -5e-4, 5e-4}, {"ins_accel_bias_n_mps2", -5e-4, 5e-4},
    {"ins_accel_bias_u_mps2", -5e-4, 5e-4}, {"ins_heading_bias_value_deg", -0.03, 0.03},
    {"ins_pitch_bias_value_deg", -0.03, 0.03}, {"ins_roll_bias_value_deg", -0.03, 0.03},
    {"ins_latency_s", 0, 0.005},       {"vibration_accel_mps2", 0, 10},   {"vibration_hz", 8, 30},
    {"vibration_deg", 0, 0.05},
};
const Range kSdriveRanges[] = {
    {"sdrive_speed_mps", 0.05, 0.2}, {"sdrive_heading_deg", 0, 25}, {"sdrive_start_distance_m", 2.5, 7},
    {"sdrive_pitch_deg", 0, 6},      {"sdrive_roll_deg", 0, 6},
};

TEST(RandomWorld, EveryDrawWithinItsDocumentedRange) {
  std::map<std::string, int> seen;
  const double duration_s = 60;
  for (uint64_t seed = 1; seed <= 200; ++seed) {
    const World w = draw(seed, duration_s);
    const ScenarioParams& p = w.scenario.params;
    for (const auto& r : kRanges) {
      EXPECT_GE(p.get(r.key), r.lo) << r.key << " seed " << seed;
      EXPECT_LE(p.get(r.key), r.hi) << r.key << " seed " << seed;
    }
    const double rise = p.get("roof_arch_rise_m");
    EXPECT_TRUE(rise == 0 || (rise >= 0.3 && rise <= 0.8)) << "seed " << seed << " rise " << rise;
    ++seen[rise > 0 ? "arched" : "flat"];
    EXPECT_NEAR(w.config.target.radius_m, p.get("target_radius_m"), 1e-12);
    EXPECT_NEAR(w.config.perception.range_noise_m, p.get("range_noise_m"), 1e-12);
    EXPECT_NEAR(p.get("lookalike_radius_m"), p.get("lookalike_scale") * p.get("target_radius_m"), 1e-12);
    // The angular vibration stays within the drawn acceleration 6 m from the pivot.
    EXPECT_LE(p.get("vibration_deg"),
              sim::Vibration::angle_for_peak_accel_deg(p.get("vibration_accel_mps2"), p.get("vibration_hz"), 6.0) + 1e-12)
        << "seed " << seed;
    // The look-alike's centre is where its distance says.
    const Eigen::Vector3d l(p.get("lookalike_x_m"), p.get("lookalike_y_m"), p.get("lookalike_z_m"));
    EXPECT_NEAR(l.norm(), p.get("lookalike_distance_m"), 1e-9) << "seed " << seed;

    // Rig: 2 or 3 units of the paper rig, names and ports kept, each jittered within its bounds.
    ASSERT_GE(w.config.lidar.units.size(), 2u);
    ASSERT_LE(w.config.lidar.units.size(), 3u);
    ++seen[std::to_string(w.config.lidar.units.size()) + " units"];
    for (const auto& u : w.config.lidar.units) {
      const config::LidarUnit* paper = nullptr;
      for (const auto& q : paper_rig().lidar.units)
        if (q.name == u.name) paper = &q;
      ASSERT_NE(paper, nullptr) << u.name;
      EXPECT_EQ(u.port, paper->port);
      const auto& a = u.extrinsics.position_m;
      const auto& b = paper->extrinsics.position_m;
      EXPECT_LE(std::abs(a[0] - b[0]), 0.3);
      EXPECT_LE(std::abs(a[1] - b[1]), 0.3);
      EXPECT_LE(std::abs(a[2] - b[2]), 0.15);
      const auto& r = u.extrinsics.rotation_deg;
      EXPECT_TRUE(r.yaw >= 175 && r.yaw <= 185 && r.pitch >= 4 && r.pitch <= 12 && r.roll >= -2 && r.roll <= 2)
          << u.name << " seed " << seed;
    }

    // INS set-up: the configuration says what the world sends.
    const bool nmea = w.config.ins.protocol == config::InsProtocol::kNmea;
    EXPECT_EQ(nmea, p.flag("ins_protocol"));
    EXPECT_EQ(w.config.ins.use_imu, p.flag("ins_use_imu"));
    EXPECT_FALSE(nmea && w.config.ins.use_imu);
    ++seen[nmea ? "nmea" : w.config.ins.use_imu ? "gpfpd+gtimu" : "gpfpd only"];

    // Motion.
    if (!p.flag("motion")) {
      ++seen["s-drive"];
      for (const auto& r : kSdriveRanges) {
        EXPECT_GE(p.get(r.key), r.lo) << r.key << " seed " << seed;
        EXPECT_LE(p.get(r.key), r.hi) << r.key << " seed " << seed;
      }
    } else if (p.get("stations") == 1) {
      ++seen["standing fallback"];
    } else {
      ++seen["stations"];
      const int n = static_cast<int>(p.get("stations"));
      EXPECT_TRUE(n >= 3 && n <= 6) << "seed " << seed;
      EXPECT_TRUE(p.get("station_turn_dps") >= 5 && p.get("station_turn_dps") <= 15);
      EXPECT_TRUE(p.get("station_speed_mps") >= 0.05 && p.get("station_speed_mps") <= 0.2);
      for (int k = 1; k <= n; ++k) {
        const std::string s = "station" + std::to_string(k) + "_";
        EXPECT_TRUE(p.get(s + "hold_s") >= 4 && p.get(s + "hold_s") <= 10) << s << " seed " << seed;
        EXPECT_LE(std::abs(p.get(s + "yaw_deg")), 25) << s;
        EXPECT_LE(std::abs(p.get(s + "pitch_deg")), 6) << s;
        EXPECT_LE(std::abs(p.get(s + "roll_deg")), 6) << s;
        if (k > 1) {
          EXPECT_TRUE(p.get(s + "advance_m") >= 0 && p.get(s + "advance_m") <= 2) << s;
        }
      }
    }

    // Occlusion: a cover and the blinded units within the run, at most 10 s, distinct units.
    const double c0 = p.get("occlusion_start_s"), c1 = p.get("occlusion_end_s");
    if (c1 > c0) {
      ++seen["cover"];
      EXPECT_LE(c1 - c0, 10);
      EXPECT_GE(c0, 0);
      EXPECT_LE(c1, duration_s);
    }
    const int ua = static_cast<int>(p.get("blind_a_unit")), ub = static_cast<int>(p.get("blind_b_unit"));
    if (ua >= 0) {
      ++seen[ub >= 0 ? "two blinded" : "one blinded"];
      EXPECT_LT(ua, static_cast<int>(w.config.lidar.units.size()));
      EXPECT_NE(ua, ub);
      EXPECT_LE(p.get("blind_a_end_s") - p.get("blind_a_start_s"), 10);
      EXPECT_LE(p.get("blind_a_end_s"), duration_s);
    }
    if (ub >= 0) {
      EXPECT_LT(ub, static_cast<int>(w.config.lidar.units.size()));
    }
    if (p.flag("person")) {
      ++seen["person"];
      EXPECT_LE(p.get("person_start_s"), 0.7 * duration_s);
      const double len = p.get("person_end_s") - p.get("person_start_s");
      EXPECT_TRUE(len >= 5 && len <= 20);
    }
    if (p.flag("duct")) ++seen["duct"];

    // The run: the target behind the machine at 2.5-11 m for most of it.
    SimulationSetup setup;
    std::string error;
    ASSERT_TRUE(build_setup(w.scenario, w.config, seed, setup, error)) << "seed " << seed << ": " << error;
    int in_band = 0, samples = 0;
    for (double t = 0; t <= duration_s; t += 0.5, ++samples) {
      const TruthRow row = truth_at(setup, t);
      const double d = std::hypot(row.x_m, row.y_m);
      in_band += d >= 2.5 && d <= 11.0;
      EXPECT_GT(row.y_m, 0) << "seed " << seed << " t " << t << ": the reference point is past the target";
    }
    EXPECT_GE(in_band, 0.85 * samples) << "seed " << seed;
  }
  for (const char* k : {"arched", "flat", "2 units", "3 units", "nmea", "gpfpd+gtimu", "gpfpd only", "s-drive",
                        "stations", "cover", "one blinded", "two blinded", "person", "duct"})
    EXPECT_GT(seen[k], 0) << k << " never occurred in 200 worlds";
  EXPECT_LE(seen["standing fallback"], 4) << "the motion draws fall back too often";
  for (const auto& [k, n] : seen) std::printf("  %-18s %3d of 200\n", k.c_str(), n);
}

TEST(RandomWorld, ConfigurationIsTheCommissioningOne) {
  for (uint64_t seed = 1; seed <= 40; ++seed) {
    const World w = draw(seed);
    const std::string text = config::dump_config(w.config);
    const auto loaded = config::load_config_text(text, "random.yaml");
    ASSERT_TRUE(loaded.ok()) << "seed " << seed << ":\n" << config::format_errors(loaded.errors, "random.yaml");
    // Every key a commissioning engineer does not set is at its default; the rest is the world's.
    config::Config expected;
    expected.survey = paper_rig().survey;
    expected.target.radius_m = w.scenario.params.get("target_radius_m");
    expected.lidar.units = w.config.lidar.units;
    expected.ins.protocol = w.config.ins.protocol;
    expected.ins.use_imu = w.config.ins.use_imu;
    expected.ins.baud = paper_rig().ins.baud;
    expected.ins.expected_rate_hz = 100;
    expected.ins.extrinsics = paper_rig().ins.extrinsics;
    expected.body = paper_rig().body;
    expected.perception.body_mask = paper_rig().perception.body_mask;
    expected.perception.body_mask_count = paper_rig().perception.body_mask_count;
    expected.perception.range_noise_m = w.scenario.params.get("range_noise_m");
    EXPECT_EQ(config::dump_config(expected), text) << "seed " << seed;
  }
}

TEST(RandomWorld, TwoUnitNoImuAndNmeaWorldsRun) {
  // The first worlds of each kind among the seeds.
  uint64_t two_units = 0, no_imu = 0, nmea = 0;
  for (uint64_t seed = 1; seed <= 100 && !(two_units && no_imu && nmea); ++seed) {
    const World w = draw(seed, 3);
    if (!two_units && w.config.lidar.units.size() == 2) two_units = seed;
    if (!no_imu && w.config.ins.protocol == config::InsProtocol::kGpfpd && !w.config.ins.use_imu) no_imu = seed;
    if (!nmea && w.config.ins.protocol == config::InsProtocol::kNmea) nmea = seed;
  }
  ASSERT_TRUE(two_units && no_imu && nmea);
  for (uint64_t seed : {two_units, no_imu, nmea}) {
    const World w = draw(seed, 3);
    const fs::path dir = temp("run_" + std::to_string(seed));
    SimulationSetup setup;
    run_world(w, seed, dir, setup);
    const auto cfg = config::load_config_file((dir / "config.yaml").string());
    ASSERT_TRUE(cfg.ok()) << config::format_errors(cfg.errors, "config.yaml");
    EXPECT_EQ(cfg.config.lidar.units.size(), w.config.lidar.units.size());
    EXPECT_EQ(cfg.config.ins.use_imu, w.config.ins.use_imu);
    InspectResult r;
    std::string error;
    ASSERT_TRUE(inspect_run(dir.string(), r, error)) << error;
    ASSERT_EQ(r.units.size(), w.config.lidar.units.size());
    for (const auto& u : r.units) {
      EXPECT_GT(u.revolutions, 20u) << u.name;  // 3 s at 10 Hz
      EXPECT_EQ(u.bad_packets, 0u) << u.name;
    }
    EXPECT_TRUE(r.has_truth);
    const std::string ins = slurp(dir / "ins.log");
    const bool is_nmea = w.config.ins.protocol == config::InsProtocol::kNmea;
    EXPECT_EQ(ins.find("$GPGGA") != std::string::npos, is_nmea) << "seed " << seed;
    EXPECT_EQ(ins.find("$GPFPD") != std::string::npos, !is_nmea) << "seed " << seed;
    EXPECT_EQ(ins.find("$GTIMU") != std::string::npos, w.config.ins.use_imu) << "seed " << seed;
    const std::string manifest = slurp(dir / "manifest.yaml");
    EXPECT_NE(manifest.find("scenario: random"), std::string::npos);
    for (const auto& q : w.scenario.params.all())
      EXPECT_NE(manifest.find("\n  " + q.key + ": "), std::string::npos) << q.key << " missing from the manifest";
  }
}

TEST(Scenario, ARunsBaudIsRaisedByTheConfigurationsOwnRule) {
  // 200 Hz on 115200 baud without $GTIMU: the simulator raises the baud, and the run's config.yaml
  // must pass --check (one rule for both, which assumes $GTIMU may be on the line).
  for (const bool use_imu : {false, true}) {
    Scenario sc;
    std::string error;
    ASSERT_TRUE(make_scenario("s-curve", sc, error)) << error;
    ASSERT_TRUE(sc.params.set_assignment("ins_rate_hz=200", error)) << error;
    ASSERT_TRUE(sc.params.set_assignment("duration_s=1", error)) << error;
    config::Config rig = paper_rig();
    rig.ins.baud = 115200;
    rig.ins.use_imu = use_imu;
    SimulationSetup setup;
    ASSERT_TRUE(build_setup(sc, rig, 1, setup, error)) << error;
    EXPECT_GE(setup.config.ins.baud, config::min_ins_baud(config::InsProtocol::kGpfpd, 200)) << "use_imu " << use_imu;
    const auto loaded = config::load_config_text(config::dump_config(setup.config), "run.yaml");
    EXPECT_TRUE(loaded.ok()) << "use_imu " << use_imu << ": " << config::format_errors(loaded.errors, "run.yaml");
  }
}

TEST(RandomWorld, BlindedUnitSeesNothingOfTheTarget) {
  Scenario sc;
  std::string error;
  ASSERT_TRUE(make_scenario("static-grid", sc, error)) << error;
  for (const char* s : {"duration_s=0.6", "blind_a_unit=0", "blind_a_start_s=0", "blind_a_end_s=0.3"})
    ASSERT_TRUE(sc.params.set_assignment(s, error)) << error;
  SimulationSetup setup;
  ASSERT_TRUE(build_setup(sc, paper_rig(), 3, setup, error)) << error;
  std::vector<CastRecord> cast;
  RunOptions opt;
  opt.seed = 3;
  opt.capture = &cast;
  opt.out_dir = temp("blind").string();
  fs::remove_all(opt.out_dir);
  RunSummary summary;
  ASSERT_TRUE(simulate_run(sc, setup, opt, summary, error)) << error;
  std::map<std::pair<int, bool>, int> on_target;  // (unit, blinded interval) -> target returns
  for (const auto& c : cast)
    if (c.material == Material::kTarget) ++on_target[{c.unit, c.t_s < 0.3}];
  EXPECT_EQ(on_target[std::make_pair(0, true)], 0);
  EXPECT_GT(on_target[std::make_pair(0, false)], 10);
  EXPECT_GT(on_target[std::make_pair(1, true)], 10);
}

TEST(RandomWorld, VibrationPeaksAtItsAcceleration) {
  for (double f : {8.0, 17.0, 30.0}) {
    Vibration v;
    v.frequency_hz = f;
    v.position_m = Vibration::position_for_peak_accel_m(10.0, f);
    v.on_intervals_s = {{0, 200}};
    const double h = 1e-4;
    double peak = 0;
    for (double t = 1; t < 199; t += 0.00037) {
      Eigen::Vector3d a, b, c;
      fusion::YprDeg ya, yb, yc;
      v.at(t - h, a, ya);
      v.at(t, b, yb);
      v.at(t + h, c, yc);
      peak = std::max(peak, std::abs((a.x() - 2 * b.x() + c.x()) / (h * h)));
    }
    EXPECT_LE(peak, 10.0 * 1.001) << f;
    EXPECT_GE(peak, 9.5) << f;
  }
}

TEST(RandomWorld, CommandLineListsTheDrawnValues) {
  const std::string rhpos = std::string(RHPOS_BINARY_DIR) + "/tools/rhpos";
  if (!fs::exists(rhpos)) GTEST_SKIP() << "rhpos not built";
  const std::string cmd = "cd " + std::string(RHPOS_SOURCE_DIR) + " && " + rhpos + " simulate random --seed 5 --list";
  FILE* pipe = popen(cmd.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string out;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof buf, pipe)) out.append(buf, n);
  EXPECT_EQ(pclose(pipe), 0);
  const World w = draw(5);
  for (const auto& q : w.scenario.params.all()) {
    char value[64];
    std::snprintf(value, sizeof value, "%-12.6g", q.value);
    EXPECT_NE(out.find(q.key), std::string::npos) << q.key;
    EXPECT_NE(out.find(std::string(value)), std::string::npos) << q.key << " = " << value;
  }
}

}  // namespace
}  // namespace rhpos::sim
