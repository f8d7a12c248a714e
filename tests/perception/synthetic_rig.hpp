#pragma once
/// An analytic scene for perception tests and the extraction benchmark: a rectangular tunnel in the
/// tunnel frame T (target centre at the origin), the paper's three units on the machine, and the
/// objects that make extraction hard (a person with a helmet, a duct, a second sphere, the machine's
/// own body). Rays are cast per laser and firing like a 16-line unit at 10 Hz and 0.2 degree steps,
/// with Gaussian range noise and 2 mm quantisation, from the unit's pose at the firing instant.

#include <cstdint>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "perception/scan.hpp"
#include "perception/target_fix.hpp"

namespace rhpos::perception::testing {

struct SceneSphere {
  Eigen::Vector3d centre_T_m = Eigen::Vector3d::Zero();
  double radius_m = 0.15;
  double cap_min_dz_m = -1e9;  ///< only the part above centre.z + this is solid (a helmet cap)
};

struct SceneVerticalCylinder {  ///< a person's body
  double x_m = 0, y_m = 0, radius_m = 0.2, z0_m = 0, z1_m = 0;
};

struct SceneAxialCylinder {  ///< a ventilation duct along the tunnel
  double x_m = 0, z_m = 0, radius_m = 0.4;
};

/// Body pose in the tunnel at time t: position and eq. 2 attitude of B relative to T, with a
/// constant velocity (tunnel axes) and yaw rate.
struct BodyTrajectory {
  Eigen::Vector3d p_T_B_m = Eigen::Vector3d::Zero();
  double yaw_deg = 0, pitch_deg = 0, roll_deg = 0;
  Eigen::Vector3d velocity_T_mps = Eigen::Vector3d::Zero();
  double yaw_rate_dps = 0;
  double t0_s = 0;

  Eigen::Isometry3d T_T_B(double t_s) const;
  Eigen::Matrix3d R_T_B(double t_s) const { return T_T_B(t_s).linear(); }
};

struct SyntheticRig {
  double half_width_m = 2.5, roof_z_m = 0.6, floor_z_m = -3.0;
  bool target_present = true;
  double target_radius_m = 0.15;
  std::vector<SceneSphere> spheres;  ///< clutter spheres (helmet caps, look-alikes)
  std::vector<SceneVerticalCylinder> people;
  std::vector<SceneAxialCylinder> ducts;
  /// Machine body box in B (self-returns); empty box when min == max.
  Eigen::Vector3d body_min_B_m{-1.3, -5.0, -1.0}, body_max_B_m{1.3, 4.5, 0.8};
  std::vector<Eigen::Isometry3d> T_B_L;  ///< the units
  std::vector<double> phase_s;           ///< each unit's revolution start offset
  double range_noise_m = 0.02;
  double dropout = 0.0;
  double rotation_hz = 10;
  double azimuth_step_deg = 0.2;
  BodyTrajectory body;

  /// The paper's rig (config/ebz200s-paper-rig.yaml): three units at the rear of the roof plate,
  /// looking back with pitches 9.333 / 10 / 10.667 degree; target `distance_m` behind the centre unit.
  static SyntheticRig paper_rig(double distance_m);

  /// One revolution of `unit` starting at t_start_s.
  perception::Revolution revolution(int unit, uint64_t index, double t_start_s, std::mt19937_64& rng) const;
  /// True target centre in the body frame at t_s.
  Eigen::Vector3d target_c_B(double t_s) const;
};

/// A frame of every unit's revolution `index` with the rig's extrinsics and attitude.
struct SyntheticFrame {
  std::vector<perception::Revolution> revolutions;
  std::vector<perception::UnitScan> scans;
  perception::TargetFrame frame;
  double t_s = 0;  ///< end of the frame
};
void make_frame(const SyntheticRig& rig, uint64_t index, std::mt19937_64& rng, SyntheticFrame& out);

/// Points of a sphere cap seen from `origin` (one direction per azimuth/elevation pair of the given
/// ring elevations), with range noise; body frame = tunnel frame here.
std::vector<Eigen::Vector3d> sphere_cap_points(const Eigen::Vector3d& centre, double radius_m,
                                               const Eigen::Vector3d& origin, const std::vector<double>& elevation_deg,
                                               double azimuth_step_deg, double range_noise_m, std::mt19937_64& rng);

}  // namespace rhpos::perception::testing
