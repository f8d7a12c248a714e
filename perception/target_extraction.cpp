#include "perception/target_extraction.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <span>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include "perception/sphere_fit.hpp"

namespace rhpos::perception {

const char* to_string(FixMethod m) {
  switch (m) {
    case FixMethod::kNone: return "none";
    case FixMethod::kPaperAlgebraic: return "paper-algebraic";
    case FixMethod::kFixedRadius: return "fixed-radius";
    case FixMethod::kFixedRadiusMsac: return "fixed-radius-msac";
  }
  return "?";
}

ExtractionWorkspace::ExtractionWorkspace() {
  // Room for a full search of a three-unit frame up front (about 10 MB): the tracking pass alone
  // would leave the buffers small, and the first full search after it would grow them on the data
  // path. A 16-line unit gives ~1,800 returns per ring and revolution, twice with dual returns.
  constexpr size_t kRingPoints = 4096, kGatedPoints = 3 * 32768, kCandidatePoints = 16384;
  ring_scratch.rings.resize(64);
  unit_scratch.near.reserve(kCandidatePoints);
  unit_scratch.near_ring.reserve(kCandidatePoints);
  unit_scratch.own.reserve(kCandidatePoints);
  for (auto& r : ring_scratch.rings) r.reserve(kRingPoints);
  ring_scratch.labels.reserve(kRingPoints);
  ring_scratch.stack.reserve(kRingPoints);
  ring_scratch.reach.reserve(kRingPoints);
  ring_scratch.offsets.reserve(kRingPoints);
  ring_scratch.members.reserve(kRingPoints);
  ring_scratch.arc_point_index.reserve(kRingPoints);
  ring_scratch.arc_points.reserve(kRingPoints);
  ring_scratch.arc_plane.reserve(kRingPoints);
  candidates.p_B.reserve(kCandidatePoints);
  candidates.origin_B.reserve(kCandidatePoints);
  candidates.t_s.reserve(kCandidatePoints);
  candidates.unit.reserve(kCandidatePoints);
  candidates.ring.reserve(kCandidatePoints);
  candidates.arcs.reserve(kRingPoints);
  cluster_scratch.subset.reserve(kCandidatePoints);
  cluster_scratch.subset_p_B.reserve(kCandidatePoints);
  cluster_scratch.labels.reserve(kCandidatePoints);
  cluster_scratch.offsets.reserve(kCandidatePoints);
  cluster_scratch.members.reserve(kCandidatePoints);
  gated.p_B.reserve(kGatedPoints);
  gated.t_s.reserve(kGatedPoints);
  gated.unit.reserve(kGatedPoints);
  gated.ring.reserve(kGatedPoints);
}

namespace {

// Wall location from the histograms (range_gate.hpp).
constexpr double kWallPeakOverBackground = 4.0;
constexpr uint32_t kWallMinPoints = 15;  // of the every-second-point histogram
constexpr double kWallMinOffset_m = 0.4;  // bins next to the unit hold its own mount, not a wall
// A ring arc of the target cannot be longer than the diameter; range noise adds this much.
constexpr double kArcExtentMargin_m = 0.15;
// Residual variance of a point is sigma^2 (n.d)^2 (range noise along the ray d); the weight
// 1/(n.d)^2 is capped where the ray grazes the sphere (n.d = cos 60 degree).
constexpr double kMinIncidenceCos2 = 0.25;
// The final fit may trust grazing points more (cos 75 degree); the tests keep the cautious cap.
constexpr double kMinIncidenceCos2Fit = 0.067;
// The wire rises from the top of the sphere; its returns are not clutter.
constexpr double kWireColumn_m = 0.08;
constexpr double kOutlierSigmas = 3.0;
/// The ray-range fit keeps returns within this many range-noise sigmas of the sphere.
constexpr double kRayRangeGateSigmas = 4.0;
/// Beyond this chi-square per degree of freedom the returns' ranges do not fit the known radius.
constexpr double kRayRangeMaxChi2PerDof = 3.0;
/// Rays nearer the outline than this incidence cosine leave the ray-range fit: their range turns
/// too fast with the centre for one linear step (0.3 lost the outline's information across the beam).
constexpr double kRayRangeMinIncidenceCos = 0.15;
/// The ray-range centre is taken only when its fit keeps at least this share of the returns.
constexpr double kRayRangeMinKeptFraction = 0.7;
// Fixes on this few scan lines have their vertical variance widened by this factor
// (widen_few_ring_vertical).
constexpr int kFewRings = 2;
constexpr double kFewRingsVerticalVarianceFactor = 4.0;
constexpr double kFewRingsMinVerticalStdPerRadius = 0.25;
constexpr double kOneHeightSpreadPerRadius = 0.5;
constexpr double kOneHeightMinVerticalStdPerRadius = 0.6;
// The trajectory is extrapolated this far past its ends (the newest INS sample may be a few
// milliseconds older than the revolution's last firing).
constexpr double kTrajectorySlack_s = 0.03;
// chi^2/dof of a true sphere is 1 +- sqrt(2/dof); beyond this many of those it is something else.
constexpr double kChi2Sigmas = 4.0;
// A ring whose ray passes this far inside the sphere's outline must hit it: a cap that lacks such
// rings is a helmet, a partly hidden target or the edge of something larger.
constexpr double kExpectedRingInset_m = 0.05;
// The tracking pass keeps the points this far beyond the search radius around the prediction: a
// ring arc near it may reach two diameters further, the isolation shell and the harvest look past
// the surface, and the body turns a far point by centimetres over a revolution.
constexpr double kTrackingBallMargin_m = 0.3;
// The fitted centre prefers solutions at least this fraction of the radius behind a cap's
// centroid; a centre this many sigmas in front of it is a concave surface.
constexpr double kConvexDepthFraction = 0.3;
constexpr double kConvexSigmas = 3.0;
// The ring DBSCAN radius is at least this many of the range-noise difference of two neighbours.
constexpr double kRingEpsNoiseSigmas = 2.5;
// A ring arc's curvature is measurable when the sagitta to tell apart exceeds this many of its noise.
constexpr double kSagittaNoiseSigmas = 2.0;
// Points this far beyond a search shell can be left out before de-skewing them: motion over a
// frame moves a point less than this.
constexpr double kDeskewMargin_m = 0.3;

using Arc = ExtractionWorkspace::Arc;
using Candidates = ExtractionWorkspace::Candidates;
using GatedPoints = ExtractionWorkspace::GatedPoints;
using RingScratch = ExtractionWorkspace::RingScratch;
using ClusterScratch = ExtractionWorkspace::ClusterScratch;
using FitPoints = ExtractionWorkspace::FitPoints;
using RingElevations = std::array<std::array<float, 64>, kMaxUnits>;

/// A stage's refusal: how far the frame got (NoFixReason is in pipeline order) and the detail for
/// the log. The default, kNone, lets the candidate through.
struct Rejection {
  NoFixReason reason = NoFixReason::kNone;
  const char* why = nullptr;
  explicit operator bool() const { return reason != NoFixReason::kNone; }
};

/// The refusals of one frame, both passes: the furthest stage reached (with the latest detail
/// given there) and, with a prediction, the refusal of the cluster nearest to it, which is the one
/// worth reporting when the target was there but refused.
struct RejectionLog {
  NoFixReason furthest = NoFixReason::kNoPoints;
  const char* furthest_why = nullptr;
  double nearest_distance_m = std::numeric_limits<double>::infinity();
  Rejection nearest;
};

void record(RejectionLog& log, const Rejection& r) {
  if (r.reason > log.furthest) log.furthest = r.reason;
  if (r.reason == log.furthest) log.furthest_why = r.why;
}

/// A sphere that passed its mode's tests.
struct Candidate {
  bool ok = false;
  Eigen::Vector3d centre_B_m = Eigen::Vector3d::Zero();
  double radius_m = 0;
  double free_radius_m = 0;
  double free_radius_sigma_m = 0;
  double chi2_per_dof = 0;
  double rms_m = 0;
  FixMethod method = FixMethod::kNone;
  int inliers = 0;
};

// --- Motion compensation --------------------------------------------------------------------

/// The frame time and how a point seen at another time is brought to it (target_fix.hpp).
struct Deskew {
  bool active = false;  ///< refined mode with a motion: candidate points are brought to t_ref
  double t_ref_s = 0;   ///< the frame time: end of the latest revolution
  const BodyMotion* motion = nullptr;
  bool through_trajectory = false;  ///< the trajectory covers t_ref: de-skew through its poses
  Eigen::Isometry3d T_T_B_ref = Eigen::Isometry3d::Identity(), T_B_T_ref = Eigen::Isometry3d::Identity();
};

/// The body pose at t from the trajectory (T_T_B), when t lies inside its span (plus a little
/// extrapolation past its newest sample, at the constant motion).
bool trajectory_pose(std::span<const PoseSample> trajectory, double t_s, Eigen::Isometry3d& T_T_B) {
  if (trajectory.size() < 2 || t_s < trajectory.front().t_s - kTrajectorySlack_s ||
      t_s > trajectory.back().t_s + kTrajectorySlack_s)
    return false;
  auto pose_of = [](const PoseSample& s) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond(s.q_T_B_wxyz[0], s.q_T_B_wxyz[1], s.q_T_B_wxyz[2], s.q_T_B_wxyz[3])
                     .normalized()
                     .toRotationMatrix();
    T.translation() = Eigen::Vector3d(s.p_T_m[0], s.p_T_m[1], s.p_T_m[2]);
    return T;
  };
  const auto after = std::upper_bound(trajectory.begin() + 1, trajectory.end() - 1, t_s,
                                      [](double t, const PoseSample& s) { return t < s.t_s; });
  const size_t hi = static_cast<size_t>(after - trajectory.begin());
  const PoseSample& a = trajectory[hi - 1];
  const PoseSample& b = trajectory[hi];
  const double span_s = b.t_s - a.t_s;
  if (!(span_s > 0)) return false;
  const double u = (t_s - a.t_s) / span_s;  // outside [0, 1]: linear extrapolation of the end pair
  const Eigen::Quaterniond qa(a.q_T_B_wxyz[0], a.q_T_B_wxyz[1], a.q_T_B_wxyz[2], a.q_T_B_wxyz[3]);
  const Eigen::Quaterniond qb(b.q_T_B_wxyz[0], b.q_T_B_wxyz[1], b.q_T_B_wxyz[2], b.q_T_B_wxyz[3]);
  const Eigen::AngleAxisd d(qa.normalized().conjugate() * qb.normalized());
  T_T_B = pose_of(a);
  T_T_B.linear() = T_T_B.linear() * Eigen::AngleAxisd(d.angle() * u, d.axis()).toRotationMatrix();
  T_T_B.translation() += u * (Eigen::Vector3d(b.p_T_m[0], b.p_T_m[1], b.p_T_m[2]) - T_T_B.translation());
  return true;
}

/// The frame time is the end of the latest revolution; compensation only in refined mode.
Deskew make_deskew(const TargetFrame& frame, const TargetParams& params, bool refined) {
  Deskew d;
  for (size_t u = 0; u < frame.units.size() && u < static_cast<size_t>(kMaxUnits); ++u)
    if (frame.units[u].revolution != nullptr) d.t_ref_s = std::max(d.t_ref_s, frame.units[u].revolution->t_end_s);
  if (frame.motion) d.motion = &*frame.motion;
  d.active = refined && params.motion_compensation && frame.motion.has_value();
  d.through_trajectory = d.active && params.trajectory_deskew &&
                         trajectory_pose(d.motion->trajectory, d.t_ref_s, d.T_T_B_ref);
  if (d.through_trajectory) d.T_B_T_ref = d.T_T_B_ref.inverse();
  return d;
}

/// p_B(t_ref) from p_B(t): through the trajectory when it covers t, else the constant motion,
/// p_B(t_ref) = exp([w] dt) p_B(t) + v dt with dt = t - t_ref (target_fix.hpp).
Eigen::Vector3d to_reference(const Deskew& d, const Eigen::Vector3d& p_B, double t_s) {
  Eigen::Isometry3d T_T_B;
  if (d.through_trajectory && trajectory_pose(d.motion->trajectory, t_s, T_T_B)) return d.T_B_T_ref * (T_T_B * p_B);
  const double dt_s = t_s - d.t_ref_s;
  const Eigen::Vector3d rot = d.motion->angular_rate_B_radps * dt_s;
  const double angle_rad = rot.norm();
  const Eigen::Vector3d q = angle_rad > 1e-12 ? Eigen::AngleAxisd(angle_rad, rot / angle_rad) * p_B : p_B;
  return q + d.motion->velocity_B_mps * dt_s;
}

/// The inverse: where a point given at t_ref was in the body frame at t.
Eigen::Vector3d from_reference(const Deskew& d, const Eigen::Vector3d& p_ref_B, double t_s) {
  Eigen::Isometry3d T_T_B;
  if (d.through_trajectory && trajectory_pose(d.motion->trajectory, t_s, T_T_B))
    return T_T_B.inverse() * (d.T_T_B_ref * p_ref_B);
  const double dt_s = t_s - d.t_ref_s;
  const Eigen::Vector3d rot = d.motion->angular_rate_B_radps * dt_s;
  const double angle_rad = rot.norm();
  const Eigen::Vector3d q = p_ref_B - d.motion->velocity_B_mps * dt_s;
  return angle_rad > 1e-12 ? Eigen::AngleAxisd(-angle_rad, rot / angle_rad) * q : q;
}

/// What every stage of one frame reads and none changes.
struct FrameSetup {
  const TargetFrame& frame;
  const TargetParams& params;
  double radius_m;
  bool refined;
  Deskew deskew;
};

/// The tracking pass looks only at the points within this of the predicted centre.
struct TrackingBall {
  bool active = false;
  Eigen::Vector3f centre_B_m = Eigen::Vector3f::Zero();
  float radius2_m2 = 0;
};

TrackingBall tracking_ball(const Eigen::Vector3d& predicted_c_B_m, const TargetParams& params, double radius_m) {
  TrackingBall ball;
  ball.active = true;
  ball.centre_B_m = predicted_c_B_m.cast<float>();
  const double r_m = params.tracking_gate_m + 3.0 * radius_m + params.isolation_shell_m + kTrackingBallMargin_m;
  ball.radius2_m2 = static_cast<float>(r_m * r_m);
  return ball;
}

// --- Steps 1-3: range gate, ring arcs, candidates ---------------------------------------------

/// The range gate's axes: a unit point in unit-origin tunnel axes (R_T_L applied, no translation).
float tunnel_x_m(const Eigen::Matrix3f& R_T_L, const LidarPoint& q) {
  return R_T_L(0, 0) * q.x_m + R_T_L(0, 1) * q.y_m + R_T_L(0, 2) * q.z_m;
}
float tunnel_z_m(const Eigen::Matrix3f& R_T_L, const LidarPoint& q) {
  return R_T_L(2, 0) * q.x_m + R_T_L(2, 1) * q.y_m + R_T_L(2, 2) * q.z_m;
}

bool in_range(const LidarPoint& q, float min_range_m, float max_range_m) {
  return q.range_m >= min_range_m && q.range_m <= max_range_m;
}

bool in_body(const Eigen::Vector3f& q, const TargetParams& params) {
  for (int b = 0; b < params.body_mask_count; ++b) {
    const auto& box = params.body_mask[static_cast<size_t>(b)];
    if (q.x() >= box.min_m[0] && q.x() <= box.max_m[0] && q.y() >= box.min_m[1] && q.y() <= box.max_m[1] &&
        q.z() >= box.min_m[2] && q.z() <= box.max_m[2])
      return true;
  }
  return false;
}

/// Walls, roof and floor of one unit's revolution. Every second point suffices: the surfaces hold
/// thousands, and the gate pass is the cost.
TunnelSurfaces locate_surfaces(std::span<const LidarPoint> points, const Eigen::Matrix3f& R_T_L, float min_range_m,
                               float max_range_m, AxisHistogram& hist_x, AxisHistogram& hist_z) {
  hist_x.clear();
  hist_z.clear();
  for (size_t i = 0; i < points.size(); i += 2) {
    const LidarPoint& q = points[i];
    if (!in_range(q, min_range_m, max_range_m)) continue;
    hist_x.add(tunnel_x_m(R_T_L, q));
    hist_z.add(tunnel_z_m(R_T_L, q));
  }
  TunnelSurfaces s;
  outermost_surfaces(hist_x, kWallMinOffset_m, kWallPeakOverBackground, kWallMinPoints, s.left_x_m, s.right_x_m);
  outermost_surfaces(hist_z, kWallMinOffset_m, kWallPeakOverBackground, kWallMinPoints, s.floor_z_m, s.roof_z_m);
  return s;
}

/// The elevation of each ring from its first return (the missing-rings test casts these rays);
/// stops once the first 16 rings are known.
void record_ring_elevations(std::span<const LidarPoint> points, std::array<float, 64>& elevation_rad) {
  elevation_rad.fill(std::numeric_limits<float>::quiet_NaN());
  for (size_t i = 0; i < points.size(); ++i) {
    const LidarPoint& q = points[i];
    if (q.ring < elevation_rad.size() && std::isnan(elevation_rad[q.ring]) && q.range_m > 0)
      elevation_rad[q.ring] = std::atan2(q.z_m, std::hypot(q.x_m, q.y_m));
    if (i > 64 && i % 64 == 0) {
      bool all = true;
      for (size_t r = 0; r < 16; ++r) all = all && !std::isnan(elevation_rad[r]);
      if (all) break;
    }
  }
}

/// Step 1 for one unit: the points inside the range gate, the walls' gate (and the tracking ball),
/// into `rings` in azimuth order. Refined mode drops the body mask's points and keeps every gated
/// point in `gated`. Returns the number gated.
int gate_unit(int unit_index, const UnitScan& scan, const TargetFrame& frame, const TargetParams& params, bool refined,
              const TrackingBall& ball, std::vector<std::vector<RingPoint>>& rings, GatedPoints& gated,
              TunnelSurfaces& surfaces, AxisHistogram& hist_x, AxisHistogram& hist_z) {
  const auto& points = scan.revolution->points;
  const Eigen::Matrix3f R_T_L = (frame.R_T_B * scan.T_B_L.linear()).cast<float>();
  const Eigen::Matrix3f R_B_L = scan.T_B_L.linear().cast<float>();
  const Eigen::Vector3f t_B_L = scan.T_B_L.translation().cast<float>();
  const auto min_range_m = static_cast<float>(params.min_range_m), max_range_m = static_cast<float>(params.max_range_m);
  surfaces = locate_surfaces(points, R_T_L, min_range_m, max_range_m, hist_x, hist_z);
  const auto lo_x_m = static_cast<float>(surfaces.left_x_m + params.wall_gate_m);
  const auto hi_x_m = static_cast<float>(surfaces.right_x_m - params.wall_gate_m);
  const auto lo_z_m = static_cast<float>(surfaces.floor_z_m + params.wall_gate_m);
  const auto hi_z_m = static_cast<float>(surfaces.roof_z_m - params.wall_gate_m);

  for (auto& r : rings) r.clear();
  int gated_count = 0;
  float az_first_rad = std::numeric_limits<float>::quiet_NaN();
  for (size_t i = 0; i < points.size(); ++i) {
    const LidarPoint& q = points[i];
    if (!in_range(q, min_range_m, max_range_m)) continue;
    if (ball.active &&
        (R_B_L * Eigen::Vector3f(q.x_m, q.y_m, q.z_m) + t_B_L - ball.centre_B_m).squaredNorm() > ball.radius2_m2)
      continue;
    const float x_m = tunnel_x_m(R_T_L, q);
    if (!(x_m > lo_x_m && x_m < hi_x_m)) continue;
    const float z_m = tunnel_z_m(R_T_L, q);
    if (!(z_m > lo_z_m && z_m < hi_z_m)) continue;
    const Eigen::Vector3f p_L(q.x_m, q.y_m, q.z_m);
    if (refined) {
      const Eigen::Vector3f p_B = R_B_L * p_L + t_B_L;
      if (params.body_mask_count > 0 && in_body(p_B, params)) continue;
      gated.p_B.push_back(p_B.cast<double>());
      gated.t_s.push_back(q.t_s);
      gated.unit.push_back(static_cast<uint8_t>(unit_index));
      gated.ring.push_back(q.ring);
    }
    ++gated_count;
    if (q.ring >= rings.size()) rings.resize(q.ring + 1u);
    float az_rad = std::atan2(q.x_m, q.y_m);
    if (std::isnan(az_first_rad)) az_first_rad = az_rad - 0.05f;  // margin: later rings may fire a hair earlier
    az_rad -= az_first_rad;
    if (az_rad < 0) az_rad += 6.2831853f;
    rings[q.ring].push_back({q.x_m, q.y_m, q.z_m, std::hypot(q.x_m, q.y_m), az_rad, static_cast<uint32_t>(i)});
  }
  return gated_count;
}

/// Step 2's curvature filter: a circle through the arc no flatter than ring_max_circle_radius_m
/// and no tighter than ring_min_circle_radius_m. Near the prediction a short arc is kept when its
/// curvature cannot be measured: the sagitta of a circle of ring_max_circle_radius_m over the
/// arc's chord is below the noise of the arc's sagitta (a far target's ring of a few points).
/// Walls, ducts and cables give long arcs, refused by arc_longer_than_target.
bool arc_curvature_fits(const CircleFit2& circle, double chord_m, size_t arc_points, const TargetParams& params,
                        bool keep_unmeasurable) {
  if (!(circle.radius_m > params.ring_max_circle_radius_m || circle.radius_m < params.ring_min_circle_radius_m))
    return true;
  const double half_chord_m = 0.5 * chord_m;
  const double r_max = params.ring_max_circle_radius_m;
  const double sagitta_m =
      half_chord_m < r_max ? r_max - std::sqrt(r_max * r_max - half_chord_m * half_chord_m) : r_max;
  const double sagitta_noise_m =
      kSagittaNoiseSigmas * params.range_noise_m / std::sqrt(static_cast<double>(arc_points));
  return keep_unmeasurable && sagitta_m < sagitta_noise_m;
}

bool arc_longer_than_target(double chord_m, double radius_m) {
  return chord_m > 2.0 * radius_m + kArcExtentMargin_m;
}

/// Step 3: the arc's points to the body frame (at the frame time when compensating), appended to
/// the candidate buffer as one more arc.
void append_arc(int unit_index, const UnitScan& scan, std::span<const uint32_t> point_index, const Deskew& deskew,
                Candidates& candidates) {
  const auto& points = scan.revolution->points;
  const Eigen::Vector3d origin_B = scan.T_B_L.translation();
  Arc arc;
  arc.begin = static_cast<uint32_t>(candidates.p_B.size());
  arc.count = static_cast<uint32_t>(point_index.size());
  for (uint32_t idx : point_index) {
    const LidarPoint& q = points[idx];
    Eigen::Vector3d p_B = scan.T_B_L * Eigen::Vector3d(q.x_m, q.y_m, q.z_m);
    Eigen::Vector3d o_B = origin_B;
    if (deskew.active) {
      p_B = to_reference(deskew, p_B, q.t_s);
      o_B = to_reference(deskew, o_B, q.t_s);
    }
    arc.centroid_B += p_B;
    candidates.p_B.push_back(p_B);
    candidates.origin_B.push_back(o_B);
    candidates.t_s.push_back(q.t_s);
    candidates.unit.push_back(static_cast<uint8_t>(unit_index));
    candidates.ring.push_back(q.ring);
  }
  arc.centroid_B /= static_cast<double>(arc.count);
  candidates.arcs.push_back(arc);
}

/// Step 2 for one unit: DBSCAN along each ring, a plane and a circle through each cluster, and the
/// arcs with the target's curvature and extent to the candidates. Returns the arcs kept.
int extract_ring_arcs(int unit_index, const UnitScan& scan, const FrameSetup& setup, bool tracking_pass,
                      RingScratch& s, Candidates& candidates) {
  const TargetParams& params = setup.params;
  // Neighbours along a ring differ in range by sqrt(2) sigma: with 3 cm of range noise a fixed
  // 8 cm radius splits a far target's arc into pieces too short to keep.
  const double ring_eps_m = std::max(params.ring_eps_m, kRingEpsNoiseSigmas * std::sqrt(2.0) * params.range_noise_m);
  const bool keep_unmeasurable = setup.refined && tracking_pass;
  int arcs = 0;
  for (size_t ring = 0; ring < s.rings.size(); ++ring) {
    const auto& ring_points = s.rings[ring];
    if (static_cast<int>(ring_points.size()) < params.ring_min_points) continue;
    const int clusters = dbscan_ring(ring_points, ring_eps_m, params.ring_min_points, s.labels, s.stack, s.reach);
    group_by_label(s.labels, clusters, s.offsets, s.members);
    for (int c = 0; c < clusters; ++c) {
      s.arc_points.clear();
      s.arc_point_index.clear();
      for (uint32_t m = s.offsets[static_cast<size_t>(c)]; m < s.offsets[static_cast<size_t>(c) + 1]; ++m) {
        const RingPoint& q = ring_points[s.members[m]];
        s.arc_points.emplace_back(q.x_m, q.y_m, q.z_m);
        s.arc_point_index.push_back(q.index);
      }
      if (static_cast<int>(s.arc_points.size()) < params.ring_min_points) continue;
      const PlaneFit plane = fit_plane(s.arc_points);
      if (!plane.ok) continue;
      s.arc_plane.clear();
      double u_min = std::numeric_limits<double>::infinity(), u_max = -u_min;
      for (const auto& a : s.arc_points) {
        const Eigen::Vector3d d = a - plane.centroid;
        const double u = d.dot(plane.u);
        u_min = std::min(u_min, u);
        u_max = std::max(u_max, u);
        s.arc_plane.emplace_back(u, d.dot(plane.v));
      }
      const CircleFit2 circle = fit_circle_algebraic(s.arc_plane);
      if (!circle.ok) continue;
      const double chord_m = u_max - u_min;
      if (!arc_curvature_fits(circle, chord_m, s.arc_points.size(), params, keep_unmeasurable)) continue;
      if (setup.refined && arc_longer_than_target(chord_m, setup.radius_m)) continue;
      append_arc(unit_index, scan, s.arc_point_index, setup.deskew, candidates);
      ++arcs;
    }
  }
  return arcs;
}

/// Steps 1-3 over every unit of the frame, from an empty candidate buffer.
void gate_frame(const FrameSetup& setup, const TrackingBall& ball, ExtractionWorkspace& w) {
  const TargetFrame& frame = setup.frame;
  w.stats = {};
  auto& cands = w.candidates;
  cands.p_B.clear();
  cands.origin_B.clear();
  cands.t_s.clear();
  cands.unit.clear();
  cands.ring.clear();
  cands.arcs.clear();
  w.gated.p_B.clear();
  w.gated.t_s.clear();
  w.gated.unit.clear();
  w.gated.ring.clear();
  for (size_t u = 0; u < frame.units.size() && u < static_cast<size_t>(kMaxUnits); ++u) {
    const UnitScan& scan = frame.units[u];
    if (scan.revolution == nullptr) continue;
    const int unit_index = static_cast<int>(u);
    w.stats.input_points += static_cast<int>(scan.revolution->points.size());
    record_ring_elevations(scan.revolution->points, w.ring_elevation_rad[u % kMaxUnits]);
    w.stats.gated_points += gate_unit(unit_index, scan, frame, setup.params, setup.refined, ball, w.ring_scratch.rings,
                                      w.gated, w.stats.surfaces[u], w.ring_scratch.hist_x, w.ring_scratch.hist_z);
    w.stats.ring_arcs += extract_ring_arcs(unit_index, scan, setup, ball.active, w.ring_scratch, w.candidates);
  }
}

// --- Step 4: the sphere tests of one cluster -------------------------------------------------

/// The candidates listed, into the fit buffer.
void gather(std::span<const uint32_t> idx, const Candidates& cands, FitPoints& fit) {
  fit.p_B.clear();
  fit.origin_B.clear();
  for (uint32_t i : idx) {
    fit.p_B.push_back(cands.p_B[i]);
    fit.origin_B.push_back(cands.origin_B[i]);
  }
}

/// The candidates of `from` within `band_m` of the surface of the sphere at c.
void select_inliers(std::span<const uint32_t> from, const Candidates& cands, const Eigen::Vector3d& c,
                    double radius_m, double band_m, std::vector<uint32_t>& to) {
  to.clear();
  for (uint32_t i : from)
    if (std::abs((cands.p_B[i] - c).norm() - radius_m) < band_m) to.push_back(i);
}

/// Distinct (unit, ring) pairs among the candidates listed.
int ring_count(std::span<const uint32_t> idx, const Candidates& cands) {
  std::array<uint64_t, kMaxUnits> mask{};
  for (uint32_t i : idx) mask[cands.unit[i] % kMaxUnits] |= uint64_t{1} << (cands.ring[i] % 64);
  int n = 0;
  for (uint64_t m : mask) n += std::popcount(m);
  return n;
}

/// The fixed-radius fit of the candidates in `idx` from the better of several initialisers: the
/// algebraic centre (when it is a plausible sphere) and the cap's centroid pushed back along the
/// view. A shallow cap of two noisy rings fits its mirror image, a centre in front of the points,
/// about as well as the true one; the units see the near side of a sphere, so a solution behind
/// the cap is preferred whenever one converges (concave_cap would refuse the mirror).
GeometricFit best_fixed_radius_fit(std::span<const uint32_t> idx, const Candidates& cands, double radius_m,
                                   FitPoints& fit) {
  gather(idx, cands, fit);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero(), origin = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < fit.p_B.size(); ++i) {
    centroid += fit.p_B[i];
    origin += fit.origin_B[i];
  }
  centroid /= static_cast<double>(fit.p_B.size());
  origin /= static_cast<double>(fit.p_B.size());
  const Eigen::Vector3d view = (centroid - origin).normalized();
  GeometricFit best;
  bool best_behind = false;
  auto consider = [&](const GeometricFit& g) {
    if (!g.ok) return;
    const bool behind = (g.centre_m - centroid).dot(view) > kConvexDepthFraction * radius_m;
    if (!best.ok || (behind && !best_behind) || (behind == best_behind && g.rms_residual_m < best.rms_residual_m)) {
      best = g;
      best_behind = behind;
    }
  };
  consider(fit_sphere_fixed_radius(fit.p_B, {}, centroid + 0.7 * radius_m * view, radius_m));
  const SphereFit alg = fit_sphere_algebraic(fit.p_B);
  if (alg.ok && std::abs(alg.radius_m - radius_m) < radius_m && (alg.centre_m - centroid).dot(view) > 0)
    consider(fit_sphere_fixed_radius(fit.p_B, {}, alg.centre_m, radius_m));
  // Undamped Gauss-Newton can step through a flat cap: start once more from a full radius behind it.
  if (!best_behind) consider(fit_sphere_fixed_radius(fit.p_B, {}, centroid + radius_m * view, radius_m));
  return best;
}

