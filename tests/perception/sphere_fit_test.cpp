#include "perception/sphere_fit.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "tests/perception/synthetic_rig.hpp"

namespace rhpos::perception {
namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

TEST(PlaneFit, RecoversTheNormalOfATiltedPlane) {
  std::vector<Eigen::Vector3d> pts;
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, -0.2, 1.0).normalized();
  const Eigen::Vector3d a = n.unitOrthogonal(), b = n.cross(a);
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 5; ++j) pts.push_back(Eigen::Vector3d(1, 2, 3) + 0.1 * i * a + 0.03 * j * b);
  const PlaneFit f = fit_plane(pts);
  ASSERT_TRUE(f.ok);
  EXPECT_NEAR(std::abs(f.normal.dot(n)), 1.0, 1e-9);
  EXPECT_NEAR(std::abs(f.u.dot(a)), 1.0, 1e-9);  // the long side is the first in-plane axis
}

TEST(CircleFit, ExactOnAnArcAndRefusesALine) {
  std::vector<Eigen::Vector2d> arc, line;
  for (int i = 0; i <= 20; ++i) {
    const double t = -1.2 + 0.1 * i;
    arc.emplace_back(0.4 + 0.12 * std::cos(t), -0.7 + 0.12 * std::sin(t));
    line.emplace_back(0.01 * i, 0.5 + 0.02 * i);
  }
  const CircleFit2 c = fit_circle_algebraic(arc);
  ASSERT_TRUE(c.ok);
  EXPECT_NEAR(c.radius_m, 0.12, 1e-9);
  EXPECT_NEAR(c.cx, 0.4, 1e-9);
  EXPECT_NEAR(c.cy, -0.7, 1e-9);
  EXPECT_FALSE(fit_circle_algebraic(line).ok);
}

TEST(SphereFit, AlgebraicIsExactOnACapAndRefusesOneExactRing) {
  std::mt19937_64 rng(1);
  const Eigen::Vector3d c(0.2, 5.0, 0.4);
  const auto cap = testing::sphere_cap_points(c, 0.15, Eigen::Vector3d::Zero(), {3.5, 4.0, 4.5, 5.0, 5.5}, 0.2, 0.0, rng);
  ASSERT_GT(cap.size(), 50u);
  const SphereFit f = fit_sphere_algebraic(cap);
  ASSERT_TRUE(f.ok);
  EXPECT_NEAR((f.centre_m - c).norm(), 0.0, 1e-7);
  EXPECT_NEAR(f.radius_m, 0.15, 1e-7);
  EXPECT_LT(paper_sphere_statistic_m(cap, f), 1e-7);
  // A circle of the sphere: every point in one plane, the centre is free along its normal.
  std::vector<Eigen::Vector3d> ring;
  for (int i = 0; i < 30; ++i) {
    const double t = 0.1 * i;
    ring.push_back(c + Eigen::Vector3d(0.1 * std::cos(t), 0.1 * std::sin(t), 0.05));
  }
  EXPECT_FALSE(fit_sphere_algebraic(ring).ok);
}

TEST(SphereFit, FixedRadiusGaussNewtonConvergesFromAPoorStart) {
  std::mt19937_64 rng(2);
  const Eigen::Vector3d c(-0.3, 7.0, 0.8);
  const auto cap = testing::sphere_cap_points(c, 0.15, Eigen::Vector3d::Zero(), {5, 7, 9}, 0.2, 0.0, rng);
  const GeometricFit g = fit_sphere_fixed_radius(cap, {}, c + Eigen::Vector3d(0.06, -0.08, 0.05), 0.15);
  ASSERT_TRUE(g.ok);
  EXPECT_LT((g.centre_m - c).norm(), 1e-8);
  EXPECT_LT(g.rms_residual_m, 1e-8);
  EXPECT_LT(g.iterations, 20);
}

TEST(SphereFit, ThreePointCentreLiesAwayFromTheViewpoint) {
  const Eigen::Vector3d c(0, 4, 0);
  const double r = 0.15;
  const Eigen::Vector3d a = c + r * Eigen::Vector3d(0, -1, 0);
  const Eigen::Vector3d b = c + r * Eigen::Vector3d(0.6, -0.8, 0);
  const Eigen::Vector3d d = c + r * Eigen::Vector3d(0, -0.8, 0.6);
  Eigen::Vector3d found;
  ASSERT_TRUE(sphere_centre_through_three(a, b, d, r, Eigen::Vector3d::Zero(), found));
  EXPECT_LT((found - c).norm(), 1e-9);
  EXPECT_FALSE(sphere_centre_through_three(a, b, d, 0.05, Eigen::Vector3d::Zero(), found));  // too small
}

