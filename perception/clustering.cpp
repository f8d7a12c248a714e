#include "perception/clustering.hpp"

#include <algorithm>
#include <cmath>

namespace rhpos::perception {
namespace {

constexpr float kHalfPi = 1.5707963f;

/// Calls f(j) for every j != i of the ring within eps of point i; `reach[i]` is the largest azimuth
/// difference at which a point can still be within eps of i (asin(eps / horizontal_i)).
template <class F>
void for_ring_neighbours(std::span<const RingPoint> pts, const std::vector<float>& reach, size_t i, float eps, F&& f) {
  const RingPoint& a = pts[i];
  const float eps2 = eps * eps, az_lo = a.azimuth_rad - reach[i], az_hi = a.azimuth_rad + reach[i];
  auto near = [&](size_t j) {
    const RingPoint& b = pts[j];
    const float dx = a.x_m - b.x_m, dy = a.y_m - b.y_m, dz = a.z_m - b.z_m;
    return dx * dx + dy * dy + dz * dz <= eps2;
  };
  for (size_t j = i + 1; j < pts.size() && pts[j].azimuth_rad <= az_hi; ++j)
    if (near(j) && !f(j)) return;
  for (size_t j = i; j-- > 0 && pts[j].azimuth_rad >= az_lo;)
    if (near(j) && !f(j)) return;
}

}  // namespace

int dbscan_ring(std::span<const RingPoint> points, double eps_m, int min_points, std::vector<int32_t>& labels,
                std::vector<uint32_t>& stack, std::vector<float>& reach) {
  const size_t n = points.size();
  const auto eps = static_cast<float>(eps_m);
  labels.assign(n, -2);  // -2 unvisited
  reach.resize(n);
  for (size_t i = 0; i < n; ++i)
    reach[i] = points[i].horizontal_m > eps ? std::asin(eps / points[i].horizontal_m) : kHalfPi;
  int clusters = 0;
  auto is_core = [&](size_t i) {
    int count = 1;
    for_ring_neighbours(points, reach, i, eps, [&](size_t) { return ++count < min_points; });
    return count >= min_points;
  };
  for (size_t i = 0; i < n; ++i) {
    if (labels[i] != -2) continue;
    if (!is_core(i)) {
      labels[i] = -1;
      continue;
    }
    const int id = clusters++;
    labels[i] = id;
    stack.clear();
    stack.push_back(static_cast<uint32_t>(i));
    while (!stack.empty()) {
      const size_t k = stack.back();
      stack.pop_back();
      for_ring_neighbours(points, reach, k, eps, [&](size_t j) {
        if (labels[j] >= 0) return true;
        const bool was_unvisited = labels[j] == -2;
        labels[j] = id;  // noise becomes a border point
        if (was_unvisited && is_core(j)) stack.push_back(static_cast<uint32_t>(j));
        return true;
      });
    }
  }
  return clusters;
}

void group_by_label(std::span<const int32_t> labels, int clusters, std::vector<uint32_t>& offsets,
                    std::vector<uint32_t>& members) {
  offsets.assign(static_cast<size_t>(clusters) + 1, 0u);
  for (int32_t l : labels)
    if (l >= 0) ++offsets[static_cast<size_t>(l) + 1];
  for (size_t c = 1; c < offsets.size(); ++c) offsets[c] += offsets[c - 1];
  members.resize(offsets.back());
  // Fill in label order, stable in index order; offsets[c] walks up to offsets[c + 1] and is restored.
  for (size_t i = 0; i < labels.size(); ++i)
    if (labels[i] >= 0) members[offsets[static_cast<size_t>(labels[i])]++] = static_cast<uint32_t>(i);
  for (size_t c = offsets.size() - 1; c > 0; --c) offsets[c] = offsets[c - 1];
  offsets[0] = 0;
}

namespace {

constexpr int64_t kCellBias = 1 << 20;

uint64_t cell_key(int64_t x, int64_t y, int64_t z) {
  return (static_cast<uint64_t>(x + kCellBias) << 42) | (static_cast<uint64_t>(y + kCellBias) << 21) |
         static_cast<uint64_t>(z + kCellBias);
}

}  // namespace

int dbscan_3d(std::span<const Eigen::Vector3d> points, double eps_m, int min_points, std::vector<int32_t>& labels,
              GridScratch& s) {
  const size_t n = points.size();
  labels.assign(n, -2);
  const double inv = 1.0 / eps_m;
  s.cells.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const auto& p = points[i];
    s.cells[i] = {cell_key(static_cast<int64_t>(std::floor(p.x() * inv)), static_cast<int64_t>(std::floor(p.y() * inv)),
                           static_cast<int64_t>(std::floor(p.z() * inv))),
                  static_cast<uint32_t>(i)};
  }
  std::sort(s.cells.begin(), s.cells.end());
  const double eps2 = eps_m * eps_m;
  // Cells differing only in z are adjacent keys: one range per (dx, dy) column.
  auto neighbours = [&](size_t i) {
    s.neighbours.clear();
    const auto& p = points[i];
    const auto cx = static_cast<int64_t>(std::floor(p.x() * inv)), cy = static_cast<int64_t>(std::floor(p.y() * inv)),
               cz = static_cast<int64_t>(std::floor(p.z() * inv));
    for (int64_t dx = -1; dx <= 1; ++dx)
      for (int64_t dy = -1; dy <= 1; ++dy) {
        const uint64_t lo = cell_key(cx + dx, cy + dy, cz - 1), hi = cell_key(cx + dx, cy + dy, cz + 1);
        auto it = std::lower_bound(s.cells.begin(), s.cells.end(), std::make_pair(lo, uint32_t{0}));
        for (; it != s.cells.end() && it->first <= hi; ++it)
          if (it->second != i && (points[it->second] - p).squaredNorm() <= eps2) s.neighbours.push_back(it->second);
      }
  };
  int clusters = 0;
  for (size_t i = 0; i < n; ++i) {
    if (labels[i] != -2) continue;
    neighbours(i);
    if (static_cast<int>(s.neighbours.size()) + 1 < min_points) {
      labels[i] = -1;
      continue;
    }
    const int id = clusters++;
    labels[i] = id;
    s.stack.assign(s.neighbours.begin(), s.neighbours.end());
    for (uint32_t j : s.stack) labels[j] = labels[j] == -2 ? -3 : labels[j];  // -3 queued
    while (!s.stack.empty()) {
      const uint32_t k = s.stack.back();
      s.stack.pop_back();
      if (labels[k] >= 0) continue;
      const bool expand = labels[k] == -3;
      labels[k] = id;
      if (!expand) continue;
      neighbours(k);
      if (static_cast<int>(s.neighbours.size()) + 1 < min_points) continue;
      for (uint32_t j : s.neighbours) {
        if (labels[j] == -2) {
          labels[j] = -3;
          s.stack.push_back(j);
        } else if (labels[j] == -1) {
          labels[j] = id;
        }
      }
    }
  }
  return clusters;
}

}  // namespace rhpos::perception
