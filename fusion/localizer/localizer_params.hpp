#pragma once
/// What the localizer is given: plain parameter structs. rhposd and the tools fill them from the
/// configuration once, at the edge (config/localizer_params.hpp); tests may fill them directly.

#include <array>
#include <vector>

#include "fusion/filter_params.hpp"
#include "fusion/ins_plausibility_params.hpp"
#include "fusion/localizer/target_watch.hpp"

namespace rhpos::fusion {

/// A sensor's mounting on the body: its origin in B and the eq. 2 angles of R_S_B (frames.md).
struct Mounting {
  std::array<double, 3> position_m = {0, 0, 0};
  double yaw_deg = 0, pitch_deg = 0, roll_deg = 0;
};

/// A surveyed target: the WGS-84 centre of its sphere.
struct SurveyedTargetLla {
  int id = 0;
  double latitude_deg = 0, longitude_deg = 0, altitude_m = 0;
};

/// What goes out and when (fusion/localizer/publication.hpp).
struct PublicationParams {
  double ins_timeout_s = 0.05;  ///< ins.timeout_s: past this without a new pose, republish as stale
  double ins_rate_hz = 200;     ///< ins.expected_rate_hz: the stale republication rate
  double valid_max_age_s = 0.05;  ///< fusion.valid_max_pose_age_s: older poses go out not valid
};

struct LocalizerParams {
  FilterParams filter;
  InsPlausibilityParams ins_plausibility;
  Mounting ins;                                       ///< the INS's mounting on the body
  std::array<double, 3> reference_point_B_m = {0, 0, 0};  ///< the published point, in B
  double tunnel_azimuth_deg = 0, tunnel_grade_deg = 0, tunnel_cross_fall_deg = 0;
  std::vector<SurveyedTargetLla> targets;  ///< at least one; the first one's centre is the tunnel origin
  /// perception.range_noise_m: the range noise behind each fix's Cramer-Rao bound (fixes.csv).
  double range_noise_m = 0.02;
  TargetWatchParams target_watch;  ///< a target pushed while the body stood (fusion/localizer/target_watch.hpp)
};

}  // namespace rhpos::fusion
