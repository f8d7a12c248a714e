// Every simulator scenario through the daemon's pipeline (rhpos replay) in both perception modes,
// scored by the evaluation of the replay's fixes: the refined mode never gives a false fix (clutter,
// the look-alike sphere, the person, dust are in every scenario) and no fix while the target is
// hidden, finds the target in nearly every frame where two rings hit it, and sits below the
// known-radius bound; the paper mode is run and reported beside it.

#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/support/simulated_run.hpp"

namespace rhpos {
namespace {

namespace fs = std::filesystem;
using perception::PerceptionMode;

struct Case {
  std::string scenario;
  double duration_s;
  std::vector<std::string> sets;
};

struct Both {
  replay::Evaluation paper, refined;
};

Both simulate_replay_evaluate(const Case& c) {
  const fs::path dir = fs::temp_directory_path() / ("rhpos_perception_" + c.scenario + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  std::vector<std::string> sets = {"duration_s=" + std::to_string(c.duration_s)};
  sets.insert(sets.end(), c.sets.begin(), c.sets.end());
  std::string error;
  const std::string run_dir = (dir / "run").string();
  EXPECT_TRUE(test::simulate_on_paper_rig(c.scenario, sets, 7, run_dir, error)) << error;
  Both out;
  for (PerceptionMode m : {PerceptionMode::kPaper, PerceptionMode::kRefined}) {
    replay::ReplayOptions ro;
    ro.run_dir = run_dir;
    ro.out_dir = (dir / perception::name(m)).string();
    ro.perception = m;
    replay::ReplaySummary rs;
    EXPECT_TRUE(replay::run_replay(ro, rs, error)) << error;
    replay::Evaluation& e = m == PerceptionMode::kPaper ? out.paper : out.refined;
    EXPECT_TRUE(replay::evaluate_replay(ro.run_dir, ro.out_dir, {}, e, error)) << error;
  }
  fs::remove_all(dir);
  return out;
}

class EveryScenario : public ::testing::TestWithParam<Case> {};

TEST_P(EveryScenario, RefinedIsRightOrSilentAndPaperIsReported) {
  const Both both = simulate_replay_evaluate(GetParam());
  const replay::FixFigures& paper = both.paper.fixes;
  const replay::FixFigures& refined = both.refined.fixes;
  ASSERT_EQ(paper.mode, "paper");
  ASSERT_EQ(refined.mode, "refined");
  std::printf("%s refined: %d frames, %d eligible, detection %.3f, %d fixes, false %d (hidden %d), median %.2f cm, "
              "error/bound %.2f; paper: %d fixes, false %d, median %.2f cm\n",
              GetParam().scenario.c_str(), refined.frames, refined.eligible_frames, refined.detection_rate,
              refined.fixes, refined.false_fixes, refined.fixes_while_hidden, refined.median_cm,
              refined.crlb_ratio_median, paper.fixes, paper.false_fixes, paper.median_cm);
  ASSERT_GT(refined.frames, 20);
  EXPECT_EQ(refined.false_fixes, 0);
  EXPECT_EQ(refined.fixes_while_hidden, 0);
  ASSERT_GT(refined.eligible_frames, 10) << "every scenario keeps the target in view of two rings most of the time";
  // Two frames go to acquiring the track; a short run cannot show 99 %.
  EXPECT_GE(refined.detection_rate, 0.9) << refined.detected << "/" << refined.eligible_frames;
  EXPECT_LT(refined.median_cm, 1.5);
  EXPECT_LT(refined.crlb_ratio_median, 1.0);
  EXPECT_GT(paper.fixes, 0);
  EXPECT_GT(paper.median_cm, refined.median_cm);
  // The JSON carries the fields rhpos evaluate promises.
  const std::string json = replay::evaluation_json(both.refined);
  for (const char* key : {"\"perception\"", "\"refined\"", "\"fix_error_cm\"", "\"median\"", "\"p95\"",
                          "\"by_distance\"", "\"range_m\"", "\"crlb_median\"", "\"crlb_ratio_median\"",
                          "\"detection_rate\"", "\"false_fixes\""})
    EXPECT_NE(json.find(key), std::string::npos) << key;
}

INSTANTIATE_TEST_SUITE_P(
    Scenarios, EveryScenario,
    ::testing::Values(Case{"static-grid", 5.0, {}}, Case{"ins-static", 4.0, {}}, Case{"s-curve", 5.0, {}},
                      Case{"cutting", 4.0, {}}, Case{"target-handover", 5.0, {"takedown_s=2.5"}}),
    [](const ::testing::TestParamInfo<Case>& info) {
      std::string n = info.param.scenario;
      for (char& ch : n)
        if (ch == '-') ch = '_';
      return n;
    });

}  // namespace
}  // namespace rhpos
