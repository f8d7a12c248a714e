#include "perception/sphere_fit.hpp"

#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>

namespace rhpos::perception {

PlaneFit fit_plane(std::span<const Eigen::Vector3d> points) {
  PlaneFit out;
  if (points.size() < 3) return out;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector3d q = p - mean;
    scatter.noalias() += q * q.transpose();
  }
  // The right singular vectors of the centred point matrix are the eigenvectors of its scatter.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(scatter);
  if (es.info() != Eigen::Success) return out;
  out.ok = es.eigenvalues()(2) > 0;
  out.centroid = mean;
  out.normal = es.eigenvectors().col(0);
  out.v = es.eigenvectors().col(1);
  out.u = es.eigenvectors().col(2);
  return out;
}

CircleFit2 fit_circle_algebraic(std::span<const Eigen::Vector2d> points) {
  CircleFit2 out;
  if (points.size() < 3) return out;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  // Normal equations of [x y 1][D E F]^T = -(x^2 + y^2), centred for conditioning.
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector2d q = p - mean;
    const Eigen::Vector3d row(q.x(), q.y(), 1.0);
    a.noalias() += row * row.transpose();
    b -= row * q.squaredNorm();
  }
  Eigen::LDLT<Eigen::Matrix3d> ldlt(a);
  if (ldlt.info() != Eigen::Success || ldlt.vectorD().cwiseAbs().minCoeff() <= 1e-12 * a.trace()) return out;
  const Eigen::Vector3d s = ldlt.solve(b);
  const double r2 = 0.25 * (s(0) * s(0) + s(1) * s(1)) - s(2);
  if (!(r2 > 0) || !std::isfinite(r2)) return out;
  out.ok = true;
  out.cx = mean.x() - 0.5 * s(0);
  out.cy = mean.y() - 0.5 * s(1);
  out.radius_m = std::sqrt(r2);
  return out;
}

SphereFit fit_sphere_algebraic(std::span<const Eigen::Vector3d> points) {
  SphereFit out;
  if (points.size() < 4) return out;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix4d a = Eigen::Matrix4d::Zero();
  Eigen::Vector4d b = Eigen::Vector4d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector3d q = p - mean;
    const Eigen::Vector4d row(q.x(), q.y(), q.z(), 1.0);
    a.noalias() += row * row.transpose();
    b -= row * q.squaredNorm();
  }
  // Exactly coplanar points leave the centre free along the normal: refuse rather than guess.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(a.topLeftCorner<3, 3>());
  if (es.eigenvalues()(0) <= 1e-10 * es.eigenvalues()(2)) return out;
  Eigen::LDLT<Eigen::Matrix4d> ldlt(a);
  if (ldlt.info() != Eigen::Success) return out;
  const Eigen::Vector4d s = ldlt.solve(b);
  const double r2 = 0.25 * s.head<3>().squaredNorm() - s(3);
  if (!(r2 > 0) || !std::isfinite(r2)) return out;
  out.ok = true;
  out.centre_m = mean - 0.5 * s.head<3>();
  out.radius_m = std::sqrt(r2);
  return out;
}

double paper_sphere_statistic_m(std::span<const Eigen::Vector3d> points, const SphereFit& fit) {
  if (points.empty()) return std::numeric_limits<double>::infinity();
  double sum = 0;
  for (const auto& p : points) sum += (p - fit.centre_m).norm();
  return std::abs(sum / static_cast<double>(points.size()) - fit.radius_m);
}

GeometricFit fit_sphere_fixed_radius(std::span<const Eigen::Vector3d> points, std::span<const double> weights,
                                     const Eigen::Vector3d& initial_centre_m, double radius_m, int max_iterations) {
  GeometricFit out;
  out.radius_m = radius_m;
  if (points.size() < 3) return out;
  const bool weighted = weights.size() == points.size();
  Eigen::Vector3d c = initial_centre_m;
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (int it = 0; it < max_iterations; ++it) {
    h.setZero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3d d = points[i] - c;
      const double dist = d.norm();
      if (dist < 1e-9) continue;
      const Eigen::Vector3d u = d / dist;
      const double w = weighted ? weights[i] : 1.0;
      h.noalias() += w * u * u.transpose();
      g += w * (dist - radius_m) * u;
    }
    Eigen::LDLT<Eigen::Matrix3d> ldlt(h);
    if (ldlt.info() != Eigen::Success || ldlt.vectorD().minCoeff() <= 1e-12) return out;
    const Eigen::Vector3d dc = ldlt.solve(g);
    if (!dc.allFinite()) return out;
    c += dc;
    out.iterations = it + 1;
    if (dc.squaredNorm() < 1e-14) break;
  }
  // Residuals and the normal matrix at the solution.
  h.setZero();
  double sum_e2 = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d d = points[i] - c;
    const double dist = d.norm();
    const double e = dist - radius_m;
    sum_e2 += e * e;
    if (dist < 1e-9) continue;
    const Eigen::Vector3d u = d / dist;
    h.noalias() += (weighted ? weights[i] : 1.0) * u * u.transpose();
  }
  Eigen::FullPivLU<Eigen::Matrix3d> lu(h);
  if (!lu.isInvertible()) return out;
  out.ok = true;
  out.centre_m = c;
  out.rms_residual_m = std::sqrt(sum_e2 / static_cast<double>(points.size()));
  out.normal_inverse.setZero();
  out.normal_inverse.topLeftCorner<3, 3>() = lu.inverse();
  return out;
}

