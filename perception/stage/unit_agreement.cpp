#include "perception/stage/unit_agreement.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <Eigen/Cholesky>


namespace rhpos::perception {

namespace {

/// Chi-square of 3 degrees of freedom at 99.9 %, on a pair's mean difference over the window.
constexpr double kDisagreementChi2 = 16.27;
/// A pair's window needs this many comparisons before it says anything.
constexpr size_t kMinSamples = 4;
/// Disagreeing for this share of the window on end flags the unit moved.
constexpr double kHoldFraction = 0.5;

}  // namespace

UnitAgreement::UnitAgreement(const TargetParams& params, size_t units)
    : params_(params), status_(units), pairs_(units * units) {}

uint32_t UnitAgreement::moved_mask() const {
  uint32_t m = 0;
  for (size_t u = 0; u < status_.size() && u < 32; ++u)
    if (status_[u].moved) m |= 1u << u;
  return m;
}

bool UnitAgreement::check(const TargetFix& fix, std::span<const int> scan_units) {
  if (!params_.unit_check || !fix.valid) return false;
  const size_t units = status_.size();
  const int n = std::min<int>({fix.unit_count, kMaxUnits, static_cast<int>(scan_units.size())});
  const double floor_m = params_.unit_disagreement_floor_m;
  const double window_s = params_.unit_moved_after_s;
  for (UnitAgreementStatus& st : status_) st.compared_now = false;
  // This frame's pairs into their windows.
  for (int k = 0; k < n; ++k)
    for (int j = k + 1; j < n; ++j) {
      const UnitUsage& a = fix.units[static_cast<size_t>(k)];
      const UnitUsage& b = fix.units[static_cast<size_t>(j)];
      const int ua = scan_units[static_cast<size_t>(k)], ub = scan_units[static_cast<size_t>(j)];
      if (!a.centre_ok || !b.centre_ok || ua < 0 || ub < 0 || static_cast<size_t>(ua) >= units ||
          static_cast<size_t>(ub) >= units)
        continue;
      const bool swap = ua > ub;
      PairWindow& w = pair(static_cast<size_t>(swap ? ub : ua), static_cast<size_t>(swap ? ua : ub));
      Sample& smp = w.samples[w.next];
      w.next = (w.next + 1) % kWindowSamples;
      w.count = std::min(w.count + 1, kWindowSamples);
      smp.t_s = fix.t_s;
      smp.d_m = swap ? Eigen::Vector3d(b.centre_B_m - a.centre_B_m) : Eigen::Vector3d(a.centre_B_m - b.centre_B_m);
      smp.info = (a.centre_cov_B_m2 + b.centre_cov_B_m2).inverse();
      if (!smp.info.allFinite()) w.count = std::max<size_t>(w.count, 1) - 1;
      status_[static_cast<size_t>(ua)].compared_now = status_[static_cast<size_t>(ub)].compared_now = true;
    }
  // Each unit compared now, against every unit over the window (not one flagged before: it is
  // out of the frames).
  const uint32_t moved_before = moved_mask();
  bool flagged = false;
  for (size_t u = 0; u < units; ++u) {
    UnitAgreementStatus& st = status_[u];
    // A run of disagreement is broken by an agreeing window, or by none for a whole window.
    if (st.disagreeing && fix.t_s - st.last_disagreed_s > window_s) st.disagreeing = false;
    if (!st.compared_now || st.moved) continue;
    int compared = 0, disagreed = 0;
    double worst_m = 0, worst_sigmas = 0;
    for (size_t v = 0; v < units; ++v) {
      if (v == u || (v < 32 && (moved_before >> v) & 1u)) continue;
      const PairWindow& w = pair(std::min(u, v), std::max(u, v));
      Eigen::Matrix3d info = Eigen::Matrix3d::Zero();
      Eigen::Vector3d weighted = Eigen::Vector3d::Zero();
      size_t used = 0;
      for (size_t i = 0; i < w.count; ++i) {
        const Sample& smp = w.samples[i];
        if (fix.t_s - smp.t_s > window_s) continue;
        info += smp.info;
        weighted += smp.info * smp.d_m;
        ++used;
      }
      if (used < kMinSamples) continue;
      const Eigen::Vector3d mean = info.ldlt().solve(weighted);
      if (!mean.allFinite()) continue;
      const double d2 = mean.dot(info * mean);
      ++compared;
      if (d2 > kDisagreementChi2 && mean.norm() > floor_m) ++disagreed;
      if (mean.norm() > worst_m) {
        worst_m = mean.norm();
        worst_sigmas = std::sqrt(std::max(0.0, d2));
      }
    }
    if (compared == 0) continue;
    ++st.comparisons;
    st.disagreement_m = worst_m;
    st.disagreement_sigmas = worst_sigmas;
    if (disagreed < compared) {
      st.disagreeing = false;
      continue;
    }
    ++st.disagreements;
    if (!st.disagreeing) st.disagreeing_since_s = fix.t_s;
    st.disagreeing = true;
    st.last_disagreed_s = fix.t_s;
    if (fix.t_s - st.disagreeing_since_s >= kHoldFraction * window_s) {
      st.moved = true;
      flagged = true;
    }
  }
  return flagged;
}

}  // namespace rhpos::perception