/// Wire, dust or a neighbouring surface in the cluster: known-radius MSAC, then two fixed-radius
/// refits on its inliers, each replacing `fit` when it converges. True when MSAC found a centre.
bool refit_through_msac(std::span<const uint32_t> cluster, const Candidates& cands, const TargetParams& params,
                        double radius_m, FitPoints& fit_points, std::vector<uint32_t>& inliers, GeometricFit& fit) {
  const double band_m = std::max(params.ransac_inlier_m, kOutlierSigmas * params.range_noise_m);
  gather(cluster, cands, fit_points);
  SampleGenerator rng;
  rng.state ^= cluster.size() * 0x9E3779B97F4A7C15ull;
  const MsacResult ms = msac_sphere_known_radius(fit_points.p_B, fit_points.origin_B, radius_m,
                                                 params.ransac_inlier_m, params.ransac_iterations, rng);
  if (!ms.ok) return false;
  Eigen::Vector3d c = ms.centre_m;
  for (int pass = 0; pass < 2; ++pass) {
    select_inliers(cluster, cands, c, radius_m, band_m, inliers);
    if (static_cast<int>(inliers.size()) < params.cluster_min_points) break;
    gather(inliers, cands, fit_points);
    const GeometricFit g = fit_sphere_fixed_radius(fit_points.p_B, {}, c, radius_m);
    if (!g.ok) break;
    c = g.centre_m;
    fit = g;
  }
  return true;
}

