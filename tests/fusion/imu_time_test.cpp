// Strapdown mode on a vibrating machine read over a jittery serial line: the raw IMU is integrated
// over the device's own time stamps (fusion.imu_device_time, fusion/sensor_clock.hpp), so the
// receive jitter (up to 1 ms, the simulator's ins_receive_jitter_s) never becomes velocity error.
// The same recording replayed with receive times as steps (the earlier form) shows what it costs.

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "tests/support/simulated_run.hpp"

namespace rhpos {
namespace {

namespace fs = std::filesystem;

class ImuTime : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    config::Config rig;
    std::string error;
    ASSERT_TRUE(test::paper_rig(rig, error)) << error;
    ASSERT_TRUE(rig.ins.use_imu) << "the rig must send $GTIMU";
    dir() = (fs::temp_directory_path() / ("rhpos_imu_time_" + std::to_string(::getpid()))).string();
    fs::remove_all(dir());
    // A roadheader cutting: 5 m/s^2 of body vibration at 13 Hz; the serial line's receive jitter.
    ASSERT_TRUE(test::simulate_on_paper_rig(
        "cutting", {"vibration_accel_mps2=5", "vibration_hz=13", "ins_receive_jitter_s=0.001", "person=0", "duration_s=40"},
        3, dir() + "/run", error))
        << error;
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
    replay::TrajectoryEvaluation e;
    std::string error;
    EXPECT_TRUE(test::replay_and_evaluate(dir() + "/" + run, dir() + "/" + run + "-replay",
                                          fusion::FilterMode::kStrapdown, e, error))
        << error;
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
