/// PCL's RANSAC sphere against the refined extraction, on the same synthetic frames and the same
/// gated points. Each frame (three units, ~86,000 points, range noise 2 cm, a person with a helmet
/// near the target, a duct, the machine's own body) goes through `extract_target` twice:
///   full    - refined, full search, no prediction (acquisition);
///   tracked - refined with the prediction at the true centre and a 0.6 m prediction gate (the
///             same prior knowledge PCL's crop below is given).
/// The points the full search's range gate and body mask kept then go to
/// pcl::SACSegmentation<pcl::PointXYZ> (SACMODEL_SPHERE, SAC_RANSAC, radius limits 0.12-0.18 m):
///   NearTarget             - the gated points within 0.6 m of the true centre;
///   GatedCloud             - every gated point of the frame (what our ring stage starts from),
///                            samples drawn within one diameter;
///   GatedCloudUnrefined    - the same without PCL's final coefficient refinement.
/// Every frame is seeded and visited exactly once, so the counters are the same on every run:
/// per method (full_, tracked_, pcl_) the answer rate, wrong answers (centre more than a radius
/// from the truth), medians of the 3-D centre error (cm) overall and per distance bin, its 95th
/// percentile, the median ratio of the error to the known-radius bound of the fit's own points
/// (method.md), the median CPU time per frame (the thread's CPU clock, like perception_benchmark);
/// PCL's no-model fraction and radius; and the ratios PCL / ours of median error and median time.
/// Our time is the whole extraction from the raw frame; PCL's is setInputCloud + segment() (and
/// the k-d tree when used) on the prepared cloud only. The time column is PCL's CPU time per frame.
/// Run: build-*/tests/perception/perception_pcl_benchmark

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <ctime>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <benchmark/benchmark.h>
#include <pcl/ModelCoefficients.h>
#include <pcl/PointIndices.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/sample_consensus/method_types.h>
#include <pcl/sample_consensus/model_types.h>
#include <pcl/segmentation/sac_segmentation.h>

#include "perception/sphere_fit.hpp"
#include "perception/target_extraction.hpp"
#include "tests/perception/synthetic_rig.hpp"

namespace {

using namespace rhpos::perception;

constexpr std::array<double, 7> kNominalDistances_m = {3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0};
constexpr int kFramesPerDistance = 30;
constexpr int kFrames = static_cast<int>(kNominalDistances_m.size()) * kFramesPerDistance;
constexpr double kRangeNoise_m = 0.02;
constexpr double kNearTarget_m = 0.6;
// PCL settings. Radius limits 12-18 cm around the 15 cm target. The inlier band is 2 sigma of the
// range noise, the same band as our known-radius MSAC (TargetParams::ransac_inlier_m). PCL's
// default of 50 iterations is too few for 4-point samples on a cap; 1000 with the default
// probability 0.99 lets RANSAC's adaptive stop end early on the near-target clouds (mostly target
// points) and bounds the whole-cloud case. Coefficients are refined on the inliers (PCL's default,
// Levenberg-Marquardt with free radius). Seeds: PCL's fixed 12345 (random = false).
constexpr double kPclRadiusMin_m = 0.12, kPclRadiusMax_m = 0.18;
constexpr double kPclThreshold_m = 0.04;
constexpr int kPclMaxIterations = 1000;
// On the whole gated cloud (thousands of points, the target a few dozen) four points drawn anywhere
// almost never span a 12-18 cm sphere, and every such sample is skipped; PCL's remedy is to draw
// the other three within a distance of the first (a k-d tree over the cloud): one diameter.
constexpr double kPclSamplesMaxDist_m = 0.3;
constexpr double kWrongFix_m = 0.15;  ///< a centre farther than one radius from the truth is another object
constexpr std::array<double, 4> kBins_m = {3.0, 5.0, 7.0, 9.0};
constexpr std::array<const char*, 4> kBinSuffix = {"_3m", "_5m", "_7m", "_9m"};

double cpu_now_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

/// Frame i: a nominal distance with the exact distance, the machine's yaw and its lateral offset
/// jittered so that the rings fall differently on the target from frame to frame.
testing::SyntheticRig rig_for(int i, std::mt19937_64& rng, double& distance_m) {
  const double nominal = kNominalDistances_m[static_cast<size_t>(i / kFramesPerDistance)];
  std::uniform_real_distribution<double> jitter(-0.5, 0.5);
  const double d = std::clamp(nominal + jitter(rng), 3.0, 9.0);
  distance_m = d;
  auto rig = testing::SyntheticRig::paper_rig(d);
  rig.range_noise_m = kRangeNoise_m;
  rig.people.push_back({0.9, 1.5, 0.22, rig.floor_z_m, rig.floor_z_m + 1.62});
  rig.spheres.push_back({{0.9, 1.5, rig.floor_z_m + 1.72}, 0.14, 0.0});
  rig.ducts.push_back({-rig.half_width_m + 0.45, rig.roof_z_m - 0.45, 0.4});
  rig.body.yaw_deg = 5.0 * (d - 6.0) + 4.0 * jitter(rng);
  rig.body.p_T_B_m.x() += 0.6 * jitter(rng);
  return rig;
}

double median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

double percentile(std::vector<double> v, int pct) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, v.size() * static_cast<size_t>(pct) / 100)];
}

