// The fusion targets on the simulated S-shaped drive (simulator defaults, seed 1, as `rhpos simulate
// s-curve --out RUN` makes it): the run is replayed through the daemon's pipeline in every fusion
// mode and evaluated as the paper's Table 1. Full mode (the default): fused 3-D mean Hausdorff
// <= 0.6 x LiDAR-only and <= 1.0 cm, ATE RMSE <= 1.5 cm, output at the INS rate; the INS alone
// shows the simulated drift; paper and strapdown mode are run on the same recording.

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "tests/support/simulated_run.hpp"

namespace rhpos {
namespace {

namespace fs = std::filesystem;

class Table1 : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    run_dir() = (fs::temp_directory_path() / ("rhpos_table1_" + std::to_string(::getpid()))).string();
    fs::remove_all(run_dir());
    std::string error;
    ASSERT_TRUE(test::simulate_on_paper_rig("s-curve", {}, 1, run_dir() + "/run", error)) << error;
  }
  static void TearDownTestSuite() { fs::remove_all(run_dir()); }
  static std::string& run_dir() {
    static std::string dir;
    return dir;
  }

  static replay::TrajectoryEvaluation replay_and_evaluate(fusion::FilterMode mode) {
    replay::TrajectoryEvaluation e;
    std::string error;
    EXPECT_TRUE(test::replay_and_evaluate(run_dir() + "/run", run_dir() + "/" + fusion::name(mode), mode, e, error))
        << error;
    return e;
  }
};

TEST_F(Table1, FullModeMeetsTheFusionTargets) {
  const replay::TrajectoryEvaluation e = replay_and_evaluate(fusion::FilterMode::kFull);
  const double lidar_cm = e.lidar.hausdorff_xyz_m * 100, fused_cm = e.fused.hausdorff_xyz_m * 100;
  std::printf("full: LiDAR %.3f cm, fused %.3f cm (ratio %.3f), ATE %.3f cm, INS %.1f cm, %.2f Hz\n", lidar_cm,
              fused_cm, fused_cm / lidar_cm, e.fused.ate.rmse_m * 100, e.ins.hausdorff_xyz_m * 100, e.output_rate_hz);
  EXPECT_LE(fused_cm, 0.6 * lidar_cm);
  EXPECT_LE(fused_cm, 1.0);
  EXPECT_LE(e.fused.ate.rmse_m, 0.015);
  EXPECT_NEAR(e.output_rate_hz, 100.0, 0.5);
  // The published pose is at most one INS period old, plus the serial line's receive jitter (the
  // simulator's ins_receive_jitter_s, 1 ms: the pose is published when its sample is read).
  EXPECT_LE(e.max_pose_interval_s, 0.0111);
  // The INS alone drifts by the simulated tens of centimetres: the INS chain is really in the loop.
  EXPECT_GT(e.ins.hausdorff_xyz_m, 0.05);
  EXPECT_LT(e.ins.hausdorff_xyz_m, 1.0);
  EXPECT_GT(e.ins.hausdorff_xyz_m, 10 * e.fused.hausdorff_xyz_m);
}

TEST_F(Table1, PaperAndStrapdownModesRunOnTheSameRecording) {
  const replay::TrajectoryEvaluation paper = replay_and_evaluate(fusion::FilterMode::kPaper);
  const replay::TrajectoryEvaluation strapdown = replay_and_evaluate(fusion::FilterMode::kStrapdown);
  std::printf("paper: fused %.3f cm (ratio %.3f); strapdown: fused %.3f cm (ratio %.3f)\n",
              paper.fused.hausdorff_xyz_m * 100, paper.fused.hausdorff_xyz_m / paper.lidar.hausdorff_xyz_m,
              strapdown.fused.hausdorff_xyz_m * 100,
              strapdown.fused.hausdorff_xyz_m / strapdown.lidar.hausdorff_xyz_m);
  // The paper's filter does what the paper reports (fused a little better than the fixes) ...
  EXPECT_LT(paper.fused.hausdorff_xyz_m, paper.lidar.hausdorff_xyz_m);
  EXPECT_LE(paper.fused.ate.rmse_m, 0.015);
  // ... and the strapdown mode meets the same targets as full mode.
  EXPECT_LE(strapdown.fused.hausdorff_xyz_m, 0.6 * strapdown.lidar.hausdorff_xyz_m);
  EXPECT_LE(strapdown.fused.ate.rmse_m, 0.015);
}

}  // namespace
}  // namespace rhpos
