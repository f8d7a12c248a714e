#pragma once
/// Sphere-target extraction on one frame (method.md steps 1-4 and the refinements).
/// `extract_target` is a pure function of its inputs; the workspace only holds reused buffers so a
/// steady stream of frames allocates nothing once the buffers have grown.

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

class ExtractionWorkspace {
 public:
  ExtractionWorkspace();
  ExtractionStats stats;

 private:
  friend struct Extractor;
  struct Arc {
    uint32_t begin = 0, count = 0;
    Eigen::Vector3d centroid_B = Eigen::Vector3d::Zero();
  };
  AxisHistogram hist_x_, hist_z_;
  std::vector<std::vector<RingPoint>> rings_;
  std::vector<int32_t> labels_;
  std::vector<uint32_t> stack_;
  std::vector<float> reach_;
  std::vector<uint32_t> offsets_, members_;
  std::vector<Eigen::Vector3d> arc_points_;
  std::vector<Eigen::Vector2d> arc_plane_;
  // Candidate points: survivors of the per-ring filter, body frame.
  std::vector<Eigen::Vector3d> cand_p_, cand_origin_;
  std::vector<double> cand_t_;
  std::vector<uint8_t> cand_unit_, cand_ring_;
  std::vector<Arc> arcs_;
  std::vector<uint32_t> subset_;
  std::vector<Eigen::Vector3d> subset_p_;
  std::vector<int32_t> labels3_;
  GridScratch grid_;
  std::vector<Eigen::Vector3d> gated_B_;  ///< every gated point, for the surroundings test
  std::vector<double> gated_t_;           ///< its time
  std::vector<uint8_t> gated_unit_, gated_ring_;
  std::vector<uint8_t> fit_ring_;
  /// Elevation of each (unit, ring) seen in the frame, radians; NaN when the ring has no point.
  std::array<std::array<float, 64>, kMaxUnits> ring_elevation_{};
  // Per-cluster fit scratch.
  std::vector<uint32_t> cluster_, inliers_, best_inliers_;
  std::vector<Eigen::Vector3d> fit_p_, fit_origin_;
  std::vector<double> fit_w_;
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