size_t bin_of(double distance_m) {
  size_t best = 0;
  for (size_t b = 1; b < kBins_m.size(); ++b)
    if (std::abs(distance_m - kBins_m[b]) < std::abs(distance_m - kBins_m[best])) best = b;
  return best;
}

/// The points extract_target's range gate and body mask kept (refined mode, no tracking ball),
/// recomputed from the surfaces it found, with its float arithmetic; returns how many it kept in
/// all, and appends those within `crop_m` of `centre_B` to `cloud`.
size_t gated_points(const TargetFrame& frame, const TargetParams& p, const ExtractionStats& stats,
                    const Eigen::Vector3d& centre_B, double crop_m, pcl::PointCloud<pcl::PointXYZ>& cloud) {
  size_t kept = 0;
  const Eigen::Vector3f c = centre_B.cast<float>();
  const auto crop2 = static_cast<float>(crop_m * crop_m);
  for (size_t u = 0; u < frame.units.size() && u < static_cast<size_t>(kMaxUnits); ++u) {
    const UnitScan& scan = frame.units[u];
    if (scan.revolution == nullptr) continue;
    const TunnelSurfaces& s = stats.surfaces[u];
    const Eigen::Matrix3f R_T_L = (frame.R_T_B * scan.T_B_L.linear()).cast<float>();
    const Eigen::Matrix3f R_B_L = scan.T_B_L.linear().cast<float>();
    const Eigen::Vector3f t_B_L = scan.T_B_L.translation().cast<float>();
    const auto min_r = static_cast<float>(p.min_range_m), max_r = static_cast<float>(p.max_range_m);
    const auto lo_x = static_cast<float>(s.left_x_m + p.wall_gate_m), hi_x = static_cast<float>(s.right_x_m - p.wall_gate_m);
    const auto lo_z = static_cast<float>(s.floor_z_m + p.wall_gate_m), hi_z = static_cast<float>(s.roof_z_m - p.wall_gate_m);
    for (const LidarPoint& q : scan.revolution->points) {
      if (!(q.range_m >= min_r && q.range_m <= max_r)) continue;
      const float x = R_T_L(0, 0) * q.x_m + R_T_L(0, 1) * q.y_m + R_T_L(0, 2) * q.z_m;
      if (!(x > lo_x && x < hi_x)) continue;
      const float z = R_T_L(2, 0) * q.x_m + R_T_L(2, 1) * q.y_m + R_T_L(2, 2) * q.z_m;
      if (!(z > lo_z && z < hi_z)) continue;
      const Eigen::Vector3f pb = R_B_L * Eigen::Vector3f(q.x_m, q.y_m, q.z_m) + t_B_L;
      bool in_body = false;
      for (int b = 0; b < p.body_mask_count && !in_body; ++b) {
        const auto& box = p.body_mask[static_cast<size_t>(b)];
        in_body = pb.x() >= box.min_m[0] && pb.x() <= box.max_m[0] && pb.y() >= box.min_m[1] &&
                  pb.y() <= box.max_m[1] && pb.z() >= box.min_m[2] && pb.z() <= box.max_m[2];
      }
      if (in_body) continue;
      ++kept;
      if ((pb - c).squaredNorm() < crop2) cloud.push_back(pcl::PointXYZ(pb.x(), pb.y(), pb.z()));
    }
  }
  return kept;
}

