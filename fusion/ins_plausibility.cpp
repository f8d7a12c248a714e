#include "fusion/ins_plausibility.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace rhpos::fusion {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kWgs84A_m = 6378137.0;
constexpr double kWgs84E2 = 6.69437999014e-3;
/// A device time may widen dt past the host's by at most this: samples held up on the line arrive
/// bunched (host dt near zero) while the INS's own clock still says one period; more than this and
/// the device time is not believed.
constexpr double kMaxDeviceLeadS = 0.1;

/// a - b in degrees, in (-180, 180].
double angle_diff_deg(double a, double b) {
  double d = std::fmod(a - b, 360.0);
  if (d > 180) d -= 360;
  if (d <= -180) d += 360;
  return d;
}

/// Each of heading, pitch and roll against `limit_deg` of change; the first beyond it fills `v`
/// (reason, field, value, step, limit) and returns true.
bool attitude_check(double heading_deg, double pitch_deg, double roll_deg, double heading0_deg, double pitch0_deg,
                    double roll0_deg, double limit_deg, InsVerdict& v) {
  const struct {
    const char* name;
    double now, before;
  } axes[] = {{"heading", heading_deg, heading0_deg}, {"pitch", pitch_deg, pitch0_deg}, {"roll", roll_deg, roll0_deg}};
  for (const auto& a : axes) {
    const double d = std::abs(angle_diff_deg(a.now, a.before));
    if (!(d <= limit_deg)) {
      v.reason = InsRefusal::kAttitudeStep;
      v.field = a.name, v.value = a.now, v.value_unit = "deg";
      v.measured = d, v.limit = limit_deg, v.unit = "deg";
      return true;
    }
  }
  return false;
}

}  // namespace

std::string describe(const InsVerdict& v) {
  char buf[256];
  switch (v.reason) {
    case InsRefusal::kNone:
      return "accepted";
    case InsRefusal::kSpeed:
      std::snprintf(buf, sizeof buf, "INS sample refused (speed): velocity %.3f m/s, at most %.3f m/s", v.value,
                    v.limit);
      break;
    case InsRefusal::kVelocityMismatch:
      std::snprintf(buf, sizeof buf,
                    "INS sample refused (velocity_mismatch): the position moved %.3f m away from the reported "
                    "velocity over %.2f s, at most %.3f m",
                    v.measured, v.dt_s, v.limit);
      break;
    default:
      std::snprintf(buf, sizeof buf,
                    "INS sample refused (%s): %s %.7g %s stepped %.4g %s in %.3f s from the accepted track, at most "
                    "%.4g %s",
                    ins_refusal_name(v.reason), v.field, v.value, v.value_unit, v.measured, v.unit, v.dt_s, v.limit,
                    v.unit);
      break;
  }
  return buf;
}

InsPlausibility::Kept InsPlausibility::make(const InsSample& s) {
  if (!have_origin_) {
    // A local level frame at the first sample: the checks compare metres over seconds, where the
    // curvature of the Earth is far below any limit.
    have_origin_ = true;
    lat0_deg_ = s.latitude_deg;
    lon0_deg_ = s.longitude_deg;
    alt0_m_ = s.altitude_m;
    const double sl = std::sin(lat0_deg_ * kPi / 180);
    const double w = 1 - kWgs84E2 * sl * sl;
    north_m_per_deg_ = kWgs84A_m * (1 - kWgs84E2) / (w * std::sqrt(w)) * kPi / 180;
    east_m_per_deg_ = kWgs84A_m / std::sqrt(w) * std::cos(lat0_deg_ * kPi / 180) * kPi / 180;
  }
  Kept k;
  k.t_s = s.t_s;
  k.device_s = s.gps_time_s;
  k.has_velocity = s.has_velocity;
  k.heading_deg = s.heading_deg;
  k.pitch_deg = s.pitch_deg;
  k.roll_deg = s.roll_deg;
  k.latitude_deg = s.latitude_deg;
  k.longitude_deg = s.longitude_deg;
  k.altitude_m = s.altitude_m;
  k.p_m = Eigen::Vector3d(angle_diff_deg(s.longitude_deg, lon0_deg_) * east_m_per_deg_,
                          (s.latitude_deg - lat0_deg_) * north_m_per_deg_, s.altitude_m - alt0_m_);
  if (s.has_velocity) k.v_mps = Eigen::Vector3d(s.ve_mps, s.vn_mps, s.vu_mps);
  return k;
}

