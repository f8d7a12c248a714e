#pragma once
/// Input and output of sphere-target extraction: a frame (the latest revolution of each unit, the
/// extrinsics, the attitude, optionally the motion and a predicted centre) gives a TargetFix.
/// Frames as docs/frames.md: T_B_L maps unit coordinates to the body, R_T_B body to tunnel.

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "perception/scan.hpp"

namespace rhpos::perception {

constexpr int kMaxUnits = 8;

/// One unit's contribution to a frame.
struct UnitScan {
  const Revolution* revolution = nullptr;  ///< the unit's latest complete revolution (not owned)
  Eigen::Isometry3d T_B_L = Eigen::Isometry3d::Identity();
};

/// One pose of the body in T from the navigation solution, as plain numbers (it crosses threads).
struct PoseSample {
  double t_s = 0;
  double p_T_m[3] = {0, 0, 0};           ///< body origin (only differences between samples matter)
  double q_T_B_wxyz[4] = {1, 0, 0, 0};
};

/// Body motion over the frame. With `trajectory` (the navigation solution's poses around the frame,
/// oldest first), a point seen at t is brought to the frame time t0 through the poses interpolated
/// at t and t0, rotation included: vibration and turns are followed sample by sample. Without it
/// (or outside its span) the motion is taken constant: velocity of the body origin and angular
/// rate, both in body axes, p_B(t0) = exp([w] (t - t0)) p_B(t) + v (t - t0).
struct BodyMotion {
  Eigen::Vector3d velocity_B_mps = Eigen::Vector3d::Zero();
  Eigen::Vector3d angular_rate_B_radps = Eigen::Vector3d::Zero();
  std::span<const PoseSample> trajectory;
};

struct TargetFrame {
  std::span<const UnitScan> units;
  Eigen::Matrix3d R_T_B = Eigen::Matrix3d::Identity();  ///< INS attitude with the survey (frames.md)
  std::optional<BodyMotion> motion;                     ///< absent: no motion compensation
  std::optional<Eigen::Vector3d> predicted_c_B_m;       ///< tracking: where the centre should be
  /// With a prediction, the full-search fallback refuses candidates farther than this from it (the
  /// caller's prediction uncertainty); infinity accepts anything the shape tests accept.
  double prediction_gate_m = std::numeric_limits<double>::infinity();
};

enum class FixMethod : uint8_t {
  kNone,
  kPaperAlgebraic,   ///< method.md step 4: free-radius algebraic sphere
  kFixedRadius,      ///< algebraic initialiser, fixed-radius Gauss-Newton
  kFixedRadiusMsac,  ///< known-radius MSAC on an outlier-carrying cluster, then Gauss-Newton
};

/// Why a frame gave no fix, in pipeline order (a later stage is "further").
enum class NoFixReason : uint8_t {
  kNone,
  kNoPoints,          ///< the frame holds no usable point
  kNoRingArcs,        ///< nothing survived the range gate, the ring clustering and the curvature filter
  kNoCluster,         ///< no merged cluster large enough
  kFitFailed,         ///< the fit did not converge on any candidate
  kNoSphere,          ///< no cluster passed the sphere tests (eq. 7, radius, rings)
  kLookAlike,         ///< sphere-like clusters found, all rejected (residual, surroundings, radius)
  kInconsistent,      ///< a fix was found but disagrees with the track (TargetTracker)
};

inline constexpr size_t kNoFixReasonCount = 8;
/// Each reason's key (frames.csv's result, evaluate's frame_results) and its description (logs),
/// by NoFixReason: the one table of them.
struct NoFixReasonName {
  const char* key;
  const char* description;
};
inline constexpr NoFixReasonName kNoFixReasonNames[kNoFixReasonCount] = {
    {"none", "none"},
    {"no_points", "no usable points in the frame"},
    {"no_ring_arcs", "no ring arc survived the range gate and the curvature filter"},
    {"no_cluster", "no merged cluster large enough"},
    {"fit_failed", "the sphere fit did not converge"},
    {"no_sphere", "no cluster passed the sphere tests"},
    {"look_alike", "sphere-like clusters rejected as look-alikes"},
    {"outside_prediction_gate", "fix inconsistent with the track"},
};
inline const char* name(NoFixReason r) {
  const size_t i = static_cast<size_t>(r);
  return i < kNoFixReasonCount ? kNoFixReasonNames[i].key : "?";
}
inline const char* to_string(NoFixReason r) {
  const size_t i = static_cast<size_t>(r);
  return i < kNoFixReasonCount ? kNoFixReasonNames[i].description : "?";
}
const char* to_string(FixMethod m);

struct UnitUsage {
  int points = 0;
  int rings = 0;
  /// Refined mode: the unit's own known-radius centre, from its returns near the fix's sphere (a
  /// wider shell than the fix takes: a unit knocked out of its extrinsics sees the sphere
  /// centimetres away). Rig health compares the units' centres (perception/stage/unit_agreement.hpp).
  bool centre_ok = false;
  int centre_rings = 0, centre_points = 0;
  Eigen::Vector3d centre_B_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d centre_cov_B_m2 = Eigen::Matrix3d::Zero();
};

/// A second surveyed target found in the same frame as a fix (perception stage, target_pairs):
/// its centre at the fix's time, in the body frame, with its covariance.
struct TargetSighting {
  bool valid = false;
  Eigen::Vector3d c_B_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov_B_m2 = Eigen::Matrix3d::Identity();
};

struct TargetFix {
  bool valid = false;
  double t_s = 0;  ///< the time the centre describes (motion compensation brings points to it)
  Eigen::Vector3d c_B_m = Eigen::Vector3d::Zero();          ///< sphere centre in the body frame
  Eigen::Matrix3d cov_B_m2 = Eigen::Matrix3d::Identity();   ///< its covariance
  double radius_m = 0;          ///< radius of the final fit (the known one for fixed-radius fits)
  double free_radius_m = 0;     ///< free-radius estimate of the same points (0 when unobservable)
  double free_radius_sigma_m = 0;  ///< its standard deviation from the fit's Jacobian and the range noise
  double rms_residual_m = 0;    ///< rms of ||p - c|| - radius over the points used (refined: at the weighted fit's centre)
  double chi2_per_dof = 0;      ///< residuals against the range noise along each ray (refined mode)
  FixMethod method = FixMethod::kNone;
  NoFixReason reason = NoFixReason::kNone;
  std::string detail;           ///< human-readable reason or notes
  bool from_tracking_gate = false;  ///< found in the gate around the predicted centre
  int candidates = 0;           ///< sphere candidates considered
  int rings_total = 0;          ///< distinct (unit, ring) pairs among the points used
  std::array<UnitUsage, kMaxUnits> units{};
  int unit_count = 0;
  std::vector<Eigen::Vector3d> points_B;  ///< points of the final fit, body frame, at t_s
  std::vector<uint8_t> point_unit;        ///< unit of each point
  /// Set by the perception stage: bit u when unit u is flagged moved and left out of the frames
  /// (perception/stage/unit_agreement.hpp).
  uint32_t units_moved = 0;
  /// Set by the perception stage: another surveyed target's centre from the same frame.
  TargetSighting companion;
};

}  // namespace rhpos::perception
