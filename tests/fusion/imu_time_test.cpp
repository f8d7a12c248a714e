// Strapdown mode on a vibrating machine read over a jittery serial line: the raw IMU is integrated
// over the device's own time stamps (fusion.imu_device_time, fusion/sensor_clock.hpp), so the
// receive jitter (up to 1 ms, the simulator's ins_receive_jitter_s) never becomes velocity error.
// The same recording replayed with receive times as steps (the earlier form) shows what it costs.

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "config/loader.hpp"
#include "tools/replay/evaluation.hpp"
#include "tools/replay/replay.hpp"
#include "tools/simulator/run.hpp"
#include "tools/simulator/scenario.hpp"

namespace rhpos {
namespace {

namespace fs = std::filesystem;

class ImuTime : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const auto rig = config::load_config_file(std::string(RHPOS_SOURCE_DIR) + "/config/ebz200s-paper-rig.yaml");
    ASSERT_TRUE(rig.ok()) << config::format_errors(rig.errors, "rig");
    ASSERT_TRUE(rig.config.ins.use_imu) << "the rig must send $GTIMU";
    sim::Scenario sc;
    std::string error;
    ASSERT_TRUE(sim::make_scenario("cutting", sc, error)) << error;
    // A roadheader cutting: 5 m/s^2 of body vibration at 13 Hz; the serial line's receive jitter.
    for (const char* a : {"vibration_accel_mps2=5", "vibration_hz=13", "ins_receive_jitter_s=0.001", "person=0",
                          "duration_s=40"})
      ASSERT_TRUE(sc.params.set_assignment(a, error)) << error;
    sim::SimulationSetup setup;
    ASSERT_TRUE(sim::build_setup(sc, rig.config, 3, setup, error)) << error;
    dir() = (fs::temp_directory_path() / ("rhpos_imu_time_" + std::to_string(::getpid()))).string();
    fs::remove_all(dir());
    sim::RunOptions opt;
    opt.out_dir = dir() + "/run";
    opt.seed = 3;
    opt.rig_source = "ebz200s-paper-rig.yaml";
    sim::RunSummary summary;
    ASSERT_TRUE(sim::simulate_run(sc, setup, opt, summary, error)) << error;
    // The same recording with the earlier form configured.
    fs::copy(dir() + "/run", dir() + "/run-receive-time", fs::copy_options::recursive);
    std::ifstream in(dir() + "/run/config.yaml");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const auto at = text.find("imu_device_time: true");
    ASSERT_NE(at, std::string::npos) << "the run's config.yaml names fusion.imu_device_time";
    text.replace(at, std::string("imu_device_time: true").size(), "imu_device_time: false");
    std::ofstream(dir() + "/run-receive-time/config.yaml") << text;
  }
  static void TearDownTestSuite() { fs::remove_all(dir()); }
  static std::string& dir() {
    static std::string d;
    return d;
  }
  static replay::TrajectoryEvaluation strapdown(const std::string& run) {
    replay::ReplayOptions o;
    o.run_dir = dir() + "/" + run;
    o.out_dir = dir() + "/" + run + "-replay";
    o.mode = fusion::FilterMode::kStrapdown;
    replay::ReplaySummary summary;
    std::string error;
    EXPECT_TRUE(replay::run_replay(o, summary, error)) << error;
    replay::TrajectoryEvaluation e;
    EXPECT_TRUE(replay::evaluate_trajectories(o.run_dir, o.out_dir, e, error)) << error;
    return e;
  }
};

TEST_F(ImuTime, DeviceTimeKeepsReceiveJitterOutOfTheIntegration) {
  const replay::TrajectoryEvaluation device = strapdown("run");
  const replay::TrajectoryEvaluation receive = strapdown("run-receive-time");
  std::printf("strapdown, 5 m/s^2 vibration, 1 ms receive jitter: LiDAR %.3f cm; fused %.3f cm over device time, "
              "%.3f cm over receive time\n",
              device.lidar.hausdorff_xyz_m * 100, device.fused.hausdorff_xyz_m * 100,
              receive.fused.hausdorff_xyz_m * 100);
  EXPECT_LE(device.fused.hausdorff_xyz_m, 0.6 * device.lidar.hausdorff_xyz_m);
  EXPECT_LE(device.fused.ate.rmse_m, 0.01);
  // The earlier form on the same bytes: what the device time buys.
  EXPECT_GT(receive.fused.hausdorff_xyz_m, 2 * device.fused.hausdorff_xyz_m);
}

}  // namespace
}  // namespace rhpos
