#include "fusion/frames.hpp"

#include <algorithm>
#include <cmath>

namespace rhpos::fusion {

Eigen::Matrix3d rotation_from_ypr(const YprDeg& ypr_deg) {
  const double g = ypr_deg.yaw * kDegToRad, a = ypr_deg.pitch * kDegToRad, b = ypr_deg.roll * kDegToRad;
  const double cg = std::cos(g), sg = std::sin(g), ca = std::cos(a), sa = std::sin(a), cb = std::cos(b),
               sb = std::sin(b);
  Eigen::Matrix3d Rz, Rx, Ry;
  Rz << cg, sg, 0, -sg, cg, 0, 0, 0, 1;
  Rx << 1, 0, 0, 0, ca, sa, 0, -sa, ca;
  Ry << cb, 0, -sb, 0, 1, 0, sb, 0, cb;
  return Ry * Rx * Rz;
}

YprDeg ypr_from_rotation(const Eigen::Matrix3d& R) {
  // R = [[cb cg - sb sa sg, cb sg + sb sa cg, -sb ca], [-ca sg, ca cg, sa], [sb cg + cb sa sg, sb sg - cb sa cg, cb ca]]
  YprDeg out;
  const double sa = std::clamp(R(1, 2), -1.0, 1.0);
  out.pitch = std::asin(sa) * kRadToDeg;
  const double ca = std::sqrt(R(1, 0) * R(1, 0) + R(1, 1) * R(1, 1));
  if (ca > 1e-9) {
    out.yaw = std::atan2(-R(1, 0), R(1, 1)) * kRadToDeg;
    out.roll = std::atan2(-R(0, 2), R(2, 2)) * kRadToDeg;
  } else {
    // Gimbal lock: only yaw +- roll is observable; put it all in yaw (roll = 0 gives R00 = cg, R01 = sg).
    out.roll = 0;
    out.yaw = std::atan2(R(0, 1), R(0, 0)) * kRadToDeg;
  }
  return out;
}

Eigen::Vector3d ypr_std_deg(const Eigen::Matrix3d& R_T_B, const Eigen::Matrix3d& cov_T_rad2) {
  constexpr double kStep_rad = 1e-6;
  Eigen::Matrix3d J;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Matrix3d dR = Eigen::AngleAxisd(kStep_rad, Eigen::Vector3d::Unit(k)).toRotationMatrix();
    const YprDeg plus = ypr_from_rotation((dR * R_T_B).transpose());
    const YprDeg minus = ypr_from_rotation((dR.transpose() * R_T_B).transpose());
    J.col(k) << wrap_deg(plus.yaw - minus.yaw), wrap_deg(plus.pitch - minus.pitch), wrap_deg(plus.roll - minus.roll);
    J.col(k) /= 2 * kStep_rad;
  }
  return (J * cov_T_rad2 * J.transpose()).diagonal().cwiseMax(0.0).cwiseSqrt();
}

double wrap_deg(double a) {
  a = std::fmod(a, 360.0);
  if (a > 180.0) a -= 360.0;
  if (a <= -180.0) a += 360.0;
  return a;
}

double yaw_from_heading_deg(double heading_deg) { return wrap_deg(-heading_deg); }

Eigen::Matrix3d R_I_N_from_ins(double heading_deg, double pitch_deg, double roll_deg) {
  return rotation_from_ypr({yaw_from_heading_deg(heading_deg), pitch_deg, roll_deg});
}

Eigen::Matrix3d R_T_N_from_survey(double azimuth_deg, double grade_deg, double cross_fall_deg) {
  return rotation_from_ypr({-azimuth_deg, grade_deg, cross_fall_deg});
}

Eigen::Isometry3d T_B_S_from_extrinsics(const Eigen::Vector3d& position_m, const YprDeg& rotation_deg) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = rotation_from_ypr(rotation_deg).transpose();
  T.translation() = position_m;
  return T;
}

Eigen::Vector3d ecef_from_lla(double latitude_deg, double longitude_deg, double altitude_m) {
  const double lat = latitude_deg * kDegToRad, lon = longitude_deg * kDegToRad;
  const double s = std::sin(lat);
  const double W = kWgs84A_m / std::sqrt(1.0 - kWgs84E2 * s * s);
  return {(W + altitude_m) * std::cos(lat) * std::cos(lon), (W + altitude_m) * std::cos(lat) * std::sin(lon),
          (W * (1.0 - kWgs84E2) + altitude_m) * s};
}

