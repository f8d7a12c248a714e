#pragma once
/// The fused pose the daemon publishes: the output reference point of the body in the tunnel frame.

#include <cstdint>

namespace rhpos::fusion {

/// Status bits of a published pose (Modbus status word, CAN status signal, replay status column).
enum PoseStatusBits : uint32_t {
  kStatusFusedValid = 1u << 0,     ///< fused LiDAR+INS, within timeouts, undisputed, std within the limit
  kStatusLidarFixFresh = 1u << 1,  ///< a LiDAR fix was applied within the fix timeout
  kStatusInsOk = 1u << 2,          ///< INS samples arrive at the expected rate in a usable mode
  kStatusDegraded = 1u << 3,       ///< something is missing (a unit, the INS, fixes); see the others
  kStatusDeadReckoning = 1u << 4,  ///< no recent fix: INS with the last correction, growing std
  kStatusLidarOnly = 1u << 5,      ///< INS lost: position from LiDAR fixes alone
  kStatusInitialising = 1u << 6,   ///< no fix yet since start or re-initialisation, or the first under fusion.valid_after_first_fix_s ago
  kStatusReanchored = 1u << 7,     ///< the filter re-anchored to its fixes after a lockout, recently
  /// A LiDAR unit was flagged moved (FusedPose::units_moved) and is left out of the fixes: the rig
  /// needs re-commissioning. The pose itself stays as valid as the other units' fixes make it.
  kStatusRigFault = 1u << 8,
  /// A surveyed target was seen to move while the body stood (FusedPose::targets_disturbed): its
  /// fixes no longer tell where the machine is. Not valid until the controller acknowledges
  /// (Modbus register 103) or a re-survey is loaded.
  kStatusTargetDisturbed = 1u << 9,
};

struct FusedPose {
  double t_s = 0;                  ///< time the pose describes, daemon clock
  double x_m = 0, y_m = 0, z_m = 0;            ///< reference point in tunnel frame T
  double yaw_deg = 0, pitch_deg = 0, roll_deg = 0;  ///< B relative to T, eq. 2 convention
  double vx_mps = 0, vy_mps = 0, vz_mps = 0;   ///< in T
  double std_x_m = 0, std_y_m = 0, std_z_m = 0;
  double cov_xy_m2 = 0, cov_xz_m2 = 0, cov_yz_m2 = 0;  ///< the position covariance's other terms (guidance)
  /// The attitude's std (the filter's where it estimates the INS attitude error, else the configured
  /// INS attitude error); 0: not known (a pose built by hand), users fall back to configuration.
  double yaw_std_deg = 0, pitch_std_deg = 0, roll_std_deg = 0;
  uint32_t status = 0;             ///< PoseStatusBits
  int target_id = 0;               ///< surveyed target the tunnel frame currently refers to
  double fix_age_s = -1;           ///< age of the last applied LiDAR fix, -1 when none
  uint64_t sequence = 0;           ///< incremented per published pose
  uint32_t units_moved = 0;        ///< bit u: LiDAR unit u flagged moved (perception/stage/unit_agreement.hpp)
  uint32_t targets_disturbed = 0;  ///< bit k: survey target k flagged disturbed (fusion/localizer/target_watch.hpp)
};

}  // namespace rhpos::fusion
