// Frames and geodesy against docs/frames.md: round trips, published values, one test per
// sign rule, and the LiDAR (eqs. 8-9) and INS (eqs. 10-14) chains on cases worked out by hand.
#include "fusion/frames.hpp"

#include <cmath>

#include <gtest/gtest.h>

namespace rhpos::fusion {
namespace {

Eigen::Vector3d row(const Eigen::Matrix3d& R, int i) { return R.row(i).transpose(); }

TEST(Frames, YprRoundTripOverAGrid) {
  for (double yaw = -179; yaw <= 180; yaw += 17)
    for (double pitch = -89; pitch <= 89; pitch += 11)
      for (double roll = -179; roll <= 180; roll += 23) {
        const YprDeg back = ypr_from_rotation(rotation_from_ypr({yaw, pitch, roll}));
        EXPECT_NEAR(back.yaw, yaw, 1e-9);
        EXPECT_NEAR(back.pitch, pitch, 1e-9);
        EXPECT_NEAR(back.roll, roll, 1e-9);
      }
}

TEST(Frames, RotationIsOrthonormalWithDeterminantOne) {
  const Eigen::Matrix3d R = rotation_from_ypr({37, -12, 81});
  EXPECT_LT((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
}

TEST(Frames, GimbalLockGivesTheSameRotation) {
  for (double pitch : {90.0, -90.0}) {
    const Eigen::Matrix3d R = rotation_from_ypr({30, pitch, 20});
    const YprDeg back = ypr_from_rotation(R);
    EXPECT_NEAR(back.pitch, pitch, 1e-6);
    EXPECT_EQ(back.roll, 0.0);
    // Only yaw +- roll is observable: pitch +90 gives yaw + roll, pitch -90 gives yaw - roll.
    EXPECT_NEAR(back.yaw, pitch > 0 ? 50.0 : 10.0, 1e-6);
    EXPECT_LT((rotation_from_ypr(back) - R).norm(), 1e-9);
  }
}

// frames.md: "pitch > 0 raises U's +Y (nose up)". U's axes in V are the rows of R_U_V.
TEST(FramesSign, PositivePitchRaisesPlusY) {
  const Eigen::Vector3d y_U_in_V = row(rotation_from_ypr({0, 10, 0}), 1);
  EXPECT_NEAR(y_U_in_V.z(), std::sin(10 * kDegToRad), 1e-12);
  EXPECT_GT(y_U_in_V.z(), 0);
  EXPECT_NEAR(y_U_in_V.x(), 0, 1e-12);
}

// frames.md: "yaw > 0 turns U's +Y counter-clockwise seen from above (from north toward west when V is ENU)".
TEST(FramesSign, PositiveYawTurnsPlusYFromNorthTowardWest) {
  const Eigen::Vector3d y_U_in_N = row(rotation_from_ypr({30, 0, 0}), 1);
  EXPECT_NEAR(y_U_in_N.x(), -0.5, 1e-12);  // east component negative: toward west
  EXPECT_NEAR(y_U_in_N.y(), std::sqrt(3.0) / 2, 1e-12);
  EXPECT_NEAR(y_U_in_N.z(), 0, 1e-12);
}

// frames.md: "roll > 0 lowers U's +X (right side down)".
TEST(FramesSign, PositiveRollLowersPlusX) {
  const Eigen::Vector3d x_U_in_V = row(rotation_from_ypr({0, 0, 10}), 0);
  EXPECT_NEAR(x_U_in_V.z(), -std::sin(10 * kDegToRad), 1e-12);
  EXPECT_LT(x_U_in_V.z(), 0);
}

// frames.md: INS heading is clockwise from north, yaw = -heading; heading 90 faces east.
TEST(FramesSign, Heading90FacesEast) {
  const Eigen::Vector3d y_I_in_N = row(R_I_N_from_ins(90, 0, 0), 1);
  EXPECT_NEAR(y_I_in_N.x(), 1, 1e-12);
  EXPECT_NEAR(y_I_in_N.y(), 0, 1e-12);
  EXPECT_NEAR(yaw_from_heading_deg(90), -90, 1e-12);
  EXPECT_NEAR(yaw_from_heading_deg(270.13), 89.87, 1e-9);
  EXPECT_NEAR(yaw_from_heading_deg(0), 0, 1e-12);
}

// The survey's azimuth is the heading of the tunnel's +Y: the paper's 270.13 points west, a little north.
TEST(FramesSign, SurveyAzimuthIsTheHeadingOfTunnelPlusY) {
  const Eigen::Matrix3d R_T_N = R_T_N_from_survey(270.13, 0.02, 0.25);
  const Eigen::Vector3d y_T_in_N = row(R_T_N, 1);
  EXPECT_NEAR(std::atan2(y_T_in_N.x(), y_T_in_N.y()) * kRadToDeg + 360, 270.13, 1e-9);
  EXPECT_NEAR(std::asin(y_T_in_N.z()) * kRadToDeg, 0.02, 1e-9);  // grade raises +Y
  EXPECT_LT(row(R_T_N, 0).z(), 0);                                // cross-fall lowers +X
}

TEST(Frames, WrapDegStaysInHalfOpenInterval) {
  EXPECT_DOUBLE_EQ(wrap_deg(180), 180);
  EXPECT_DOUBLE_EQ(wrap_deg(-180), 180);
  EXPECT_DOUBLE_EQ(wrap_deg(540), 180);
  EXPECT_NEAR(wrap_deg(-190), 170, 1e-12);
  EXPECT_NEAR(wrap_deg(725), 5, 1e-12);
}

TEST(Frames, ExtrinsicsOfABackwardLookingUnit) {
  // frames.md: a LiDAR that looks backward has yaw 180; its +Y is the body's -Y.
  const Eigen::Isometry3d T_B_L = T_B_S_from_extrinsics({0.4, 1.2, 2.1}, {180, 0, 0});
  const Eigen::Vector3d ahead_of_unit = T_B_L * Eigen::Vector3d(0, 5, 0);
  EXPECT_NEAR(ahead_of_unit.x(), 0.4, 1e-12);
  EXPECT_NEAR(ahead_of_unit.y(), 1.2 - 5, 1e-12);
  EXPECT_NEAR(ahead_of_unit.z(), 2.1, 1e-12);
  const Eigen::Isometry3d round = T_B_L * T_B_L.inverse();
  EXPECT_LT((round.matrix() - Eigen::Matrix4d::Identity()).norm(), 1e-12);
}

// Published value: the WGS-84 semi-minor axis b = a (1 - f) = 6356752.3142 m (NIMA TR8350.2,
// "Department of Defense World Geodetic System 1984", 3rd ed., Table 3.3) is the ECEF Z of the pole.
TEST(Geodesy, PoleIsAtTheSemiMinorAxis) {
  const Eigen::Vector3d p = ecef_from_lla(90, 0, 0);
  EXPECT_NEAR(p.z(), 6356752.3142, 1e-4);
  EXPECT_NEAR(std::hypot(p.x(), p.y()), 0, 1e-6);
  const Eigen::Vector3d eq = ecef_from_lla(0, 90, 0);
  EXPECT_NEAR(eq.y(), 6378137.0, 1e-9);
}

// Published value: GeographicLib's example-Geocentric.cpp (C. Karney) converts Mt Everest,
// lat 27.99, lon 86.93, h 8820 m, and prints "302 5636 2980" (km, rounded).
TEST(Geodesy, EverestMatchesGeographicLibExample) {
  const Eigen::Vector3d p = ecef_from_lla(27.99, 86.93, 8820);
  EXPECT_EQ(std::floor(p.x() / 1000 + 0.5), 302);
  EXPECT_EQ(std::floor(p.y() / 1000 + 0.5), 5636);
  EXPECT_EQ(std::floor(p.z() / 1000 + 0.5), 2980);
}

TEST(Geodesy, LlaEcefRoundTrip) {
  for (double lat = -89.5; lat <= 89.5; lat += 7.3)
    for (double lon = -179.0; lon <= 180.0; lon += 31.1)
      for (double h : {-1500.0, 0.0, 412.35, 9000.0}) {
        const Eigen::Vector3d lla = lla_from_ecef(ecef_from_lla(lat, lon, h));
        EXPECT_NEAR(lla.x(), lat, 1e-9);
        EXPECT_NEAR(lla.y(), lon, 1e-9);
        EXPECT_NEAR(lla.z(), h, 5e-9);  // a few ulps of a 6.4e6 m coordinate (9.3e-10 m each)
      }
  const Eigen::Vector3d pole = lla_from_ecef(ecef_from_lla(90, 0, 100));
  EXPECT_NEAR(pole.x(), 90, 1e-9);
  EXPECT_NEAR(pole.z(), 100, 5e-9);
}

TEST(Geodesy, EnuAxesAtTheOrigin) {
  const double lat0 = 34.2641234, lon0 = 108.9412345;
  const Eigen::Matrix3d S = R_N_E_at(lat0, lon0);
  EXPECT_LT((S * S.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  // A point 2 m straight up the ellipsoid normal is (0, 0, 2) in ENU.
  const Eigen::Vector3d d = ecef_from_lla(lat0, lon0, 402) - ecef_from_lla(lat0, lon0, 400);
  const Eigen::Vector3d enu = S * d;
  EXPECT_NEAR(enu.x(), 0, 1e-9);
  EXPECT_NEAR(enu.y(), 0, 1e-9);
  EXPECT_NEAR(enu.z(), 2, 1e-9);
}

TEST(Geodesy, TunnelFrameRoundTrip) {
  const TunnelFrame t = TunnelFrame::from_survey(34.2641234, 108.9412345, 412.35, 270.13, 0.02, 0.25);
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1.5, 8.5, -2.0),
                                  Eigen::Vector3d(-3, 250, 4), Eigen::Vector3d(2, -40, 1)}) {
    const Eigen::Vector3d lla = t.lla_from_p_T(p);
    EXPECT_LT((t.p_T_from_lla(lla.x(), lla.y(), lla.z()) - p).norm(), 5e-9) << p.transpose();  // through ECEF: a few ulps of 6.4e6 m
  }
}

// Eqs. 8-9 by hand. Tunnel azimuth 270 (its +Y points west), INS heading 270, level: R_T_B = I.
// Sphere 6 m behind, 0.5 m right, 1.2 m up in B: c_B = (0.5, -6, 1.2), so p_T(B) = -c_B = (-0.5, 6, -1.2).
TEST(LidarFix, BodyParallelToTunnel) {
  const TunnelFrame t = TunnelFrame::from_survey(34.0, 109.0, 400.0, 270.0, 0, 0);
  const Eigen::Matrix3d R_T_B = R_T_B_from_ins(t, 270.0, 0, 0, Eigen::Matrix3d::Identity());
  EXPECT_LT((R_T_B - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  const Eigen::Vector3d p = lidar_fix_p_T_B(R_T_B, {0.5, -6, 1.2});
  EXPECT_NEAR(p.x(), -0.5, 1e-12);
  EXPECT_NEAR(p.y(), 6.0, 1e-12);
  EXPECT_NEAR(p.z(), -1.2, 1e-12);
}

// Eqs. 8-9 by hand. Heading 260 in a tunnel of azimuth 270: the body is yawed +10 degree in T
// (nose turned toward the tunnel's -X). Body +Y in T = (-sin 10, cos 10, 0), so a sphere 6 m
// straight behind (c_B = (0, -6, 0)) sits at p_B + 6 (sin 10, -cos 10, 0) = 0, giving
// p_T(B) = (-6 sin 10, 6 cos 10, 0) = (-1.041889066, 5.908846518, 0). Seen from a second target
// surveyed at (0, 20, 0) in T the same view gives (-1.041889066, 25.908846518, 0).
TEST(LidarFix, BodyYawedTenDegrees) {
  const TunnelFrame t = TunnelFrame::from_survey(34.0, 109.0, 400.0, 270.0, 0, 0);
  const Eigen::Matrix3d R_T_B = R_T_B_from_ins(t, 260.0, 0, 0, Eigen::Matrix3d::Identity());
  EXPECT_NEAR(ypr_from_rotation(R_T_B.transpose()).yaw, 10.0, 1e-9);
  const Eigen::Vector3d p = lidar_fix_p_T_B(R_T_B, {0, -6, 0});
  EXPECT_NEAR(p.x(), -1.041889066, 1e-8);
  EXPECT_NEAR(p.y(), 5.908846518, 1e-8);
  EXPECT_NEAR(p.z(), 0, 1e-12);
  const Eigen::Vector3d q = lidar_fix_p_T_B(R_T_B, {0, -6, 0}, {0, 20, 0});
  EXPECT_NEAR(q.x(), -1.041889066, 1e-8);
  EXPECT_NEAR(q.y(), 25.908846518, 1e-8);
}

// Eqs. 8-9 by hand, pitch. Tunnel azimuth 0 (+Y north), INS heading 0, pitch +5 (nose up).
// Body +Y in T = (0, cos 5, sin 5), body +Z = (0, -sin 5, cos 5). A sphere with c_B = (0, -6, 1)
// is at p_B - 6 (0, cos5, sin5) + (0, -sin5, cos5) = 0, so
// p_T(B) = (0, 6 cos 5 + sin 5, 6 sin 5 - cos 5) = (0, 6.064323931, -0.473260242).
TEST(LidarFix, BodyPitchedNoseUp) {
  const TunnelFrame t = TunnelFrame::from_survey(34.0, 109.0, 400.0, 0.0, 0, 0);
  const Eigen::Matrix3d R_T_B = R_T_B_from_ins(t, 0.0, 5.0, 0, Eigen::Matrix3d::Identity());
  const Eigen::Vector3d p = lidar_fix_p_T_B(R_T_B, {0, -6, 1});
  EXPECT_NEAR(p.x(), 0, 1e-12);
  EXPECT_NEAR(p.y(), 6.064323931, 1e-8);
  EXPECT_NEAR(p.z(), -0.473260242, 1e-8);
}

// Eqs. 10-14 by hand. Tunnel azimuth 90: R_T_N = Rz(-90), so p_T = (-n, e, u). INS 2 m straight
// above the origin: p_N(I) = (0, 0, 2). Heading 90, level: R_T_B = I, R_N_B = R_T_N^T.
// Lever arm p_B(I) = (0.3, 1.0, 0.5): R_N_B p_B(I) = (1.0, -0.3, 0.5), p_N(B) = (-1.0, 0.3, 1.5),
// p_T(B) = R_T_N p_N(B) = (-0.3, -1.0, 1.5) (= p_T(I) - p_B(I), as it must be with R_T_B = I).
TEST(InsChain, LeverArmLevelBody) {
  const double lat0 = 34.2641234, lon0 = 108.9412345, h0 = 412.35;
  const TunnelFrame t = TunnelFrame::from_survey(lat0, lon0, h0, 90.0, 0, 0);
  const Eigen::Matrix3d R_T_B = R_T_B_from_ins(t, 90.0, 0, 0, Eigen::Matrix3d::Identity());
  EXPECT_LT((R_T_B - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  const Eigen::Vector3d p = ins_p_T_B(t, lat0, lon0, h0 + 2.0, R_T_B, {0.3, 1.0, 0.5});
  EXPECT_NEAR(p.x(), -0.3, 1e-8);
  EXPECT_NEAR(p.y(), -1.0, 1e-8);
  EXPECT_NEAR(p.z(), 1.5, 1e-8);
}

// Eqs. 10-14 by hand, with attitude. Tunnel azimuth 0 (T = N), INS heading 0 and roll +90 (an
// extreme but exact case): R_I_N = Ry(90) = [[0 0 -1], [0 1 0], [1 0 0]], R_T_B = R_I_N^T.
// Lever arm p_B(I) = (1, 0, 0): R_T_B p_B(I) = (0, 0, -1) (the right side points down), so with
// the INS at the origin p_T(B) = (0, 0, 1): the body origin is 1 m above the INS.
TEST(InsChain, LeverArmRotatedByRoll) {
  const double lat0 = -23.5, lon0 = -46.6, h0 = 760;
  const TunnelFrame t = TunnelFrame::from_survey(lat0, lon0, h0, 0.0, 0, 0);
  const Eigen::Matrix3d R_T_B = R_T_B_from_ins(t, 0.0, 0.0, 90.0, Eigen::Matrix3d::Identity());
  const Eigen::Vector3d p = ins_p_T_B(t, lat0, lon0, h0, R_T_B, {1, 0, 0});
  EXPECT_NEAR(p.x(), 0, 1e-9);
  EXPECT_NEAR(p.y(), 0, 1e-9);
  EXPECT_NEAR(p.z(), 1, 1e-9);
}

// Eqs. 10-11 by hand, horizontal: 10 m east of the origin along its parallel,
// dlon = 10 / ((W + h) cos lat0). ENU east = (W+h) cos lat0 sin(dlon) = 10 - 4e-12; north and up
// are the curvature terms, below 1e-5 m (10^2 / (2 R) = 7.8e-6 m).
TEST(InsChain, TenMetresEast) {
  const double lat0 = 34.2641234, lon0 = 108.9412345, h0 = 412.35;
  const double s = std::sin(lat0 * kDegToRad);
  const double W = kWgs84A_m / std::sqrt(1 - kWgs84E2 * s * s);
  const double dlon_deg = 10.0 / ((W + h0) * std::cos(lat0 * kDegToRad)) * kRadToDeg;
  const TunnelFrame t = TunnelFrame::from_survey(lat0, lon0, h0, 0.0, 0, 0);
  const Eigen::Vector3d p_N = t.p_N_from_lla(lat0, lon0 + dlon_deg, h0);
  EXPECT_NEAR(p_N.x(), 10.0, 1e-8);
  EXPECT_NEAR(p_N.y(), 0, 1e-5);
  EXPECT_NEAR(p_N.z(), 0, 1e-5);
  EXPECT_LT(p_N.z(), 0);  // the Earth curves away below the tangent plane
}

}  // namespace
}  // namespace rhpos::fusion

namespace rhpos::fusion {
namespace {

TEST(AttitudeStd, ASmallRotationInTReachesTheAnglesItTurns) {
  const double s = 0.01 * kDegToRad;
  // Level and unturned: a rotation about T's Z is yaw, about X pitch, about Y roll, one for one.
  const Eigen::Matrix3d level = rotation_from_ypr({0, 0, 0}).transpose();
  const Eigen::Vector3d about_z = ypr_std_deg(level, Eigen::Vector3d(0, 0, s * s).asDiagonal());
  EXPECT_NEAR(about_z[0], 0.01, 1e-6);
  EXPECT_NEAR(about_z[1], 0.0, 1e-6);
  EXPECT_NEAR(about_z[2], 0.0, 1e-6);
  const Eigen::Vector3d about_x = ypr_std_deg(level, Eigen::Vector3d(s * s, 0, 0).asDiagonal());
  EXPECT_NEAR(about_x[1], 0.01, 1e-6);
  EXPECT_NEAR(about_x[2], 0.0, 1e-6);
  // Yawed 90 degree: T's X now lies along the body's Y axis, so a rotation about it is the body's
  // roll, not its pitch (a Jacobian taken in the body frame would say pitch).
  const Eigen::Matrix3d yawed = rotation_from_ypr({90, 0, 0}).transpose();
  const Eigen::Vector3d turned = ypr_std_deg(yawed, Eigen::Vector3d(s * s, 0, 0).asDiagonal());
  EXPECT_NEAR(turned[0], 0.0, 1e-6);
  EXPECT_NEAR(turned[1], 0.0, 1e-6);
  EXPECT_NEAR(turned[2], 0.01, 1e-6);
  // An isotropic error near level is the same on every angle.
  const Eigen::Vector3d iso = ypr_std_deg(rotation_from_ypr({30, 2, -1}).transpose(), s * s * Eigen::Matrix3d::Identity());
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(iso[k], 0.01, 0.0002) << k;
}

}  // namespace
}  // namespace rhpos::fusion