/// sum e^2 / (sigma^2 (n.d)^2) per degree of freedom over the fit points: about 1 for a sphere of
/// the target's radius, more for a shape that only resembles one.
double weighted_chi2_per_dof(const FitPoints& fit, const Eigen::Vector3d& c, double radius_m, double range_noise_m) {
  const double s2 = range_noise_m * range_noise_m;
  double chi2 = 0;
  for (size_t k = 0; k < fit.p_B.size(); ++k) {
    const Eigen::Vector3d dv = fit.p_B[k] - c;
    const double dist_m = dv.norm();
    const double e_m = dist_m - radius_m;
    const double cos_incidence = dv.dot((fit.p_B[k] - fit.origin_B[k]).normalized()) / dist_m;
    chi2 += e_m * e_m / (s2 * std::max(kMinIncidenceCos2, cos_incidence * cos_incidence));
  }
  return chi2 / std::max(1.0, static_cast<double>(fit.p_B.size()) - 3.0);
}

/// The free-radius estimate where the points determine it.
struct FreeRadius {
  bool ok = false;
  double radius_m = 0, sigma_m = 0;
};

FreeRadius free_radius_estimate(const FitPoints& fit, const Eigen::Vector3d& c, double radius_m, double range_noise_m) {
  const GeometricFit free = fit_sphere_free_radius(fit.p_B, c, radius_m);
  if (!free.ok) return {};
  return {true, free.radius_m, range_noise_m * std::sqrt(std::max(0.0, free.normal_inverse(3, 3)))};
}

