// The perception stage with two surveyed targets in view (perception/stage/perception_stage.hpp,
// target_pairs): the frame's fix is the active target's, and the second target's centre comes
// with it as the fix's companion, where that target hangs; off means off.
#include "perception/stage/perception_stage.hpp"

#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "tests/perception/synthetic_rig.hpp"

namespace rhpos::perception {
namespace {

using testing::SyntheticRig;

const Eigen::Vector3d kSecondTarget_T_m{0.1, -3.5, 0.0};  // hung behind the first (the origin)

struct StageRun {
  int fixes = 0, companions = 0;
  double worst_companion_error_m = 0;
  double worst_fix_error_m = 0;
};

StageRun run_stage(bool target_pairs, bool second_surveyed) {
  SyntheticRig rig = SyntheticRig::paper_rig(3.0);
  rig.spheres.push_back({kSecondTarget_T_m, 0.15});
  PerceptionStageParams params;
  params.perception.mode = PerceptionMode::kRefined;
  params.perception.body_mask_count = 1;
  params.perception.body_mask[0] = {{-1.4, -5.2, -1.0}, {1.4, 5.2, 0.85}};
  params.perception.target_pairs = target_pairs;
  params.T_B_L = rig.T_B_L;
  PerceptionStage stage(params);
  std::mt19937_64 rng(5);
  StageRun out;
  for (uint64_t k = 0; k < 12; ++k) {
    for (int u = 0; u < 3; ++u) {
      const double t_start = 0.1 * static_cast<double>(k) + rig.phase_s[static_cast<size_t>(u)];
      Revolution rev = rig.revolution(u, k, t_start, rng);
      const double t_end = t_start + 0.1;
      MotionPrior prior;
      prior.valid = prior.located = true;
      prior.position_std_m = 0.01;
      const Eigen::Isometry3d T = rig.body.T_T_B(t_end);
      prior.set_state({t_end, T.translation(), Eigen::Quaterniond(T.linear()), Eigen::Vector3d::Zero()});
      prior.target_T_m = {0, 0, 0};
      prior.targets_T_m[0] = {0, 0, 0};
      prior.target_index[0] = 0;
      prior.target_count = 1;
      if (second_surveyed) {
        prior.targets_T_m[1] = array(kSecondTarget_T_m);
        prior.target_index[1] = 1;
        prior.target_count = 2;
      }
      const TargetFix* fix = stage.on_revolution(rev, prior);
      if (!fix) continue;
      ++out.fixes;
      const Eigen::Isometry3d T_B_T = rig.body.T_T_B(fix->t_s).inverse();
      out.worst_fix_error_m = std::max(out.worst_fix_error_m, (fix->c_B_m - T_B_T * Eigen::Vector3d::Zero()).norm());
      if (!fix->companion.valid) continue;
      ++out.companions;
      out.worst_companion_error_m =
          std::max(out.worst_companion_error_m, (fix->companion.c_B_m - T_B_T * kSecondTarget_T_m).norm());
    }
  }
  EXPECT_EQ(stage.counters().companions_found, static_cast<uint64_t>(out.companions));
  return out;
}

TEST(PerceptionStagePairs, TheSecondTargetInViewComesWithTheFix) {
  const StageRun r = run_stage(true, true);
  ASSERT_GT(r.fixes, 6);
  // Every fix after the second target's track is acquired (two frames) carries it.
  EXPECT_GE(r.companions, r.fixes - 2);
  EXPECT_LT(r.worst_fix_error_m, 0.03);
  EXPECT_LT(r.worst_companion_error_m, 0.03);
}

TEST(PerceptionStagePairs, NoCompanionWhenOffOrNotSurveyed) {
  const StageRun off = run_stage(false, true);
  EXPECT_GT(off.fixes, 6);
  EXPECT_EQ(off.companions, 0);
  // A sphere that is no surveyed target is never a companion.
  const StageRun unsurveyed = run_stage(true, false);
  EXPECT_GT(unsurveyed.fixes, 6);
  EXPECT_EQ(unsurveyed.companions, 0);
}

}  // namespace
}  // namespace rhpos::perception
