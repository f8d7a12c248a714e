#pragma once
/// The machine's true motion: the body frame B in the tunnel frame T as a smooth function of time.
/// A trajectory gives a "floor pose" (body origin x, y and the attitude of B relative to T); the body
/// height follows from the crawlers standing on the flat floor: the machine tilts about the crawler end
/// (or side) that stays on the floor. Vibration (cutting) is added on top.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <vector>

#include "fusion/frames.hpp"
#include "fusion/guidance/alignment.hpp"
#include "fusion/guidance/boom.hpp"

namespace rhpos::sim {

/// Commanded pose: body origin over the floor and attitude of B relative to T (eq. 2, degree).
struct FloorPose {
  double x_m = 0, y_m = 0;
  double yaw_deg = 0, pitch_deg = 0, roll_deg = 0;
};

/// The full rigid pose of the body in the tunnel.
struct BodyPose {
  Eigen::Isometry3d T_T_B = Eigen::Isometry3d::Identity();
  fusion::YprDeg ypr_deg;  ///< of B relative to T: R_B_T = rotation_from_ypr(ypr_deg)
};

/// Where the crawlers touch the floor, in B.
struct ContactGeometry {
  double floor_below_origin_m = 0.9;  ///< the body's bottom, below the body origin
  double half_length_m = 2.2;         ///< crawler ends, +-along Y
  double half_width_m = 1.2;          ///< crawler sides, +-along X
};

/// A commanded floor-pose path; smooth (twice differentiable) so the INS sees finite accelerations.
class PosePath {
 public:
  virtual ~PosePath() = default;
  virtual FloorPose at(double t_s) const = 0;
};

/// Poses held and moved between with a quintic smootherstep (zero velocity and acceleration at
/// each key): stop-and-go tests such as static-grid and ins-static.
class KeyframePath final : public PosePath {
 public:
  struct Key {
    double t_s;
    FloorPose pose;
  };
  explicit KeyframePath(std::vector<Key> keys) : keys_(std::move(keys)) {}
  FloorPose at(double t_s) const override;
  const std::vector<Key>& keys() const { return keys_; }

 private:
  std::vector<Key> keys_;
};

/// An S-shaped drive along +Y: distance s(t) with smooth ramps, x = amplitude sin(2 pi s / length),
/// the heading following the path tangent, pitch and roll undulating as the crawlers ride the floor.
class SCurvePath final : public PosePath {
 public:
  struct Params {
    double x0_m = 0, y0_m = 0;
    double length_m = 8.5;
    double amplitude_m = 0.3;
    double start_s = 5, drive_s = 85, ramp_s = 5;
    double pitch_amplitude_deg = 1.5, roll_amplitude_deg = 0.8;
  };
  explicit SCurvePath(const Params& p) : p_(p) {}
  FloorPose at(double t_s) const override;
  /// Distance driven at t, metres.
  double distance_m(double t_s) const;

 private:
  Params p_;
};

/// A drive along a designed roadway axis (a curved roadway, docs/guidance.md): the body origin's
/// chainage advances as SCurvePath's distance, wandering sideways off the axis as a steered machine
/// does, its heading along its own path; pitch and roll undulate as on the S-curve.
class DesignPath final : public PosePath {
 public:
  struct Params {
    double start_chainage_m = 0;  ///< the body origin's chainage at t = 0
    SCurvePath::Params drive;     ///< its start_s, drive_s, ramp_s, length_m and undulations; x0, y0, amplitude unused
    double wander_m = 0.05;       ///< sideways amplitude off the axis
    double wander_wavelength_m = 12;
  };
  DesignPath(const fusion::guidance::HorizontalAlignment& plan, const Params& p) : plan_(plan), p_(p), drive_(p.drive) {}
  FloorPose at(double t_s) const override;

 private:
  fusion::guidance::HorizontalAlignment plan_;
  Params p_;
  SCurvePath drive_;
};

/// The boom moving through a cutting cycle: slewing across the face, lifted in steps, the
/// telescope sumping in and out. Deterministic in t.
struct BoomCycle {
  double slew_amplitude_deg = 30, slew_period_s = 12;
  double lift_mid_deg = 5, lift_amplitude_deg = 18, lift_period_s = 37;
  double stroke_max_m = 0.5, sump_period_s = 23;
  fusion::guidance::BoomReading at(double t_s) const;
};

/// Small oscillations of the body while the cutting head works (sum of sines, seeded phases).
struct Vibration {
  double position_m = 0;   ///< amplitude per axis
  double angle_deg = 0;    ///< amplitude per angle
  double frequency_hz = 12;
  std::vector<std::pair<double, double>> on_intervals_s;  ///< [start, end) while cutting
  double phases_rad[6] = {0, 1, 2, 3, 4, 5};
  /// Position (T) and angle (yaw, pitch, roll) offsets at t; smoothly faded in and out over 0.5 s.
  void at(double t_s, Eigen::Vector3d& dp_m, fusion::YprDeg& dypr_deg) const;
  /// The `position_m` whose acceleration peaks at `peak_accel_mps2` on the x and z axes: a pure tone
  /// needs a / (2 pi f)^2; the second tone (half the amplitude at 1.7 f) adds 0.5 * 1.7^2 of it.
  static double position_for_peak_accel_m(double peak_accel_mps2, double frequency_hz);
  /// The `angle_deg` whose angular acceleration gives `peak_accel_mps2` at `lever_m` from the pivot
  /// (same two tones): the most angular vibration a body shaking at that acceleration can carry.
  static double angle_for_peak_accel_deg(double peak_accel_mps2, double frequency_hz, double lever_m);
};

class Trajectory {
 public:
  Trajectory(std::shared_ptr<const PosePath> path, ContactGeometry contact, Vibration vibration, double floor_z_m)
      : path_(std::move(path)), contact_(contact), vibration_(std::move(vibration)), floor_z_m_(floor_z_m) {}

  BodyPose at(double t_s) const;
  /// Linear velocity (T) of a body-fixed point p_B at t, by central differences.
  Eigen::Vector3d velocity_T(const Eigen::Vector3d& p_B_m, double t_s) const;
  /// Linear acceleration (T) of a body-fixed point p_B at t.
  Eigen::Vector3d acceleration_T(const Eigen::Vector3d& p_B_m, double t_s) const;
  const PosePath& path() const { return *path_; }

 private:
  std::shared_ptr<const PosePath> path_;
  ContactGeometry contact_;
  Vibration vibration_;
  double floor_z_m_ = 0;
};

/// Body pose for a floor pose: attitude from the eq. 2 angles, height from the floor contact.
BodyPose body_pose_on_floor(const FloorPose& pose, const ContactGeometry& contact, double floor_z_m);

/// Quintic smootherstep 6u^5 - 15u^4 + 10u^3 on [0, 1], clamped.
double smootherstep(double u);

}  // namespace rhpos::sim
