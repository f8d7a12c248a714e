#pragma once
/// The error level estimated online from the fixes' innovations: the configured process noise and
/// fix covariance are a prior, scaled up when the normalised innovations are persistently larger
/// than their degrees of freedom say (the INS drifts faster, or the fixes scatter more, than
/// configured) and down, to a floor, when they are persistently smaller. Without it an INS five
/// times worse than configured locks the filter out of its own fixes, and fixes worse than their
/// covariance make a std that is too small; with it the std is what the innovations show.
///
/// Covariance matching on an exponentially weighted mean of NIS / dof; each NIS is capped, so one
/// look-alike or a burst of bad fixes moves the scale by a bounded step only.

#include <algorithm>
#include <cmath>

namespace rhpos::fusion {

class NoiseAdapter {
 public:
  NoiseAdapter() = default;
  /// `min_scale` .. `max_scale`: bounds of the variance scale (1 is the configured noise).
  NoiseAdapter(bool enabled, double min_scale, double max_scale)
      : enabled_(enabled), min_(std::min(min_scale, 1.0)), max_(std::max(max_scale, 1.0)) {}

  /// One fix's NIS (accepted or refused) with its degrees of freedom; returns the new scale.
  double add(double nis, int dof) {
    if (!enabled_ || !(nis >= 0) || dof <= 0) return scale_;
    const double ratio = std::min(nis, kNisCapPerDof * dof) / dof;
    mean_ratio_ = (1.0 - kWeight) * mean_ratio_ + kWeight * ratio;  // starts at the prior's 1
    ++count_;
    if (count_ < kWarmUp) return scale_;
    if (mean_ratio_ > kHigh) {
      scale_ = std::min(max_, scale_ * std::min(mean_ratio_, kMaxStep));
    } else if (mean_ratio_ < kLow) {
      scale_ = std::max(min_, scale_ * kRelax);
    } else if (mean_ratio_ < kBackToPrior && scale_ > 1.0) {
      scale_ = std::max(1.0, scale_ * kRelax);  // the evidence is gone: back towards the prior
    } else if (mean_ratio_ > 1.0 / kBackToPrior && scale_ < 1.0) {
      scale_ = std::min(1.0, scale_ / kRelax);
    }
    return scale_;
  }
  double scale() const { return scale_; }
  double mean_nis_ratio() const { return mean_ratio_; }

 private:
  static constexpr double kWeight = 0.05;       ///< about the last forty fixes (four seconds)
  static constexpr int kWarmUp = 20;
  static constexpr double kNisCapPerDof = 10.0;
  // The weighted mean of a consistent filter's NIS / dof wanders by about 0.15 around 1: the scale
  // leaves the prior only on evidence well outside that, and relaxes back when it is gone.
  static constexpr double kHigh = 1.5, kLow = 0.45, kBackToPrior = 1.1;
  static constexpr double kMaxStep = 1.2;       ///< variance factor per fix at most
  static constexpr double kRelax = 0.99;        ///< per fix
  bool enabled_ = false;
  double min_ = 1.0, max_ = 1.0;
  double scale_ = 1.0;
  double mean_ratio_ = 1.0;
  long count_ = 0;
};

}  // namespace rhpos::fusion
