#include "tools/replay/truth_labels.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include <Eigen/Geometry>

#include "drivers/lidar/pcap_source.hpp"
#include "fusion/frames.hpp"

namespace rhpos::replay {

std::vector<Eigen::Vector3d> surveyed_targets_T(const config::Config& config) {
  std::vector<Eigen::Vector3d> out;
  const auto& survey = config.survey;
  if (survey.targets.empty()) return out;
  const auto& t0 = survey.targets.front();
  const fusion::TunnelFrame tunnel =
      fusion::TunnelFrame::from_survey(t0.latitude_deg, t0.longitude_deg, t0.altitude_m, survey.tunnel.azimuth_deg,
                                       survey.tunnel.grade_deg, survey.tunnel.cross_fall_deg);
  for (size_t i = 0; i < survey.targets.size(); ++i) {
    const auto& t = survey.targets[i];
    out.push_back(i == 0 ? Eigen::Vector3d::Zero() : tunnel.p_T_from_lla(t.latitude_deg, t.longitude_deg, t.altitude_m));
  }
  return out;
}

bool label_revolutions(const config::Config& config, const std::string& pcap_path, const sim::TruthTrack& truth,
                       double surface_m, std::vector<RevolutionLabel>& out, std::string& error,
                       const std::function<void(double t_end_s)>& on_revolution) {
  out.clear();
  const std::vector<Eigen::Vector3d> targets = surveyed_targets_T(config);
  std::vector<Eigen::Isometry3d> T_B_L;
  for (const auto& u : config.lidar.units) {
    const auto& r = u.extrinsics.rotation_deg;
    T_B_L.push_back(fusion::T_B_S_from_extrinsics(fusion::vec3(u.extrinsics.position_m), {r.yaw, r.pitch, r.roll}));
  }
  const Eigen::Vector3d ref_B = fusion::vec3(config.body.reference_point_m);
  const double radius_m = config.target.radius_m;
  // A point farther than this from the centre at the revolution's middle cannot be on the sphere at
  // its own time (the body moves centimetres in half a revolution).
  const double coarse_m = radius_m + 0.3;

  lidar::PcapSource source(config.lidar);
  if (!source.open(pcap_path, error)) {
    error = pcap_path + ": " + error;
    return false;
  }
  const lidar::RevolutionSink sink = [&](perception::Revolution& rev) {
    if (rev.unit < 0 || static_cast<size_t>(rev.unit) >= T_B_L.size()) return;
    RevolutionLabel label;
    label.unit = rev.unit;
    label.t_end_s = rev.t_end_s;
    label.rings_on_target.assign(targets.size(), 0);
    sim::TruthRow row;
    if (!truth.at(0.5 * (rev.t_start_s + rev.t_end_s), row)) {
      out.push_back(std::move(label));
      return;
    }
    const Eigen::Isometry3d T_mid = sim::T_T_B_from_truth(row, ref_B);
    const Eigen::Isometry3d& T_BL = T_B_L[static_cast<size_t>(rev.unit)];
    for (size_t k = 0; k < targets.size(); ++k) {
      const Eigen::Vector3d c_L = T_BL.inverse() * (T_mid.inverse() * targets[k]);
      std::array<int, 256> count{};
      for (const auto& p : rev.points) {
        const Eigen::Vector3d p_L(p.x_m, p.y_m, p.z_m);
        if ((p_L - c_L).squaredNorm() > coarse_m * coarse_m) continue;
        if (!truth.at(p.t_s, row)) continue;
        const Eigen::Vector3d p_T = sim::T_T_B_from_truth(row, ref_B) * (T_BL * p_L);
        if (std::abs((p_T - targets[k]).norm() - radius_m) < surface_m) ++count[p.ring];
      }
      for (int n : count) label.rings_on_target[k] += n >= 2;
    }
    if (on_revolution) on_revolution(label.t_end_s);
    out.push_back(std::move(label));
  };
  source.run(sink);
  std::stable_sort(out.begin(), out.end(),
                   [](const RevolutionLabel& a, const RevolutionLabel& b) { return a.t_end_s < b.t_end_s; });
  if (out.empty() && !source.reader_error().empty()) {
    error = pcap_path + ": " + source.reader_error();
    return false;
  }
  return true;
}

int frame_truth_rings(const std::vector<RevolutionLabel>& labels, size_t unit_count, double t_trigger_s,
                      double join_s) {
  std::vector<const RevolutionLabel*> latest(unit_count, nullptr);
  auto it = std::upper_bound(labels.begin(), labels.end(), t_trigger_s + 1e-6,
                             [](double t, const RevolutionLabel& l) { return t < l.t_end_s; });
  while (it != labels.begin()) {
    --it;
    if (it->t_end_s < t_trigger_s - join_s - 1e-6) break;
    const auto u = static_cast<size_t>(it->unit);
    if (u < unit_count && !latest[u]) latest[u] = &*it;
  }
  int best = 0;
  for (size_t k = 0; !labels.empty() && k < labels.front().rings_on_target.size(); ++k) {
    int sum = 0;
    for (const RevolutionLabel* l : latest)
      if (l) sum += l->rings_on_target[k];
    best = std::max(best, sum);
  }
  return best;
}

}  // namespace rhpos::replay
