#include "fusion/ins_smoother.hpp"

#include <algorithm>

namespace rhpos::fusion {

InsState InsPositionSmoother::smooth(const InsState& s, bool has_velocity) {
  const Eigen::Vector3d p_I = s.p_T_B_m + s.q_T_B * lever_B_m_;
  const double dt = s.t_s - t_s_;
  jump_T_m_.setZero();
  if (!(time_constant_s_ > 0)) return s;
  if (!has_velocity) {
    started_ = false;
    return s;
  }
  if (!started_ || !(dt > 0) || dt > max_gap_s_ || !p_T_I_m_.allFinite()) {
    started_ = true;
    t_s_ = s.t_s;
    p_T_I_m_ = p_I;
    v_T_mps_ = s.v_T_mps;
    return s;
  }
  // Trapezoid over the step, then a first-order pull towards the reported position.
  const Eigen::Vector3d predicted = p_T_I_m_ + 0.5 * (v_T_mps_ + s.v_T_mps) * dt;
  if (jump_m_ > 0 && (p_I - predicted).norm() > jump_m_) {
    jump_T_m_ = p_I - predicted;
    p_T_I_m_ = p_I;
    v_T_mps_ = s.v_T_mps;
    t_s_ = s.t_s;
    return s;
  }
  const double gain = std::min(1.0, dt / time_constant_s_);
  p_T_I_m_ = predicted + gain * (p_I - predicted);
  v_T_mps_ = s.v_T_mps;
  t_s_ = s.t_s;
  InsState out = s;
  out.p_T_B_m = p_T_I_m_ - s.q_T_B * lever_B_m_;
  return out;
}

}  // namespace rhpos::fusion
