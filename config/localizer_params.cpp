#include "config/localizer_params.hpp"

#include "fusion/frames.hpp"

namespace rhpos::config {

namespace {

fusion::Mounting mounting(const Extrinsics& e) {
  return {.position_m = e.position_m,
          .yaw_deg = e.rotation_deg.yaw,
          .pitch_deg = e.rotation_deg.pitch,
          .roll_deg = e.rotation_deg.roll};
}

}  // namespace

perception::PerceptionStageParams perception_stage_params(const Config& config) {
  perception::PerceptionStageParams p;
  p.target = config.target;
  p.perception = config.perception;
  for (const auto& u : config.lidar.units) {
    const Extrinsics& e = u.extrinsics;
    p.T_B_L.push_back(fusion::T_B_S_from_extrinsics(fusion::vec3(e.position_m),
                                                    {e.rotation_deg.yaw, e.rotation_deg.pitch, e.rotation_deg.roll}));
  }
  return p;
}

fusion::LocalizerParams localizer_params(const Config& config) {
  fusion::LocalizerParams p;
  p.filter = config.fusion;
  p.ins_plausibility = config.ins.plausibility;
  p.ins = mounting(config.ins.extrinsics);
  p.reference_point_B_m = config.body.reference_point_m;
  p.tunnel_azimuth_deg = config.survey.tunnel.azimuth_deg;
  p.tunnel_grade_deg = config.survey.tunnel.grade_deg;
  p.tunnel_cross_fall_deg = config.survey.tunnel.cross_fall_deg;
  for (const auto& t : config.survey.targets)
    p.targets.push_back(
        {.id = t.id, .latitude_deg = t.latitude_deg, .longitude_deg = t.longitude_deg, .altitude_m = t.altitude_m});
  p.range_noise_m = config.perception.range_noise_m;
  p.target_watch.enabled = config.fusion.target_watch;
  p.target_watch.threshold_m = config.fusion.target_disturbed_m;
  return p;
}

fusion::PublicationParams publication_params(const Config& config) {
  return {.ins_timeout_s = config.ins.timeout_s,
          .ins_rate_hz = config.ins.expected_rate_hz,
          .valid_max_age_s = config.fusion.valid_max_pose_age_s};
}

}  // namespace rhpos::config
