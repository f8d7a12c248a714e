#pragma once
/// Shape fits of sphere-target extraction (method.md steps 2 and 4, and the refinements):
/// SVD plane, algebraic circle in plane coordinates, algebraic sphere, fixed-radius geometric
/// Gauss-Newton, known-radius MSAC, and the known-radius Cramer-Rao bound of method.md.
/// All functions are pure; the ones that need scratch space take it from the caller.

#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

namespace rhpos::perception {

struct PlaneFit {
  bool ok = false;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< smallest singular direction
  Eigen::Vector3d u = Eigen::Vector3d::UnitX();       ///< in-plane axes, largest spread first
  Eigen::Vector3d v = Eigen::Vector3d::UnitY();
};

/// Least-squares plane (SVD of the centred points; for 3x3 scatter this is its eigen decomposition).
PlaneFit fit_plane(std::span<const Eigen::Vector3d> points);

struct CircleFit2 {
  bool ok = false;
  double cx = 0, cy = 0, radius_m = 0;
};

/// Algebraic (Kasa) circle fit, paper eqs. 3-6 written in 2-D: min sum (x^2 + y^2 + D x + E y + F)^2.
/// Coordinates are relative to the caller's origin; fewer than 3 points or collinear points give !ok.
CircleFit2 fit_circle_algebraic(std::span<const Eigen::Vector2d> points);

struct SphereFit {
  bool ok = false;
  Eigen::Vector3d centre_m = Eigen::Vector3d::Zero();
  double radius_m = 0;
};

/// Algebraic sphere fit, paper eqs. 4-6 with 3-D points: min sum (|p|^2 + D.p + F)^2.
/// Points that span fewer than three dimensions (one scan line) give !ok.
SphereFit fit_sphere_algebraic(std::span<const Eigen::Vector3d> points);

/// Eq. 7: |mean_k ||o_k - c|| - r'|, the paper's sphere test statistic.
double paper_sphere_statistic_m(std::span<const Eigen::Vector3d> points, const SphereFit& fit);

struct GeometricFit {
  bool ok = false;
  Eigen::Vector3d centre_m = Eigen::Vector3d::Zero();
  double radius_m = 0;        ///< the fixed radius, or the estimate when free
  double rms_residual_m = 0;  ///< sqrt(mean (||p - c|| - R)^2)
  int iterations = 0;
  /// (J^T W J)^-1 of the last step; the centre covariance is sigma^2 times this (top-left 3x3).
  Eigen::Matrix4d normal_inverse = Eigen::Matrix4d::Zero();
};

/// Fixed-radius orthogonal-distance fit, min sum w_i (||p_i - c|| - R)^2 by Gauss-Newton,
/// dc = (sum w u u^T)^-1 sum w u e with u = (p - c)/||p - c||. `weights` may be empty (all 1).
GeometricFit fit_sphere_fixed_radius(std::span<const Eigen::Vector3d> points, std::span<const double> weights,
                                     const Eigen::Vector3d& initial_centre_m, double radius_m,
                                     int max_iterations = 20);

/// Fixed-radius fit by the range each ray measured: min sum (rho_i - t_i(c))^2, where rho_i is
/// the return's range from its unit's origin o_i and t_i(c) the range along the same ray to the
/// near side of the sphere. A unit's noise is along its ray: the orthogonal distance sees it
/// shortened by the incidence and, off the normal, biased outward by sigma^2 sin^2 / 2R; the range
/// residual has neither. Returns whose ray misses the sphere, grazes it (the intersection deeper
/// than `min_incidence_cos` x R from the tangent is kept) or lies more than `gate_m` off are
/// left out of that step; `used` counts those kept at the solution. normal_inverse holds
/// (J^T J)^-1, rms_residual_m the range residuals' rms.
struct RayRangeFit {
  GeometricFit fit;
  size_t used = 0;
  double chi2_per_sigma2 = 0;  ///< sum of the kept range residuals squared, m^2
};
RayRangeFit fit_sphere_ray_range(std::span<const Eigen::Vector3d> points, std::span<const Eigen::Vector3d> origins,
                                 const Eigen::Vector3d& initial_centre_m, double radius_m, double gate_m,
                                 double min_incidence_cos = 0.15, int max_iterations = 12);

/// Free-radius orthogonal-distance fit (centre and radius), Gauss-Newton from an initial guess.
GeometricFit fit_sphere_free_radius(std::span<const Eigen::Vector3d> points, const Eigen::Vector3d& initial_centre_m,
                                    double initial_radius_m, int max_iterations = 30);

/// The centre of a sphere of radius R through three points, on the side away from `viewpoint`
/// (the sensor sees the near side of the target). False when the points are too far apart for R
/// or collinear.
bool sphere_centre_through_three(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                                 double radius_m, const Eigen::Vector3d& viewpoint_m, Eigen::Vector3d& centre_m);

/// Small deterministic generator (xorshift64*) so MSAC gives the same answer on the same input.
struct SampleGenerator {
  uint64_t state = 0x9E3779B97F4A7C15ull;
  uint32_t next(uint32_t bound);
};

struct MsacResult {
  bool ok = false;
  Eigen::Vector3d centre_m = Eigen::Vector3d::Zero();
  int inliers = 0;
  double cost = 0;
};

/// Known-radius MSAC (Torr and Zisserman 2000): hypotheses from 3-point samples, cost
/// sum min(e^2, T^2) with e = ||p - c|| - R and T = `inlier_m`. `viewpoints` holds, per point, the
/// optical centre it was seen from (same frame as the points).
MsacResult msac_sphere_known_radius(std::span<const Eigen::Vector3d> points,
                                    std::span<const Eigen::Vector3d> viewpoints, double radius_m,
                                    double inlier_m, int iterations, SampleGenerator& rng);

/// method.md: Fisher information F = sum n n^T / sigma^2 with n = (p - c)/||p - c|| (known radius);
/// returns sqrt(trace(F^-1)), the bound on the 3-D centre error, or +inf when F is singular.
double known_radius_crlb_m(std::span<const Eigen::Vector3d> points, const Eigen::Vector3d& centre_m,
                           double range_noise_m);

}  // namespace rhpos::perception