struct Tally {
  std::vector<double> err_cm, crlb_ratio, cpu_ms;
  std::array<std::vector<double>, kBins_m.size()> err_cm_by_bin;
  int answers = 0, wrong = 0;
  std::array<int, kBins_m.size()> frames_by_bin{}, answers_by_bin{}, wrong_by_bin{};

  void add(size_t bin, bool answered, const Eigen::Vector3d& centre_m, const Eigen::Vector3d& truth_m,
           double bound_m, double cpu_ms_frame) {
    cpu_ms.push_back(cpu_ms_frame);
    ++frames_by_bin[bin];
    if (!answered) return;
    ++answers;
    ++answers_by_bin[bin];
    const double e = (centre_m - truth_m).norm();
    wrong += e > kWrongFix_m;
    wrong_by_bin[bin] += e > kWrongFix_m;
    err_cm.push_back(100.0 * e);
    err_cm_by_bin[bin].push_back(100.0 * e);
    if (std::isfinite(bound_m) && bound_m > 0) crlb_ratio.push_back(e / bound_m);
  }
};

void run(benchmark::State& state, double crop_m, bool refine) {
  TargetParams params;
  params.mode = PerceptionMode::kRefined;
  params.range_noise_m = kRangeNoise_m;
  params.body_mask_count = 1;
  params.body_mask[0] = {{-1.4, -5.2, -1.0}, {1.4, 5.2, 0.85}};
  ExtractionWorkspace ws;
  TargetFix fix;
  testing::SyntheticFrame sf;
  const bool whole_cloud = !std::isfinite(crop_m);

  pcl::SACSegmentation<pcl::PointXYZ> seg(false);
  seg.setModelType(pcl::SACMODEL_SPHERE);
  seg.setMethodType(pcl::SAC_RANSAC);
  seg.setRadiusLimits(kPclRadiusMin_m, kPclRadiusMax_m);
  seg.setDistanceThreshold(kPclThreshold_m);
  seg.setMaxIterations(kPclMaxIterations);
  seg.setOptimizeCoefficients(refine);
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
  if (whole_cloud) seg.setSamplesMaxDist(kPclSamplesMaxDist_m, tree);
  pcl::PointIndices inliers;
  pcl::ModelCoefficients coefficients;
  std::vector<Eigen::Vector3d> inlier_points;

  Tally full, tracked, pcl;
  std::vector<double> radius_cm, cloud_points;
  int i = 0;
  for (auto _ : state) {
    if (i >= kFrames) {
      state.SkipWithError("more iterations than frames");
      break;
    }
    std::mt19937_64 rng(0x5EED0000u + static_cast<uint64_t>(i));
    double distance_m = 0;
    const testing::SyntheticRig rig = rig_for(i, rng, distance_m);
    testing::make_frame(rig, static_cast<uint64_t>(i % kFramesPerDistance), rng, sf);
    const Eigen::Vector3d truth = rig.target_c_B(sf.t_s);
    const size_t bin = bin_of(distance_m);
    // Ours with the prediction the tracker would give (here the truth, the same prior as PCL's
    // crop): its search starts within tracking_gate_m of it and refuses fixes beyond the 0.6 m gate.
    TargetFrame predicted = sf.frame;
    predicted.predicted_c_B_m = truth;
    predicted.prediction_gate_m = kNearTarget_m;
    // The workspace grows its buffers on the first frame; time a steady state, as the daemon runs.
    if (i == 0) {
      extract_target(predicted, TargetModel{}, params, ws, fix);
      extract_target(sf.frame, TargetModel{}, params, ws, fix);
    }

    double c0 = cpu_now_s();
    extract_target(predicted, TargetModel{}, params, ws, fix);
    double ms = 1e3 * (cpu_now_s() - c0);
    tracked.add(bin, fix.valid, fix.c_B_m, truth,
                fix.valid ? known_radius_crlb_m(fix.points_B, fix.c_B_m, kRangeNoise_m) : 0.0, ms);

    // Last, the full search: its workspace then holds the surfaces and the count of the whole gate.
    c0 = cpu_now_s();
    extract_target(sf.frame, TargetModel{}, params, ws, fix);
    ms = 1e3 * (cpu_now_s() - c0);
    full.add(bin, fix.valid, fix.c_B_m, truth,
             fix.valid ? known_radius_crlb_m(fix.points_B, fix.c_B_m, kRangeNoise_m) : 0.0, ms);

    cloud->clear();
    const size_t kept = gated_points(sf.frame, params, ws.stats, truth, crop_m, *cloud);
    if (kept != static_cast<size_t>(ws.stats.gated_points)) {
      state.SkipWithError("the recomputed range gate disagrees with the extraction's gated point count");
      break;
    }
    cloud_points.push_back(static_cast<double>(cloud->size()));

    c0 = cpu_now_s();
    if (whole_cloud) tree->setInputCloud(cloud);
    seg.setInputCloud(cloud);
    seg.segment(inliers, coefficients);
    ms = 1e3 * (cpu_now_s() - c0);
    state.SetIterationTime(1e-3 * ms);
    const bool model = !inliers.indices.empty() && coefficients.values.size() == 4;
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    double bound_m = 0;
    if (model) {
      centre = {coefficients.values[0], coefficients.values[1], coefficients.values[2]};
      radius_cm.push_back(100.0 * coefficients.values[3]);
      inlier_points.clear();
      for (int k : inliers.indices) {
        const auto& q = (*cloud)[static_cast<size_t>(k)];
        inlier_points.emplace_back(q.x, q.y, q.z);
      }
      bound_m = known_radius_crlb_m(inlier_points, centre, kRangeNoise_m);
    }
    pcl.add(bin, model, centre, truth, bound_m, ms);
    benchmark::DoNotOptimize(coefficients.values.data());
    ++i;
  }
  if (i == 0) return;

  const double n = static_cast<double>(i);
  auto& ctr = state.counters;
  ctr["frames"] = n;
  ctr["pcl_cloud_points"] = median(cloud_points);
  const std::array<std::pair<const char*, const Tally*>, 3> tallies = {
      {{"full_", &full}, {"tracked_", &tracked}, {"pcl_", &pcl}}};
  for (const auto& [prefix, t] : tallies) {
    const std::string pre = prefix;
    ctr[pre + "answer_rate"] = t->answers / n;
    ctr[pre + "wrong"] = t->wrong / n;
    ctr[pre + "err_cm"] = median(t->err_cm);
    ctr[pre + "err_p95_cm"] = percentile(t->err_cm, 95);
    ctr[pre + "crlb_ratio"] = median(t->crlb_ratio);
    ctr[pre + "cpu_ms"] = median(t->cpu_ms);
    for (size_t b = 0; b < kBins_m.size(); ++b) {
      const double frames_b = std::max(1, t->frames_by_bin[b]);
      ctr[pre + "err_cm" + kBinSuffix[b]] = median(t->err_cm_by_bin[b]);
      ctr[pre + "answer_rate" + kBinSuffix[b]] = t->answers_by_bin[b] / frames_b;
      ctr[pre + "wrong" + kBinSuffix[b]] = t->wrong_by_bin[b] / frames_b;
    }
  }
  for (size_t b = 0; b < kBins_m.size(); ++b) ctr[std::string("frames") + kBinSuffix[b]] = pcl.frames_by_bin[b];
  ctr["pcl_no_model"] = 1.0 - pcl.answers / n;
  ctr["pcl_radius_cm"] = median(radius_cm);
  ctr["err_ratio_pcl_full"] = median(pcl.err_cm) / median(full.err_cm);
  ctr["err_ratio_pcl_tracked"] = median(pcl.err_cm) / median(tracked.err_cm);
  ctr["time_ratio_pcl_full"] = median(pcl.cpu_ms) / median(full.cpu_ms);
  ctr["time_ratio_pcl_tracked"] = median(pcl.cpu_ms) / median(tracked.cpu_ms);
}

void BM_PclSphereNearTarget(benchmark::State& s) { run(s, kNearTarget_m, true); }
void BM_PclSphereGatedCloud(benchmark::State& s) { run(s, std::numeric_limits<double>::infinity(), true); }
void BM_PclSphereGatedCloudUnrefined(benchmark::State& s) { run(s, std::numeric_limits<double>::infinity(), false); }

BENCHMARK(BM_PclSphereNearTarget)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(kFrames);
BENCHMARK(BM_PclSphereGatedCloud)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(kFrames);
BENCHMARK(BM_PclSphereGatedCloudUnrefined)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(kFrames);

}  // namespace

BENCHMARK_MAIN();
