#include "fusion/guidance/guide.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "fusion/frames.hpp"

namespace rhpos::fusion::guidance {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// A reading this far after `now` counts as read now (two threads' clock reads).
constexpr double kClockSlack_s = 0.005;
/// Without a rate, a reading serves a pose this close to its time.
constexpr double kNoRateSpan_s = 0.005;

std::string describe(const char* where, const DesignError& e) {
  std::string s = where;
  if (!e.whole_list) {
    s += '[';
    s += std::to_string(e.index);
    s += ']';
  }
  s += ": found ";
  s += e.found;
  s += ", expected ";
  s += e.expected;
  return s;
}

/// The head's inputs: the published point, the body's attitude, the boom.
using HeadInputs = Eigen::Matrix<double, 9, 1>;
/// The head's figures: its centre in T, its chainage and offsets, its profile distance.
using HeadFigures = Eigen::Matrix<double, 7, 1>;

Eigen::Matrix3d position_covariance(const FusedPose& p) {
  Eigen::Matrix3d c;
  c << p.std_x_m * p.std_x_m, p.cov_xy_m2, p.cov_xz_m2, p.cov_xy_m2, p.std_y_m * p.std_y_m, p.cov_yz_m2, p.cov_xz_m2,
      p.cov_yz_m2, p.std_z_m * p.std_z_m;
  return c;
}

}  // namespace

std::optional<Guide> Guide::build(const DesignParams& design, const BoomParams& boom,
                                  const Eigen::Vector3d& reference_B_m, double attitude_sigma_deg, std::string& error) {
  Guide g;
  g.reference_B_m_ = reference_B_m;
  g.design_ = design;
  g.boom_ = boom;
  g.attitude_sigma_rad_ = attitude_sigma_deg * kDegToRad;
  if (design.enabled) {
    DesignError e;
    g.plan_ = HorizontalAlignment::build({design.start_x_m, design.start_y_m}, design.start_bearing_deg * kDegToRad,
                                         design.start_chainage_m, design.horizontal, e);
    if (!g.plan_) {
      error = describe("design.horizontal", e);
      return std::nullopt;
    }
    g.profile_ = VerticalProfile::build(design.vertical, e);
    if (!g.profile_) {
      error = describe("design.vertical", e);
      return std::nullopt;
    }
    if (design.section.shape != SectionShape::kNone) {
      g.section_ = CrossSection::build(design.section, e);
      if (!g.section_) {
        error = describe("design.cross_section", e);
        return std::nullopt;
      }
    }
  }
  return g;
}

bool Guide::in_range(const BoomReading& r) const {
  const double slew_deg = r.slew_rad * kRadToDeg, lift_deg = r.lift_rad * kRadToDeg;
  return std::abs(slew_deg) <= boom_.slew_limit_deg && lift_deg >= boom_.lift_min_deg &&
         lift_deg <= boom_.lift_max_deg && r.stroke_m >= 0 && r.stroke_m <= boom_.stroke_max_m;
}

