#pragma once
/// Sphere-target extraction on one frame (method.md steps 1-4 and the refinements).
/// `extract_target` is a pure function of its inputs; the workspace only holds reused buffers so a
/// steady stream of frames allocates nothing once the buffers have grown.

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "perception/clustering.hpp"
#include "perception/range_gate.hpp"
#include "perception/target_fix.hpp"
#include "perception/target_params.hpp"

namespace rhpos::perception {

/// Counters of one extraction, for diagnostics and the benchmark.
struct ExtractionStats {
  int input_points = 0;
  int gated_points = 0;    ///< after the range gate (and the body mask in refined mode)
  int ring_arcs = 0;       ///< ring clusters that passed the curvature filter
  int candidate_points = 0;
  int clusters = 0;
  std::array<TunnelSurfaces, kMaxUnits> surfaces{};
};

/// The buffers extract_target's stages hand each other, sized up front for a three-unit frame.
/// Only `stats` is meant for the caller: the rest is scratch, overwritten by the next frame.
struct ExtractionWorkspace {
  ExtractionWorkspace();

  ExtractionStats stats;

  /// A ring arc with the target's curvature; its points are candidates [begin, begin + count).
  struct Arc {
    uint32_t begin = 0, count = 0;
    Eigen::Vector3d centroid_B = Eigen::Vector3d::Zero();
  };
  /// The flat candidate buffer: points of the ring arcs, body frame (at the frame time when
  /// motion-compensated), with the origin of the unit that saw each.
  struct Candidates {
    std::vector<Eigen::Vector3d> p_B, origin_B;
    std::vector<double> t_s;
    std::vector<uint8_t> unit, ring;
    std::vector<Arc> arcs;
  };
  /// Every gated point, body frame at its own time (refined mode: the surroundings test, the harvest).
  struct GatedPoints {
    std::vector<Eigen::Vector3d> p_B;
    std::vector<double> t_s;
    std::vector<uint8_t> unit, ring;
  };
  /// Steps 1-2 of one unit: the wall histograms, the points by ring and the ring DBSCAN.
  struct RingScratch {
    AxisHistogram hist_x{16.0, 0.02}, hist_z{16.0, 0.02};  ///< unit-origin tunnel X and Z
    std::vector<std::vector<RingPoint>> rings;
    std::vector<int32_t> labels;
    std::vector<uint32_t> stack;
    std::vector<float> reach;
    std::vector<uint32_t> offsets, members;
    std::vector<uint32_t> arc_point_index;  ///< the arc's points, as indices into the revolution
    std::vector<Eigen::Vector3d> arc_points;
    std::vector<Eigen::Vector2d> arc_plane;
  };
  /// Step 4: the 3-D DBSCAN over a subset of the candidates and the clusters' candidate indices.
  struct ClusterScratch {
    std::vector<uint32_t> subset;
    std::vector<Eigen::Vector3d> subset_p_B;
    std::vector<int32_t> labels;
    GridScratch grid;
    std::vector<uint32_t> offsets, members;
    std::vector<uint32_t> cluster, inliers, best_inliers;
  };
  /// The points of the fit being made; the final fit adds their weights and rings.
  struct FitPoints {
    std::vector<Eigen::Vector3d> p_B, origin_B;
    std::vector<double> weight;
    std::vector<uint8_t> ring;
  };

  /// Each unit's own sphere (rig health): its returns near the fix's sphere.
  struct UnitScratch {
    std::vector<Eigen::Vector3d> near, own;
    std::vector<uint8_t> near_ring;
  };

  Candidates candidates;
  GatedPoints gated;
  UnitScratch unit_scratch;
  /// Elevation of each (unit, ring) seen in the frame, radians; NaN when the ring has no point.
  std::array<std::array<float, 64>, kMaxUnits> ring_elevation_rad{};
  RingScratch ring_scratch;
  ClusterScratch cluster_scratch;
  FitPoints fit;
};

/// Finds the target in one frame. Mode and tunables come from `params`; `target.radius_m` is the
/// sphere's radius. On no fix, `out.valid` is false and `out.reason`/`out.detail` say why.
void extract_target(const TargetFrame& frame, const TargetModel& target, const TargetParams& params,
                    ExtractionWorkspace& workspace, TargetFix& out);

inline TargetFix extract_target(const TargetFrame& frame, const TargetModel& target, const TargetParams& params,
                                ExtractionWorkspace& workspace) {
  TargetFix fix;
  extract_target(frame, target, params, workspace, fix);
  return fix;
}

}  // namespace rhpos::perception
