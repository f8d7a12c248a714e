// Rig health: each unit's own sphere centre (measured by the extraction) and the unit-agreement
// check of the perception stage (perception/stage/unit_agreement.hpp).
#include "perception/stage/unit_agreement.hpp"
#include "perception/target_extraction.hpp"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "tests/perception/synthetic_rig.hpp"

namespace rhpos::perception {
namespace {

using testing::SyntheticFrame;
using testing::SyntheticRig;

TargetParams refined_params() {
  TargetParams p;
  p.mode = PerceptionMode::kRefined;
  p.body_mask_count = 1;
  p.body_mask[0] = {{-1.4, -5.2, -1.0}, {1.4, 5.2, 0.85}};
  return p;
}

/// Unit 1 pitched by `knock_deg` about its own X axis: the points come from there, while the
/// frame still carries the configured mounting.
TargetFix fix_with_knock(double distance_m, double knock_deg, uint64_t frame, SyntheticRig& rig) {
  rig = SyntheticRig::paper_rig(distance_m);
  const Eigen::Isometry3d nominal = rig.T_B_L[1];
  rig.T_B_L[1].linear() = nominal.linear() * Eigen::AngleAxisd(knock_deg * M_PI / 180, Eigen::Vector3d::UnitX()).toRotationMatrix();
  std::mt19937_64 rng(17 + frame);
  SyntheticFrame sf;
  testing::make_frame(rig, frame, rng, sf);
  sf.scans[1].T_B_L = nominal;
  sf.frame.units = sf.scans;
  ExtractionWorkspace ws;
  return extract_target(sf.frame, TargetModel{}, refined_params(), ws);
}

TEST(UnitCentres, EachUnitsOwnCentreIsTheTargetWhileTheRigIsAsConfigured) {
  SyntheticRig rig;
  const TargetFix fix = fix_with_knock(4.0, 0.0, 0, rig);
  ASSERT_TRUE(fix.valid) << fix.detail;
  const Eigen::Vector3d truth = rig.target_c_B(fix.t_s);
  int with_centre = 0;
  for (int u = 0; u < fix.unit_count; ++u) {
    const UnitUsage& usage = fix.units[static_cast<size_t>(u)];
    if (!usage.centre_ok) continue;
    ++with_centre;
    EXPECT_GE(usage.centre_rings, 2) << u;
    EXPECT_LT((usage.centre_B_m - truth).norm(), 0.02) << u;
    // Its covariance covers its error (about 3 std).
    const Eigen::Vector3d e = usage.centre_B_m - truth;
    EXPECT_LT(e.dot(usage.centre_cov_B_m2.ldlt().solve(e)), 3 * 3 * 3.0) << u;
  }
  EXPECT_EQ(with_centre, 3);
}

TEST(UnitCentres, AKnockedUnitSeesTheTargetWhereItsNewMountingPutsIt) {
  // Its points no longer sit on the others' sphere: a frame may give no fix at all (the residuals
  // are beyond the range noise); of the frames that give one, the knocked unit's own centre is
  // where its new mounting puts the target, the others' where it is.
  int measured = 0;
  for (uint64_t frame = 0; frame < 20; ++frame) {
    SyntheticRig rig;
    const TargetFix fix = fix_with_knock(4.0, 0.5, frame, rig);
    if (!fix.valid || !fix.units[1].centre_ok) continue;
    ++measured;
    const Eigen::Vector3d truth = rig.target_c_B(fix.t_s);
    // 0.5 degree at about 4.5 m from the unit: some 4 cm.
    const double off_m = (fix.units[1].centre_B_m - truth).norm();
    EXPECT_GT(off_m, 0.025) << frame;
    EXPECT_LT(off_m, 0.06) << frame;
    for (int u : {0, 2}) {
      const UnitUsage& usage = fix.units[static_cast<size_t>(u)];
      if (usage.centre_ok) {
        EXPECT_LT((usage.centre_B_m - truth).norm(), 0.02) << frame << " unit " << u;
      }
    }
  }
  EXPECT_GE(measured, 3);
}

/// A fix of `units` units at t_s whose own centres are `centres`, each with `sigma_m` per axis.
TargetFix fix_of(double t_s, const std::vector<Eigen::Vector3d>& centres, double sigma_m) {
  TargetFix f;
  f.valid = true;
  f.t_s = t_s;
  f.unit_count = static_cast<int>(centres.size());
  for (size_t u = 0; u < centres.size(); ++u) {
    f.units[u].points = 30;
    f.units[u].rings = f.units[u].centre_rings = 3;
    f.units[u].centre_ok = true;
    f.units[u].centre_B_m = centres[u];
    f.units[u].centre_cov_B_m2 = sigma_m * sigma_m * Eigen::Matrix3d::Identity();
  }
  return f;
}

struct AgreementRun {
  double flagged_at_s = -1;
  uint32_t mask = 0;
  int disagreeing_frames = 0;
};

/// 10 Hz fixes for `seconds`; unit `moved` (-1: none) is `offset` off from `at_s` on.
AgreementRun run(size_t units, int moved, const Eigen::Vector3d& offset, double at_s, double seconds, double noise_m,
        TargetParams params = refined_params()) {
  UnitAgreement check(params, units);
  std::vector<int> scan_units;
  for (size_t u = 0; u < units; ++u) scan_units.push_back(static_cast<int>(u));
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0, noise_m);
  const Eigen::Vector3d c(0.2, -6.0, 2.1);
  AgreementRun r;
  for (int k = 0; k < static_cast<int>(seconds * 10); ++k) {
    const double t = 0.1 * k;
    std::vector<Eigen::Vector3d> centres;
    for (size_t u = 0; u < units; ++u) {
      Eigen::Vector3d p = c + Eigen::Vector3d(n(rng), n(rng), n(rng));
      if (static_cast<int>(u) == moved && t >= at_s) p += offset;
      centres.push_back(p);
    }
    check.check(fix_of(t, centres, noise_m), scan_units);
    for (const UnitAgreementStatus& st : check.status()) r.disagreeing_frames += st.compared_now && st.disagreeing;
    if (check.moved_mask() && r.flagged_at_s < 0) r.flagged_at_s = t;
  }
  r.mask = check.moved_mask();
  return r;
}

TEST(UnitAgreement, UnitsInPlaceAreNeverFlagged) {
  const AgreementRun r = run(3, -1, Eigen::Vector3d::Zero(), 0, 120, 0.01);
  EXPECT_EQ(r.mask, 0u);
  EXPECT_LT(r.disagreeing_frames, 5);
}

TEST(UnitAgreement, TheKnockedUnitOfThreeIsFlaggedWithinTwoSecondsAndTheOthersAreNot) {
  const AgreementRun r = run(3, 1, Eigen::Vector3d(0, 0, 0.05), 10.0, 30, 0.01);
  EXPECT_EQ(r.mask, 0b010u);
  ASSERT_GE(r.flagged_at_s, 10.0);
  EXPECT_LE(r.flagged_at_s - 10.0, 2.0);
}

TEST(UnitAgreement, ADisagreementWithinTheFloorNeverCounts) {
  // 1.5 cm, well beyond 0.5 mm of noise but under the 2 cm floor (extrinsics are not that good).
  const AgreementRun r = run(3, 1, Eigen::Vector3d(0, 0, 0.015), 5.0, 30, 0.0005);
  EXPECT_EQ(r.mask, 0u);
  TargetParams tight = refined_params();
  tight.unit_disagreement_floor_m = 0.005;
  EXPECT_EQ(run(3, 1, Eigen::Vector3d(0, 0, 0.015), 5.0, 30, 0.0005, tight).mask, 0b010u);
}

TEST(UnitAgreement, TwoUnitsThatDisagreeAreBothFlagged) {
  // Which of two moved cannot be told: neither is trusted.
  const AgreementRun r = run(2, 0, Eigen::Vector3d(0.06, 0, 0), 3.0, 10, 0.01);
  EXPECT_EQ(r.mask, 0b11u);
}

TEST(UnitAgreement, OffMeansOff) {
  TargetParams off = refined_params();
  off.unit_check = false;
  EXPECT_EQ(run(3, 1, Eigen::Vector3d(0, 0, 0.2), 1.0, 10, 0.01, off).mask, 0u);
}

}  // namespace
}  // namespace rhpos::perception
