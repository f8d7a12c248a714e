#pragma once
/// The commissioning adjustment of `rhpos calibrate` (docs/commissioning.md): each LiDAR unit's six
/// mounting parameters, and the INS's heading and pitch mounting where the survey gives the body's
/// heading and pitch, from the machine standing at surveyed stations.
///
/// One weighted least-squares problem, solved by Gauss-Newton:
/// - per unit: position (x, y, z in B) and eq. 2 angles of R_L_B, with a weak prior at the configured
///   values (so an undetermined parameter shows as a large 1-sigma, never as a failure);
/// - per station, nuisance parameters: the reference point in T and the body's attitude, tied to the
///   surveyed position (and heading, pitch) and to the INS attitude through the INS mounting;
/// - per station and unit: the unit's own known-radius sphere centre in L, averaged over the
///   station, predicted as R_L_B (R_B_T (target_T - p_T(ref)) + ref_B - p_B(L)).
/// A sighting whose residual is beyond chance (chi-square at p = 0.001) is left out, or the whole
/// station when most of its sightings are (a survey blunder), and the problem solved again, as long
/// as four stations remain. Pure and deterministic.

#include <array>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "config/config.hpp"

namespace rhpos::calib {

/// One unit at one station: the mean of its own known-radius centres over the station.
struct UnitSighting {
  bool seen = false;
  Eigen::Vector3d c_L_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov_L_m2 = Eigen::Matrix3d::Identity();  ///< covariance of the mean
  int frames = 0;          ///< frames averaged
  int frames_dropped = 0;  ///< frames left out as outliers of the station
  double rings = 0;        ///< mean lines on the target per frame
};

/// The units' sightings of one surveyed target at one station.
struct TargetSighting {
  Eigen::Vector3d target_T_m = Eigen::Vector3d::Zero();
  int target_id = 0;
  std::vector<UnitSighting> units;  ///< by configured unit
};

struct StationObservation {
  int line = 0;                         ///< STATIONS.csv line, for messages
  double t_start_s = 0, t_end_s = 0;
  Eigen::Vector3d p_T_ref_m = Eigen::Vector3d::Zero();  ///< surveyed reference point
  std::optional<double> yaw_deg, pitch_deg;             ///< surveyed attitude of B relative to T
  Eigen::Matrix3d R_T_I = Eigen::Matrix3d::Identity();  ///< INS attitude (R_T_N R_N_I), averaged
  double ins_mean_std_deg = 0;  ///< the scatter of the INS attitude over the station over sqrt(n)
  int ins_samples = 0;
  std::vector<TargetSighting> targets;  ///< the surveyed targets in view
};

struct AdjustmentNoise {
  double survey_position_std_m = 0.001;
  double survey_angle_std_deg = 0.005;
  /// The INS attitude's error at a station beyond its averaged white noise (drift between stations).
  double ins_attitude_std_deg = 0.005;
  /// Added in quadrature to each station's centre, per axis: what averaging cannot remove (the
  /// sphere's own form and the range calibration, about half a millimetre each).
  double centre_floor_m = 0.0005;
  double prior_position_std_m = 0.5;  ///< how far a unit may sit from its configured position
  double prior_rotation_std_deg = 5;  ///< and turn from its configured angles
  double prior_ins_std_deg = 5;
};

struct AdjustmentInput {
  std::vector<std::string> unit_names;
  std::vector<config::Extrinsics> nominal_units;  ///< the configured mountings, the starting point
  config::RotationDeg nominal_ins;
  Eigen::Vector3d ref_B_m = Eigen::Vector3d::Zero();  ///< the reference point the survey measures
  std::vector<StationObservation> stations;
  AdjustmentNoise noise;
};

/// Parameter order of a unit: x, y, z (m), yaw, pitch, roll (degree).
constexpr const char* kUnitParameterNames[6] = {"position_m.x", "position_m.y", "position_m.z",
                                                "rotation_deg.yaw", "rotation_deg.pitch", "rotation_deg.roll"};

struct UnitEstimate {
  config::Extrinsics extrinsics;
  std::array<double, 6> sigma{};  ///< m, m, m, degree, degree, degree
  int stations_seen = 0;
};

/// Unit `to` in the frame of unit `from`: its origin (m) and the eq. 2 angles of R_to_from (degree).
struct RelativePose {
  int from = 0, to = 0;
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  config::RotationDeg rotation_deg;
  std::array<double, 6> sigma{};
};

struct StationResidual {
  bool used = true;
  std::string note;  ///< why it was left out
  double chi2 = 0;
  int rows = 0;
  Eigen::Vector3d survey_residual_m = Eigen::Vector3d::Zero();  ///< surveyed minus adjusted reference point
  /// By target in view and unit: measured minus predicted centre, absent when not seen.
  std::vector<std::vector<std::optional<Eigen::Vector3d>>> residual_L_m;
  /// The same over its covariance: sqrt(chi2 / 3); NaN when not seen.
  std::vector<std::vector<double>> normalised;
  /// By target and unit: why that sighting was left out (empty: used, or not seen).
  std::vector<std::vector<std::string>> sighting_notes;
};

/// What an extra station would bring: the parameter it helps most and the station.
struct StationSuggestion {
  std::string parameter;  ///< "left.rotation_deg.roll"
  double sigma_now = 0, sigma_with = 0;
  double x_m = 0, y_m = 0;       ///< reference point in T
  double distance_m = 0;         ///< horizontal, from the target
  double heading_deg = 0, pitch_deg = 0;  ///< body yaw and pitch relative to T
};

struct AdjustmentResult {
  bool ok = false;
  std::string error;
  std::vector<UnitEstimate> units;
  config::RotationDeg ins_rotation_deg;
  std::array<double, 3> ins_sigma_deg{};  ///< yaw, pitch, roll; 0 where held
  bool ins_yaw_pitch_estimated = false;
  std::vector<RelativePose> relative;  ///< every unit after the first, in the first's frame
  std::vector<StationResidual> stations;
  double chi2 = 0;
  int dof = 0;
  int iterations = 0;
  std::vector<StationSuggestion> suggestions;
  std::vector<std::string> warnings;
};

/// Commissioning tolerances: a parameter whose 1-sigma exceeds them draws a warning.
constexpr double kTolerancePositionM = 0.003;
constexpr double kToleranceRotationDeg = 0.02;

AdjustmentResult adjust_rig(const AdjustmentInput& input);

}  // namespace rhpos::calib