TEST(SphereFit, MsacFindsTheSphereUnderThirtyPercentOutliers) {
  std::mt19937_64 rng(3);
  const Eigen::Vector3d c(0.5, 4.0, 0.3);
  auto pts = testing::sphere_cap_points(c, 0.15, Eigen::Vector3d::Zero(), {1, 3, 5, 7, 9}, 0.2, 0.005, rng);
  const size_t good = pts.size();
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  for (size_t i = 0; i < good * 3 / 7; ++i) pts.push_back(c + Eigen::Vector3d(u(rng), u(rng) - 0.3, u(rng)));
  std::vector<Eigen::Vector3d> views(pts.size(), Eigen::Vector3d::Zero());
  SampleGenerator gen;
  const MsacResult m = msac_sphere_known_radius(pts, views, 0.15, 0.02, 200, gen);
  ASSERT_TRUE(m.ok);
  EXPECT_LT((m.centre_m - c).norm(), 0.02);
  EXPECT_GE(m.inliers, static_cast<int>(good * 9 / 10));
  // Gauss-Newton on the plain cluster is pulled off; on MSAC's inliers it lands on the sphere.
  std::vector<Eigen::Vector3d> inl;
  for (const auto& p : pts)
    if (std::abs((p - m.centre_m).norm() - 0.15) < 0.02) inl.push_back(p);
  const GeometricFit g = fit_sphere_fixed_radius(inl, {}, m.centre_m, 0.15);
  ASSERT_TRUE(g.ok);
  EXPECT_LT((g.centre_m - c).norm(), 0.004);
  const GeometricFit all = fit_sphere_fixed_radius(pts, {}, m.centre_m, 0.15);
  EXPECT_GT((all.centre_m - c).norm(), (g.centre_m - c).norm());
}

TEST(Crlb, MatchesTheClosedFormOnAWholeSphere) {
  // Evenly spread normals: F = N / (3 sigma^2) I, so the bound is sqrt(9 sigma^2 / N) = 3 sigma / sqrt(N).
  std::vector<Eigen::Vector3d> pts;
  const int n = 2000;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n, r = std::sqrt(1 - z * z);
    pts.emplace_back(0.15 * r * std::cos(golden * i), 0.15 * r * std::sin(golden * i), 0.15 * z);
  }
  EXPECT_NEAR(known_radius_crlb_m(pts, Eigen::Vector3d::Zero(), 0.02), 3 * 0.02 / std::sqrt(n), 1e-5);
  // A single point carries information along one direction only.
  std::vector<Eigen::Vector3d> ring(pts.begin(), pts.begin() + 1);
  EXPECT_TRUE(std::isinf(known_radius_crlb_m(ring, Eigen::Vector3d::Zero(), 0.02)));
}

/// One scan line on the target (beyond ~6 m a 16-line unit often gives only that): the free-radius
/// fits are unobservable or wild, the fixed-radius fit is not.
TEST(SphereFit, FixedRadiusBeatsFreeRadiusOnOneRingCaps) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> offset(-0.09, 0.09);
  std::vector<double> fixed_err, fixed_horizontal_err, algebraic_err, free_err;
  for (int trial = 0; trial < 300; ++trial) {
    const double dist = 6.0 + 3.0 * (trial % 10) / 10.0;
    // The ring cuts the sphere between 0.09 m below and above its centre.
    const double dz = offset(rng);
    const double elev = std::atan2(-dz, dist) * 57.29577951308232;
    const Eigen::Vector3d c(0.0, dist, 0.0);
    const auto pts = testing::sphere_cap_points(c, 0.15, Eigen::Vector3d::Zero(), {elev}, 0.2, 0.02, rng);
    if (pts.size() < 6) continue;
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const auto& p : pts) centroid += p;
    centroid /= static_cast<double>(pts.size());
    const Eigen::Vector3d init = centroid + 0.7 * 0.15 * centroid.normalized();
    const GeometricFit g = fit_sphere_fixed_radius(pts, {}, init, 0.15);
    fixed_err.push_back(g.ok ? (g.centre_m - c).norm() : 1e9);
    fixed_horizontal_err.push_back(g.ok ? (g.centre_m - c).head<2>().norm() : 1e9);
    const SphereFit a = fit_sphere_algebraic(pts);
    algebraic_err.push_back(a.ok ? (a.centre_m - c).norm() : 1e9);
    const GeometricFit fr = fit_sphere_free_radius(pts, init, 0.15);
    free_err.push_back(fr.ok ? (fr.centre_m - c).norm() : 1e9);
  }
  ASSERT_GT(fixed_err.size(), 200u);
  const double fixed = median(fixed_err), algebraic = median(algebraic_err), free = median(free_err);
  const double horizontal = median(fixed_horizontal_err);
  std::printf("one-ring median centre error: fixed %.4f m (horizontal %.4f m), algebraic %.4f m, free %.4f m\n",
              fixed, horizontal, algebraic, free);
  // Above or below the ring is a two-fold ambiguity for any fit; across the line of sight the
  // fixed radius pins the centre.
  EXPECT_LT(fixed, 0.15);
  EXPECT_LT(horizontal, 0.05);
  EXPECT_LT(fixed, 0.5 * algebraic);
  EXPECT_LT(fixed, 0.5 * free);
}