// The look-alike tests. Each returns the refusal, or kNone for a cluster that passes.

Rejection paper_statistic_above_j(std::span<const Eigen::Vector3d> points, const SphereFit& alg,
                                  const TargetParams& params) {
  if (paper_sphere_statistic_m(points, alg) > params.sphere_j_m)
    return {NoFixReason::kNoSphere, "eq. 7 statistic above J"};
  return {};
}

Rejection paper_radius_outside_tolerance(const SphereFit& alg, double radius_m, const TargetParams& params) {
  if (std::abs(alg.radius_m - radius_m) > params.radius_tolerance_m)
    return {NoFixReason::kNoSphere, "fitted radius outside the tolerance"};
  return {};
}

Rejection mostly_off_sphere(size_t inliers, size_t cluster_points, const TargetParams& params) {
  if (static_cast<int>(inliers) < params.cluster_min_points || inliers * 2 < cluster_points)
    return {NoFixReason::kLookAlike, "most of the cluster is off any sphere of the target's radius"};
  return {};
}

Rejection rms_too_large(const GeometricFit& fit, const TargetParams& params) {
  if (fit.rms_residual_m > params.max_rms_residual_m)
    return {NoFixReason::kLookAlike, "rms residual above max_rms_residual_m"};
  return {};
}

Rejection residuals_beyond_noise(double chi2_per_dof, size_t points) {
  if (chi2_per_dof > 1.0 + kChi2Sigmas * std::sqrt(2.0 / std::max(1.0, static_cast<double>(points) - 3.0)))
    return {NoFixReason::kLookAlike, "residuals larger than the range noise explains"};
  return {};
}