double InsPlausibility::span_s(double t_s, double device_s, double t0_s, double device0_s) {
  const double host_s = t_s - t0_s;
  double dt = host_s;
  if (device_s > 0 && device0_s > 0) {
    const double device_dt_s = device_s - device0_s;
    if (device_dt_s > 0) dt = std::max(dt, std::min(device_dt_s, host_s + kMaxDeviceLeadS));
  }
  return std::max(dt, 0.0);
}

double InsPlausibility::deviation(const Kept& k, const Kept& ref) const {
  // Where `ref` with its own velocity says the INS is now: the steps allowed grow with time, this
  // does not (a step stays a step however long ago it began).
  const double dt = dt_between(k, ref);
  Eigen::Vector3d expected_m = ref.p_m;
  if (ref.has_velocity) expected_m += ref.v_mps * dt;
  double d = (k.p_m - expected_m).norm() / params_.position_noise_m;
  if (k.has_velocity && ref.has_velocity) d = std::max(d, (k.v_mps - ref.v_mps).norm() / params_.velocity_noise_mps);
  for (const double a : {angle_diff_deg(k.heading_deg, ref.heading_deg), angle_diff_deg(k.pitch_deg, ref.pitch_deg),
                         angle_diff_deg(k.roll_deg, ref.roll_deg)})
    d = std::max(d, std::abs(a) / params_.attitude_noise_deg);
  return d;
}

InsVerdict InsPlausibility::step_check(const Kept& k, const Kept& prev) const {
  const InsPlausibilityParams& p = params_;
  const double dt = dt_between(k, prev);
  InsVerdict v;
  v.dt_s = dt;
  // Position: no farther than the top speed carries it, plus the INS's rounding and jitter.
  const Eigen::Vector3d dp = k.p_m - prev.p_m;
  const double step_limit_m = p.max_speed_mps * dt + p.position_noise_m;
  if (!(dp.norm() <= step_limit_m)) {
    v.reason = InsRefusal::kPositionStep;
    v.measured = dp.norm();
    v.limit = step_limit_m;
    v.unit = "m";
    // Name the field that carries most of the step.
    int axis = 0;
    dp.cwiseAbs().maxCoeff(&axis);
    if (axis == 0) {
      v.field = "longitude", v.value = k.longitude_deg, v.value_unit = "deg";
    } else if (axis == 1) {
      v.field = "latitude", v.value = k.latitude_deg, v.value_unit = "deg";
    } else {
      v.field = "altitude", v.value = k.altitude_m, v.value_unit = "m";
    }
    return v;
  }
  if (k.has_velocity && prev.has_velocity) {
    const double dv = (k.v_mps - prev.v_mps).norm();
    const double dv_limit = p.max_acceleration_mps2 * dt + p.velocity_noise_mps;
    if (!(dv <= dv_limit)) {
      v.reason = InsRefusal::kAcceleration;
      v.field = "velocity", v.value = k.v_mps.norm(), v.value_unit = "m/s";
      v.measured = dv, v.limit = dv_limit, v.unit = "m/s";
      return v;
    }
  }
  attitude_check(k.heading_deg, k.pitch_deg, k.roll_deg, prev.heading_deg, prev.pitch_deg, prev.roll_deg,
                 p.max_angular_rate_dps * dt + p.attitude_noise_deg, v);
  return v;
}

