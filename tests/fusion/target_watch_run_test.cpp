// The target watch on whole simulated runs: the cutting scenario (the machine stands 30 s per cycle)
// with its target pushed 5 cm by the boom during the first cut is flagged within 5 s, publishes no
// valid pose from then until the controller acknowledges (commands.csv, as Modbus register 103),
// and the same run without the push raises nothing.
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "tests/support/simulated_run.hpp"

namespace rhpos {
namespace {

namespace fs = std::filesystem;
constexpr double kStartS = 1767225600;  // the scenario's t = 0 on the host clock

struct Outputs {
  double first_flag_s = -1;
  int valid_between = 0;  ///< valid outputs from the first flag to the acknowledgement
  int valid_after = 0;    ///< valid outputs after the acknowledgement
  int flagged_after = 0;  ///< flagged outputs after the acknowledgement
};

Outputs read_outputs(const fs::path& replay, double ack_s) {
  Outputs o;
  std::ifstream in(replay / "outputs.csv");
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string field;
    double t = 0;
    unsigned status = 0;
    for (int k = 0; std::getline(ss, field, ','); ++k) {
      if (k == 0) t = std::stod(field) - kStartS;
      if (k == 12) status = static_cast<unsigned>(std::stoul(field));
    }
    const bool flagged = status & fusion::kStatusTargetDisturbed, valid = status & fusion::kStatusFusedValid;
    if (flagged && o.first_flag_s < 0) o.first_flag_s = t;
    if (o.first_flag_s >= 0 && t < ack_s) o.valid_between += valid;
    if (t > ack_s + 0.5) {
      o.valid_after += valid;
      o.flagged_after += flagged;
    }
  }
  return o;
}

class TargetWatchRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("rhpos_target_watch_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static fs::path dir_;
};
fs::path TargetWatchRun::dir_;

TEST_F(TargetWatchRun, APushedTargetIsFlaggedAndThePoseNotValidUntilAcknowledged) {
  const fs::path run = dir_ / "pushed", out = dir_ / "pushed_replay";
  std::string error;
  constexpr double kPushS = 20, kAckS = 50;
  ASSERT_TRUE(test::simulate_on_paper_rig("cutting", {"push_target=0", "push_at_s=20", "push_x_m=0.05"}, 1,
                                          run.string(), error))
      << error;
  std::ofstream(run / "commands.csv") << "t,command,value\n" << std::fixed << kStartS + kAckS << ",acknowledge_targets,1\n";
  replay::ReplayOptions o;
  o.run_dir = run.string();
  o.out_dir = out.string();
  replay::ReplaySummary s;
  ASSERT_TRUE(replay::run_replay(o, s, error)) << error;
  EXPECT_EQ(s.counters.targets_flagged_disturbed, 1u);
  EXPECT_EQ(s.commands, 1u);
  const Outputs r = read_outputs(out, kAckS);
  ASSERT_GT(r.first_flag_s, 0) << "the push was never flagged";
  std::printf("pushed at %.1f s, flagged at %.2f s (%.2f s later)\n", kPushS, r.first_flag_s, r.first_flag_s - kPushS);
  EXPECT_GT(r.first_flag_s, kPushS);
  EXPECT_LT(r.first_flag_s - kPushS, 5.0);
  EXPECT_EQ(r.valid_between, 0) << "a valid pose while the target was flagged";
  EXPECT_EQ(r.flagged_after, 0);
  EXPECT_GT(r.valid_after, 1000) << "the pose stays not valid after the acknowledgement";
}

TEST_F(TargetWatchRun, TheSameRunWithoutThePushRaisesNothing) {
  const fs::path run = dir_ / "still", out = dir_ / "still_replay";
  std::string error;
  ASSERT_TRUE(test::simulate_on_paper_rig("cutting", {}, 1, run.string(), error)) << error;
  replay::ReplayOptions o;
  o.run_dir = run.string();
  o.out_dir = out.string();
  replay::ReplaySummary s;
  ASSERT_TRUE(replay::run_replay(o, s, error)) << error;
  EXPECT_EQ(s.counters.targets_flagged_disturbed, 0u);
  EXPECT_EQ(s.targets_disturbed, 0u);
}

}  // namespace
}  // namespace rhpos
