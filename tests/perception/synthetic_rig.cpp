#include "tests/perception/synthetic_rig.hpp"

#include <cmath>
#include <limits>

#include "fusion/frames.hpp"

namespace rhpos::perception::testing {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// formats.md laser id to elevation.
constexpr double kElevationDeg[16] = {-15, 1, -13, 3, -11, 5, -9, 7, -7, 9, -5, 11, -3, 13, -1, 15};
constexpr double kChannelStep_s = 3e-6;  // gu16 profile
constexpr double kMaxRange_m = 100;

double hit_sphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& c, double r,
                  double cap_min_dz = -1e9) {
  const Eigen::Vector3d oc = o - c;
  const double b = oc.dot(d);
  const double disc = b * b - (oc.squaredNorm() - r * r);
  if (disc < 0) return kInf;
  const double s = std::sqrt(disc);
  for (double t : {-b - s, -b + s}) {
    if (t <= 1e-6) continue;
    if ((o + t * d).z() - c.z() >= cap_min_dz) return t;
  }
  return kInf;
}

double hit_plane(double o, double d, double at) {
  if (std::abs(d) < 1e-12) return kInf;
  const double t = (at - o) / d;
  return t > 1e-6 ? t : kInf;
}

double hit_box(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  double t0 = 0, t1 = kInf;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      if (o[k] < lo[k] || o[k] > hi[k]) return kInf;
      continue;
    }
    double a = (lo[k] - o[k]) / d[k], b = (hi[k] - o[k]) / d[k];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    if (t0 > t1) return kInf;
  }
  return t0 > 1e-6 ? t0 : kInf;
}

double hit_vertical_cylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const SceneVerticalCylinder& c) {
  const double ox = o.x() - c.x_m, oy = o.y() - c.y_m;
  const double a = d.x() * d.x() + d.y() * d.y();
  if (a < 1e-12) return kInf;
  const double b = ox * d.x() + oy * d.y();
  const double disc = b * b - a * (ox * ox + oy * oy - c.radius_m * c.radius_m);
  if (disc < 0) return kInf;
  const double t = (-b - std::sqrt(disc)) / a;
  if (t <= 1e-6) return kInf;
  const double z = o.z() + t * d.z();
  return z >= c.z0_m && z <= c.z1_m ? t : kInf;
}

double hit_axial_cylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const SceneAxialCylinder& c) {
  const double ox = o.x() - c.x_m, oz = o.z() - c.z_m;
  const double a = d.x() * d.x() + d.z() * d.z();
  if (a < 1e-12) return kInf;
  const double b = ox * d.x() + oz * d.z();
  const double disc = b * b - a * (ox * ox + oz * oz - c.radius_m * c.radius_m);
  if (disc < 0) return kInf;
  const double t = (-b - std::sqrt(disc)) / a;
  return t > 1e-6 ? t : kInf;
}

}  // namespace

Eigen::Isometry3d BodyTrajectory::T_T_B(double t_s) const {
  const double dt = t_s - t0_s;
  const Eigen::Matrix3d R_B_T = fusion::rotation_from_ypr({yaw_deg + yaw_rate_dps * dt, pitch_deg, roll_deg});
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R_B_T.transpose();
  T.translation() = p_T_B_m + velocity_T_mps * dt;
  return T;
}

SyntheticRig SyntheticRig::paper_rig(double distance_m) {
  SyntheticRig rig;
  rig.T_B_L = {fusion::T_B_S_from_extrinsics({-0.80, -3.00, 1.00}, {180.0, 9.333, 0.0}),
               fusion::T_B_S_from_extrinsics({0.00, -3.10, 1.05}, {180.0, 10.0, 0.0}),
               fusion::T_B_S_from_extrinsics({0.80, -3.00, 1.00}, {180.0, 10.667, 0.0})};
  rig.phase_s = {0.0, 0.031, 0.067};
  rig.body.p_T_B_m = {0.0, distance_m + 3.10, rig.floor_z_m + 1.0};
  return rig;
}

Eigen::Vector3d SyntheticRig::target_c_B(double t_s) const { return body.T_T_B(t_s).inverse() * Eigen::Vector3d::Zero(); }

