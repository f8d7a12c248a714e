// rhpos calibrate on whole simulated commissioning runs (docs/commissioning.md): over 20 seeds,
// each with its own rig built up to 1 degree and 3 cm off the drawings, every unit's six mounting
// parameters recovered within 0.02 degree and 3 mm and within 3 sigma of the truth; a station with a
// wrong survey left out; and a drive on the calibrated configuration fixing as well as on the
// true one.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "config/rig_fragment.hpp"
#include "tests/support/simulated_run.hpp"
#include "tools/calibrate/calibration_report.hpp"
#include "tools/calibrate/commissioning_run.hpp"
#include "tools/calibrate/rig_adjustment.hpp"

namespace rhpos {
namespace {

namespace fs = std::filesystem;

class Commissioning : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("rhpos_commissioning_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static fs::path dir_;
};
fs::path Commissioning::dir_;

struct Calibrated {
  calib::AdjustmentInput input;
  calib::AdjustmentResult result;
  config::RigFragment truth;
  calib::TruthComparison comparison;
};

bool calibrate(const fs::path& run, Calibrated& c, std::string& error) {
  calib::GatherOptions g;
  g.run_dir = run.string();
  g.stations_csv = (run / "STATIONS.csv").string();
  calib::GatherSummary summary;
  if (!calib::gather_observations(g, c.input, summary, error)) return false;
  c.result = calib::adjust_rig(c.input);
  if (!c.result.ok) {
    error = c.result.error;
    return false;
  }
  if (!config::load_rig_fragment((run / "rig-truth.yaml").string(), c.truth, error)) return false;
  c.comparison = calib::compare_with_truth(c.input, c.result, c.truth);
  return true;
}

/// One commissioning run simulated and calibrated; the run folder removed (a few hundred MB).
struct SeedOutcome {
  bool ok = false;
  std::string error;
  Calibrated c;
};

SeedOutcome commission(const fs::path& dir, uint64_t seed) {
  SeedOutcome o;
  const fs::path run = dir / ("com" + std::to_string(seed));
  // On a worker thread an exception would end the process without naming the seed.
  try {
    if (!test::simulate_on_paper_rig("commissioning", {}, seed, run.string(), o.error)) {
      o.error = "simulate: " + o.error;
    } else {
      o.ok = calibrate(run, o.c, o.error);
    }
  } catch (const std::exception& e) {
    o.ok = false;
    o.error = std::string("exception: ") + e.what();
  }
  std::error_code ec;
  fs::remove_all(run, ec);
  return o;
}

/// The seeds' runs on as many threads as the machine has cores (RHPOS_JOBS if set): each run is
/// independent, and one after another they take most of the slow tier's wall time on one core.
std::vector<SeedOutcome> commission_all(const fs::path& dir, uint64_t first, uint64_t last) {
  unsigned jobs = std::max(1u, std::thread::hardware_concurrency());
  if (const char* j = std::getenv("RHPOS_JOBS"); j && std::atoi(j) > 0) jobs = static_cast<unsigned>(std::atoi(j));
  std::vector<SeedOutcome> out(last - first + 1);
  std::atomic<uint64_t> next{first};
  std::vector<std::thread> workers;
  for (unsigned k = 0; k < std::min<unsigned>(jobs, static_cast<unsigned>(out.size())); ++k)
    workers.emplace_back([&] {
      for (uint64_t seed = next++; seed <= last; seed = next++) out[seed - first] = commission(dir, seed);
    });
  for (auto& w : workers) w.join();
  return out;
}

TEST_F(Commissioning, TwentyRigsRecoveredWithinToleranceAndTheirOwnSigma) {
  double worst_rotation_deg = 0, worst_position_m = 0, worst_normalised = 0, sum_sq_normalised = 0;
  int parameters = 0, beyond_2_sigma = 0, beyond_3_sigma = 0, sightings_left_out = 0;
  const std::vector<SeedOutcome> outcomes = commission_all(dir_, 1, 20);
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    const SeedOutcome& o = outcomes[seed - 1];
    ASSERT_TRUE(o.ok) << "seed " << seed << ": " << o.error;
    const Calibrated& c = o.c;
    ASSERT_EQ(c.comparison.rows.size(), 3u * 6u + 2u) << "seed " << seed;
    for (const auto& row : c.comparison.rows) {
      const double n = std::abs(row.error) / row.sigma;
      // 360 honest Gaussian errors put about one beyond 3 sigma: one is allowed, up to 3.5.
      EXPECT_LT(n, 3.5) << "seed " << seed << " " << row.parameter << ": error " << row.error << ", 1-sigma "
                        << row.sigma;
      if (n > 3) std::printf("seed %llu %s: error over 1-sigma %.2f\n", static_cast<unsigned long long>(seed),
                             row.parameter.c_str(), n);
      beyond_3_sigma += n > 3;
      if (row.parameter.rfind("ins.", 0) == 0) continue;
      EXPECT_LT(std::abs(row.error), row.angle ? 0.02 : 0.003) << "seed " << seed << " " << row.parameter;
      (row.angle ? worst_rotation_deg : worst_position_m) =
          std::max(row.angle ? worst_rotation_deg : worst_position_m, std::abs(row.error));
      worst_normalised = std::max(worst_normalised, n);
      sum_sq_normalised += n * n;
      beyond_2_sigma += n > 2;
      ++parameters;
    }
    for (const auto& s : c.result.stations) EXPECT_TRUE(s.used) << "seed " << seed << ": " << s.note;
    for (const auto& s : c.result.stations)
      for (const auto& t : s.sighting_notes)
        for (const auto& n : t) sightings_left_out += !n.empty();
  }
  const double rms = std::sqrt(sum_sq_normalised / parameters);
  std::printf("20 seeds: %d unit sightings of a target left out as beyond chance\n", sightings_left_out);
  std::printf("20 seeds, %d unit parameters: worst error %.4f degree, %.2f mm; error over 1-sigma rms %.2f, worst "
              "%.2f, beyond 2 sigma %d (%.1f %%), beyond 3 sigma %d\n",
              parameters, worst_rotation_deg, worst_position_m * 1e3, rms, worst_normalised, beyond_2_sigma,
              100.0 * beyond_2_sigma / parameters, beyond_3_sigma);
  // Honest, not only inside: the errors fill their sigma (neither far below nor above it).
  EXPECT_GT(rms, 0.5);
  EXPECT_LT(rms, 1.2);
  EXPECT_LE(beyond_3_sigma, 1);
  EXPECT_LT(beyond_2_sigma, 0.08 * parameters);
}

TEST_F(Commissioning, AStationSurveyedWrongIsLeftOut) {
  const fs::path run = dir_ / "blunder";
  std::string error;
  ASSERT_TRUE(test::simulate_on_paper_rig("commissioning", {"survey_blunder_station=2", "survey_blunder_m=0.05"}, 21,
                                          run.string(), error))
      << error;
  Calibrated c;
  ASSERT_TRUE(calibrate(run, c, error)) << error;
  fs::remove_all(run);
  ASSERT_EQ(c.result.stations.size(), 8u);
  EXPECT_FALSE(c.result.stations[2].used);
  EXPECT_NEAR(c.result.stations[2].survey_residual_m.x(), 0.05, 0.01);
  for (size_t k = 0; k < 8; ++k) {
    if (k != 2) {
      EXPECT_TRUE(c.result.stations[k].used) << k << ": " << c.result.stations[k].note;
    }
  }
  for (const auto& row : c.comparison.rows) EXPECT_LT(std::abs(row.error) / row.sigma, 3.0) << row.parameter;
}

/// `run` replayed on `config` (a copy of the run folder with that configuration) and scored.
bool replay_with(const fs::path& run, const config::Config& config, const fs::path& work, replay::Evaluation& e,
                 std::string& error) {
  fs::create_directories(work / "run");
  for (const char* f : {"lidar.pcap", "ins.log", "truth.csv"}) fs::create_symlink(fs::absolute(run / f), work / "run" / f);
  std::FILE* out = std::fopen((work / "run" / "config.yaml").c_str(), "w");
  if (!out) return false;
  const std::string text = config::dump_config(config);
  std::fwrite(text.data(), 1, text.size(), out);
  std::fclose(out);
  replay::ReplayOptions o;
  o.run_dir = (work / "run").string();
  o.out_dir = (work / "replay").string();
  replay::ReplaySummary summary;
  return replay::run_replay(o, summary, error) &&
         replay::evaluate_replay(o.run_dir, o.out_dir, replay::EvaluationOptions{}, e, error);
}

TEST_F(Commissioning, ADriveOnTheCalibratedRigFixesAsOnTheTrueOne) {
  const uint64_t seed = 5;
  const fs::path com = dir_ / "drive_com";
  std::string error;
  ASSERT_TRUE(test::simulate_on_paper_rig("commissioning", {}, seed, com.string(), error)) << error;
  Calibrated c;
  ASSERT_TRUE(calibrate(com, c, error)) << error;
  fs::remove_all(com);
  // The same rig (its errors are drawn from the seed alone) driving the S-curve.
  const fs::path drive = dir_ / "drive";
  ASSERT_TRUE(test::simulate_on_paper_rig("s-curve",
                                          {"rig_error_rotation_deg=1", "rig_error_position_m=0.03",
                                           "ins_mount_error_deg=0.3", "ins_attitude_bias_deg=0",
                                           "ins_heading_bias_deg=0"},
                                          seed, drive.string(), error))
      << error;
  const auto loaded = config::load_config_file((drive / "config.yaml").string());
  ASSERT_TRUE(loaded.ok());
  config::Config calibrated = loaded.config, truth = loaded.config;
  ASSERT_TRUE(config::apply_rig_fragment(calib::result_fragment(c.input, c.result), calibrated, error)) << error;
  ASSERT_TRUE(config::apply_rig_fragment(c.truth, truth, error)) << error;
  replay::Evaluation before, after, ideal;
  ASSERT_TRUE(replay_with(drive, loaded.config, dir_ / "before", before, error)) << error;
  ASSERT_TRUE(replay_with(drive, calibrated, dir_ / "after", after, error)) << error;
  ASSERT_TRUE(replay_with(drive, truth, dir_ / "ideal", ideal, error)) << error;
  std::printf("drive fixes (median / p95 cm, fixes): configured rig %.2f / %.2f (%d), calibrated %.2f / %.2f (%d), "
              "true rig %.2f / %.2f (%d)\n",
              before.fixes.median_cm, before.fixes.p95_cm, before.fixes.fixes, after.fixes.median_cm,
              after.fixes.p95_cm, after.fixes.fixes, ideal.fixes.median_cm, ideal.fixes.p95_cm, ideal.fixes.fixes);
  ASSERT_GT(ideal.fixes.fixes, 300);
  EXPECT_GE(after.fixes.fixes, 0.95 * ideal.fixes.fixes);
  EXPECT_LE(after.fixes.median_cm, 1.1 * ideal.fixes.median_cm);
  EXPECT_LE(after.fixes.p95_cm, 1.1 * ideal.fixes.p95_cm);
  // What the calibration is for: the drawings' rig fixes worse, or not at all.
  EXPECT_TRUE(before.fixes.fixes < 0.5 * ideal.fixes.fixes || before.fixes.median_cm > 1.5 * ideal.fixes.median_cm);
}

}  // namespace
}  // namespace rhpos
