// The one pipeline on eight random worlds (rhpos sweep: simulate random -> replay -> evaluate), none
// of which the filter was tuned on: what the cutting controller relies on, asserted per world. A
// valid pose is never far off nor far outside its std, the fused pose is better than the fixes
// alone, no look-alike is ever taken for the target. Figures over 50 worlds are in README; some of
// the targets (availability, detection, fused/LiDAR in every world) are not met yet.
#include <filesystem>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include "tools/replay/sweep.hpp"

namespace rhpos {
namespace {

namespace fs = std::filesystem;

TEST(RandomSweep, EveryWorldKeepsItsPromises) {
  const fs::path dir = fs::temp_directory_path() / ("rhpos_random_sweep_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  replay::SweepOptions o;
  o.worlds = 8;
  o.seconds = 20;
  o.first_seed = 101;  // not the seeds the defaults were looked at on (1-12)
  o.scenario = "random";
  o.out_dir = dir.string();
  o.rig_path = std::string(RHPOS_SOURCE_DIR) + "/config/ebz200s-paper-rig.yaml";
  replay::SweepResult r;
  std::string error;
  ASSERT_TRUE(replay::run_sweep(o, r, error)) << error;
  fs::remove_all(dir);
  ASSERT_EQ(r.worlds.size(), 8u);
  EXPECT_EQ(r.failed, 0);
  for (const auto& w : r.worlds) {
    std::map<std::string, double> f;
    for (const auto& h : w.figures) f[h.name] = h.value;
    SCOPED_TRACE("seed " + std::to_string(w.seed));
    ASSERT_TRUE(w.ok) << w.error;
    // The fixes are of the target: a look-alike taken would put the median a metre or more off.
    EXPECT_LT(f["fix_error_cm.median"], 10.0);
    // A valid pose: its std at most fusion.valid_max_std_m (5 cm) and honest, so within the issue's
    // 5 cm, and within 3 std on every axis in at least 99 % of them (on this release the 8 worlds
    // give at most 4.7 cm and 0.9 %).
    EXPECT_LT(f["valid_pose.max_error_cm"], 5.0);
    EXPECT_LT(f["valid_pose.over_3sigma_fraction"], 0.01);
    for (const char* axis : {"x", "y", "z"}) EXPECT_LT(f[std::string("valid_pose.error_over_std_rms.") + axis], 1.3) << axis;
    // Fusion helps: well below the fixes alone (at most 0.61 here), and the fixes are not refused
    // wholesale (at most 4.1 % of the good ones here).
    EXPECT_LT(f["fused_over_lidar_xyz"], 0.7);
    EXPECT_LT(f["good_fixes_refused"], 0.05);
  }
}

}  // namespace
}  // namespace rhpos
