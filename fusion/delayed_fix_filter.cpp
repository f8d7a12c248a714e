#include "fusion/delayed_fix_filter.hpp"

#include <algorithm>

#include <Eigen/Cholesky>

namespace rhpos::fusion {

namespace {

/// The 12-state model takes position fixes only (H_position = I).
FixUpdate update_with(PositionEskf& f, const Eigen::Vector3d& z, const Eigen::Matrix3d& R, double gate_chi2,
                      const Eigen::Matrix3d&, const Eigen::Matrix3d&) {
  return f.update(z, R, gate_chi2);
}

FixUpdate update_with(InsErrorEskf& f, const Eigen::Vector3d& z, const Eigen::Matrix3d& R, double gate_chi2,
                      const Eigen::Matrix3d& H_position, const Eigen::Matrix3d& H_attitude) {
  return f.update(z, R, gate_chi2, H_position, H_attitude);
}

}  // namespace

template <class Eskf>
BasicDelayedFixFilter<Eskf>::BasicDelayedFixFilter(const FilterParams& params) : params_(params), filter_(params) {
  // The history spans history_s of INS steps; sized for 400 Hz so steady state never allocates.
  const size_t steps = static_cast<size_t>(params.history_s * 400.0) + 16;
  nodes_.reserve(steps);
  fixes_.reserve(static_cast<size_t>(params.history_s * 40.0) + 16);
}

template <class Eskf>
Eskf BasicDelayedFixFilter<Eskf>::make_filter() const {
  Eskf f(params_);
  f.set_noise_scale(noise_scale_);
  return f;
}

template <class Eskf>
void BasicDelayedFixFilter<Eskf>::set_noise_scale(double scale) {
  noise_scale_ = scale;
  filter_.set_noise_scale(scale);
}

template <class Eskf>
DelayedFixResult BasicDelayedFixFilter<Eskf>::reanchor(double t_fix, const Eigen::Vector3d& z,
                                                       const Eigen::Matrix3d& R, const Eigen::Matrix3d& spread,
                                                       double over_s, const Eigen::Vector3d& los) {
  DelayedFixResult out;
  if (!started_ || nodes_.empty() || t_fix < nodes_.front().t_s || t_fix > t_now_s_ + 1e-9) return out;
  // Widen the position and velocity blocks of every kept state from t_fix on, then take the fix.
  auto node = std::upper_bound(nodes_.begin(), nodes_.end(), t_fix,
                               [](double t, const Node& n) { return t < n.t_s; });
  --node;
  const double dt = std::max(over_s, 0.1);
  for (auto n = node; n != nodes_.end(); ++n) {
    n->P.template block<3, 3>(0, 0) += spread;
    n->P.template block<3, 3>(3, 3) += spread / (dt * dt);
  }
  return apply(t_fix, z, R, 0.0, Eigen::Matrix3d::Identity(), -InsErrorEskf::skew(los));
}

template <class Eskf>
void BasicDelayedFixFilter<Eskf>::reapply(Eskf& f, const KeptFix& k) const {
  if (!k.widen) {
    update_with(f, k.z_m, k.R_m2, 0.0, k.H_position, k.H_attitude);
    return;
  }
  StateMatrix P = f.P();
  P.template block<3, 3>(0, 0) += k.R_m2;
  f.set_state(f.x(), P);
}

template <class Eskf>
void BasicDelayedFixFilter<Eskf>::widen_position(const Eigen::Matrix3d& add) {
  if (!started_) return;
  KeptFix k{t_now_s_, Eigen::Vector3d::Zero(), add, Eigen::Matrix3d::Zero(), Eigen::Matrix3d::Zero(), true};
  reapply(filter_, k);
  // After every kept entry of this time, so a fix at the same instant sees the widened state.
  auto at = std::upper_bound(fixes_.begin(), fixes_.end(), t_now_s_,
                             [](double t, const KeptFix& f) { return t < f.t_s; });
  fixes_.insert(at, k);
  if (!nodes_.empty() && nodes_.back().t_s >= t_now_s_) nodes_.back().P = filter_.P();
}

template <class Eskf>
void BasicDelayedFixFilter<Eskf>::reset() {
  filter_.reset();
  filter_.set_noise_scale(noise_scale_);
  started_ = false;
  nodes_.clear();
  fixes_.clear();
}

template <class Eskf>
void BasicDelayedFixFilter<Eskf>::advance_to(double t_s) {
  if (!started_) {
    started_ = true;
    t_now_s_ = t_s;
    nodes_.push_back({t_s, filter_.x(), filter_.P()});
    return;
  }
  if (!(t_s > t_now_s_)) return;
  filter_.predict(t_s - t_now_s_);
  t_now_s_ = t_s;
  nodes_.push_back({t_s, filter_.x(), filter_.P()});
  prune();
}

template <class Eskf>
void BasicDelayedFixFilter<Eskf>::prune() {
  const double oldest = t_now_s_ - params_.history_s;
  // Keep one node at or before the horizon so that a fix right at the horizon has a start.
  while (nodes_.size() > 2 && nodes_[1].t_s <= oldest) nodes_.pop_front();
  while (!fixes_.empty() && fixes_.front().t_s < nodes_.front().t_s) fixes_.pop_front();
}

template <class Eskf>
Eskf BasicDelayedFixFilter<Eskf>::at(double t_s) const {
  Eskf f = make_filter();
  auto it = std::upper_bound(nodes_.begin(), nodes_.end(), t_s, [](double t, const Node& n) { return t < n.t_s; });
  if (it == nodes_.begin()) {
    f.set_state(nodes_.front().x, nodes_.front().P);
    return f;
  }
  --it;
  f.set_state(it->x, it->P);
  f.predict(t_s - it->t_s);
  return f;
}

template <class Eskf>
DelayedFixResult BasicDelayedFixFilter<Eskf>::apply_fix(double t_fix, const Eigen::Vector3d& z,
                                                        const Eigen::Matrix3d& R, double gate_chi2,
                                                        const Eigen::Vector3d& los) {
  return apply(t_fix, z, R, gate_chi2, Eigen::Matrix3d::Identity(), -InsErrorEskf::skew(los));
}

template <class Eskf>
DelayedFixResult BasicDelayedFixFilter<Eskf>::apply(double t_fix, const Eigen::Vector3d& z, const Eigen::Matrix3d& R,
                                                    double gate_chi2, const Eigen::Matrix3d& Hp,
                                                    const Eigen::Matrix3d& Ha) {
  DelayedFixResult out;
  if (!started_ || nodes_.empty() || t_fix < nodes_.front().t_s) {
    out.outcome = FixOutcome::kTooOld;
    return out;
  }
  if (t_fix > t_now_s_ + 1e-9) {
    out.outcome = FixOutcome::kInFuture;
    return out;
  }
  if (!R.allFinite() || !z.allFinite() || R.llt().info() != Eigen::Success) {
    out.outcome = FixOutcome::kBadCovariance;
    return out;
  }
  // Start from the last kept state at or before t_fix (it already includes the fixes before it).
  auto node = std::upper_bound(nodes_.begin(), nodes_.end(), t_fix,
                               [](double t, const Node& n) { return t < n.t_s; });
  --node;
  Eskf f = make_filter();
  f.set_state(node->x, node->P);
  double t = node->t_s;
  // Fixes kept after the start node but not after t_fix come first (same order as live).
  auto fix = std::upper_bound(fixes_.begin(), fixes_.end(), t,
                              [](double tt, const KeptFix& k) { return tt < k.t_s; });
  for (; fix != fixes_.end() && fix->t_s <= t_fix; ++fix) {
    f.predict(fix->t_s - t);
    t = fix->t_s;
    reapply(f, *fix);
  }
  f.predict(t_fix - t);
  t = t_fix;
  const FixUpdate u = update_with(f, z, R, gate_chi2, Hp, Ha);
  out.nis = u.nis;
  if (!u.accepted) {
    out.outcome = FixOutcome::kRejectedGate;
    return out;
  }
  out.outcome = FixOutcome::kAccepted;
  const auto inserted = fixes_.insert(fix, KeptFix{t_fix, z, R, Hp, Ha, false});
  fix = std::next(inserted);
  // Carry the correction forward through every later step, re-applying later fixes.
  for (auto n = std::next(node); n != nodes_.end(); ++n) {
    for (; fix != fixes_.end() && fix->t_s <= n->t_s; ++fix) {
      f.predict(fix->t_s - t);
      t = fix->t_s;
      reapply(f, *fix);
    }
    f.predict(n->t_s - t);
    t = n->t_s;
    n->x = f.x();
    n->P = f.P();
  }
  // A fix exactly at the newest step time leaves t == t_now; otherwise t is the last node.
  filter_.set_state(f.x(), f.P());
  return out;
}

template class BasicDelayedFixFilter<PositionEskf>;
template class BasicDelayedFixFilter<InsErrorEskf>;

}  // namespace rhpos::fusion
