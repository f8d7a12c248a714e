#include "perception/range_gate.hpp"

#include <algorithm>
#include <cmath>

namespace rhpos::perception {

AxisHistogram::AxisHistogram(double half_span_m, double bin_m)
    : half_span_m_(half_span_m), bin_m_(bin_m), inv_bin_(1.0 / bin_m),
      counts_(static_cast<size_t>(std::ceil(2.0 * half_span_m / bin_m)), 0u),
      half_span_f_(static_cast<float>(half_span_m)), inv_bin_f_(static_cast<float>(1.0 / bin_m)),
      size_f_(static_cast<float>(counts_.size())) {}

void AxisHistogram::clear() { std::fill(counts_.begin(), counts_.end(), 0u); }

namespace {

// A surface is a peak that stands above the spread of the surfaces crossing its bins (a floor seen
// across the whole width): at least kPeakOverBackground times the mean of the bins around it.
constexpr long kBackgroundHalfBins = 25;
constexpr long kPeakHalfBins = 3;

uint32_t smoothed(const std::vector<uint32_t>& c, size_t i) {
  uint32_t s = c[i];
  if (i > 0) s += c[i - 1];
  if (i + 1 < c.size()) s += c[i + 1];
  return s;
}

/// Scans from the outermost bin toward `inner` and returns the position of the first strong peak,
/// refined to the count-weighted mean of its 5 bins.
double outermost_peak(const AxisHistogram& h, long inner, long outer, double peak_over_background,
                      uint32_t min_points, double none) {
  const auto& c = h.counts();
  const long n = static_cast<long>(c.size());
  const long step = outer > inner ? 1 : -1;
  auto at = [&](long i) { return i >= 0 && i < n ? smoothed(c, static_cast<size_t>(i)) : 0u; };
  auto background = [&](long i) {
    double sum = 0;
    int bins = 0;
    for (long k = i - kBackgroundHalfBins; k <= i + kBackgroundHalfBins; ++k) {
      if (k < 0 || k >= n || std::abs(k - i) <= kPeakHalfBins) continue;
      sum += c[static_cast<size_t>(k)];
      ++bins;
    }
    return bins ? 3.0 * sum / bins : 0.0;  // 3 bins per smoothed value
  };
  for (long i = outer - step; i != inner - step; i -= step) {
    const uint32_t v = at(i);
    if (v < min_points) continue;
    // Climb to the local maximum of this peak (inward).
    long peak = i;
    while (peak != inner && at(peak - step) > at(peak)) peak -= step;
    if (at(peak) < peak_over_background * background(peak)) {
      i = peak;  // part of a spread surface: keep scanning inward past it
      continue;
    }
    double sum = 0, weight = 0;
    for (long k = peak - 2; k <= peak + 2; ++k) {
      if (k < 0 || k >= n) continue;
      sum += h.centre_of(static_cast<size_t>(k)) * c[static_cast<size_t>(k)];
      weight += c[static_cast<size_t>(k)];
    }
    return weight > 0 ? sum / weight : h.centre_of(static_cast<size_t>(peak));
  }
  return none;
}

}  // namespace

void outermost_surfaces(const AxisHistogram& h, double min_offset_m, double peak_over_background,
                        uint32_t min_points, double& negative_side_m, double& positive_side_m) {
  const long n = static_cast<long>(h.counts().size());
  const long zero = static_cast<long>((h.half_span_m()) / h.bin_m());
  const long offset = static_cast<long>(std::ceil(min_offset_m / h.bin_m()));
  const long neg_inner = std::max(0L, zero - offset), pos_inner = std::min(n - 1, zero + offset);
  negative_side_m = outermost_peak(h, neg_inner, -1, peak_over_background, min_points,
                                   -std::numeric_limits<double>::infinity());
  positive_side_m = outermost_peak(h, pos_inner, n, peak_over_background, min_points,
                                   std::numeric_limits<double>::infinity());
}

}  // namespace rhpos::perception
