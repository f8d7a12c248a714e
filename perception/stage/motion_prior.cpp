#include "perception/stage/motion_prior.hpp"

namespace rhpos::perception {

BodyState MotionPrior::state() const {
  BodyState s;
  s.t_s = t_s;
  s.p_T_B_m = vector(p_T_B_m);
  s.q_T_B = Eigen::Quaterniond(q_T_B_wxyz[0], q_T_B_wxyz[1], q_T_B_wxyz[2], q_T_B_wxyz[3]);
  s.v_T_mps = vector(v_T_mps);
  return s;
}

void MotionPrior::set_state(const BodyState& s) {
  t_s = s.t_s;
  p_T_B_m = array(s.p_T_B_m);
  q_T_B_wxyz = {s.q_T_B.w(), s.q_T_B.x(), s.q_T_B.y(), s.q_T_B.z()};
  v_T_mps = array(s.v_T_mps);
}

BodyState MotionPrior::at(double t) const {
  const BodyState now = state();
  BodyState s = now;
  const double dt = t - now.t_s;
  s.t_s = t;
  s.p_T_B_m += now.v_T_mps * dt;
  const Eigen::Vector3d turn = angular_rate() * dt;
  const double angle = turn.norm();
  if (angle > 1e-12) s.q_T_B = (now.q_T_B * Eigen::Quaterniond(Eigen::AngleAxisd(angle, turn / angle))).normalized();
  return s;
}

}  // namespace rhpos::perception
