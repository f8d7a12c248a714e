#include "perception/target_extraction.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "fusion/frames.hpp"
#include "perception/sphere_fit.hpp"
#include "tests/perception/synthetic_rig.hpp"

namespace rhpos::perception {
namespace {

using testing::SyntheticFrame;
using testing::SyntheticRig;

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

TargetParams rig_params(PerceptionMode mode) {
  TargetParams p;
  p.mode = mode;
  p.body_mask_count = 1;
  p.body_mask[0] = {{-1.4, -5.2, -1.0}, {1.4, 5.2, 0.85}};
  return p;
}

struct FrameRun {
  int frames = 0, fixes = 0;
  std::vector<double> error_m, bound_m;
  int false_fixes = 0;  ///< fixes more than 10 cm from the true centre
};

FrameRun run_frames(const SyntheticRig& rig, const TargetParams& params, int frames, uint64_t seed,
               bool predicted = false) {
  std::mt19937_64 rng(seed);
  ExtractionWorkspace ws;
  SyntheticFrame sf;
  TargetFix fix;
  FrameRun r;
  for (int k = 0; k < frames; ++k) {
    testing::make_frame(rig, static_cast<uint64_t>(k), rng, sf);
    if (predicted) sf.frame.predicted_c_B_m = rig.target_c_B(sf.t_s) + Eigen::Vector3d(0.1, -0.1, 0.05);
    extract_target(sf.frame, TargetModel{}, params, ws, fix);
    ++r.frames;
    if (!fix.valid) continue;
    ++r.fixes;
    const double err = (fix.c_B_m - rig.target_c_B(fix.t_s)).norm();
    if (err > 0.10) ++r.false_fixes;
    r.error_m.push_back(err);
    r.bound_m.push_back(known_radius_crlb_m(fix.points_B, fix.c_B_m, rig.range_noise_m));
  }
  return r;
}

class ByDistance : public ::testing::TestWithParam<double> {};

TEST_P(ByDistance, RefinedIsAtTheBoundAndPaperIsWorse) {
  const double distance = GetParam();
  const SyntheticRig rig = SyntheticRig::paper_rig(distance);
  const FrameRun refined = run_frames(rig, rig_params(PerceptionMode::kRefined), 12, 11);
  const FrameRun paper = run_frames(rig, rig_params(PerceptionMode::kPaper), 12, 11);
  EXPECT_GE(refined.fixes, 11) << distance;
  EXPECT_EQ(refined.false_fixes, 0);
  EXPECT_LE(median(refined.error_m), std::max(0.010, median(refined.bound_m))) << distance;
  EXPECT_LE(median(refined.error_m), 1.0 * median(refined.bound_m) + 0.002) << distance;
  EXPECT_GE(paper.fixes, 1) << distance;
  if (!paper.error_m.empty()) {
    EXPECT_GT(median(paper.error_m), median(refined.error_m)) << distance;
  }
}

INSTANTIATE_TEST_SUITE_P(Distances, ByDistance, ::testing::Values(3.0, 5.0, 7.0, 9.0));

TEST(Extraction, ReportsPointsRingsAndCovariance) {
  const SyntheticRig rig = SyntheticRig::paper_rig(5.0);
  std::mt19937_64 rng(3);
  SyntheticFrame sf;
  testing::make_frame(rig, 0, rng, sf);
  ExtractionWorkspace ws;
  const TargetFix fix = extract_target(sf.frame, TargetModel{}, rig_params(PerceptionMode::kRefined), ws);
  ASSERT_TRUE(fix.valid) << fix.detail;
  EXPECT_EQ(fix.unit_count, 3);
  int points = 0;
  for (int u = 0; u < 3; ++u) {
    EXPECT_GE(fix.units[static_cast<size_t>(u)].rings, 1) << u;
    points += fix.units[static_cast<size_t>(u)].points;
  }
  EXPECT_EQ(static_cast<size_t>(points), fix.points_B.size());
  EXPECT_EQ(fix.point_unit.size(), fix.points_B.size());
  EXPECT_GE(fix.rings_total, 4);
  EXPECT_DOUBLE_EQ(fix.radius_m, 0.15);
  EXPECT_LT(fix.rms_residual_m, 0.03);
  // Covariance: symmetric, positive definite, of the size of the bound.
  EXPECT_LT((fix.cov_B_m2 - fix.cov_B_m2.transpose()).norm(), 1e-12);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(fix.cov_B_m2);
  EXPECT_GT(es.eigenvalues().minCoeff(), 0);
  const double bound = known_radius_crlb_m(fix.points_B, fix.c_B_m, 0.02);
  EXPECT_GT(std::sqrt(fix.cov_B_m2.trace()), 0.3 * bound);
  EXPECT_LT(std::sqrt(fix.cov_B_m2.trace()), 3.0 * bound);
  // The fix describes a time inside the frame.
  EXPECT_GT(fix.t_s, sf.revolutions[0].t_start_s);
  EXPECT_LE(fix.t_s, sf.t_s);  // with motion compensation: the frame time
}

/// Two units side by side at one height and pitch put one scan line each across a far sphere at
/// the same height: those chords fit a centre above them exactly as well as below, the worst case
/// of lines at one height. Over many such fixes (the body raised and lowered so the lines cross at
/// every height) the stated vertical std covers the vertical error: at most one of them beyond
/// 3 std, error/std RMS under 1.5 (the fit picks a side at random here; with a quarter-radius
/// floor, as for other two-line fixes, 48 of 145 were beyond 3 std, RMS 3.0).
TEST(Extraction, LinesAtOneHeightStateAnHonestVerticalStd) {
  SyntheticRig rig;
  rig.target_radius_m = 0.13;
  rig.range_noise_m = 0.026;
  rig.T_B_L = {fusion::T_B_S_from_extrinsics({-1.0, -3.0, 1.0}, {180.0, 10.0, 0.0}),
               fusion::T_B_S_from_extrinsics({0.0, -3.0, 1.0}, {180.0, 10.0, 0.0})};
  rig.phase_s = {0.0, 0.031};
  TargetModel target;
  target.radius_m = rig.target_radius_m;
  TargetParams params = rig_params(PerceptionMode::kRefined);
  params.range_noise_m = rig.range_noise_m;
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> height(-0.25, 0.25);
  ExtractionWorkspace ws;
  SyntheticFrame sf;
  TargetFix fix;
  int fixes = 0, beyond = 0;
  double z2 = 0;
  for (int k = 0; k < 240; ++k) {
    rig.body.p_T_B_m = {0.3, 11.5 + 3.0, rig.floor_z_m + 1.2 + height(rng)};
    testing::make_frame(rig, static_cast<uint64_t>(k), rng, sf);
    extract_target(sf.frame, target, params, ws, fix);
    if (!fix.valid || fix.rings_total != 2 || fix.units[0].rings != 1 || fix.units[1].rings != 1) continue;
    const double e_z = fix.c_B_m.z() - rig.target_c_B(fix.t_s).z();
    const double std_z = std::sqrt(fix.cov_B_m2(2, 2));
    ++fixes;
    z2 += e_z * e_z / (std_z * std_z);
    if (std::abs(e_z) > 3 * std_z) ++beyond;
  }
  ASSERT_GE(fixes, 60);
  EXPECT_LE(beyond, 1) << fixes;
  std::printf("one-height fixes %d, beyond 3 std %d, error/std RMS %.2f\n", fixes, beyond, std::sqrt(z2 / fixes));
  EXPECT_LE(std::sqrt(z2 / fixes), 1.5) << fixes;
}

TEST(Extraction, DeterministicAcrossCallsAndWorkspaces) {
  const SyntheticRig rig = SyntheticRig::paper_rig(6.0);
  std::mt19937_64 rng(5);
  SyntheticFrame sf;
  testing::make_frame(rig, 0, rng, sf);
  ExtractionWorkspace a, b;
  const TargetParams p = rig_params(PerceptionMode::kRefined);
  const TargetFix f1 = extract_target(sf.frame, TargetModel{}, p, a);
  const TargetFix f2 = extract_target(sf.frame, TargetModel{}, p, a);
  const TargetFix f3 = extract_target(sf.frame, TargetModel{}, p, b);
  ASSERT_TRUE(f1.valid);
  EXPECT_EQ(f1.c_B_m, f2.c_B_m);
  EXPECT_EQ(f1.c_B_m, f3.c_B_m);
  EXPECT_EQ(f1.points_B.size(), f3.points_B.size());
}

TEST(Extraction, NoFixWhenTheTargetIsAbsentOrOccluded) {
  for (auto mode : {PerceptionMode::kRefined, PerceptionMode::kPaper}) {
    SyntheticRig rig = SyntheticRig::paper_rig(5.0);
    rig.target_present = false;
    const FrameRun r = run_frames(rig, rig_params(mode), 4, 21);
    EXPECT_EQ(r.fixes, 0) << static_cast<int>(mode);
    // A column standing 1 m in front of the target hides it; a helmet-sized cap sits on top.
    SyntheticRig occluded = SyntheticRig::paper_rig(5.0);
    occluded.people.push_back({0.0, 1.0, 0.35, occluded.floor_z_m, 0.2});
    occluded.spheres.push_back({{0.0, 1.0, 0.2}, 0.14, 0.0});
    const FrameRun o = run_frames(occluded, rig_params(mode), 4, 22);
    EXPECT_EQ(o.false_fixes, 0) << static_cast<int>(mode);
    if (mode == PerceptionMode::kRefined) {
      EXPECT_EQ(o.fixes, 0);
    }
  }
}

/// The clutter of the simulated tunnel: a person with a helmet between machine and target, a duct
/// along the upper wall, a smaller ball off the centre line.
void add_clutter(SyntheticRig& rig, double person_x_m, double person_y_m) {
  rig.people.push_back({person_x_m, person_y_m, 0.2, rig.floor_z_m, rig.floor_z_m + 1.5});
  rig.spheres.push_back({{person_x_m, person_y_m, rig.floor_z_m + 1.60}, 0.10});       // head
  rig.spheres.push_back({{person_x_m, person_y_m, rig.floor_z_m + 1.62}, 0.14, 0.0});  // helmet cap
  rig.ducts.push_back({rig.half_width_m - 0.5, rig.roof_z_m - 0.55, 0.4});
  rig.spheres.push_back({{-1.3, -0.8, -0.6}, 0.09});
}

TEST(Extraction, ClutterIsNeverAcceptedInRefinedMode) {
  // A prediction from a pose 0.4 m off, with the gate its uncertainty allows.
  for (double distance : {4.0, 6.0, 8.0}) {
    SyntheticRig rig = SyntheticRig::paper_rig(distance);
    rig.target_present = false;
    add_clutter(rig, 1.0, 1.0);
    std::mt19937_64 rng(31);
    ExtractionWorkspace ws;
    SyntheticFrame sf;
    TargetParams p = rig_params(PerceptionMode::kRefined);
    int fixes = 0;
    for (int k = 0; k < 5; ++k) {
      testing::make_frame(rig, static_cast<uint64_t>(k), rng, sf);
      sf.frame.predicted_c_B_m = rig.target_c_B(sf.t_s) + Eigen::Vector3d(0.3, 0.25, -0.1);
      sf.frame.prediction_gate_m = 1.2;
      const TargetFix fix = extract_target(sf.frame, TargetModel{}, p, ws);
      fixes += fix.valid;
    }
    EXPECT_EQ(fixes, 0) << distance;
    // The same clutter with the target present: every fix is on the target.
    rig.target_present = true;
    int on_target = 0;
    for (int k = 0; k < 5; ++k) {
      testing::make_frame(rig, static_cast<uint64_t>(k), rng, sf);
      sf.frame.predicted_c_B_m = rig.target_c_B(sf.t_s) + Eigen::Vector3d(0.3, 0.25, -0.1);
      sf.frame.prediction_gate_m = 1.2;
      const TargetFix fix = extract_target(sf.frame, TargetModel{}, p, ws);
      ASSERT_TRUE(fix.valid) << distance << " " << fix.detail;
      on_target += (fix.c_B_m - rig.target_c_B(fix.t_s)).norm() < 0.05;
    }
    EXPECT_EQ(on_target, 5) << distance;
  }
}

TEST(Extraction, ShapeTestsAloneRejectMostNearbyHelmets) {
  // No prediction at all: at close range a helmet over a head is told from the target by its
  // residuals against the range noise; farther out only the prediction can (test above).
  SyntheticRig rig = SyntheticRig::paper_rig(3.0);
  rig.target_present = false;
  rig.spheres.push_back({{0.0, 0.0, 0.0}, 0.14, 0.0});
  rig.spheres.push_back({{0.0, 0.0, -0.02}, 0.10});
  const FrameRun r = run_frames(rig, rig_params(PerceptionMode::kRefined), 8, 33);
  EXPECT_LE(r.fixes, 2);
}

TEST(Extraction, TrackingGatePrefersThePredictedSphereOverALookAlike) {
  // A second sphere of the same radius 1.5 m to the side: only the prediction tells them apart.
  SyntheticRig rig = SyntheticRig::paper_rig(4.0);
  rig.spheres.push_back({{1.4, -0.5, -0.3}, 0.15});
  const FrameRun r = run_frames(rig, rig_params(PerceptionMode::kRefined), 6, 41, /*predicted=*/true);
  EXPECT_EQ(r.fixes, 6);
  EXPECT_EQ(r.false_fixes, 0);
}

TEST(Extraction, MotionCompensationHelpsWhileTheMachineTurns) {
  SyntheticRig rig = SyntheticRig::paper_rig(7.0);
  rig.body.yaw_rate_dps = 4.0;
  rig.body.velocity_T_mps = {0.05, 0.25, 0.0};
  TargetParams with = rig_params(PerceptionMode::kRefined), without = with;
  without.motion_compensation = false;
  const FrameRun a = run_frames(rig, with, 16, 51), b = run_frames(rig, without, 16, 51);
  ASSERT_GE(a.fixes, 14);
  ASSERT_GE(b.fixes, 10);
  EXPECT_LT(median(a.error_m), 0.8 * median(b.error_m));
  EXPECT_LT(median(a.error_m), 0.015);
}

TEST(Extraction, BodyMaskRemovesSelfReturns) {
  const SyntheticRig rig = SyntheticRig::paper_rig(5.0);
  std::mt19937_64 rng(61);
  SyntheticFrame sf;
  testing::make_frame(rig, 0, rng, sf);
  ExtractionWorkspace ws;
  TargetParams masked = rig_params(PerceptionMode::kRefined), open = masked;
  open.body_mask_count = 0;
  const TargetFix a = extract_target(sf.frame, TargetModel{}, masked, ws);
  const int gated_masked = ws.stats.gated_points;
  const TargetFix b = extract_target(sf.frame, TargetModel{}, open, ws);
  const int gated_open = ws.stats.gated_points;
  EXPECT_LT(gated_masked, gated_open);
  ASSERT_TRUE(a.valid);
  EXPECT_LT((a.c_B_m - rig.target_c_B(a.t_s)).norm(), 0.03);
}

TEST(Extraction, EmptyFrameSaysWhy) {
  ExtractionWorkspace ws;
  Revolution empty;
  const std::vector<UnitScan> scans = {{&empty, Eigen::Isometry3d::Identity()}};
  TargetFrame f;
  f.units = scans;
  const TargetFix fix = extract_target(f, TargetModel{}, TargetParams{}, ws);
  EXPECT_FALSE(fix.valid);
  EXPECT_EQ(fix.reason, NoFixReason::kNoPoints);
  EXPECT_FALSE(fix.detail.empty());
  EXPECT_STREQ(to_string(fix.reason), "no usable points in the frame");
}

}  // namespace
}  // namespace rhpos::perception