Eigen::Vector3d lla_from_ecef(const Eigen::Vector3d& p) {
  const double lon = std::atan2(p.y(), p.x());
  const double rho = std::hypot(p.x(), p.y());
  double lat = std::atan2(p.z(), rho * (1.0 - kWgs84E2));
  double h = 0;
  for (int i = 0; i < 20; ++i) {
    const double s = std::sin(lat);
    const double W = kWgs84A_m / std::sqrt(1.0 - kWgs84E2 * s * s);
    h = rho / std::cos(lat) - W;
    const double next = std::atan2(p.z(), rho * (1.0 - kWgs84E2 * W / (W + h)));
    const bool done = std::abs(next - lat) < 1e-14;
    lat = next;
    if (done) break;
  }
  const double s = std::sin(lat);
  const double W = kWgs84A_m / std::sqrt(1.0 - kWgs84E2 * s * s);
  // Near the poles cos(lat) -> 0; the z form of the height is well conditioned there.
  h = std::abs(std::cos(lat)) > 1e-3 ? rho / std::cos(lat) - W : p.z() / s - W * (1.0 - kWgs84E2);
  return {lat * kRadToDeg, lon * kRadToDeg, h};
}

Eigen::Matrix3d R_N_E_at(double latitude_deg, double longitude_deg) {
  const double lat = latitude_deg * kDegToRad, lon = longitude_deg * kDegToRad;
  const double sl = std::sin(lat), cl = std::cos(lat), so = std::sin(lon), co = std::cos(lon);
  Eigen::Matrix3d S;
  S << -so, co, 0, -sl * co, -sl * so, cl, cl * co, cl * so, sl;
  return S;
}

TunnelFrame TunnelFrame::from_survey(double lat0, double lon0, double h0, double azimuth_deg, double grade_deg,
                                     double cross_fall_deg) {
  TunnelFrame t;
  t.origin_E_m = ecef_from_lla(lat0, lon0, h0);
  t.R_N_E = R_N_E_at(lat0, lon0);
  t.R_T_N = R_T_N_from_survey(azimuth_deg, grade_deg, cross_fall_deg);
  return t;
}

Eigen::Vector3d TunnelFrame::p_N_from_lla(double lat, double lon, double h) const {
  return R_N_E * (ecef_from_lla(lat, lon, h) - origin_E_m);
}

Eigen::Vector3d TunnelFrame::p_T_from_lla(double lat, double lon, double h) const {
  return R_T_N * p_N_from_lla(lat, lon, h);
}

Eigen::Vector3d TunnelFrame::lla_from_p_T(const Eigen::Vector3d& p_T_m) const {
  const Eigen::Vector3d p_N = R_T_N.transpose() * p_T_m;
  return lla_from_ecef(origin_E_m + R_N_E.transpose() * p_N);
}

Eigen::Matrix3d R_T_B_from_ins(const TunnelFrame& tunnel, double heading_deg, double pitch_deg, double roll_deg,
                               const Eigen::Matrix3d& R_I_B) {
  return tunnel.R_T_N * R_I_N_from_ins(heading_deg, pitch_deg, roll_deg).transpose() * R_I_B;
}

Eigen::Vector3d lidar_fix_p_T_B(const Eigen::Matrix3d& R_T_B, const Eigen::Vector3d& c_B_m,
                                const Eigen::Vector3d& target_p_T_m) {
  return target_p_T_m - R_T_B * c_B_m;
}

Eigen::Vector3d ins_p_T_B(const TunnelFrame& tunnel, double lat, double lon, double h, const Eigen::Matrix3d& R_T_B,
                          const Eigen::Vector3d& lever_arm_B_m) {
  const Eigen::Vector3d p_N_I = tunnel.p_N_from_lla(lat, lon, h);
  const Eigen::Matrix3d R_N_B = tunnel.R_T_N.transpose() * R_T_B;
  return tunnel.R_T_N * (p_N_I - R_N_B * lever_arm_B_m);
}

}  // namespace rhpos::fusion