/// The centre must not lie in front of the points as seen from the units (a convex cap faces
/// them; a concave surface such as a corner or the inside of a duct fits a centre in front). The
/// depth of the centre behind the cap's centroid is about 0.8 sqrt(R^2 - h^2) for a ring crossing
/// at height h, so two rings straddling the outline of a far target put it near zero: only a
/// centre in front by more than the noise of that depth (the fit's along the view and the
/// centroid's) marks a concave cap.
Rejection concave_cap(const GeometricFit& fit, std::span<const uint32_t> idx, const Candidates& cands,
                      double range_noise_m) {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero(), origin = Eigen::Vector3d::Zero();
  for (uint32_t i : idx) {
    centroid += cands.p_B[i];
    origin += cands.origin_B[i];
  }
  const double n = static_cast<double>(idx.size());
  centroid /= n;
  origin /= n;
  const Eigen::Vector3d view = (centroid - origin).normalized();
  const double s2 = range_noise_m * range_noise_m;
  const double var_depth_m2 = s2 * view.dot(fit.normal_inverse.topLeftCorner<3, 3>() * view) + s2 / n;
  if ((fit.centre_m - centroid).dot(view) > -kConvexSigmas * std::sqrt(std::max(0.0, var_depth_m2))) return {};
  return {NoFixReason::kLookAlike, "concave cap: the centre is in front of the points"};
}

Rejection too_few_rings(std::span<const uint32_t> idx, const Candidates& cands, const TargetParams& params) {
  if (ring_count(idx, cands) < params.min_rings)
    return {NoFixReason::kNoSphere, "fewer rings on the candidate than min_rings"};
  return {};
}

/// A clearly different radius is another object.
Rejection free_radius_differs(const FreeRadius& free, double radius_m, const TargetParams& params) {
  if (free.ok && std::abs(free.radius_m - radius_m) > std::max(params.radius_tolerance_m, 3.0 * free.sigma_m))
    return {NoFixReason::kLookAlike, "free-radius estimate far from the target's radius"};
  return {};
}

/// Rings of the frame whose ray toward the centre passes well inside the sphere but that put no
/// inlier on it; one such ring, and one more per four expected, are tolerated (dust, a ring end).
Rejection rings_missing(const Eigen::Vector3d& c_B, std::span<const uint32_t> inliers, const Candidates& cands,
                        const RingElevations& elevations, const FrameSetup& setup) {
  const TargetFrame& frame = setup.frame;
  std::array<uint64_t, kMaxUnits> hit{};
  for (uint32_t i : inliers) hit[cands.unit[i] % kMaxUnits] |= uint64_t{1} << (cands.ring[i] % 64);
  int expected = 0, missing = 0;
  const double inner_m = setup.radius_m - kExpectedRingInset_m;
  for (size_t u = 0; u < frame.units.size() && u < static_cast<size_t>(kMaxUnits); ++u) {
    if (frame.units[u].revolution == nullptr) continue;
    // The centre where this unit saw it: at the time its sweep passed the target's azimuth.
    const Revolution& rev = *frame.units[u].revolution;
    Eigen::Vector3d c_L = frame.units[u].T_B_L.inverse() * c_B;
    if (setup.deskew.active && !rev.points.empty()) {
      const LidarPoint& first = rev.points.front();
      double turn = (std::atan2(c_L.x(), c_L.y()) - std::atan2(first.x_m, first.y_m)) / (2 * M_PI);
      turn -= std::floor(turn);
      const double t_seen_s = rev.t_start_s + turn * (rev.t_end_s - rev.t_start_s);
      c_L = frame.units[u].T_B_L.inverse() * from_reference(setup.deskew, c_B, t_seen_s);
    }
    const double rho_m = std::hypot(c_L.x(), c_L.y());
    if (rho_m < 1e-6) continue;
    const auto& elevation_rad = elevations[u];
    for (size_t r = 0; r < elevation_rad.size(); ++r) {
      if (std::isnan(elevation_rad[r])) continue;
      const double e = elevation_rad[r];
      const Eigen::Vector3d d(std::cos(e) * c_L.x() / rho_m, std::cos(e) * c_L.y() / rho_m, std::sin(e));
      const double along_m = c_L.dot(d);
      if (along_m <= 0 || (c_L - along_m * d).norm() >= inner_m) continue;
      ++expected;
      if (!(hit[u] >> r & 1u)) ++missing;
    }
  }
  if (missing > 1 + expected / 4)
    return {NoFixReason::kLookAlike, "rings that must cross the sphere do not: a cap, a hidden target or an edge"};
  return {};
}

/// Gated points in the shell between the target surface and isolation_shell_m beyond it, leaving
/// out the wire's column above the centre: a hung target has nothing there.
Rejection surfaces_around(const Eigen::Vector3d& c, size_t inliers, const GatedPoints& gated, const FrameSetup& setup) {
  const TargetParams& params = setup.params;
  const double r_in_m = setup.radius_m + kOutlierSigmas * params.range_noise_m + 0.02;
  const double r_out_m = setup.radius_m + params.isolation_shell_m;
  const double in2 = r_in_m * r_in_m, out2 = r_out_m * r_out_m;
  const Eigen::Vector3d up_B = setup.frame.R_T_B.row(2).transpose();
  int count = 0;
  const double near2 = (r_out_m + kDeskewMargin_m) * (r_out_m + kDeskewMargin_m);
  for (size_t k = 0; k < gated.p_B.size(); ++k) {
    Eigen::Vector3d d = gated.p_B[k] - c;
    if (d.squaredNorm() >= near2) continue;
    if (setup.deskew.active) d = to_reference(setup.deskew, gated.p_B[k], gated.t_s[k]) - c;
    const double d2 = d.squaredNorm();
    if (d2 <= in2 || d2 >= out2) continue;
    const double h_m = d.dot(up_B);
    if (h_m > 0 && d2 - h_m * h_m < kWireColumn_m * kWireColumn_m) continue;
    ++count;
  }
  if (count > 2 + static_cast<int>(params.max_shell_fraction * static_cast<double>(inliers)))
    return {NoFixReason::kLookAlike, "surfaces around the candidate: part of a larger object"};
  return {};
}

/// Method.md step 4: the free-radius algebraic sphere, eq. 7 and the radius tolerance. The
/// inliers are the whole cluster.
Rejection evaluate_paper(std::span<const uint32_t> cluster, const FrameSetup& setup, const Candidates& cands,
                         FitPoints& fit, std::vector<uint32_t>& inliers, Candidate& cand) {
  gather(cluster, cands, fit);
  const SphereFit alg = fit_sphere_algebraic(fit.p_B);
  if (!alg.ok) return {NoFixReason::kFitFailed, "algebraic sphere fit degenerate"};
  if (const Rejection r = paper_statistic_above_j(fit.p_B, alg, setup.params)) return r;
  if (const Rejection r = paper_radius_outside_tolerance(alg, setup.radius_m, setup.params)) return r;
  double sum_e2 = 0;
  for (const auto& q : fit.p_B) {
    const double e_m = (q - alg.centre_m).norm() - alg.radius_m;
    sum_e2 += e_m * e_m;
  }
  cand.ok = true;
  cand.centre_B_m = alg.centre_m;
  cand.radius_m = alg.radius_m;
  cand.free_radius_m = alg.radius_m;
  cand.rms_m = std::sqrt(sum_e2 / static_cast<double>(fit.p_B.size()));
  cand.method = FixMethod::kPaperAlgebraic;
  cand.inliers = static_cast<int>(cluster.size());
  inliers.assign(cluster.begin(), cluster.end());
  return {};
}

/// The fixed-radius fit (through MSAC when the cluster carries outliers) and the look-alike tests.
Rejection evaluate_refined(std::span<const uint32_t> cluster, const FrameSetup& setup, const Candidates& cands,
                           const GatedPoints& gated, const RingElevations& elevations, FitPoints& fit_points,
                           std::vector<uint32_t>& inliers, Candidate& cand) {
  const TargetParams& params = setup.params;
  const double radius_m = setup.radius_m;
  const double sigma_m = params.range_noise_m;
  GeometricFit fit = best_fixed_radius_fit(cluster, cands, radius_m, fit_points);
  if (!fit.ok) return {NoFixReason::kFitFailed, "fixed-radius fit did not converge"};
  cand.method = FixMethod::kFixedRadius;
  select_inliers(cluster, cands, fit.centre_m, radius_m, kOutlierSigmas * sigma_m, inliers);
  const size_t outliers = cluster.size() - inliers.size();
  if (outliers > std::max<size_t>(1, cluster.size() / 50)) {
    if (refit_through_msac(cluster, cands, params, radius_m, fit_points, inliers, fit))
      cand.method = FixMethod::kFixedRadiusMsac;
    select_inliers(cluster, cands, fit.centre_m, radius_m, kOutlierSigmas * sigma_m, inliers);
  }
  if (const Rejection r = mostly_off_sphere(inliers.size(), cluster.size(), params)) return r;
  gather(inliers, cands, fit_points);
  fit = fit_sphere_fixed_radius(fit_points.p_B, {}, fit.centre_m, radius_m);
  if (!fit.ok) return {NoFixReason::kFitFailed, "fixed-radius refit did not converge"};
  if (const Rejection r = rms_too_large(fit, params)) return r;
  cand.chi2_per_dof = weighted_chi2_per_dof(fit_points, fit.centre_m, radius_m, sigma_m);
  if (const Rejection r = residuals_beyond_noise(cand.chi2_per_dof, fit_points.p_B.size())) return r;
  if (const Rejection r = concave_cap(fit, inliers, cands, sigma_m)) return r;
  if (const Rejection r = too_few_rings(inliers, cands, params)) return r;
  const FreeRadius free = free_radius_estimate(fit_points, fit.centre_m, radius_m, sigma_m);
  if (free.ok && free.sigma_m < radius_m) {
    cand.free_radius_m = free.radius_m;
    cand.free_radius_sigma_m = free.sigma_m;
  }
  if (const Rejection r = free_radius_differs(free, radius_m, params)) return r;
  if (const Rejection r = rings_missing(fit.centre_m, inliers, cands, elevations, setup)) return r;
  if (const Rejection r = surfaces_around(fit.centre_m, inliers.size(), gated, setup)) return r;
  cand.ok = true;
  cand.centre_B_m = fit.centre_m;
  cand.radius_m = radius_m;
  cand.rms_m = fit.rms_residual_m;
  cand.inliers = static_cast<int>(inliers.size());
  return {};
}

