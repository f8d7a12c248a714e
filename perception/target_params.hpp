#pragma once
/// Tunables of target extraction (method.md steps 1-4 and the refinements). Defaults are the
/// paper's values where it gives them; the rest are chosen for a 30 cm sphere and 16-line units.

#include <array>
#include <cstdint>

namespace rhpos::perception {

enum class PerceptionMode : uint8_t { kPaper, kRefined };
/// The names the configuration, the command line and the replay's summary use, in the enum's order.
inline constexpr std::array<const char*, 2> kPerceptionModeNames = {"paper", "refined"};
inline const char* name(PerceptionMode m) { return kPerceptionModeNames[static_cast<size_t>(m)]; }

struct TargetModel {
  double radius_m = 0.15;  ///< the paper's 30 cm diameter sphere
};

/// An axis-aligned box in the body frame B; points inside are the machine's own body.
struct BodyBox {
  std::array<double, 3> min_m = {0, 0, 0};
  std::array<double, 3> max_m = {0, 0, 0};
};

struct TargetParams {
  PerceptionMode mode = PerceptionMode::kRefined;
  // Step 1: range gate against walls, roof and floor, in tunnel axes.
  double wall_gate_m = 0.3;        ///< paper: drop points within 0.3 m of walls, roof, floor
  double min_range_m = 0.5;        ///< closer returns are dust or the machine itself
  double max_range_m = 20.0;       ///< beyond this a 16-line unit cannot put two rings on the target
  // Step 2: per-ring clustering and curvature filter.
  double ring_eps_m = 0.08;        ///< DBSCAN radius along a ring
  int ring_min_points = 3;
  double ring_max_circle_radius_m = 0.30;  ///< flatter arcs are walls, ducts, cables
  double ring_min_circle_radius_m = 0.03;
  // Step 4: clusters and the sphere test.
  double cluster_eps_m = 0.30;     ///< paper: target diameter
  int cluster_min_points = 4;
  double sphere_j_m = 0.03;        ///< eq. 7 threshold J on the mean radial residual
  double radius_tolerance_m = 0.05;///< |fitted radius - radius| allowed for the free-radius fit
  // Refined mode.
  double range_noise_m = 0.02;     ///< range noise sigma used for the fix covariance
  double ransac_inlier_m = 0.04;   ///< MSAC inlier band for the known-radius fit
  int ransac_iterations = 64;
  double tracking_gate_m = 0.6;    ///< search radius around the predicted centre
  double max_rms_residual_m = 0.05;///< a sphere whose fit is worse is a look-alike
  int min_rings = 2;               ///< fewer distinct (unit, ring) lines leave the centre ill-determined
  double isolation_shell_m = 0.35; ///< a hung target has nothing this far beyond its surface but the wire
  double max_shell_fraction = 0.1; ///< more points in that shell (per target point) mark a look-alike
  double track_lost_s = 1.0;       ///< no fix this long: the track is dropped and re-acquired
  int track_acquire_frames = 2;    ///< consistent fixes needed before a new track publishes
  bool motion_compensation = true;
  /// De-skew through the navigation poses interpolated at each point's time (else constant motion).
  bool trajectory_deskew = true;
  /// Refined mode's final fit by each return's range along its ray (else the incidence-weighted
  /// orthogonal distance).
  bool ray_range_fit = true;
  bool tracking = true;
  /// Look for a second surveyed target in the same frame once the first gave a fix: the pair's
  /// direction, against the survey's, is the body's heading (fusion: target_pair_heading).
  bool target_pairs = true;
  // The perception stage's rig check (perception/stage/unit_agreement.hpp): each unit's own sphere
  // centre against the other units'.
  bool unit_check = true;
  double unit_moved_after_s = 1.0;        ///< a unit disagreeing this long is flagged moved and left out
  double unit_disagreement_floor_m = 0.02;///< a disagreement smaller than this never counts
  std::array<BodyBox, 4> body_mask{};  ///< boxes with min == max are unused
  int body_mask_count = 0;
};

}  // namespace rhpos::perception
