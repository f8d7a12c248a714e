#include "fusion/ins_track.hpp"

#include <algorithm>

namespace rhpos::fusion {

bool InsTrack::push(const InsState& s) {
  if (!samples_.empty() && !(s.t_s > samples_.back().t_s)) return false;
  samples_.push_back(s);
  while (samples_.size() > 2 && samples_.front().t_s < s.t_s - keep_s_) samples_.pop_front();
  return true;
}

std::optional<InsState> InsTrack::at(double t, double max_extrapolation_s) const {
  if (samples_.empty() || t < samples_.front().t_s) return std::nullopt;
  const InsState& last = samples_.back();
  if (t >= last.t_s) {
    if (t - last.t_s > max_extrapolation_s) return std::nullopt;
    InsState s = last;
    s.p_T_B_m += last.v_T_mps * (t - last.t_s);
    s.t_s = t;
    return s;
  }
  auto hi = std::upper_bound(samples_.begin(), samples_.end(), t,
                             [](double tt, const InsState& x) { return tt < x.t_s; });
  auto lo = std::prev(hi);
  const double u = (t - lo->t_s) / (hi->t_s - lo->t_s);
  InsState s;
  s.t_s = t;
  s.p_T_B_m = (1 - u) * lo->p_T_B_m + u * hi->p_T_B_m;
  s.v_T_mps = (1 - u) * lo->v_T_mps + u * hi->v_T_mps;
  s.q_T_B = lo->q_T_B.slerp(u, hi->q_T_B);
  return s;
}

}  // namespace rhpos::fusion
