#include "tools/simulator/inspect.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>

#include "config/loader.hpp"
#include "drivers/lidar/decoder.hpp"
#include "drivers/lidar/pcap.hpp"
#include "fusion/frames.hpp"
#include "tools/plot/plot.hpp"
#include "tools/simulator/target_geometry.hpp"
#include "tools/simulator/truth.hpp"

namespace rhpos::sim {

bool inspect_run(const std::string& run_dir, InspectResult& out, std::string& error, double tolerance_m,
                 const std::function<void(double done_s)>& on_progress) {
  out = {};
  const std::filesystem::path dir(run_dir);
  const config::LoadResult loaded = config::load_config_file((dir / "config.yaml").string());
  if (!loaded.ok()) {
    error = config::format_errors(loaded.errors, (dir / "config.yaml").string());
    return false;
  }
  const config::Config& cfg = loaded.config;
  TruthTrack truth;
  if (std::filesystem::exists(dir / "truth.csv")) {
    if (!truth.load((dir / "truth.csv").string(), error)) return false;
    out.has_truth = true;
  }
  const auto& first = cfg.survey.targets.front();
  const auto& tn = cfg.survey.tunnel;
  const auto tunnel = fusion::TunnelFrame::from_survey(first.latitude_deg, first.longitude_deg, first.altitude_m,
                                                       tn.azimuth_deg, tn.grade_deg, tn.cross_fall_deg);
  std::vector<Eigen::Vector3d> targets_T;
  for (size_t i = 0; i < cfg.survey.targets.size(); ++i) {
    const auto& t = cfg.survey.targets[i];
    targets_T.push_back(i == 0 ? Eigen::Vector3d::Zero()
                               : tunnel.p_T_from_lla(t.latitude_deg, t.longitude_deg, t.altitude_m));
  }
  const Eigen::Vector3d ref_B(cfg.body.reference_point_m[0], cfg.body.reference_point_m[1],
                              cfg.body.reference_point_m[2]);
  const double radius = cfg.target.radius_m;

  std::vector<std::unique_ptr<lidar::UnitDecoder>> decoders;
  std::map<int, size_t> by_port;
  for (size_t i = 0; i < cfg.lidar.units.size(); ++i) {
    decoders.push_back(std::make_unique<lidar::UnitDecoder>(cfg.lidar.units[i], static_cast<int>(i)));
    by_port[cfg.lidar.units[i].port] = i;
  }

  auto on_revolution = [&](perception::Revolution& rev) {
    if (!out.has_truth || rev.points.empty()) return;
    const double t_mid = 0.5 * (rev.t_start_s + rev.t_end_s);
    TruthRow row;
    if (!truth.at(t_mid, row)) return;
    const auto& u = cfg.lidar.units[rev.unit];
    const auto& e = u.extrinsics;
    const Eigen::Isometry3d T_B_L = fusion::T_B_S_from_extrinsics(
        Eigen::Vector3d(e.position_m[0], e.position_m[1], e.position_m[2]),
        {e.rotation_deg.yaw, e.rotation_deg.pitch, e.rotation_deg.roll});
    const Eigen::Isometry3d T_L_T = (T_T_B_from_truth(row, ref_B) * T_B_L).inverse();
    std::array<double, 16> elevation{};
    for (int k = 0; k < 16; ++k)
      elevation[k] = u.elevation_deg.size() == 16 ? u.elevation_deg[k] : lidar::kStandardElevationDeg[k];
    const auto& profile = lidar::timing_profile(u.profile);
    const double step_deg = 360.0 * lidar::kNominalRotationHz * profile.firing_sequence_us * 1e-6;
    for (size_t k = 0; k < targets_T.size(); ++k) {
      const Eigen::Vector3d c = T_L_T * targets_T[k];
      TargetRevolution tr;
      tr.unit = rev.unit;
      tr.revolution = rev.index;
      tr.t_s = t_mid;
      tr.target_id = cfg.survey.targets[k].id;
      tr.distance_m = c.norm();
      uint32_t ring_mask = 0;
      for (const auto& p : rev.points) {
        const double d = (Eigen::Vector3d(p.x_m, p.y_m, p.z_m) - c).norm();
        if (std::abs(d - radius) > tolerance_m) continue;
        ++tr.points;
        ring_mask |= 1u << (p.ring & 15);
      }
      tr.rings = std::popcount(ring_mask);
      const TargetCoverage cov = expected_coverage(c, radius, elevation, step_deg);
      tr.expected_rings = cov.rings;
      tr.expected_points = cov.points;
      out.targets.push_back(tr);
    }
  };

  lidar::PcapReader reader;
  if (!reader.open((dir / "lidar.pcap").string(), error)) return false;
  lidar::PcapDatagram dg;
  double first_t_s = -1, next_progress_s = 0;
  while (reader.next(dg)) {
    if (first_t_s < 0) first_t_s = dg.t_s;
    if (on_progress && dg.t_s - first_t_s >= next_progress_s) {
      on_progress(dg.t_s - first_t_s);
      next_progress_s = dg.t_s - first_t_s + 1.0;
    }
    const auto it = by_port.find(dg.dst_port);
    if (it == by_port.end()) {
      ++out.skipped_datagrams;
      continue;
    }
    decoders[it->second]->push(dg.payload, dg.t_s, on_revolution);
  }
  for (auto& d : decoders) {
    d->flush(on_revolution);
    const lidar::UnitCounters c = d->counters();
    InspectUnit u;
    u.name = d->name();
    u.port = d->unit().port;
    u.packets = c[lidar::Counter::kPackets];
    u.revolutions = c[lidar::Counter::kRevolutions];
    u.points = c[lidar::Counter::kPoints];
    u.bad_packets = c.bad_packets();
    u.finding = d->profile_check().finding();
    out.units.push_back(u);
  }
  return true;
}

std::string format_inspect_table(const InspectResult& r, double bin_m) {
  std::string s;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%-10s %6s %9s %12s %14s %6s\n", "unit", "port", "packets", "revolutions", "points",
                "bad");
  s += buf;
  for (const auto& u : r.units) {
    std::snprintf(buf, sizeof buf, "%-10s %6d %9llu %12llu %14llu %6llu\n", u.name.c_str(), u.port,
                  static_cast<unsigned long long>(u.packets), static_cast<unsigned long long>(u.revolutions),
                  static_cast<unsigned long long>(u.points), static_cast<unsigned long long>(u.bad_packets));
    s += buf;
    if (!u.finding.empty()) s += "  " + u.finding + "\n";
  }
  if (!r.has_truth) {
    s += "\nno truth.csv: the targets' places in the unit frames are unknown, rings on target not counted\n";
    return s;
  }
  s += "\nrings and points on the target per revolution (measured / closed form), by unit-to-target distance\n";
  std::snprintf(buf, sizeof buf, "%-10s %6s %11s %5s %11s %11s %12s %12s\n", "unit", "target", "distance_m", "revs",
                "rings", "rings_cf", "points", "points_cf");
  s += buf;
  struct Acc {
    int n = 0;
    double rings = 0, rings_cf = 0, points = 0, points_cf = 0;
  };
  std::map<std::tuple<int, int, long>, Acc> bins;
  for (const auto& t : r.targets) {
    auto& a = bins[{t.unit, t.target_id, std::lround(std::floor(t.distance_m / bin_m))}];
    ++a.n;
    a.rings += t.rings;
    a.rings_cf += t.expected_rings;
    a.points += t.points;
    a.points_cf += t.expected_points;
  }
  for (const auto& [key, a] : bins) {
    const auto [unit, target, bin] = key;
    char range[32];
    std::snprintf(range, sizeof range, "%.1f-%.1f", bin * bin_m, (bin + 1) * bin_m);
    const std::string name = unit < static_cast<int>(r.units.size()) ? r.units[unit].name : std::to_string(unit);
    std::snprintf(buf, sizeof buf, "%-10s %6d %11s %5d %11.2f %11.2f %12.1f %12.1f\n", name.c_str(), target, range, a.n,
                  a.rings / a.n, a.rings_cf / a.n, a.points / a.n, a.points_cf / a.n);
    s += buf;
  }
  return s;
}

