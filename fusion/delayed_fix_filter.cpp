#include "fusion/delayed_fix_filter.hpp"

#include <algorithm>

#include <Eigen/Cholesky>

namespace rhpos::fusion {

DelayedFixFilter::DelayedFixFilter(const FilterParams& params) : params_(params), filter_(params) {
  // The history spans history_s of INS steps; sized for 400 Hz so steady state never allocates.
  const size_t steps = static_cast<size_t>(params.history_s * 400.0) + 16;
  nodes_.reserve(steps);
  fixes_.reserve(static_cast<size_t>(params.history_s * 40.0) + 16);
}

void DelayedFixFilter::reset() {
  filter_.reset();
  started_ = false;
  nodes_.clear();
  fixes_.clear();
}

void DelayedFixFilter::advance_to(double t_s) {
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

void DelayedFixFilter::prune() {
  const double oldest = t_now_s_ - params_.history_s;
  // Keep one node at or before the horizon so that a fix right at the horizon has a start.
  while (nodes_.size() > 2 && nodes_[1].t_s <= oldest) nodes_.pop_front();
  while (!fixes_.empty() && fixes_.front().t_s < nodes_.front().t_s) fixes_.pop_front();
}

PositionEskf DelayedFixFilter::at(double t_s) const {
  PositionEskf f(params_);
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

DelayedFixResult DelayedFixFilter::apply_fix(double t_fix, const Eigen::Vector3d& z, const Eigen::Matrix3d& R,
                                             double gate_chi2) {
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
  PositionEskf f(params_);
  f.set_state(node->x, node->P);
  double t = node->t_s;
  // Fixes kept after the start node but not after t_fix come first (same order as live).
  auto fix = std::upper_bound(fixes_.begin(), fixes_.end(), t,
                              [](double tt, const KeptFix& k) { return tt < k.t_s; });
  for (; fix != fixes_.end() && fix->t_s <= t_fix; ++fix) {
    f.predict(fix->t_s - t);
    t = fix->t_s;
    f.update(fix->z_m, fix->R_m2, 0.0);
  }
  f.predict(t_fix - t);
  t = t_fix;
  const FixUpdate u = f.update(z, R, gate_chi2);
  out.nis = u.nis;
  if (!u.accepted) {
    out.outcome = FixOutcome::kRejectedGate;
    return out;
  }
  out.outcome = FixOutcome::kAccepted;
  const auto inserted = fixes_.insert(fix, KeptFix{t_fix, z, R});
  fix = std::next(inserted);
  // Carry the correction forward through every later step, re-applying later fixes.
  for (auto n = std::next(node); n != nodes_.end(); ++n) {
    for (; fix != fixes_.end() && fix->t_s <= n->t_s; ++fix) {
      f.predict(fix->t_s - t);
      t = fix->t_s;
      f.update(fix->z_m, fix->R_m2, 0.0);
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

}  // namespace rhpos::fusion
