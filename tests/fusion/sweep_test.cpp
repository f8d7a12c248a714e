// rhpos sweep on two short s-curve worlds: in-process simulate -> replay -> evaluate, the statistics
// of every figure over the worlds (worst as max or min as the figure demands, its seed), worlds.csv,
// and no world folder left behind.

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "tools/replay/sweep.hpp"

namespace rhpos {
namespace {

namespace fs = std::filesystem;

const replay::SweepFigure* find(const replay::SweepResult& r, const std::string& name) {
  for (const auto& f : r.figures)
    if (f.name == name) return &f;
  return nullptr;
}

TEST(Sweep, TwoShortWorldsGiveEveryFigureWithItsWorstSeed) {
  const fs::path dir = fs::temp_directory_path() / ("rhpos_sweep_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  replay::SweepOptions o;
  o.worlds = 2;
  o.seconds = 3;
  o.first_seed = 11;
  o.scenario = "s-curve";
  o.out_dir = dir.string();
  o.rig_path = std::string(RHPOS_SOURCE_DIR) + "/config/ebz200s-paper-rig.yaml";
  int progress_lines = 0;
  o.progress = [&](const std::string&) { ++progress_lines; };
  replay::SweepResult r;
  std::string error;
  ASSERT_TRUE(replay::run_sweep(o, r, error)) << error;
  ASSERT_EQ(r.worlds.size(), 2u);
  EXPECT_EQ(r.failed, 0) << r.worlds[0].error << " " << r.worlds[1].error;
  EXPECT_EQ(r.worlds[0].seed, 11u);
  EXPECT_EQ(r.worlds[1].seed, 12u);
  EXPECT_GE(progress_lines, 8);
  EXPECT_NEAR(r.seconds, 3.0, 1e-9);
  for (const auto& f : r.figures) {
    EXPECT_EQ(f.worlds, 2) << f.name;
    EXPECT_TRUE(f.worst_seed == 11 || f.worst_seed == 12) << f.name;
    if (f.worst_is_max) {
      EXPECT_LE(f.median, f.worst) << f.name;
      EXPECT_LE(f.p90, f.worst) << f.name;
    } else {
      EXPECT_GE(f.median, f.worst) << f.name;
      EXPECT_GE(f.p90, f.worst) << f.name;
    }
  }
  // Sane values on the s-curve.
  const auto* detection = find(r, "detection_rate");
  ASSERT_NE(detection, nullptr);
  EXPECT_FALSE(detection->worst_is_max);
  EXPECT_GT(detection->worst, 0.8);
  const auto* availability = find(r, "availability");
  ASSERT_NE(availability, nullptr);
  EXPECT_FALSE(availability->worst_is_max);
  // 3 s worlds: the first half second after the first fix is initialising (fusion.valid_after_first_fix_s).
  EXPECT_GT(availability->worst, 0.7);
  const auto* max_error = find(r, "valid_pose.max_error_cm");
  ASSERT_NE(max_error, nullptr);
  EXPECT_TRUE(max_error->worst_is_max);
  EXPECT_GT(max_error->worst, 0.0);
  EXPECT_LT(max_error->worst, 5.0);
  ASSERT_NE(find(r, "false_fixes"), nullptr);
  EXPECT_EQ(find(r, "false_fixes")->worst, 0.0);
  for (const char* name : {"fix_error_over_std_rms.x", "good_fixes_refused", "fused_over_lidar_xyz",
                           "ate_rmse_cm.fused", "valid_pose.over_3sigma_fraction", "valid_pose.error_over_std_rms.z",
                           "crlb_ratio_median", "fix_error_cm.median"})
    EXPECT_NE(find(r, name), nullptr) << name;

  const std::string json = replay::sweep_json(r);
  for (const char* key : {"\"figures\"", "\"detection_rate\": {", "\"median\"", "\"p90\"", "\"worst\"",
                          "\"worst_seed\"", "\"worst_is\": \"min\"", "\"worst_is\": \"max\"",
                          "\"valid_pose.max_error_cm\""})
    EXPECT_NE(json.find(key), std::string::npos) << key;
  // worlds.csv: a header and one row per world; no world folder kept.
  std::ifstream csv(dir / "worlds.csv");
  ASSERT_TRUE(csv);
  int rows = 0;
  for (std::string l; std::getline(csv, l);) ++rows;
  EXPECT_EQ(rows, 3);
  for (const auto& entry : fs::directory_iterator(dir)) EXPECT_EQ(entry.path().filename(), "worlds.csv");
  fs::remove_all(dir);
}

TEST(Sweep, AnUnknownScenarioIsAUserError) {
  replay::SweepOptions o;
  o.worlds = 1;
  o.scenario = "no-such-world";
  o.out_dir = (fs::temp_directory_path() / "rhpos_sweep_unknown").string();
  replay::SweepResult r;
  std::string error;
  EXPECT_FALSE(replay::run_sweep(o, r, error));
  EXPECT_NE(error.find("no-such-world"), std::string::npos) << error;
  EXPECT_NE(error.find("s-curve"), std::string::npos) << error;  // the known names are listed
}

TEST(Sweep, WorstIsTheLargestErrorAndTheSmallestRate) {
  std::vector<replay::SweepWorld> worlds;
  const double errors[] = {1.0, 5.0, 2.0, 3.0}, rates[] = {0.99, 0.95, 0.5, 0.97};
  for (int i = 0; i < 4; ++i) {
    replay::SweepWorld w;
    w.seed = 100 + static_cast<uint64_t>(i);
    w.ok = true;
    w.figures = {{"error_cm", errors[i], true}, {"rate", rates[i], false}};
    worlds.push_back(w);
  }
  replay::SweepWorld failed;
  failed.seed = 999;
  failed.error = "simulation failed";
  worlds.push_back(failed);
  const auto figs = replay::summarize_worlds(worlds);
  ASSERT_EQ(figs.size(), 2u);
  EXPECT_EQ(figs[0].worst, 5.0);
  EXPECT_EQ(figs[0].worst_seed, 101u);
  EXPECT_DOUBLE_EQ(figs[0].median, 2.5);
  EXPECT_EQ(figs[0].p90, 5.0);
  EXPECT_EQ(figs[0].worlds, 4);
  EXPECT_EQ(figs[1].worst, 0.5);
  EXPECT_EQ(figs[1].worst_seed, 102u);
  EXPECT_DOUBLE_EQ(figs[1].median, 0.96);
  EXPECT_EQ(figs[1].p90, 0.5);  // nearest rank of 4: the 10th percentile is the smallest
}

}  // namespace
}  // namespace rhpos