// --- Step 4: clusters and the choice among them ----------------------------------------------

/// The paper keeps the radius closest to the target's; refined mode the sphere nearest the
/// prediction, else the one with the most inliers. Lower is better.
double candidate_score(const Candidate& cand, const FrameSetup& setup) {
  if (!setup.refined) return std::abs(cand.radius_m - setup.radius_m);
  if (setup.frame.predicted_c_B_m) return (cand.centre_B_m - *setup.frame.predicted_c_B_m).norm();
  return -cand.inliers;
}

Rejection outside_prediction_gate(const Candidate& cand, const TargetFrame& frame) {
  if (frame.predicted_c_B_m && (cand.centre_B_m - *frame.predicted_c_B_m).norm() > frame.prediction_gate_m)
    return {NoFixReason::kInconsistent, "sphere found outside the prediction gate"};
  return {};
}

/// With a prediction, a refused cluster nearer to it than any before gives the refusal to report.
void note_if_nearest(const Rejection& r, std::span<const uint32_t> cluster, const Candidates& cands,
                     const Eigen::Vector3d& predicted_c_B_m, RejectionLog& log) {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (uint32_t i : cluster) centroid += cands.p_B[i];
  const double d_m = (centroid / static_cast<double>(cluster.size()) - predicted_c_B_m).norm();
  if (d_m < log.nearest_distance_m) {
    log.nearest_distance_m = d_m;
    log.nearest = r;
  }
}

/// Step 4 over the candidates of the arcs listed (all, or those near the prediction): the 3-D
/// DBSCAN, each cluster through its mode's tests, and the best survivor, whose inliers are left in
/// best_inliers. `considered` counts the clusters tested.
bool find_sphere(const FrameSetup& setup, bool near_prediction, ExtractionWorkspace& w, RejectionLog& log,
                 int& considered, Candidate& best) {
  const TargetFrame& frame = setup.frame;
  const TargetParams& params = setup.params;
  const Candidates& cands = w.candidates;
  ClusterScratch& s = w.cluster_scratch;
  s.subset.clear();
  s.subset_p_B.clear();
  for (const auto& arc : cands.arcs) {
    if (near_prediction && (arc.centroid_B - *frame.predicted_c_B_m).norm() > params.tracking_gate_m + setup.radius_m)
      continue;
    for (uint32_t i = arc.begin; i < arc.begin + arc.count; ++i) {
      s.subset.push_back(i);
      s.subset_p_B.push_back(cands.p_B[i]);
    }
  }
  if (s.subset.empty()) return false;
  w.stats.candidate_points = static_cast<int>(s.subset.size());
  const int clusters = dbscan_3d(s.subset_p_B, params.cluster_eps_m, params.cluster_min_points, s.labels, s.grid);
  w.stats.clusters = clusters;
  double best_score = std::numeric_limits<double>::infinity();
  group_by_label(s.labels, clusters, s.offsets, s.members);
  for (int c = 0; c < clusters; ++c) {
    s.cluster.clear();
    for (uint32_t m = s.offsets[static_cast<size_t>(c)]; m < s.offsets[static_cast<size_t>(c) + 1]; ++m)
      s.cluster.push_back(s.subset[s.members[m]]);
    if (static_cast<int>(s.cluster.size()) < params.cluster_min_points) {
      record(log, {NoFixReason::kNoCluster, "clusters smaller than cluster_min_points"});
      continue;
    }
    ++considered;
    Candidate cand;
    const Rejection refused =
        setup.refined ? evaluate_refined(s.cluster, setup, cands, w.gated, w.ring_elevation_rad, w.fit, s.inliers, cand)
                      : evaluate_paper(s.cluster, setup, cands, w.fit, s.inliers, cand);
    if (refused) {
      record(log, refused);
      if (frame.predicted_c_B_m) note_if_nearest(refused, s.cluster, cands, *frame.predicted_c_B_m, log);
      continue;
    }
    if (setup.refined) {
      if (const Rejection r = outside_prediction_gate(cand, frame)) {
        record(log, r);
        continue;
      }
    }
    const double score = candidate_score(cand, setup);
    if (score < best_score) {
      best_score = score;
      best = cand;
      s.best_inliers = s.inliers;
    }
  }
  return best.ok;
}

// --- The fix record ----------------------------------------------------------------------------

/// The chosen sphere's inliers as the fix's points; their origins and rings for the final fit.
void take_inliers(std::span<const uint32_t> idx, const Candidates& cands, TargetFix& out, FitPoints& fit) {
  out.points_B.clear();
  out.point_unit.clear();
  fit.origin_B.clear();
  fit.ring.clear();
  for (uint32_t i : idx) {
    out.points_B.push_back(cands.p_B[i]);
    out.point_unit.push_back(cands.unit[i]);
    fit.origin_B.push_back(cands.origin_B[i]);
    fit.ring.push_back(cands.ring[i]);
  }
}

/// Every gated point on the chosen sphere (within 3 sigma of its surface, on the side the unit
/// sees), not only those of ring arcs that passed the curvature filter: short arcs near the
/// outline carry the most information about the centre. Replaces the fix's points when it is more.
void harvest_sphere_points(const Eigen::Vector3d& c, const FrameSetup& setup, const GatedPoints& gated,
                           TargetFix& out, FitPoints& fit) {
  const Deskew& deskew = setup.deskew;
  const double band_m = kOutlierSigmas * setup.params.range_noise_m;
  const double r_lo_m = setup.radius_m - band_m, r_hi_m = setup.radius_m + band_m;
  const double near2 = (r_hi_m + kDeskewMargin_m) * (r_hi_m + kDeskewMargin_m);
  size_t found = 0;
  for (size_t k = 0; k < gated.p_B.size(); ++k) {
    if ((gated.p_B[k] - c).squaredNorm() >= near2) continue;
    const Eigen::Vector3d q = deskew.active ? to_reference(deskew, gated.p_B[k], gated.t_s[k]) : gated.p_B[k];
    const double d_m = (q - c).norm();
    if (d_m > r_lo_m && d_m < r_hi_m) ++found;
  }
  if (found <= out.points_B.size()) return;
  out.points_B.clear();
  out.point_unit.clear();
  fit.origin_B.clear();
  fit.ring.clear();
  for (size_t k = 0; k < gated.p_B.size(); ++k) {
    if ((gated.p_B[k] - c).squaredNorm() >= near2) continue;
    const Eigen::Vector3d q = deskew.active ? to_reference(deskew, gated.p_B[k], gated.t_s[k]) : gated.p_B[k];
    const double d_m = (q - c).norm();
    if (!(d_m > r_lo_m && d_m < r_hi_m)) continue;
    const size_t u = gated.unit[k];
    const Eigen::Vector3d o0 = setup.frame.units[u].T_B_L.translation();
    const Eigen::Vector3d o = deskew.active ? to_reference(deskew, o0, gated.t_s[k]) : o0;
    if ((q - c).dot(o - c) <= 0) continue;  // the far side cannot be seen: not a return of the sphere
    out.points_B.push_back(q);
    out.point_unit.push_back(static_cast<uint8_t>(u));
    fit.origin_B.push_back(o);
    fit.ring.push_back(gated.ring[k]);
  }
}

/// A unit's returns this far inside or outside the fix's sphere may still be of the target: a unit
/// knocked by half a degree sees it 5-9 cm away at 6-10 m.
constexpr double kUnitShell_m = 0.12;
/// A unit's own centre is kept when its 3-D standard deviation is below this, and from two rings
/// or more: one ring of known radius gives the centre's height from the ring's size alone, which
/// the range noise biases by centimetres at 8 m.
constexpr double kUnitCentreMaxStd_m = 0.05;