/// With several rings the fixed-radius fit still wins and sits near the known-radius bound.
TEST(SphereFit, FixedRadiusNearTheBoundOnMultiRingCaps) {
  std::mt19937_64 rng(5);
  std::vector<double> ratio_fixed, ratio_algebraic;
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d c(0.1, 7.0, 0.03);
    const auto pts = testing::sphere_cap_points(c, 0.15, Eigen::Vector3d::Zero(), {-1, 0.333, 1.0}, 0.2, 0.02, rng);
    const double bound = known_radius_crlb_m(pts, c, 0.02);
    const SphereFit a = fit_sphere_algebraic(pts);
    const GeometricFit g = fit_sphere_fixed_radius(pts, {}, a.ok ? a.centre_m : c, 0.15);
    ASSERT_TRUE(g.ok);
    ratio_fixed.push_back((g.centre_m - c).norm() / bound);
    ratio_algebraic.push_back(a.ok ? (a.centre_m - c).norm() / bound : 1e9);
  }
  EXPECT_LT(median(ratio_fixed), 1.0);
  EXPECT_GT(median(ratio_algebraic), 1.5 * median(ratio_fixed));
}

/// Range noise lies along each ray. Over many caps of three rings at 9 m with 3 cm of range
/// noise the fit by range along the ray is unbiased, at least as close as the incidence-weighted
/// orthogonal fit, and its covariance honest: error / std about 1 on every axis.
TEST(SphereFit, RayRangeFitIsUnbiasedAndItsCovarianceHonest) {
  std::mt19937_64 rng(11);
  const Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  const Eigen::Vector3d c(0.4, 9.0, 0.9);
  const double R = 0.15, sigma = 0.03;
  Eigen::Vector3d sum_ray = Eigen::Vector3d::Zero(), sum_dist = Eigen::Vector3d::Zero();  // bias
  Eigen::Vector3d z2 = Eigen::Vector3d::Zero();
  std::vector<double> err_ray, err_dist;
  int n = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const auto pts = testing::sphere_cap_points(c, R, origin, {5.0, 5.667, 6.333}, 0.1, sigma, rng);
    const std::vector<Eigen::Vector3d> origins(pts.size(), origin);
    // The orthogonal fit weighted by incidence, as refined mode's final fit before this one.
    std::vector<double> w(pts.size());
    GeometricFit g = fit_sphere_fixed_radius(pts, {}, c + Eigen::Vector3d(0, -0.05, 0.03), R);
    ASSERT_TRUE(g.ok);
    for (int pass = 0; pass < 2; ++pass) {
      for (size_t k = 0; k < pts.size(); ++k) {
        const double cos_i = (pts[k] - g.centre_m).normalized().dot((pts[k] - origin).normalized());
        w[k] = 1.0 / std::max(0.067, cos_i * cos_i);
      }
      g = fit_sphere_fixed_radius(pts, w, g.centre_m, R);
      ASSERT_TRUE(g.ok);
    }
    const RayRangeFit r = fit_sphere_ray_range(pts, origins, g.centre_m, R, 4 * sigma);
    ASSERT_TRUE(r.fit.ok);
    const Eigen::Vector3d e = r.fit.centre_m - c;
    const Eigen::Matrix3d cov = sigma * sigma * r.fit.normal_inverse.topLeftCorner<3, 3>();
    for (int a = 0; a < 3; ++a) z2[a] += e[a] * e[a] / cov(a, a);
    sum_ray += e;
    sum_dist += g.centre_m - c;
    err_ray.push_back(e.norm());
    err_dist.push_back((g.centre_m - c).norm());
    ++n;
  }
  const Eigen::Vector3d bias_ray = sum_ray / n, bias_dist = sum_dist / n;
  std::printf("bias ray %.4f %.4f %.4f  dist %.4f %.4f %.4f  z rms %.2f %.2f %.2f  median %.4f / %.4f\n", bias_ray.x(),
              bias_ray.y(), bias_ray.z(), bias_dist.x(), bias_dist.y(), bias_dist.z(), std::sqrt(z2.x() / n),
              std::sqrt(z2.y() / n), std::sqrt(z2.z() / n), median(err_ray), median(err_dist));
  for (int a = 0; a < 3; ++a) {
    const double rms = std::sqrt(z2[a] / n);
    EXPECT_GT(rms, 0.8) << "axis " << a;
    EXPECT_LT(rms, 1.25) << "axis " << a;
  }
  EXPECT_LT(bias_ray.norm(), 0.1 * median(err_ray));
  EXPECT_LE(median(err_ray), 1.02 * median(err_dist));
}

}  // namespace
}  // namespace rhpos::perception