InsPlausibility::Kept InsPlausibility::integrated(Kept k) const {
  if (!have_accepted_ || !k.has_velocity || !accepted_.has_velocity) return k;
  // On the INS's own clock where it has one: position and velocity are both of its timeline, and
  // the host's may run apart from it (samples delayed, a source slower than real time).
  double dt = dt_between(k, accepted_);
  if (k.device_s > 0 && accepted_.device_s > 0 && k.device_s - accepted_.device_s > 0 &&
      k.device_s - accepted_.device_s < 1.0)
    dt = k.device_s - accepted_.device_s;
  k.integral_m = accepted_.integral_m + 0.5 * (k.v_mps + accepted_.v_mps) * dt;
  return k;
}

InsVerdict InsPlausibility::window_check(const Kept& k) const {
  InsVerdict v;
  if (!(params_.consistency_window_s > 0) || count_ == 0) return v;
  // The oldest accepted sample inside the window: a reported position that moves otherwise than the
  // reported velocity says is a position (or velocity) the INS did not really have.
  const WindowEntry* old = nullptr;
  for (size_t i = 0; i < count_; ++i) {
    const WindowEntry& e = window_[(head_ + i) % kHistory];
    if (k.t_s - e.t_s <= params_.consistency_window_s) {
      old = &e;
      break;
    }
  }
  if (!old) return v;
  // Many steps each inside its limit (the noise allowance is per step) must not add up to a speed
  // or a turn rate above the limits: the same limits from every sample of the window, with one
  // allowance (a rate r above the limit R shows after noise / (r - R), whichever span that is).
  for (size_t i = 0; i < count_; ++i) {
    const WindowEntry& e = window_[(head_ + i) % kHistory];
    if (k.t_s - e.t_s > params_.consistency_window_s) continue;
    const double span = span_s(k.t_s, k.device_s, e.t_s, e.device_s);
    v.dt_s = span;
    const double moved_m = (k.p_m - e.p_m).norm();
    const double reach_m = params_.max_speed_mps * span + params_.position_noise_m;
    if (!(moved_m <= reach_m)) {
      v.reason = InsRefusal::kPositionStep;
      v.field = "position", v.value = moved_m, v.value_unit = "m";
      v.measured = moved_m, v.limit = reach_m, v.unit = "m";
      return v;
    }
    if (attitude_check(k.heading_deg, k.pitch_deg, k.roll_deg, e.heading_deg, e.pitch_deg, e.roll_deg,
                       params_.max_angular_rate_dps * span + params_.attitude_noise_deg, v))
      return v;
  }
  v.dt_s = k.t_s - old->t_s;
  if (!k.has_velocity || !(old->t_s > integral_since_s_)) return v;
  const double mismatch_m = ((k.p_m - old->p_m) - (k.integral_m - old->integral_m)).norm();
  if (!(mismatch_m <= params_.max_velocity_mismatch_m)) {
    v.reason = InsRefusal::kVelocityMismatch;
    v.field = "position", v.value = (k.p_m - old->p_m).norm(), v.value_unit = "m";
    v.measured = mismatch_m, v.limit = params_.max_velocity_mismatch_m, v.unit = "m";
    return v;
  }
  return InsVerdict{};
}

void InsPlausibility::push_accepted(const Kept& k) {
  // Without a velocity there is nothing to integrate: the mismatch is measured from here on.
  if (!k.has_velocity) integral_since_s_ = k.t_s;
  while (count_ > 0 && (count_ == kHistory || k.t_s - window_[head_].t_s > params_.consistency_window_s)) {
    head_ = (head_ + 1) % kHistory;
    --count_;
  }
  WindowEntry& e = window_[(head_ + count_) % kHistory];
  e.t_s = k.t_s;
  e.p_m = k.p_m;
  e.integral_m = k.integral_m;
  e.device_s = k.device_s;
  e.has_velocity = k.has_velocity;
  e.heading_deg = k.heading_deg, e.pitch_deg = k.pitch_deg, e.roll_deg = k.roll_deg;
  ++count_;
  accepted_ = k;
  have_accepted_ = true;
}