RayRangeFit fit_sphere_ray_range(std::span<const Eigen::Vector3d> points, std::span<const Eigen::Vector3d> origins,
                                 const Eigen::Vector3d& initial_centre_m, double radius_m, double gate_m,
                                 double min_incidence_cos, int max_iterations) {
  RayRangeFit out;
  out.fit.radius_m = radius_m;
  if (points.size() < 4 || origins.size() != points.size()) return out;
  Eigen::Vector3d c = initial_centre_m;
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  double sum_e2 = 0;
  // One pass: the normal matrix and gradient at c, over the returns whose ray meets the sphere.
  auto accumulate = [&](Eigen::Vector3d& g) {
    h.setZero();
    g.setZero();
    sum_e2 = 0;
    out.used = 0;
    for (size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3d ray = points[i] - origins[i];
      const double range_m = ray.norm();
      if (!(range_m > 1e-6)) continue;
      const Eigen::Vector3d d = ray / range_m;
      const Eigen::Vector3d oc = c - origins[i];
      const double along_m = d.dot(oc);
      const double disc = along_m * along_m - oc.squaredNorm() + radius_m * radius_m;
      if (!(disc > 0)) continue;
      const double root_m = std::sqrt(disc);
      if (root_m < min_incidence_cos * radius_m) continue;
      const double e_m = range_m - (along_m - root_m);
      if (std::abs(e_m) > gate_m) continue;
      const Eigen::Vector3d J = d - (along_m * d - oc) / root_m;  // d(predicted range)/dc
      h.noalias() += J * J.transpose();
      g += J * e_m;
      sum_e2 += e_m * e_m;
      ++out.used;
    }
  };
  Eigen::Vector3d g;
  for (int it = 0; it < max_iterations; ++it) {
    accumulate(g);
    if (out.used < 4) return out;
    Eigen::LDLT<Eigen::Matrix3d> ldlt(h);
    if (ldlt.info() != Eigen::Success || ldlt.vectorD().minCoeff() <= 1e-12) return out;
    Eigen::Vector3d dc = ldlt.solve(g);
    if (!dc.allFinite()) return out;
    // A step is at most half the radius: the set of rays that meet the sphere changes with c, and
    // a longer step can jump past the returns.
    if (dc.norm() > 0.5 * radius_m) dc *= 0.5 * radius_m / dc.norm();
    c += dc;
    out.fit.iterations = it + 1;
    if (dc.squaredNorm() < 1e-14) break;
  }
  accumulate(g);
  if (out.used < 4) return out;
  Eigen::FullPivLU<Eigen::Matrix3d> lu(h);
  if (!lu.isInvertible()) return out;
  out.fit.ok = true;
  out.fit.centre_m = c;
  out.fit.rms_residual_m = std::sqrt(sum_e2 / static_cast<double>(out.used));
  out.fit.normal_inverse.setZero();
  out.fit.normal_inverse.topLeftCorner<3, 3>() = lu.inverse();
  out.chi2_per_sigma2 = sum_e2;
  return out;
}