/// Refined mode: each unit's own known-radius centre from its visible returns within kUnitShell_m of
/// the fix's sphere, then again from those within the noise band of the unit's own sphere; kept
/// when its standard deviation is below kUnitCentreMaxStd_m.
void measure_units(const Eigen::Vector3d& c, const FrameSetup& setup, const GatedPoints& gated,
                   ExtractionWorkspace::UnitScratch& s, TargetFix& out) {
  const Deskew& deskew = setup.deskew;
  const double R = setup.radius_m, sigma_m = setup.params.range_noise_m;
  const double near2 = (R + kUnitShell_m + kDeskewMargin_m) * (R + kUnitShell_m + kDeskewMargin_m);
  for (int u = 0; u < out.unit_count; ++u) {
    UnitUsage& usage = out.units[static_cast<size_t>(u)];
    s.near.clear();
    s.near_ring.clear();
    const Eigen::Vector3d o0 = setup.frame.units[static_cast<size_t>(u)].T_B_L.translation();
    for (size_t k = 0; k < gated.p_B.size(); ++k) {
      if (gated.unit[k] != u || (gated.p_B[k] - c).squaredNorm() >= near2) continue;
      const Eigen::Vector3d q = deskew.active ? to_reference(deskew, gated.p_B[k], gated.t_s[k]) : gated.p_B[k];
      const double d_m = (q - c).norm();
      if (d_m < R - kUnitShell_m || d_m > R + kUnitShell_m) continue;
      const Eigen::Vector3d o = deskew.active ? to_reference(deskew, o0, gated.t_s[k]) : o0;
      if ((q - c).dot(o - c) <= 0) continue;  // the far side: not a return of the sphere
      s.near.push_back(q);
      s.near_ring.push_back(gated.ring[k]);
    }
    if (s.near.size() < 6) continue;
    GeometricFit g = fit_sphere_fixed_radius(s.near, {}, c, R);
    if (!g.ok) continue;
    s.own.clear();
    uint64_t rings = 0;
    for (size_t k = 0; k < s.near.size(); ++k)
      if (std::abs((s.near[k] - g.centre_m).norm() - R) < kOutlierSigmas * sigma_m) {
        s.own.push_back(s.near[k]);
        rings |= uint64_t{1} << (s.near_ring[k] % 64);
      }
    const int n_rings = std::popcount(rings);
    if (n_rings < 2 || s.own.size() < 6) continue;
    g = fit_sphere_fixed_radius(s.own, {}, g.centre_m, R);
    if (!g.ok || !g.centre_m.allFinite()) continue;
    const double fit_sigma_m = std::max(sigma_m, g.rms_residual_m);
    const double std_3d_m = fit_sigma_m * std::sqrt(std::max(0.0, g.normal_inverse.topLeftCorner<3, 3>().trace()));
    if (!(std_3d_m < kUnitCentreMaxStd_m)) continue;
    usage.centre_ok = true;
    usage.centre_rings = n_rings;
    usage.centre_points = static_cast<int>(s.own.size());
    usage.centre_B_m = g.centre_m;
    // One or two lines on a cap fix the centre along them through small chord differences, where
    // the linearised covariance is optimistic (as for the fix itself, widen_few_ring_vertical):
    // their std is taken twice as large.
    const double inflation = n_rings <= 2 ? 4.0 : 1.0;
    usage.centre_cov_B_m2 = inflation * fit_sigma_m * fit_sigma_m * g.normal_inverse.topLeftCorner<3, 3>();
  }
}

/// Refined mode's final fit: fixed radius, each point weighted by its incidence. Two passes, as
/// the weights depend on the normals at the centre; the weights stay in fit.weight.
void weighted_final_fit(std::span<const Eigen::Vector3d> points, double radius_m, FitPoints& fit, Eigen::Vector3d& c,
                        double& rms_m) {
  for (int pass = 0; pass < 2; ++pass) {
    fit.weight.resize(points.size());
    for (size_t k = 0; k < points.size(); ++k) {
      const Eigen::Vector3d n = (points[k] - c).normalized();
      const Eigen::Vector3d d = (points[k] - fit.origin_B[k]).normalized();
      fit.weight[k] = 1.0 / std::max(kMinIncidenceCos2Fit, n.dot(d) * n.dot(d));
    }
    const GeometricFit g = fit_sphere_fixed_radius(points, fit.weight, c, radius_m);
    if (!g.ok) break;
    c = g.centre_m;
    rms_m = g.rms_residual_m;
  }
}

/// sigma^2 (sum w n n^T)^-1 from the centre's information, widened by chi^2/dof when the
/// residuals exceed the range noise; the identity when the points do not determine the centre.
Eigen::Matrix3d centre_covariance(const Eigen::Matrix3d& info, double chi2, size_t points, double sigma_m) {
  const double dof = std::max(1.0, static_cast<double>(points) - 3.0);
  const double inflation = std::max(1.0, chi2 / dof);
  Eigen::FullPivLU<Eigen::Matrix3d> lu(info);
  return lu.isInvertible() ? Eigen::Matrix3d(sigma_m * sigma_m * inflation * lu.inverse())
                           : Eigen::Matrix3d(Eigen::Matrix3d::Identity());
}

/// The range along each ray, from the weighted fit's centre: replaces centre and covariance when
/// it converges near it on most of the returns (the fix's rms stays the weighted fit's). A jump of
/// more than the radius, or a centre that keeps fewer than kRayRangeMinKeptFraction of the
/// returns, is a fit that left them.
void ray_range_final_fit(std::span<const Eigen::Vector3d> points, double radius_m, double sigma_m,
                         const FitPoints& fit, Eigen::Vector3d& c, Eigen::Matrix3d& cov_B_m2) {
  const RayRangeFit r = fit_sphere_ray_range(points, fit.origin_B, c, radius_m, kRayRangeGateSigmas * sigma_m, kRayRangeMinIncidenceCos);
  if (!r.fit.ok || !((r.fit.centre_m - c).norm() < radius_m)) return;
  if (static_cast<double>(r.used) < kRayRangeMinKeptFraction * static_cast<double>(points.size())) return;
  const double dof = std::max(1.0, static_cast<double>(r.used) - 3.0);
  const double chi2_per_dof = r.chi2_per_sigma2 / (sigma_m * sigma_m) / dof;
  // Ranges that do not fit a sphere of this radius (a look-alike of another size) leave the
  // weighted fit's centre and covariance as they were: its gate and tracker already judge those.
  if (!(chi2_per_dof <= kRayRangeMaxChi2PerDof)) return;
  c = r.fit.centre_m;
  const double inflation = std::max(1.0, chi2_per_dof);
  cov_B_m2 = sigma_m * sigma_m * inflation * r.fit.normal_inverse.topLeftCorner<3, 3>();
}

/// The covariance of a weighted fixed-radius fit (refined mode).
Eigen::Matrix3d weighted_fit_covariance(std::span<const Eigen::Vector3d> points, std::span<const double> weights,
                                        const Eigen::Vector3d& c, double radius_m, double sigma_m) {
  Eigen::Matrix3d info = Eigen::Matrix3d::Zero();
  double chi2 = 0;
  for (size_t k = 0; k < points.size(); ++k) {
    const Eigen::Vector3d dv = points[k] - c;
    const Eigen::Vector3d n = dv.normalized();
    const double e_m = dv.norm() - radius_m;
    info.noalias() += weights[k] * n * n.transpose();
    chi2 += weights[k] * e_m * e_m / (sigma_m * sigma_m);
  }
  return centre_covariance(info, chi2, points.size(), sigma_m);
}

/// The covariance the paper's method implies: unit weights, the range noise as the residual.
Eigen::Matrix3d unweighted_fit_covariance(std::span<const Eigen::Vector3d> points, const Eigen::Vector3d& c,
                                          double sigma_m) {
  Eigen::Matrix3d info = Eigen::Matrix3d::Zero();
  for (const auto& q : points) {
    const Eigen::Vector3d n = (q - c).normalized();
    info.noalias() += n * n.transpose();
  }
  return centre_covariance(info, 0, points.size(), sigma_m);
}

/// Points and distinct rings per unit among the fix's points.
void count_unit_usage(std::span<const uint8_t> point_ring, TargetFix& out) {
  std::array<uint64_t, kMaxUnits> mask{};
  for (size_t k = 0; k < out.points_B.size(); ++k) {
    const size_t u = out.point_unit[k] % kMaxUnits;
    ++out.units[u].points;
    mask[u] |= uint64_t{1} << (point_ring[k] % 64);
  }
  out.rings_total = 0;
  for (size_t u = 0; u < kMaxUnits; ++u) {
    out.units[u].rings = std::popcount(mask[u]);
    out.rings_total += out.units[u].rings;
  }
}

/// Whether the fix's scan lines cross the sphere at one height: their mean heights (along up_B)
/// within kOneHeightSpreadPerRadius of the radius, as with one line per unit and the units' lines
/// level with each other.
bool lines_at_one_height(const Eigen::Vector3d& up_B, double radius_m, std::span<const uint8_t> point_ring,
                         const TargetFix& out) {
  std::array<double, 2 * kFewRings> sum_m{}, count{};
  std::array<int, 2 * kFewRings> key{};
  size_t lines = 0;
  for (size_t k = 0; k < out.points_B.size(); ++k) {
    const int id = static_cast<int>(out.point_unit[k] % kMaxUnits) * 64 + point_ring[k] % 64;
    size_t j = 0;
    while (j < lines && key[j] != id) ++j;
    if (j == lines) {
      if (lines == key.size()) return false;
      key[lines++] = id;
    }
    sum_m[j] += up_B.dot(out.points_B[k]);
    count[j] += 1;
  }
  if (lines == 0) return false;
  double lo = 1e9, hi = -1e9;
  for (size_t j = 0; j < lines; ++j) {
    lo = std::min(lo, sum_m[j] / count[j]);
    hi = std::max(hi, sum_m[j] / count[j]);
  }
  return hi - lo < kOneHeightSpreadPerRadius * radius_m;
}