InsVerdict InsPlausibility::restart(Kept k) {
  chain_count_ = 0;
  count_ = 0;
  k.integral_m.setZero();
  push_accepted(k);
  InsVerdict v;
  v.restarted = true;
  return v;
}

InsVerdict InsPlausibility::check(const InsSample& s) {
  InsVerdict v;
  const Kept raw = make(s);
  const bool after_silence = have_seen_ && s.t_s - last_seen_s_ >= params_.restart_after_silence_s;
  if (!params_.enabled) {
    push_accepted(integrated(raw));
    return v;
  }
  // Physical limits first: such a sample belongs to no track, accepted or new.
  if (s.has_velocity) {
    const double speed = raw.v_mps.norm();
    if (!(speed <= params_.max_speed_mps)) {
      v.reason = InsRefusal::kSpeed;
      v.field = "velocity", v.value = speed, v.value_unit = "m/s";
      v.measured = speed, v.limit = params_.max_speed_mps, v.unit = "m/s";
      return v;
    }
  }
  // Silence ends with the first sample within the physical limits.
  have_seen_ = true;
  last_seen_s_ = s.t_s;
  if (!have_accepted_) {
    push_accepted(raw);
    return v;
  }
  const Kept k = integrated(raw);
  auto attitude_step_deg = [](const Kept& a, const Kept& b) {
    return std::max({std::abs(angle_diff_deg(a.heading_deg, b.heading_deg)),
                     std::abs(angle_diff_deg(a.pitch_deg, b.pitch_deg)),
                     std::abs(angle_diff_deg(a.roll_deg, b.roll_deg))});
  };
  auto open_chain = [&](const InsVerdict& why) {
    chain_count_ = 1;
    chain_start_s_ = k.t_s;
    chain_last_ = k;
    chain_attitude_step_deg_ = attitude_step_deg(k, accepted_);
    InsVerdict out = why;
    out.opened_chain = true;
    return out;
  };
  if (chain_count_ > 0) {
    // A sample may pass against both: the chain's last sample and the accepted track, when the
    // allowance from either has grown with the time since (a stalled line after a small spike, or a
    // step the old track's allowance has caught up with). It belongs to the one it is nearer to, in
    // units of the noise allowances: a spike's chain must not swallow the real track coming back,
    // and a persistent step must not slide back onto the old track because time has passed.
    const bool on_chain = step_check(k, chain_last_).accepted();
    InsVerdict back = step_check(k, accepted_);
    if (back.accepted()) back = window_check(k);
    if (back.accepted() && (!on_chain || deviation(k, accepted_) <= deviation(k, chain_last_))) {
      chain_count_ = 0;  // back on the accepted track: what was refused was a spike
      push_accepted(k);
      return back;
    }
    if (after_silence) return restart(k);
    // Consistent with the chain's last sample: the INS holds its new level; it stays refused until
    // the caller has the fixes confirm it, however long (its distance from the accepted track is
    // not a motion the machine made).
    if (on_chain) {
      ++chain_count_;
      chain_last_ = k;
      v = step_check(k, accepted_);
      if (v.accepted()) {
        v.field = "position", v.value = (k.p_m - accepted_.p_m).norm(), v.value_unit = "m";
        v.measured = v.value, v.unit = "m", v.dt_s = dt_between(k, accepted_);
      }
      v.reason = InsRefusal::kUnconfirmedStep;
      v.continued_chain = true;
      return v;
    }
    return open_chain(back);
  }
  v = step_check(k, accepted_);
  if (v.accepted()) v = window_check(k);
  if (!v.accepted()) return after_silence ? restart(k) : open_chain(v);
  push_accepted(k);
  return v;
}

void InsPlausibility::accept_chain() {
  if (chain_count_ == 0) return;
  chain_count_ = 0;
  // The step breaks the position/velocity relation across it: the window starts on the new level.
  count_ = 0;
  Kept k = chain_last_;
  k.integral_m.setZero();
  push_accepted(k);
}

}  // namespace rhpos::fusion
