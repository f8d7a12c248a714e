#include "tools/simulator/trajectory.hpp"

#include <algorithm>
#include <cmath>

namespace rhpos::sim {

double smootherstep(double u) {
  u = std::clamp(u, 0.0, 1.0);
  return u * u * u * (u * (u * 6.0 - 15.0) + 10.0);
}

FloorPose KeyframePath::at(double t) const {
  if (keys_.empty()) return {};
  if (t <= keys_.front().t_s) return keys_.front().pose;
  if (t >= keys_.back().t_s) return keys_.back().pose;
  const auto it = std::upper_bound(keys_.begin(), keys_.end(), t, [](double x, const Key& k) { return x < k.t_s; });
  const Key& b = *it;
  const Key& a = *(it - 1);
  const double span = b.t_s - a.t_s;
  const double s = span > 0 ? smootherstep((t - a.t_s) / span) : 1.0;
  auto lerp = [s](double x, double y) { return x + (y - x) * s; };
  return {lerp(a.pose.x_m, b.pose.x_m), lerp(a.pose.y_m, b.pose.y_m), lerp(a.pose.yaw_deg, b.pose.yaw_deg),
          lerp(a.pose.pitch_deg, b.pose.pitch_deg), lerp(a.pose.roll_deg, b.pose.roll_deg)};
}

double SCurvePath::distance_m(double t) const {
  // Speed: smoothstep ramp up over ramp_s, constant, ramp down; v chosen so the drive covers length.
  const double T = p_.drive_s, R = std::min(p_.ramp_s, 0.5 * p_.drive_s);
  if (T <= 0) return 0;
  const double v = p_.length_m / (T - R);  // each ramp covers v R / 2
  const double tau = std::clamp(t - p_.start_s, 0.0, T);
  auto ramp_area = [&](double x) {  // integral of 3u^2 - 2u^3, u = x / R, times R
    const double u = std::clamp(x / R, 0.0, 1.0);
    return R * (u * u * u - 0.5 * u * u * u * u);
  };
  if (R <= 0) return v * tau;
  if (tau <= R) return v * ramp_area(tau);
  if (tau <= T - R) return v * (0.5 * R + (tau - R));
  return v * (0.5 * R + (T - 2 * R) + (0.5 * R - ramp_area(T - tau)));
}

FloorPose SCurvePath::at(double t) const {
  const double s = distance_m(t);
  const double k = 2.0 * M_PI / p_.length_m;
  FloorPose out;
  out.y_m = p_.y0_m + s;
  out.x_m = p_.x0_m + p_.amplitude_m * std::sin(k * s);
  // Heading along the tangent: yaw > 0 turns +Y toward -X (frames.md).
  out.yaw_deg = std::atan2(-p_.amplitude_m * k * std::cos(k * s), 1.0) * fusion::kRadToDeg;
  out.pitch_deg = p_.pitch_amplitude_deg * std::sin(2.0 * k * s);
  out.roll_deg = p_.roll_amplitude_deg * std::sin(1.5 * k * s + 0.7);
  return out;
}

FloorPose DesignPath::at(double t) const {
  const double driven = drive_.distance_m(t);
  const double s = p_.start_chainage_m + driven;
  const double k = 2.0 * M_PI / p_.wander_wavelength_m;
  const double lateral = p_.wander_m * std::sin(k * driven);
  const double slope = p_.wander_m * k * std::cos(k * driven);
  const fusion::guidance::PlanPoint axis = plan_.at(s);
  const Eigen::Vector2d xy = plan_.position(s, lateral);
  // A path a lateral offset right of the axis is shorter by (1 - curvature x offset) per metre.
  const double heading = axis.bearing_rad + std::atan2(slope, 1.0 - axis.curvature_per_m * lateral);
  FloorPose out;
  out.x_m = xy.x();
  out.y_m = xy.y();
  out.yaw_deg = -heading * fusion::kRadToDeg;  // yaw > 0 turns +Y toward -X, a bearing toward +X
  const double u = 2.0 * M_PI / std::max(1.0, p_.drive.length_m);
  out.pitch_deg = p_.drive.pitch_amplitude_deg * std::sin(2.0 * u * driven);
  out.roll_deg = p_.drive.roll_amplitude_deg * std::sin(1.5 * u * driven + 0.7);
  return out;
}

fusion::guidance::BoomReading BoomCycle::at(double t) const {
  const double w = 2.0 * M_PI;
  return {slew_amplitude_deg * std::sin(w * t / slew_period_s) * fusion::kDegToRad,
          (lift_mid_deg + lift_amplitude_deg * std::sin(w * t / lift_period_s)) * fusion::kDegToRad,
          stroke_max_m * 0.5 * (1.0 - std::cos(w * t / sump_period_s))};
}

void Vibration::at(double t, Eigen::Vector3d& dp, fusion::YprDeg& da) const {
  dp.setZero();
  da = {};
  double w = 0;
  for (const auto& [a, b] : on_intervals_s) {
    if (t < a || t >= b) continue;
    const double fade = std::min(0.5, 0.5 * (b - a));
    w = smootherstep((t - a) / fade) * smootherstep((b - t) / fade);
  }
  if (w <= 0 || (position_m == 0 && angle_deg == 0)) return;
  const double om = 2.0 * M_PI * frequency_hz;
  // Two frequencies per axis so the motion is not a pure tone.
  auto wave = [&](int i) { return std::sin(om * t + phases_rad[i]) + 0.5 * std::sin(1.7 * om * t + 2 * phases_rad[i]); };
  dp = w * position_m * Eigen::Vector3d(wave(0), 0.5 * wave(1), wave(2));
  da.yaw = w * angle_deg * 0.3 * wave(3);
  da.pitch = w * angle_deg * wave(4);
  da.roll = w * angle_deg * wave(5);
}

double Vibration::position_for_peak_accel_m(double peak_accel_mps2, double frequency_hz) {
  if (!(frequency_hz > 0)) return 0;
  const double om = 2.0 * M_PI * frequency_hz;
  return peak_accel_mps2 / (om * om * (1.0 + 0.5 * 1.7 * 1.7));
}

double Vibration::angle_for_peak_accel_deg(double peak_accel_mps2, double frequency_hz, double lever_m) {
  if (!(lever_m > 0)) return 0;
  return position_for_peak_accel_m(peak_accel_mps2, frequency_hz) / lever_m * fusion::kRadToDeg;
}

BodyPose body_pose_on_floor(const FloorPose& pose, const ContactGeometry& c, double floor_z_m) {
  BodyPose out;
  out.ypr_deg = {pose.yaw_deg, pose.pitch_deg, pose.roll_deg};
  const Eigen::Matrix3d R_T_B = fusion::rotation_from_ypr(out.ypr_deg).transpose();
  // The lowest crawler corner stands on the floor; a smooth minimum (log-sum-exp, 3 mm) keeps the
  // height twice differentiable when the machine rocks from one crawler end to the other.
  constexpr double kTau = 0.003;
  double heights[4];
  int k = 0;
  for (double sx : {-1.0, 1.0})
    for (double sy : {-1.0, 1.0})
      heights[k++] = (R_T_B * Eigen::Vector3d(sx * c.half_width_m, sy * c.half_length_m, -c.floor_below_origin_m)).z();
  const double lowest = *std::min_element(heights, heights + 4);
  double sum = 0;
  for (double h : heights) sum += std::exp(-(h - lowest) / kTau);
  const double soft_min = lowest - kTau * std::log(sum) + kTau * std::log(4.0);
  out.T_T_B.linear() = R_T_B;
  out.T_T_B.translation() = Eigen::Vector3d(pose.x_m, pose.y_m, floor_z_m - soft_min);
  return out;
}

BodyPose Trajectory::at(double t) const {
  FloorPose p = path_->at(t);
  Eigen::Vector3d dp;
  fusion::YprDeg da;
  vibration_.at(t, dp, da);
  p.yaw_deg += da.yaw;
  p.pitch_deg += da.pitch;
  p.roll_deg += da.roll;
  BodyPose out = body_pose_on_floor(p, contact_, floor_z_m_);
  out.T_T_B.translation() += dp;
  return out;
}

Eigen::Vector3d Trajectory::velocity_T(const Eigen::Vector3d& p_B, double t) const {
  constexpr double h = 1e-3;
  return (at(t + h).T_T_B * p_B - at(t - h).T_T_B * p_B) / (2 * h);
}

Eigen::Vector3d Trajectory::acceleration_T(const Eigen::Vector3d& p_B, double t) const {
  constexpr double h = 2e-3;
  return (at(t + h).T_T_B * p_B - 2.0 * (at(t).T_T_B * p_B) + at(t - h).T_T_B * p_B) / (h * h);
}

}  // namespace rhpos::sim