std::string format_inspect_csv(const InspectResult& r) {
  std::string s = "unit,revolution,t_s,target_id,distance_m,rings,points,expected_rings,expected_points\n";
  char buf[256];
  for (const auto& t : r.targets) {
    std::snprintf(buf, sizeof buf, "%d,%llu,%.6f,%d,%.4f,%d,%d,%d,%.2f\n", t.unit,
                  static_cast<unsigned long long>(t.revolution), t.t_s, t.target_id, t.distance_m, t.rings, t.points,
                  t.expected_rings, t.expected_points);
    s += buf;
  }
  return s;
}

bool write_inspect_plot(const InspectResult& r, const std::string& path, std::string& error) {
  plot::Figure rings, points;
  rings.title = "Laser lines on the target per revolution";
  rings.x_label = "unit to target distance (m)";
  rings.y_label = "rings";
  points.title = "Points on the target per revolution";
  points.x_label = "unit to target distance (m)";
  points.y_label = "points";
  std::vector<std::pair<double, double>> cf_rings, cf_points;
  for (size_t u = 0; u < r.units.size(); ++u) {
    std::vector<double> d, nr, np;
    for (const auto& t : r.targets) {
      if (t.unit != static_cast<int>(u) || t.expected_rings == 0) continue;
      d.push_back(t.distance_m);
      nr.push_back(t.rings);
      np.push_back(t.points);
      cf_rings.emplace_back(t.distance_m, t.expected_rings);
      cf_points.emplace_back(t.distance_m, t.expected_points);
    }
    rings.add_scatter(r.units[u].name, d, nr).color = plot::palette(u);
    points.add_scatter(r.units[u].name, d, np).color = plot::palette(u);
  }
  auto closed_form = [](plot::Figure& f, std::vector<std::pair<double, double>> v) {
    std::sort(v.begin(), v.end());
    std::vector<double> x, y;
    for (const auto& [a, b] : v) {
      x.push_back(a);
      y.push_back(b);
    }
    auto& s = f.add_scatter("closed form", x, y);
    s.color = plot::Color{60, 60, 60};
    s.marker_radius_px = 1.5;
  };
  closed_form(rings, cf_rings);
  closed_form(points, cf_points);
  return plot::save_grid({rings, points}, 1, path, error);
}

}  // namespace rhpos::sim