GuidanceOutput Guide::evaluate(const FusedPose& pose, const BoomTrack* track, double now_s) const {
  const TimedBoomReading* boom = track && track->count > 0 ? &track->newest : nullptr;
  GuidanceOutput out;
  out.t_s = pose.t_s;
  out.sequence = pose.sequence;
  Guidance& pt = out.point;
  for (double* x : {&pt.chainage_m, &pt.lateral_offset_m, &pt.vertical_offset_m, &pt.heading_deviation_rad,
                    &pt.pitch_deviation_rad, &pt.predicted_lateral_offset_m, &pt.predicted_vertical_offset_m,
                    &pt.chainage_std_m, &pt.lateral_std_m, &pt.vertical_std_m, &pt.heading_deviation_std_rad,
                    &pt.pitch_deviation_std_rad, &pt.predicted_lateral_std_m, &pt.predicted_vertical_std_m,
                    &out.head_x_m, &out.head_y_m, &out.head_z_m, &out.head_chainage_m, &out.head_lateral_m,
                    &out.head_vertical_m, &out.head_profile_distance_m, &out.head_std_x_m, &out.head_std_y_m,
                    &out.head_std_z_m, &out.head_chainage_std_m, &out.head_lateral_std_m, &out.head_vertical_std_m,
                    &out.head_profile_distance_std_m})
    *x = kNaN;
  const bool pose_valid = (pose.status & kStatusFusedValid) != 0;
  const Eigen::Vector3d p_T_m(pose.x_m, pose.y_m, pose.z_m);
  const Eigen::Matrix3d cov_p = position_covariance(pose);
  if (plan_) {
    out.status |= kGuidanceConfigured;
    if (!section_) out.status |= kGuidanceNoSection;
    GuidancePose gp;
    gp.p_T_m = p_T_m;
    gp.yaw_rad = pose.yaw_deg * kDegToRad;
    gp.pitch_rad = pose.pitch_deg * kDegToRad;
    gp.cov_p_m2 = cov_p;
    gp.yaw_std_rad = attitude_std_rad(pose.yaw_std_deg);
    gp.pitch_std_rad = attitude_std_rad(pose.pitch_std_deg);
    out.point = guide(*plan_, *profile_, gp, design_.advance_m);
    if (out.point.beyond_design) out.status |= kGuidanceBeyondDesign;
    if (pose_valid && !out.point.beyond_design && std::isfinite(out.point.chainage_m)) out.status |= kGuidanceValid;
  }
  if (!boom_.enabled) return out;
  out.status |= kGuidanceBoomConfigured;
  if (boom) out.boom_age_s = now_s - boom->t_s;
  // A reading stamped a little after `now` (clocks read on two threads) is fresh; more is not.
  if (boom && out.boom_age_s < 0 && out.boom_age_s > -kClockSlack_s) out.boom_age_s = 0;
  if (!boom || !(out.boom_age_s >= 0 && out.boom_age_s <= boom_.max_age_s)) {
    out.status |= kGuidanceBoomStale;
    return out;
  }
  if (boom->out_of_range || !in_range(boom->reading)) {
    out.status |= kGuidanceBoomOutOfRange;
    return out;
  }
  auto figures = [&](const HeadInputs& q, bool* beyond) {
    const Eigen::Matrix3d R_T_B = rotation_from_ypr({q[3] * kRadToDeg, q[4] * kRadToDeg, q[5] * kRadToDeg}).transpose();
    const Eigen::Vector3d head_B = head_centre_B(boom_, {q[6], q[7], q[8]});
    const Eigen::Vector3d head_T = q.head<3>() + R_T_B * (head_B - reference_B_m_);
    HeadFigures f;
    f.head<3>() = head_T;
    f.tail<4>().setConstant(kNaN);
    if (plan_) {
      const StationOffset so = plan_->station_offset(head_T.head<2>());
      const double vertical = head_T.z() - profile_->elevation_m(so.chainage_m);
      if (beyond) *beyond = so.beyond_ends;
      f[3] = so.chainage_m;
      f[4] = so.offset_m;
      f[5] = vertical;
      // The head's edge reaches a radius beyond its centre toward the outline.
      if (section_) f[6] = section_->signed_distance_m({so.offset_m, vertical}) + boom_.head_radius_m;
    }
    return f;
  };
  // The boom at the pose's time: the newest reading carried on at the rate of the last two (the
  // rate belongs to the middle of their interval). The error, with lambda = span / interval:
  // the readings' noise, sigma^2 ((1 + lambda)^2 + lambda^2), and what an acceleration `a` may have
  // changed since the rate's moment, a span (interval + span) / 2. Without a rate (one reading,
  // or two too close or too far apart to give one) the reading is good only for the moment it was
  // read: beyond kNoRateSpan_s the head is not valid.
  BoomReading at_pose = boom->reading;
  const double span_s = pose.t_s - boom->t_s;
  const double interval_s = track->count >= 2 ? boom->t_s - track->previous.t_s : 0;
  const double angle_sigma = boom_.angle_sigma_deg * kDegToRad;
  double angle_var = angle_sigma * angle_sigma, stroke_var = boom_.stroke_sigma_m * boom_.stroke_sigma_m;
  bool carried = false;
  if (std::abs(span_s) <= kNoRateSpan_s) {
    // No rate needed this close to the reading, but the boom may have moved at its fastest since.
    const double moved_rad = boom_.max_angular_rate_deg_s * kDegToRad * std::abs(span_s);
    const double moved_m = boom_.max_stroke_rate_mps * std::abs(span_s);
    angle_var += moved_rad * moved_rad;
    stroke_var += moved_m * moved_m;
    carried = true;
  }
  if (!track->previous.out_of_range && interval_s >= BoomTrack::kMinRateInterval_s && interval_s <= boom_.max_age_s &&
      std::isfinite(span_s)) {
    const BoomReading& before = track->previous.reading;
    const double slew_rate = (boom->reading.slew_rad - before.slew_rad) / interval_s;
    const double lift_rate = (boom->reading.lift_rad - before.lift_rad) / interval_s;
    const double stroke_rate = (boom->reading.stroke_m - before.stroke_m) / interval_s;
    // A rate no boom makes is two readings stamped out of step, not a motion.
    const double max_rate = boom_.max_angular_rate_deg_s * kDegToRad;
    if (std::abs(slew_rate) <= max_rate && std::abs(lift_rate) <= max_rate &&
        std::abs(stroke_rate) <= boom_.max_stroke_rate_mps) {
      at_pose.slew_rad += slew_rate * span_s;
      at_pose.lift_rad += lift_rate * span_s;
      at_pose.stroke_m += stroke_rate * span_s;
      const double lambda = std::abs(span_s) / interval_s;
      const double noise_gain = (1 + lambda) * (1 + lambda) + lambda * lambda;
      const double changed_rad =
          0.5 * boom_.max_angular_accel_deg_s2 * kDegToRad * std::abs(span_s) * (interval_s + std::abs(span_s));
      angle_var = angle_sigma * angle_sigma * noise_gain + changed_rad * changed_rad;
      stroke_var = boom_.stroke_sigma_m * boom_.stroke_sigma_m * noise_gain;
      carried = true;
    }
  }
  // The mechanical stops: a boom carried past them stands at them.
  const double slew_limit = boom_.slew_limit_deg * kDegToRad;
  at_pose.slew_rad = std::clamp(at_pose.slew_rad, -slew_limit, slew_limit);
  at_pose.lift_rad = std::clamp(at_pose.lift_rad, boom_.lift_min_deg * kDegToRad, boom_.lift_max_deg * kDegToRad);
  at_pose.stroke_m = std::clamp(at_pose.stroke_m, 0.0, boom_.stroke_max_m);
  HeadInputs q0;
  q0 << p_T_m, pose.yaw_deg * kDegToRad, pose.pitch_deg * kDegToRad, pose.roll_deg * kDegToRad, at_pose.slew_rad,
      at_pose.lift_rad, at_pose.stroke_m;
  bool head_beyond = false;
  const HeadFigures f0 = figures(q0, &head_beyond);
  if (head_beyond) out.status |= kGuidanceHeadBeyondDesign;
  // Central differences, as guide(): 1 mm, 1e-4 rad.
  Eigen::Matrix<double, 7, 9> J;
  for (int k = 0; k < 9; ++k) {
    const double h = (k < 3 || k == 8) ? 1e-3 : 1e-4;
    HeadInputs dq = HeadInputs::Zero();
    dq[k] = h;
    J.col(k) = (figures(q0 + dq, nullptr) - figures(q0 - dq, nullptr)) / (2 * h);
  }
  Eigen::Matrix<double, 9, 9> cov = Eigen::Matrix<double, 9, 9>::Zero();
  cov.topLeftCorner<3, 3>() = cov_p;
  const double att_std_rad[3] = {attitude_std_rad(pose.yaw_std_deg), attitude_std_rad(pose.pitch_std_deg),
                                 attitude_std_rad(pose.roll_std_deg)};
  for (int k = 3; k < 6; ++k) cov(k, k) = att_std_rad[k - 3] * att_std_rad[k - 3];
  cov(6, 6) = cov(7, 7) = angle_var;
  cov(8, 8) = stroke_var;
  const HeadFigures sd = (J * cov * J.transpose()).diagonal().cwiseMax(0.0).cwiseSqrt();
  out.head_x_m = f0[0];
  out.head_y_m = f0[1];
  out.head_z_m = f0[2];
  out.head_chainage_m = f0[3];
  out.head_lateral_m = f0[4];
  out.head_vertical_m = f0[5];
  out.head_profile_distance_m = f0[6];
  out.head_std_x_m = sd[0];
  out.head_std_y_m = sd[1];
  out.head_std_z_m = sd[2];
  out.head_chainage_std_m = sd[3];
  out.head_lateral_std_m = sd[4];
  out.head_vertical_std_m = sd[5];
  out.head_profile_distance_std_m = sd[6];
  if (!carried) out.status |= kGuidanceBoomNoRate;
  // Valid: a valid pose (and, with a design, the point within it and the head too), the boom at
  // the pose's time.
  if (pose_valid && carried && !head_beyond && (!plan_ || (out.status & kGuidanceValid)))
    out.status |= kGuidanceHeadValid;
  return out;
}