GeometricFit fit_sphere_free_radius(std::span<const Eigen::Vector3d> points, const Eigen::Vector3d& initial_centre_m,
                                    double initial_radius_m, int max_iterations) {
  GeometricFit out;
  if (points.size() < 4) return out;
  Eigen::Vector3d c = initial_centre_m;
  double r = initial_radius_m;
  Eigen::Matrix4d h = Eigen::Matrix4d::Zero();
  for (int it = 0; it < max_iterations; ++it) {
    h.setZero();
    Eigen::Vector4d g = Eigen::Vector4d::Zero();
    for (const auto& p : points) {
      const Eigen::Vector3d d = p - c;
      const double dist = d.norm();
      if (dist < 1e-9) continue;
      // Residual e = ||p - c|| - r; its gradient with respect to (c, r) is -(u, 1).
      const Eigen::Vector4d j(d.x() / dist, d.y() / dist, d.z() / dist, 1.0);
      h.noalias() += j * j.transpose();
      g += (dist - r) * j;
    }
    Eigen::LDLT<Eigen::Matrix4d> ldlt(h);
    if (ldlt.info() != Eigen::Success || ldlt.vectorD().minCoeff() <= 1e-12) return out;
    const Eigen::Vector4d step = ldlt.solve(g);
    if (!step.allFinite()) return out;
    c += step.head<3>();
    r += step(3);
    out.iterations = it + 1;
    if (step.squaredNorm() < 1e-14) break;
  }
  if (!(r > 0)) return out;
  double sum_e2 = 0;
  for (const auto& p : points) {
    const double e = (p - c).norm() - r;
    sum_e2 += e * e;
  }
  Eigen::FullPivLU<Eigen::Matrix4d> lu(h);
  if (!lu.isInvertible()) return out;
  out.ok = true;
  out.centre_m = c;
  out.radius_m = r;
  out.rms_residual_m = std::sqrt(sum_e2 / static_cast<double>(points.size()));
  out.normal_inverse = lu.inverse();
  return out;
}

bool sphere_centre_through_three(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                                 double radius_m, const Eigen::Vector3d& viewpoint_m, Eigen::Vector3d& centre_m) {
  const Eigen::Vector3d ab = b - a, ac = c - a;
  const Eigen::Vector3d n = ab.cross(ac);
  const double n2 = n.squaredNorm();
  if (n2 < 1e-12) return false;
  // Circumcentre of the triangle in its plane.
  const Eigen::Vector3d to_cc = (ac.squaredNorm() * n.cross(ab) + ab.squaredNorm() * ac.cross(n)) / (2.0 * n2);
  const double rho2 = to_cc.squaredNorm();
  const double h2 = radius_m * radius_m - rho2;
  if (h2 < 0) return false;
  const Eigen::Vector3d cc = a + to_cc;
  Eigen::Vector3d axis = n / std::sqrt(n2);
  if (axis.dot(cc - viewpoint_m) < 0) axis = -axis;
  centre_m = cc + std::sqrt(h2) * axis;
  return true;
}

uint32_t SampleGenerator::next(uint32_t bound) {
  state ^= state >> 12;
  state ^= state << 25;
  state ^= state >> 27;
  const uint64_t x = state * 0x2545F4914F6CDD1Dull;
  return bound == 0 ? 0 : static_cast<uint32_t>((x >> 32) % bound);
}

MsacResult msac_sphere_known_radius(std::span<const Eigen::Vector3d> points,
                                    std::span<const Eigen::Vector3d> viewpoints, double radius_m, double inlier_m,
                                    int iterations, SampleGenerator& rng) {
  MsacResult best;
  const auto n = static_cast<uint32_t>(points.size());
  if (n < 3 || viewpoints.size() != points.size()) return best;
  const double t2 = inlier_m * inlier_m;
  best.cost = std::numeric_limits<double>::infinity();
  for (int it = 0; it < iterations; ++it) {
    const uint32_t i = rng.next(n);
    uint32_t j = rng.next(n);
    uint32_t k = rng.next(n);
    if (i == j || i == k || j == k) continue;
    Eigen::Vector3d c;
    if (!sphere_centre_through_three(points[i], points[j], points[k], radius_m, viewpoints[i], c)) continue;
    double cost = 0;
    int inliers = 0;
    for (const auto& p : points) {
      const double e = (p - c).norm() - radius_m;
      const double e2 = e * e;
      if (e2 < t2) {
        cost += e2;
        ++inliers;
      } else {
        cost += t2;
      }
      if (cost >= best.cost) break;
    }
    if (cost < best.cost) {
      best.cost = cost;
      best.centre_m = c;
      best.inliers = inliers;
      best.ok = true;
    }
  }
  return best;
}

double known_radius_crlb_m(std::span<const Eigen::Vector3d> points, const Eigen::Vector3d& centre_m,
                           double range_noise_m) {
  Eigen::Matrix3d f = Eigen::Matrix3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector3d d = p - centre_m;
    const double dist = d.norm();
    if (dist < 1e-12) continue;
    const Eigen::Vector3d u = d / dist;
    f.noalias() += u * u.transpose();
  }
  f /= range_noise_m * range_noise_m;
  Eigen::FullPivLU<Eigen::Matrix3d> lu(f);
  if (!lu.isInvertible()) return std::numeric_limits<double>::infinity();
  const double tr = lu.inverse().trace();
  return tr > 0 ? std::sqrt(tr) : std::numeric_limits<double>::infinity();
}

}  // namespace rhpos::perception