perception::Revolution SyntheticRig::revolution(int unit, uint64_t index, double t_start_s, std::mt19937_64& rng) const {
  perception::Revolution rev;
  rev.unit = unit;
  rev.index = index;
  const int firings = static_cast<int>(std::lround(360.0 / azimuth_step_deg));
  const double firing_s = 1.0 / (rotation_hz * firings);
  rev.points.reserve(static_cast<size_t>(firings) * 16);
  std::normal_distribution<double> noise(0.0, range_noise_m);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const Eigen::Isometry3d& T_B_L_u = T_B_L[static_cast<size_t>(unit)];
  const bool has_body = (body_max_B_m - body_min_B_m).minCoeff() > 0;
  for (int k = 0; k < firings; ++k) {
    const double az_deg = k * azimuth_step_deg;
    const double az = az_deg * fusion::kDegToRad;
    for (int laser = 0; laser < 16; ++laser) {
      const double t = t_start_s + k * firing_s + laser * kChannelStep_s;
      const double e = kElevationDeg[laser] * fusion::kDegToRad;
      const Eigen::Vector3d d_L(std::cos(e) * std::sin(az), std::cos(e) * std::cos(az), std::sin(e));
      const Eigen::Isometry3d T_T_L = body.T_T_B(t) * T_B_L_u;
      const Eigen::Vector3d o = T_T_L.translation();
      const Eigen::Vector3d d = T_T_L.linear() * d_L;
      double r = kInf;
      r = std::min(r, hit_plane(o.x(), d.x(), -half_width_m));
      r = std::min(r, hit_plane(o.x(), d.x(), half_width_m));
      r = std::min(r, hit_plane(o.z(), d.z(), roof_z_m));
      r = std::min(r, hit_plane(o.z(), d.z(), floor_z_m));
      if (target_present) r = std::min(r, hit_sphere(o, d, Eigen::Vector3d::Zero(), target_radius_m));
      for (const auto& s : spheres) r = std::min(r, hit_sphere(o, d, s.centre_T_m, s.radius_m, s.cap_min_dz_m));
      for (const auto& c : people) r = std::min(r, hit_vertical_cylinder(o, d, c));
      for (const auto& c : ducts) r = std::min(r, hit_axial_cylinder(o, d, c));
      if (has_body) r = std::min(r, hit_box(T_B_L_u.translation(), T_B_L_u.linear() * d_L, body_min_B_m, body_max_B_m));
      if (!(r < kMaxRange_m)) continue;
      if (dropout > 0 && uniform(rng) < dropout) continue;
      double measured = r + noise(rng);
      measured = std::round(measured / 0.002) * 0.002;
      if (measured <= 0) continue;
      perception::LidarPoint p;
      p.x_m = static_cast<float>(measured * d_L.x());
      p.y_m = static_cast<float>(measured * d_L.y());
      p.z_m = static_cast<float>(measured * d_L.z());
      p.range_m = static_cast<float>(measured);
      p.azimuth_deg = static_cast<float>(az_deg);
      p.ring = static_cast<uint8_t>(laser);
      p.t_s = t;
      rev.points.push_back(p);
    }
  }
  rev.t_start_s = t_start_s;
  rev.t_end_s = t_start_s + (firings - 1) * firing_s + 15 * kChannelStep_s;
  return rev;
}

void make_frame(const SyntheticRig& rig, uint64_t index, std::mt19937_64& rng, SyntheticFrame& out) {
  out.revolutions.clear();
  out.scans.clear();
  double t_end = 0;
  for (size_t u = 0; u < rig.T_B_L.size(); ++u) {
    const double t_start = rig.body.t0_s + static_cast<double>(index) / rig.rotation_hz + rig.phase_s[u];
    out.revolutions.push_back(rig.revolution(static_cast<int>(u), index, t_start, rng));
    t_end = std::max(t_end, out.revolutions.back().t_end_s);
  }
  for (size_t u = 0; u < rig.T_B_L.size(); ++u) out.scans.push_back({&out.revolutions[u], rig.T_B_L[u]});
  out.t_s = t_end;
  out.frame = {};
  out.frame.units = out.scans;
  out.frame.R_T_B = rig.body.R_T_B(t_end);
  // Body-frame motion from the trajectory itself: velocity and the rate of R_B0_B1.
  const double dt = 1e-3;
  const Eigen::Matrix3d R0 = rig.body.R_T_B(t_end), R1 = rig.body.R_T_B(t_end + dt);
  const Eigen::AngleAxisd aa(R0.transpose() * R1);
  perception::BodyMotion motion;
  motion.velocity_B_mps = R0.transpose() * rig.body.velocity_T_mps;
  motion.angular_rate_B_radps = aa.axis() * aa.angle() / dt;
  out.frame.motion = motion;
}

std::vector<Eigen::Vector3d> sphere_cap_points(const Eigen::Vector3d& centre, double radius_m,
                                               const Eigen::Vector3d& origin, const std::vector<double>& elevation_deg,
                                               double azimuth_step_deg, double range_noise_m, std::mt19937_64& rng) {
  std::vector<Eigen::Vector3d> out;
  std::normal_distribution<double> noise(0.0, range_noise_m);
  const Eigen::Vector3d rel = centre - origin;
  const double az0 = std::atan2(rel.x(), rel.y()) * fusion::kRadToDeg;
  const double half = std::asin(std::min(1.0, radius_m / rel.head<2>().norm())) * fusion::kRadToDeg + 1.0;
  for (double e_deg : elevation_deg) {
    const double e = e_deg * fusion::kDegToRad;
    for (double a = az0 - half; a <= az0 + half; a += azimuth_step_deg) {
      const double az = a * fusion::kDegToRad;
      const Eigen::Vector3d d(std::cos(e) * std::sin(az), std::cos(e) * std::cos(az), std::sin(e));
      const double t = hit_sphere(origin, d, centre, radius_m);
      if (!(t < kInf)) continue;
      out.push_back(origin + (t + noise(rng)) * d);
    }
  }
  return out;
}

}  // namespace rhpos::perception::testing
