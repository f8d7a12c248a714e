// Rig health on a whole simulated run: a unit knocked by 0.5 degree during the s-curve drive is
// flagged moved and left out, and the valid poses stay near the truth; with the check off the same
// run publishes valid poses centimetres off (what the check is for).
#include <unistd.h>

#include <cstdio>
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
constexpr double kKnockS = 10;

struct Scored {
  replay::ReplaySummary summary;
  replay::Evaluation evaluation;
  double first_rig_fault_s = -1;  ///< run time of the first output with the rig-fault bit
};

bool replay_and_score(const fs::path& run, const fs::path& out, Scored& s, std::string& error) {
  replay::ReplayOptions o;
  o.run_dir = run.string();
  o.out_dir = out.string();
  if (!replay::run_replay(o, s.summary, error)) return false;
  if (!replay::evaluate_replay(run.string(), out.string(), replay::EvaluationOptions{}, s.evaluation, error))
    return false;
  std::ifstream in(out / "outputs.csv");
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string field;
    double t = 0;
    unsigned status = 0;
    for (int k = 0; std::getline(ss, field, ','); ++k) {
      if (k == 0) t = std::stod(field);
      if (k == 12) status = static_cast<unsigned>(std::stoul(field));
    }
    if ((status & fusion::kStatusRigFault) && s.first_rig_fault_s < 0) s.first_rig_fault_s = t - kStartS;
  }
  return true;
}

class RigHealthRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("rhpos_rig_health_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static fs::path dir_;
};
fs::path RigHealthRun::dir_;

TEST_F(RigHealthRun, AKnockedUnitIsFlaggedLeftOutAndThePoseStaysNearTheTruth) {
  std::string error;
  const fs::path run = dir_ / "knock";
  ASSERT_TRUE(test::simulate_on_paper_rig(
      "s-curve", {"knock_unit=1", "knock_at_s=" + std::to_string(kKnockS)}, 1, run.string(), error))
      << error;
  Scored on;
  ASSERT_TRUE(replay_and_score(run, dir_ / "on", on, error)) << error;
  EXPECT_EQ(on.summary.perception_counters.units_flagged_moved, 1u);
  EXPECT_EQ(on.summary.units_moved, 0b010u);  // the knocked unit, and only it
  ASSERT_GE(on.first_rig_fault_s, kKnockS);
  EXPECT_LE(on.first_rig_fault_s - kKnockS, 2.0);
  const double on_max_cm = 100 * on.evaluation.valid_pose.max_error_m;
  std::printf("check on: flagged %.2f s after the knock; valid poses max error %.2f cm\n",
              on.first_rig_fault_s - kKnockS, on_max_cm);
  EXPECT_LT(on_max_cm, 3.0);

  // The same run with the check off: the knocked unit's fixes pull the valid pose away.
  const fs::path off_run = dir_ / "knock_off";
  fs::copy(run, off_run, fs::copy_options::recursive);
  {
    std::ifstream in(off_run / "config.yaml");
    std::stringstream ss;
    ss << in.rdbuf();
    std::string text = ss.str();
    const size_t at = text.find("unit_check: true");
    ASSERT_NE(at, std::string::npos);
    text.replace(at, std::string("unit_check: true").size(), "unit_check: false");
    std::ofstream(off_run / "config.yaml") << text;
  }
  Scored off;
  ASSERT_TRUE(replay_and_score(off_run, dir_ / "off", off, error)) << error;
  EXPECT_EQ(off.summary.units_moved, 0u);
  const double off_max_cm = 100 * off.evaluation.valid_pose.max_error_m;
  std::printf("check off: valid poses max error %.2f cm\n", off_max_cm);
  EXPECT_GT(off_max_cm, 5.0);
}

TEST_F(RigHealthRun, NoUnitIsFlaggedOnTheRunAsCommissioned) {
  std::string error;
  const fs::path run = dir_ / "clean";
  ASSERT_TRUE(test::simulate_on_paper_rig("s-curve", {}, 1, run.string(), error)) << error;
  Scored s;
  ASSERT_TRUE(replay_and_score(run, dir_ / "clean_rep", s, error)) << error;
  EXPECT_EQ(s.summary.perception_counters.units_flagged_moved, 0u);
  EXPECT_EQ(s.summary.perception_counters.fixes_units_disagree, 0u);
  EXPECT_LT(s.first_rig_fault_s, 0);
}

}  // namespace
}  // namespace rhpos
