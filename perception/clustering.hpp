#pragma once
/// DBSCAN (Ester et al. 1996) in the two forms extraction needs: along one scan line, where the
/// azimuth order bounds the neighbour search, and in 3-D over merged candidates with a voxel grid.
/// Labels: -1 noise, 0..k-1 cluster ids. Scratch buffers are the caller's, so nothing is allocated
/// once they have grown to the working size.

#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace rhpos::perception {

/// A point of one ring in the unit frame, with its horizontal range and unwrapped azimuth.
struct RingPoint {
  float x_m, y_m, z_m;
  float horizontal_m;  ///< sqrt(x^2 + y^2)
  float azimuth_rad;   ///< non-decreasing along the ring
  uint32_t index;      ///< index of the point in its revolution
};

/// DBSCAN along a ring whose points are in azimuth order. A point j can only be within eps of i
/// when horizontal_i * sin|az_j - az_i| <= eps (its distance to the vertical half-plane of j), so
/// the search stops there. Returns the number of clusters. `stack` and `reach` are scratch.
int dbscan_ring(std::span<const RingPoint> points, double eps_m, int min_points, std::vector<int32_t>& labels,
                std::vector<uint32_t>& stack, std::vector<float>& reach);

/// Members of each cluster, in index order: cluster c is members[offsets[c] .. offsets[c + 1]).
void group_by_label(std::span<const int32_t> labels, int clusters, std::vector<uint32_t>& offsets,
                    std::vector<uint32_t>& members);

struct GridScratch {
  std::vector<std::pair<uint64_t, uint32_t>> cells;  ///< (cell key, point index), sorted
  std::vector<uint32_t> stack;
  std::vector<uint32_t> neighbours;
};

/// DBSCAN in 3-D with a voxel grid of cell size eps. Returns the number of clusters.
int dbscan_3d(std::span<const Eigen::Vector3d> points, double eps_m, int min_points, std::vector<int32_t>& labels,
              GridScratch& scratch);

}  // namespace rhpos::perception
