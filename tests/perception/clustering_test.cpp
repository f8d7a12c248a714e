#include "perception/clustering.hpp"

#include <cmath>
#include <map>
#include <random>
#include <set>

#include <gtest/gtest.h>

#include "perception/range_gate.hpp"

namespace rhpos::perception {
namespace {

RingPoint ring_point(double range_m, double az_deg, uint32_t index) {
  const double az = az_deg * M_PI / 180.0;
  const auto x = static_cast<float>(range_m * std::sin(az)), y = static_cast<float>(range_m * std::cos(az));
  return {x, y, 0.f, std::hypot(x, y), static_cast<float>(az), index};
}

TEST(RingDbscan, SeparatesTwoArcsAndDropsIsolatedPoints) {
  std::vector<RingPoint> pts;
  uint32_t i = 0;
  for (int k = 0; k < 20; ++k) pts.push_back(ring_point(4.0, 10 + 0.2 * k, i++));  // arc 1, 1.4 cm steps
  pts.push_back(ring_point(2.0, 20.0, i++));                                      // isolated
  for (int k = 0; k < 15; ++k) pts.push_back(ring_point(6.0, 30 + 0.2 * k, i++));  // arc 2
  pts.push_back(ring_point(9.0, 50.0, i++));                                         // isolated
  std::vector<int32_t> labels;
  std::vector<uint32_t> stack;
  std::vector<float> reach;
  const int k = dbscan_ring(pts, 0.08, 3, labels, stack, reach);
  ASSERT_EQ(k, 2);
  std::set<int> first(labels.begin(), labels.begin() + 20), second(labels.begin() + 21, labels.begin() + 36);
  EXPECT_EQ(first.size(), 1u);
  EXPECT_EQ(second.size(), 1u);
  EXPECT_NE(*first.begin(), *second.begin());
  EXPECT_EQ(labels[20], -1);
  EXPECT_EQ(labels.back(), -1);
}

TEST(RingDbscan, TwoObjectsAtTheSameAzimuthButDifferentRangeStayApart) {
  std::vector<RingPoint> pts;
  uint32_t i = 0;
  for (int k = 0; k < 10; ++k) {
    pts.push_back(ring_point(3.0, 10 + 0.2 * k, i++));
    pts.push_back(ring_point(3.5, 10 + 0.2 * k, i++));  // dual-return style interleaving
  }
  std::vector<int32_t> labels;
  std::vector<uint32_t> stack;
  std::vector<float> reach;
  EXPECT_EQ(dbscan_ring(pts, 0.08, 3, labels, stack, reach), 2);
}

/// Connected components of core points by brute force, compared with the grid version.
TEST(GridDbscan, AgreesWithBruteForceOnCorePoints) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-2, 2);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 600; ++i) pts.emplace_back(u(rng), u(rng), 0.3 * u(rng));
  const double eps = 0.3;
  const int min_pts = 4;
  std::vector<int32_t> labels;
  GridScratch scratch;
  dbscan_3d(pts, eps, min_pts, labels, scratch);
  const size_t n = pts.size();
  std::vector<int> count(n, 0);
  for (size_t i = 0; i < n; ++i)
    for (size_t j = 0; j < n; ++j) count[i] += (pts[i] - pts[j]).norm() <= eps;
  std::vector<size_t> parent(n);
  for (size_t i = 0; i < n; ++i) parent[i] = i;
  auto find = [&](size_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (size_t i = 0; i < n; ++i)
    for (size_t j = 0; j < n; ++j)
      if (count[i] >= min_pts && count[j] >= min_pts && (pts[i] - pts[j]).norm() <= eps) parent[find(i)] = find(j);
  std::map<size_t, int> component_to_label;
  std::map<int, size_t> label_to_component;
  int cores = 0;
  for (size_t i = 0; i < n; ++i) {
    if (count[i] < min_pts) continue;
    ++cores;
    ASSERT_GE(labels[i], 0);
    const size_t comp = find(i);
    auto [a, ins_a] = component_to_label.emplace(comp, labels[i]);
    auto [b, ins_b] = label_to_component.emplace(labels[i], comp);
    EXPECT_EQ(a->second, labels[i]);
    EXPECT_EQ(b->second, comp);
  }
  EXPECT_GT(cores, 100);
  for (size_t i = 0; i < n; ++i) {
    if (count[i] >= min_pts) continue;
    bool near_core = false;
    for (size_t j = 0; j < n; ++j) near_core |= count[j] >= min_pts && (pts[i] - pts[j]).norm() <= eps;
    EXPECT_EQ(labels[i] >= 0, near_core) << i;
  }
}

TEST(RangeGate, OutermostSurfacesIgnoreStrongerInnerPeaks) {
  AxisHistogram h(16.0, 0.02);
  for (int i = 0; i < 400; ++i) h.add(-2.5f + 0.0001f * (i % 50));  // left wall
  for (int i = 0; i < 300; ++i) h.add(2.48f + 0.0001f * (i % 50));  // right wall
  for (int i = 0; i < 2000; ++i) h.add(0.9f);                       // the machine's own plate, stronger
  for (int i = 0; i < 500; ++i) h.add(-2.4f + 4.8f * static_cast<float>(i) / 500.f);  // floor spread
  h.add(-6.0f);  // a stray return beyond the wall
  double neg, pos;
  outermost_surfaces(h, 0.4, 4.0, 30, neg, pos);
  EXPECT_NEAR(neg, -2.49, 0.02);
  EXPECT_NEAR(pos, 2.49, 0.02);
  // A side with nothing strong stays open.
  AxisHistogram empty(16.0, 0.02);
  empty.add(1.0f);
  outermost_surfaces(empty, 0.4, 4.0, 30, neg, pos);
  EXPECT_TRUE(std::isinf(neg));
  EXPECT_TRUE(std::isinf(pos));
}

}  // namespace
}  // namespace rhpos::perception
