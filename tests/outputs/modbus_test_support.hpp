#pragma once
/// A Modbus server on a loopback ephemeral port, served by its own thread, for the tests.

#include <stdio.h>

#include <array>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "drivers/modbus/server.hpp"

namespace rhpos::modbus::testing {

/// The pose the read tests publish and the register values it must give.
inline fusion::FusedPose known_pose() {
  fusion::FusedPose p;
  p.t_s = 1000.0;
  p.x_m = 123.456;
  p.y_m = -2345.678;
  p.z_m = -0.9;
  p.yaw_deg = -135.25;
  p.pitch_deg = 1.5;
  p.roll_deg = -0.75;
  p.vx_mps = 0.012;
  p.vy_mps = -0.034;
  p.vz_mps = 0.001;
  p.std_x_m = 0.011;
  p.std_y_m = 0.022;
  p.std_z_m = 0.033;
  p.status = fusion::kStatusFusedValid | fusion::kStatusLidarFixFresh | fusion::kStatusInsOk;
  p.target_id = 3;
  p.fix_age_s = 0.125;
  p.sequence = 42;
  return p;
}

/// The guidance record the guidance tests publish.
inline fusion::guidance::GuidanceOutput known_guidance() {
  fusion::guidance::GuidanceOutput g;
  g.status = fusion::guidance::kGuidanceValid | fusion::guidance::kGuidanceHeadValid |
             fusion::guidance::kGuidanceConfigured | fusion::guidance::kGuidanceBoomConfigured;
  g.sequence = 42;
  g.boom_age_s = 0.08;
  const double deg = 3.14159265358979323846 / 180;
  g.point = {2512.345, -0.031, 0.012, 0.25 * deg, -0.5 * deg, -0.047, 0.018, 0.009, 0.008, 0.011, 0.03 * deg,
             0.03 * deg, 0.012, 0.013, false};
  g.head_x_m = 1.1;
  g.head_y_m = 2350.25;
  g.head_z_m = -1.75;
  g.head_chainage_m = 2519.9;
  g.head_lateral_m = 1.125;
  g.head_vertical_m = 2.5;
  g.head_profile_distance_m = 0.021;  // 21 mm of overbreak
  g.head_std_x_m = g.head_std_y_m = g.head_std_z_m = 0.014;
  g.head_lateral_std_m = g.head_vertical_std_m = g.head_profile_distance_std_m = g.head_chainage_std_m = 0.015;
  return g;
}

/// The boom the guidance tests configure.
inline fusion::guidance::BoomParams known_boom() {
  fusion::guidance::BoomParams b;
  b.enabled = true;
  b.arm_length_m = 5;
  b.stroke_max_m = 0.6;
  b.slew_limit_deg = 40;
  b.lift_min_deg = -20;
  b.lift_max_deg = 35;
  return b;
}

class RunningServer {
 public:
  /// `pose` null: the known pose. Settings not given keep the config defaults except the address.
  /// `guidance`: serve the known guidance record and take readings of the known boom.
  explicit RunningServer(config::Modbus cfg = {}, PoseSource pose = nullptr, bool guidance = false) {
    cfg.address = "127.0.0.1";
    if (cfg.port == 502) cfg.port = 0;
    if (!pose) pose = [](fusion::FusedPose& p) {
      p = known_pose();
      return true;
    };
    server_ = std::make_unique<Server>(cfg, std::vector<int>{1, 2, 3}, std::move(pose), [this](const Command& c) {
      std::lock_guard<std::mutex> lock(mutex_);
      commands_.push_back(c);
    });
    if (guidance)
      server_->set_guidance(
          [](fusion::guidance::GuidanceOutput& g) {
            g = known_guidance();
            return true;
          },
          known_boom());
    std::string error;
    opened_ = server_->open(error);
    EXPECT_TRUE(opened_) << error;
    if (opened_) thread_ = std::thread([this] { server_->run(); });
  }
  ~RunningServer() { stop(); }
  void stop() {
    server_->stop();
    if (thread_.joinable()) thread_.join();
  }
  int port() const { return server_->tcp_port(); }
  Server& server() { return *server_; }
  std::vector<Command> commands() {
    std::lock_guard<std::mutex> lock(mutex_);
    return commands_;
  }

 private:
  std::unique_ptr<Server> server_;
  std::thread thread_;
  bool opened_ = false;
  std::mutex mutex_;
  std::vector<Command> commands_;
};

/// Runs a shell command; returns its stdout and sets `status` to its exit status.
inline std::string run_command(const std::string& cmd, int& status) {
  std::string out;
  FILE* f = popen(cmd.c_str(), "r");
  if (!f) {
    status = -1;
    return out;
  }
  std::array<char, 4096> buf{};
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), f)) > 0) out.append(buf.data(), n);
  const int rc = pclose(f);
  status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  return out;
}

}  // namespace rhpos::modbus::testing