int format_guidance_row(char* buf, size_t size, double t_out_s, const GuidanceOutput& g) {
  const Guidance& p = g.point;
  return std::snprintf(
      buf, size,
      "%.6f,%llu,%.6f,%u,%.5f,%.5f,%.5f,%.7f,%.7f,%.5f,%.5f,%.5f,%.5f,%.5f,%.7f,%.7f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,"
      "%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.3f",
      t_out_s, static_cast<unsigned long long>(g.sequence), g.t_s, g.status, p.chainage_m, p.lateral_offset_m,
      p.vertical_offset_m, p.heading_deviation_rad * kRadToDeg, p.pitch_deviation_rad * kRadToDeg,
      p.predicted_lateral_offset_m, p.predicted_vertical_offset_m, p.chainage_std_m, p.lateral_std_m, p.vertical_std_m,
      p.heading_deviation_std_rad * kRadToDeg, p.pitch_deviation_std_rad * kRadToDeg, g.head_x_m, g.head_y_m, g.head_z_m,
      g.head_chainage_m, g.head_lateral_m, g.head_vertical_m, g.head_profile_distance_m, g.head_std_x_m, g.head_std_y_m,
      g.head_std_z_m, g.head_lateral_std_m, g.head_vertical_std_m, g.head_profile_distance_std_m, g.boom_age_s);
}

}  // namespace rhpos::fusion::guidance
