#pragma once
/// Method.md step 1: the range gate against walls, roof and floor. In "unit origin, tunnel axes"
/// (R_T_L applied, no translation) the side walls are the dominant constant-X surfaces and roof and
/// floor the dominant constant-Z ones; they are located from the cloud itself with a histogram.

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace rhpos::perception {

/// A histogram of one coordinate over [-half_span_m, half_span_m) with fixed bins.
class AxisHistogram {
 public:
  AxisHistogram(double half_span_m = 16.0, double bin_m = 0.02);
  void clear();
  void add(float value_m) {
    const float f = (value_m + half_span_f_) * inv_bin_f_;
    if (f >= 0.f && f < size_f_) ++counts_[static_cast<size_t>(f)];
  }
  double bin_m() const { return bin_m_; }
  double half_span_m() const { return half_span_m_; }
  const std::vector<uint32_t>& counts() const { return counts_; }
  double centre_of(size_t bin) const { return (static_cast<double>(bin) + 0.5) * bin_m_ - half_span_m_; }

 private:
  double half_span_m_, bin_m_, inv_bin_;
  std::vector<uint32_t> counts_;
  float half_span_f_, inv_bin_f_, size_f_;
};

/// The surfaces in unit-origin tunnel axes; a side without a clear surface is at +-infinity.
struct TunnelSurfaces {
  double left_x_m = -std::numeric_limits<double>::infinity();
  double right_x_m = std::numeric_limits<double>::infinity();
  double floor_z_m = -std::numeric_limits<double>::infinity();
  double roof_z_m = std::numeric_limits<double>::infinity();
};

/// The outermost strong peak on each side of zero: a surface that bounds the cloud. "Strong" is at
/// least `min_points` points in 3 bins and `peak_over_background` times the mean of the bins around
/// it (a wall stands out of the floor points spread across the width); the outermost rather than
/// the highest because the machine's own roof plate or a duct can outnumber a far wall, while
/// nothing lies beyond the wall. `min_offset_m` ignores the bins nearest the unit.
void outermost_surfaces(const AxisHistogram& h, double min_offset_m, double peak_over_background,
                        uint32_t min_points, double& negative_side_m, double& positive_side_m);

}  // namespace rhpos::perception