/// Two scan lines on a cap fix the centre across them well, but along the vertical only through
/// the lines' small chord differences, where the linearised covariance is optimistic: over the
/// sweep of random worlds the vertical error of such fixes is about twice its Gauss-Newton std
/// (three or more lines: about one). Refined mode widens that direction accordingly.
/// Two lines also fit a centre on the other side of them nearly as well (the chords match a
/// centre above the lines or below them): at 12 m a fix 10-14 cm off with a 2 cm std was
/// seen, so the vertical std of such a fix is at least a quarter of the radius (half the radius
/// made the S-curve's pose invalid a quarter of the time for fixes that were right).
///
/// Lines at one height (lines_at_one_height) fix the height far less: the same chords fit a
/// centre the same distance above them or below, and the ranges tell the two apart only through
/// small differences between the lines. Such a fix's vertical std is at least
/// kOneHeightMinVerticalStdPerRadius of the radius (with the centre anywhere within a radius of
/// the lines the RMS is R / sqrt(3)). Over the random worlds these fixes had been up to 14 cm off a
/// 12 cm sphere while stating 3 cm. Neither moving the centre to the lines' height nor picking
/// the side whose ranges fit better did as well (docs/decisions.md, "Lines at one height").
void widen_few_ring_vertical(const FrameSetup& setup, const FitPoints& fit, TargetFix& out) {
  if (out.rings_total > kFewRings || !out.cov_B_m2.allFinite()) return;
  const double radius_m = setup.radius_m;
  const Eigen::Vector3d up_B = setup.frame.R_T_B.row(2).transpose();
  const double var_up_m2 = up_B.dot(out.cov_B_m2 * up_B);
  const double min_std_m = (lines_at_one_height(up_B, radius_m, fit.ring, out) ? kOneHeightMinVerticalStdPerRadius
                                                                              : kFewRingsMinVerticalStdPerRadius) *
                           radius_m;
  const double wanted_m2 = std::max(kFewRingsVerticalVarianceFactor * var_up_m2, min_std_m * min_std_m);
  out.cov_B_m2 += (wanted_m2 - var_up_m2) * up_B * up_B.transpose();
}

/// The chosen sphere to the output record: the final fit (refined: harvested points, weighted),
/// its covariance and the points used.
void write_fix(const Candidate& cand, const FrameSetup& setup, ExtractionWorkspace& w, TargetFix& out) {
  const auto& idx = w.cluster_scratch.best_inliers;
  const Candidates& cands = w.candidates;
  double t_s = 0;
  for (uint32_t i : idx) t_s += cands.t_s[i];
  t_s /= static_cast<double>(idx.size());
  if (setup.deskew.active) t_s = setup.deskew.t_ref_s;  // the points were brought there
  take_inliers(idx, cands, out, w.fit);
  if (setup.refined) harvest_sphere_points(cand.centre_B_m, setup, w.gated, out, w.fit);
  const double sigma_m = setup.params.range_noise_m;
  Eigen::Vector3d c = cand.centre_B_m;
  double rms_m = cand.rms_m;
  if (setup.refined) {
    weighted_final_fit(out.points_B, setup.radius_m, w.fit, c, rms_m);
    out.cov_B_m2 = weighted_fit_covariance(out.points_B, w.fit.weight, c, setup.radius_m, sigma_m);
    if (setup.params.ray_range_fit) ray_range_final_fit(out.points_B, setup.radius_m, sigma_m, w.fit, c, out.cov_B_m2);
  } else {
    out.cov_B_m2 = unweighted_fit_covariance(out.points_B, c, sigma_m);
  }
  out.valid = true;
  out.t_s = t_s;
  out.c_B_m = c;
  out.radius_m = cand.radius_m;
  out.free_radius_m = cand.free_radius_m;
  out.free_radius_sigma_m = cand.free_radius_sigma_m;
  out.chi2_per_dof = cand.chi2_per_dof;
  out.rms_residual_m = rms_m;
  out.method = cand.method;
  out.reason = NoFixReason::kNone;
  out.detail.clear();
  count_unit_usage(w.fit.ring, out);
  if (setup.refined) {
    widen_few_ring_vertical(setup, w.fit, out);
    measure_units(c, setup, w.gated, w.unit_scratch, out);
  }
}

void clear_fix(const TargetFrame& frame, TargetFix& out) {
  out.valid = false;
  out.t_s = 0;
  out.method = FixMethod::kNone;
  out.reason = NoFixReason::kNone;
  out.detail.clear();
  out.from_tracking_gate = false;
  out.radius_m = out.free_radius_m = out.free_radius_sigma_m = out.rms_residual_m = out.chi2_per_dof = 0;
  out.cov_B_m2.setIdentity();
  out.candidates = 0;
  out.rings_total = 0;
  out.units.fill({});
  out.unit_count = static_cast<int>(std::min<size_t>(frame.units.size(), kMaxUnits));
  out.points_B.clear();
  out.point_unit.clear();
}

void fail(const Rejection& r, TargetFix& out) {
  out.valid = false;
  out.reason = r.reason;
  out.detail = r.why;
  out.points_B.clear();
  out.point_unit.clear();
}

/// Before step 4: a frame with nothing gated, or no ring arc, has nothing to cluster.
Rejection nothing_to_cluster(const ExtractionStats& stats, const Candidates& cands) {
  if (stats.gated_points == 0)
    return stats.input_points == 0 ? Rejection{NoFixReason::kNoPoints, "no points"}
                                   : Rejection{NoFixReason::kNoRingArcs, "every point was gated out"};
  if (cands.arcs.empty()) return {NoFixReason::kNoRingArcs, "no ring arc with the target's curvature"};
  return {};
}

/// Steps 1-4 over the whole frame; on no fix, the refusal that says most: the one of the cluster
/// nearest a prediction, else the furthest stage reached.
void search_whole_frame(const FrameSetup& setup, ExtractionWorkspace& w, RejectionLog& log, TargetFix& out) {
  gate_frame(setup, TrackingBall{}, w);
  out.t_s = setup.deskew.t_ref_s;
  if (const Rejection r = nothing_to_cluster(w.stats, w.candidates)) {
    fail(r, out);
    return;
  }
  log.furthest = std::max(log.furthest, NoFixReason::kNoRingArcs);
  Candidate best;
  if (find_sphere(setup, false, w, log, out.candidates, best)) {
    write_fix(best, setup, w, out);
    return;
  }
  if (log.nearest && log.nearest_distance_m < setup.params.tracking_gate_m + setup.radius_m) {
    fail(log.nearest, out);
    return;
  }
  fail({log.furthest == NoFixReason::kNoRingArcs ? NoFixReason::kNoCluster : log.furthest,
        log.furthest_why ? log.furthest_why : "no candidate"},
       out);
}

/// Method.md as the paper has it: one search of the whole frame, no motion compensation.
void extract_paper(const TargetFrame& frame, const TargetModel& target, const TargetParams& params,
                   ExtractionWorkspace& w, TargetFix& out) {
  clear_fix(frame, out);
  const FrameSetup setup{frame, params, target.radius_m, false, make_deskew(frame, params, false)};
  RejectionLog log;
  search_whole_frame(setup, w, log, out);
}

/// The refinements: de-skewed points, and with a prediction a first pass over the points near it
/// only (a few thousand of the frame's ~86,000), which finds the target in almost every frame;
/// the whole frame is searched only when it does not.
void extract_refined(const TargetFrame& frame, const TargetModel& target, const TargetParams& params,
                     ExtractionWorkspace& w, TargetFix& out) {
  clear_fix(frame, out);
  const FrameSetup setup{frame, params, target.radius_m, true, make_deskew(frame, params, true)};
  RejectionLog log;
  if (params.tracking && frame.predicted_c_B_m) {
    gate_frame(setup, tracking_ball(*frame.predicted_c_B_m, params, target.radius_m), w);
    out.t_s = setup.deskew.t_ref_s;
    Candidate best;
    if (!w.candidates.arcs.empty() && find_sphere(setup, true, w, log, out.candidates, best)) {
      write_fix(best, setup, w, out);
      out.from_tracking_gate = true;
      return;
    }
  }
  search_whole_frame(setup, w, log, out);
}

}  // namespace

void extract_target(const TargetFrame& frame, const TargetModel& target, const TargetParams& params,
                    ExtractionWorkspace& workspace, TargetFix& out) {
  if (params.mode == PerceptionMode::kRefined)
    extract_refined(frame, target, params, workspace, out);
  else
    extract_paper(frame, target, params, workspace, out);
}

}  // namespace rhpos::perception
