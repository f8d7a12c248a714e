#include "fusion/localizer/target_watch.hpp"

#include <algorithm>
#include <cmath>

namespace rhpos::fusion {

namespace {

double yaw_of(const Eigen::Quaterniond& q) {
  const Eigen::Vector3d y = q * Eigen::Vector3d::UnitY();  // the body's forward axis in T
  return std::atan2(y.x(), y.y());
}

}  // namespace

void TargetWatch::restart_anchors() {
  for (Watch& w : watches_) {
    w.fixes.clear();
    w.anchored = false;
    w.beyond_since_s = -1;
  }
}

void TargetWatch::on_ins(double t_s, const Eigen::Vector3d& p_T_B_m, const Eigen::Vector3d* v_T_mps,
                         const Eigen::Quaterniond& q_T_B) {
  if (!params_.enabled) return;
  ins_.push({t_s, p_T_B_m, v_T_mps ? *v_T_mps : Eigen::Vector3d::Zero(), v_T_mps != nullptr, yaw_of(q_T_B)});
  while (ins_.count > 2 && ins_[1].t_s <= t_s - params_.standstill_window_s) ins_.pop();
  // The window's mean velocity, and its heading from the first quarter's mean to the last's:
  // vibration while cutting (millimetres and hundredths of a degree at 10-20 Hz) and the INS's own
  // noise average out; a crawler's motion does not. The INS position is reported to about a
  // centimetre, its velocity to a millimetre per second: the velocity tells standing apart. Without
  // a velocity (NMEA's GGA, whose position has a tenth of a millimetre) the quarters' positions do.
  const InsPoint& first = ins_.front();
  const bool spans = t_s - first.t_s >= 0.9 * params_.standstill_window_s;
  bool still = false;
  if (spans) {
    const double quarter_s = 0.25 * (t_s - first.t_s);
    Eigen::Vector3d v = Eigen::Vector3d::Zero(), p0 = Eigen::Vector3d::Zero(), p1 = Eigen::Vector3d::Zero();
    double y0 = 0, y1 = 0, t0 = 0, t1 = 0;
    int n0 = 0, n1 = 0;
    bool velocity = true;
    for (size_t i = 0; i < ins_.count; ++i) {
      const InsPoint& q = ins_[i];
      v += q.v_mps;
      velocity = velocity && q.has_velocity;
      const double dy = std::remainder(q.yaw_rad - first.yaw_rad, 2 * M_PI);
      if (q.t_s <= first.t_s + quarter_s) {
        y0 += dy;
        p0 += q.p_m;
        t0 += q.t_s;
        ++n0;
      } else if (q.t_s >= t_s - quarter_s) {
        y1 += dy;
        p1 += q.p_m;
        t1 += q.t_s;
        ++n1;
      }
    }
    if (n0 > 0 && n1 > 0) {
      const double dt = t1 / n1 - t0 / n0;
      const double speed = velocity ? (v / static_cast<double>(ins_.count)).norm()
                                    : dt > 0 ? (p1 / n1 - p0 / n0).norm() / dt : 1e9;
      still = speed < params_.standstill_mps && std::abs(y1 / n1 - y0 / n0) * 180 / M_PI < params_.standstill_deg;
    }
  }
  if (still && !standing_) {
    standing_ = true;
    standing_since_s_ = first.t_s;
  } else if (!still && standing_) {
    standing_ = false;
    restart_anchors();  // the body moved: what the fixes saw no longer applies
  }
}

bool TargetWatch::median(const Ring<Fix, 64>& fixes, double t_s, Eigen::Vector3d& out, Eigen::Vector3d& var_m2,
                         double& spread_m, double& fix_std_m) const {
  std::array<double, 64> axis[3];
  size_t n = 0;
  Eigen::Vector3d var_sum = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < fixes.count; ++i) {
    const Fix& f = fixes[i];
    if (f.t_s <= t_s - params_.window_s || f.t_s > t_s) continue;
    for (int a = 0; a < 3; ++a) axis[a][n] = f.p_m[a];
    var_sum += f.var_m2;
    ++n;
  }
  if (static_cast<int>(n) < params_.min_fixes) return false;
  const double count = static_cast<double>(n);
  var_m2 = (M_PI / 2) * var_sum / count / count;
  fix_std_m = std::sqrt(var_sum.sum() / (3 * count));
  spread_m = 0;
  for (int a = 0; a < 3; ++a) {
    double* v = axis[a].data();
    std::sort(v, v + n);
    out[a] = v[n / 2];
    // The spread of the middle half, as a robust scale.
    spread_m = std::max(spread_m, v[(3 * n) / 4] - v[n / 4]);
  }
  return true;
}

void TargetWatch::on_fix(double t_s, size_t index, const Eigen::Vector3d& p_T_B_m, const Eigen::Vector3d& std_m) {
  if (!params_.enabled || index >= watches_.size() || !standing_) return;
  if (t_s < standing_since_s_ + params_.settle_s) return;
  Watch& w = watches_[index];
  w.fixes.push({t_s, p_T_B_m, std_m.cwiseAbs2()});
  while (w.fixes.count > 0 && w.fixes.front().t_s < t_s - params_.window_s) w.fixes.pop();
  Eigen::Vector3d m, var;
  double spread = 0, fix_std = 0;
  if (!median(w.fixes, t_s, m, var, spread, fix_std)) return;
  if (!w.anchored) {
    // The fixes agree the body stands: this is where they put it.
    if (spread < std::max(0.5 * params_.threshold_m, 2 * 1.35 * fix_std)) {
      w.anchored = true;
      w.anchor_m = m;
      w.anchor_var_m2 = var;
    }
    return;
  }
  const Eigen::Vector3d d = m - w.anchor_m;
  const double shift = d.norm();
  const double chi2 = (d.array().square() / (var + w.anchor_var_m2).array().max(1e-12)).sum();
  constexpr double kChi2_3dof_p001 = 16.27;
  if (shift <= params_.threshold_m || chi2 <= kChi2_3dof_p001) {
    w.beyond_since_s = -1;
    return;
  }
  if (w.beyond_since_s < 0) w.beyond_since_s = t_s;
  const uint32_t bit = 1u << index;  // index < kMaxWatched = 32 (watches_ is no larger)
  if (t_s - w.beyond_since_s >= params_.confirm_s && !(mask_ & bit)) {
    mask_ |= bit;
    ++flags_;
    last_shift_m_ = shift;
  }
}

void TargetWatch::acknowledge() {
  mask_ = 0;
  restart_anchors();
}

}  // namespace rhpos::fusion
