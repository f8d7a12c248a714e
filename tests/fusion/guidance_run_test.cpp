// Guidance on the simulated curved roadway (docs/guidance.md): the machine drives from the
// straight into the clothoid and the arc while the boom works through its cutting cycle; the
// replay's guidance.csv is scored against guidance-truth.csv by rhpos evaluate's own scoring.
// Targets of the guidance issue: chainage and offsets within 1 cm RMS, the head within 2 cm RMS
// with 0.05 degree of boom angle noise; and every std honest (no more than 1 % of valid rows
// beyond 3 std). With one target in view the heading deviation is the INS's heading error against
// the design (its bias drawn with a 0.03 degree std): 0.032 degree RMS on seed 2, bound 0.04 here.
// With a second target hung 4 m behind the first (target2=1), the pair's direction against the
// survey measures the heading (fusion/target_pair.hpp): the 0.02 degree is the bound.

#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/support/simulated_run.hpp"

namespace rhpos {
namespace {

namespace fs = std::filesystem;

const replay::GuidanceFigure& figure(const replay::GuidanceEvaluation& g, const std::string& name) {
  for (const auto& f : g.figures)
    if (f.name == name) return f;
  throw std::runtime_error("no guidance figure " + name);
}

struct GuidanceCase {
  uint64_t seed;
  bool two_targets;
};

class GuidanceRun : public ::testing::TestWithParam<GuidanceCase> {};

TEST_P(GuidanceRun, CurvedRoadwayMeetsTheGuidanceTargets) {
  const auto [seed, two_targets] = GetParam();
  const fs::path dir = fs::temp_directory_path() /
                       ("rhpos_guidance_" + std::to_string(::getpid()) + "_" + std::to_string(seed) + (two_targets ? "_2" : ""));
  fs::remove_all(dir);
  std::string error;
  // The drive shortened to 50 s: 9 m along the axis, past the clothoid into the arc.
  std::vector<std::string> set = {"duration_s=50", "drive_s=40"};
  if (two_targets) set.push_back("target2=1");
  ASSERT_TRUE(test::simulate_on_paper_rig("curved-roadway", set, seed, (dir / "run").string(), error)) << error;
  ASSERT_TRUE(fs::exists(dir / "run" / "boom.csv"));
  replay::ReplayOptions ro;
  ro.run_dir = (dir / "run").string();
  ro.out_dir = (dir / "rep").string();
  replay::ReplaySummary rs;
  ASSERT_TRUE(replay::run_replay(ro, rs, error)) << error;
  replay::Evaluation e;
  ASSERT_TRUE(replay::evaluate_replay(ro.run_dir, ro.out_dir, {}, e, error)) << error;
  const replay::GuidanceEvaluation& g = e.guidance;
  ASSERT_TRUE(g.present);
  EXPECT_EQ(rs.guidance_rows, rs.outputs);
  // Most of the run is guided: valid, the head too (the boom's readings come at 20 Hz).
  EXPECT_GT(g.valid_rows, g.rows * 8 / 10) << g.valid_rows << " of " << g.rows;
  EXPECT_GT(g.head_valid_rows, g.valid_rows * 9 / 10);
  for (const char* name : {"chainage", "lateral", "vertical"}) {
    EXPECT_LT(figure(g, name).rms, 0.01) << name;
    EXPECT_GT(figure(g, name).samples, 1000u) << name;
  }
  if (two_targets) {
    // Both targets are found in most frames while the second is within reach (the first half).
    EXPECT_GT(rs.counters.target_pairs_accepted, rs.counters.fixes_accepted / 4);
    EXPECT_EQ(rs.counters.target_pairs_rejected, 0u);
    EXPECT_LT(figure(g, "heading_dev").rms, 0.02);
  } else {
    EXPECT_EQ(rs.counters.target_pairs, 0u);
    EXPECT_LT(figure(g, "heading_dev").rms, 0.04);
  }
  EXPECT_LT(g.head_position_rms_m, 0.02);
  for (const char* name : {"head_lateral", "head_vertical", "head_profile_distance"})
    EXPECT_LT(figure(g, name).rms, 0.02) << name;
  for (const auto& f : g.figures) {
    EXPECT_LE(f.over_3sigma_fraction, 0.01) << f.name;
    // Honest: not overconfident (error / std about 1 or below).
    EXPECT_LT(f.error_over_std_rms, 1.3) << f.name;
  }
  fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(Seeds, GuidanceRun,
                         ::testing::Values(GuidanceCase{2, false}, GuidanceCase{1, true}, GuidanceCase{2, true}));

}  // namespace
}  // namespace rhpos
