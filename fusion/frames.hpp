#pragma once
/// Frames and geodesy exactly as docs/frames.md defines them.
/// `T_a_b` maps coordinates in frame b to frame a: p_a = T_a_b * p_b. `R_a_b` is its rotation.
/// Frames: L LiDAR unit, B body, I INS, N navigation (ENU at the tunnel origin), E ECEF, T tunnel.

#include <array>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace rhpos::fusion {

/// Yaw, pitch, roll in degrees, eq. 2 convention (yaw about Z, then pitch about X, then roll about Y).
struct YprDeg {
  double yaw = 0, pitch = 0, roll = 0;
};

constexpr double kDegToRad = 0.017453292519943295;
constexpr double kRadToDeg = 57.29577951308232;

/// Eq. 2: R_U_V = Ry(roll) * Rx(pitch) * Rz(yaw), passive rotations; yaw > 0 turns U's +Y
/// counter-clockwise seen from above, pitch > 0 raises U's +Y, roll > 0 lowers U's +X.
Eigen::Matrix3d rotation_from_ypr(const YprDeg& ypr_deg);
/// Inverse of eq. 2. At gimbal lock (pitch = +-90) roll is set to 0 and yaw takes the rest.
YprDeg ypr_from_rotation(const Eigen::Matrix3d& R_U_V);

/// The std of the eq. 2 angles of B relative to T (yaw, pitch, roll, degree) from the covariance of
/// a small rotation in T (R_T_B true = exp([dtheta]x) R_T_B), through the angles' Jacobian by
/// central differences (no closed form holds at every corner of the convention).
Eigen::Vector3d ypr_std_deg(const Eigen::Matrix3d& R_T_B, const Eigen::Matrix3d& cov_T_rad2);

/// INS heading (clockwise from north) to eq. 2 yaw: yaw = -heading, wrapped to (-180, 180].
double yaw_from_heading_deg(double heading_deg);
/// Wraps an angle to (-180, 180].
double wrap_deg(double angle_deg);

/// R_I_N from INS heading, pitch, roll (degrees, frames.md signs).
Eigen::Matrix3d R_I_N_from_ins(double heading_deg, double pitch_deg, double roll_deg);

/// R_T_N = Ry(cross_fall) * Rx(grade) * Rz(-azimuth) from the mine survey.
Eigen::Matrix3d R_T_N_from_survey(double azimuth_deg, double grade_deg, double cross_fall_deg);

/// T_B_S = [R_S_B^T | position] for a sensor S with position_m in B and rotation R_S_B by eq. 2.
Eigen::Isometry3d T_B_S_from_extrinsics(const Eigen::Vector3d& position_m, const YprDeg& rotation_deg);
/// A configuration triple (x, y, z) as a vector.
inline Eigen::Vector3d vec3(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }

// WGS-84 (frames.md).
constexpr double kWgs84A_m = 6378137.0;
constexpr double kWgs84F = 1.0 / 298.257223563;
constexpr double kWgs84E2 = kWgs84F * (2.0 - kWgs84F);

/// Geodetic latitude/longitude (degrees) and ellipsoidal height (m) to ECEF (m).
Eigen::Vector3d ecef_from_lla(double latitude_deg, double longitude_deg, double altitude_m);
/// ECEF (m) to (latitude_deg, longitude_deg, altitude_m), iterated to below 1e-12 rad.
Eigen::Vector3d lla_from_ecef(const Eigen::Vector3d& p_E_m);
/// The matrix S of frames.md: R_N_E, ENU axes at (lat0, lon0).
Eigen::Matrix3d R_N_E_at(double latitude_deg, double longitude_deg);

/// The tunnel frame fixed by the survey: its origin (first target centre) and the rotations that
/// bring ECEF and ENU coordinates into it. One S at the origin keeps N fixed (frames.md).
struct TunnelFrame {
  Eigen::Vector3d origin_E_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R_N_E = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d R_T_N = Eigen::Matrix3d::Identity();

  static TunnelFrame from_survey(double origin_latitude_deg, double origin_longitude_deg, double origin_altitude_m,
                                 double azimuth_deg, double grade_deg, double cross_fall_deg);
  /// ENU coordinates at the tunnel origin of a geodetic point.
  Eigen::Vector3d p_N_from_lla(double latitude_deg, double longitude_deg, double altitude_m) const;
  /// Tunnel coordinates of a geodetic point (a surveyed target, an INS position).
  Eigen::Vector3d p_T_from_lla(double latitude_deg, double longitude_deg, double altitude_m) const;
  /// Geodetic point of tunnel coordinates (used by the simulator to write INS sentences).
  Eigen::Vector3d lla_from_p_T(const Eigen::Vector3d& p_T_m) const;
};

/// R_T_B = R_T_N * R_N_I * R_I_B (frames.md, eq. 8), from INS attitude and mounting.
Eigen::Matrix3d R_T_B_from_ins(const TunnelFrame& tunnel, double heading_deg, double pitch_deg, double roll_deg,
                               const Eigen::Matrix3d& R_I_B);

/// Eqs. 8-9: the sphere centre seen from the body, c_B, is the origin of the target it belongs to;
/// the body origin in the tunnel is p_T(target) - R_T_B * c_B (p_T(target) = 0 for the first target).
Eigen::Vector3d lidar_fix_p_T_B(const Eigen::Matrix3d& R_T_B, const Eigen::Vector3d& c_B_m,
                                const Eigen::Vector3d& target_p_T_m = Eigen::Vector3d::Zero());

/// Eqs. 10-14 with the errata fixed: body origin in T from the INS position and attitude,
/// p_N(B) = p_N(I) - R_N_B * p_B(I), p_T(B) = R_T_N * p_N(B).
Eigen::Vector3d ins_p_T_B(const TunnelFrame& tunnel, double latitude_deg, double longitude_deg, double altitude_m,
                          const Eigen::Matrix3d& R_T_B, const Eigen::Vector3d& lever_arm_B_m);

}  // namespace rhpos::fusion
