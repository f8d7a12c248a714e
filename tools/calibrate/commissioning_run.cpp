#include "tools/calibrate/commissioning_run.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <Eigen/Geometry>

#include "config/loader.hpp"
#include "config/localizer_params.hpp"
#include "drivers/ins/capture.hpp"
#include "drivers/lidar/pcap_source.hpp"
#include "fusion/frames.hpp"
#include "perception/sphere_fit.hpp"
#include "perception/target_extraction.hpp"

namespace rhpos::calib {

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

bool parse_number(const std::string& cell, double& v) {
  char* end = nullptr;
  v = std::strtod(cell.c_str(), &end);
  return !cell.empty() && end == cell.c_str() + cell.size() && std::isfinite(v);
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) {
    const auto a = cell.find_first_not_of(" \t\r"), b = cell.find_last_not_of(" \t\r");
    cells.push_back(a == std::string::npos ? "" : cell.substr(a, b - a + 1));
  }
  if (!line.empty() && line.back() == ',') cells.emplace_back();
  return cells;
}

/// One unit at one station: each frame's centre and the points of its fit, in L.
struct UnitFrames {
  std::vector<Vector3d> c_L;
  std::vector<Vector3d> points_L;
  std::vector<int> rings;
  std::vector<size_t> first_point;  ///< each frame's points start here in points_L
};

/// The unit's sphere at the station: one known-radius fit of every frame's returns together, by
/// the range each ray should have measured to the sphere. A unit puts two or three of its lines on
/// the target, and the vertical of a two-line centre rests on small differences of the lines'
/// chords: a frame's fit is biased there by millimetres, by the distance residual's own bias
/// (range noise at incidence theta puts a point sigma^2 sin^2(theta) / 2R outside the sphere on
/// average) and by which returns the frame's shell kept. The range along the ray is what the unit
/// measures, with the range noise and no bias; a frame's centre only picks the returns near it.
UnitSighting pooled_fit(const UnitFrames& f, double radius_m, double range_noise_m) {
  UnitSighting s;
  const size_t n = f.c_L.size();
  if (n < 5) return s;  // too few frames to tell a steady sphere
  // The start, and the frames kept: those near the median centre (not a look-alike, nor a fit
  // that put the centre on the wrong side of its two lines).
  Vector3d med;
  for (int a = 0; a < 3; ++a) {
    std::vector<double> v;
    for (const auto& c : f.c_L) v.push_back(c[a]);
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    med[a] = v[v.size() / 2];
  }
  std::vector<Vector3d> points;
  double rings = 0;
  int kept = 0;
  for (size_t i = 0; i < n; ++i) {
    if ((f.c_L[i] - med).norm() > 0.05) continue;
    const size_t end = i + 1 < n ? f.first_point[i + 1] : f.points_L.size();
    points.insert(points.end(), f.points_L.begin() + static_cast<long>(f.first_point[i]),
                  f.points_L.begin() + static_cast<long>(end));
    ++kept;
    rings += f.rings[i];
  }
  if (kept < 5) return s;
  constexpr double kMinIncidenceCos = 0.3;  // nearer the limb a ray's range turns with every micron
  const double gate_m = 4 * range_noise_m;
  Vector3d c = med;
  Matrix3d info = Matrix3d::Zero();
  double chi2 = 0;
  size_t used = 0;
  for (int it = 0; it < 12; ++it) {
    info.setZero();
    Vector3d g = Vector3d::Zero();
    chi2 = 0;
    used = 0;
    for (const auto& p : points) {
      const double range = p.norm();
      if (range <= 0) continue;
      const Vector3d d = p / range;
      const double a = d.dot(c);
      const double disc = a * a - c.squaredNorm() + radius_m * radius_m;
      if (disc <= 0) continue;
      const double root = std::sqrt(disc);
      if (root < kMinIncidenceCos * radius_m) continue;
      const double predicted = a - root;
      const double e = range - predicted;
      if (std::abs(e) > gate_m) continue;
      const Vector3d J = d - (a * d - c) / root;  // d(predicted)/dc
      info += J * J.transpose();
      g += J * e;
      chi2 += e * e / (range_noise_m * range_noise_m);
      ++used;
    }
    if (used < 20) return s;
    const Vector3d dc = info.ldlt().solve(g);
    if (!dc.allFinite()) return s;
    c += dc;
    if (dc.norm() < 1e-8) break;
  }
  Eigen::FullPivLU<Matrix3d> lu(info);
  if (!lu.isInvertible() || (c - med).norm() > 0.05) return s;
  const double dof = std::max(1.0, static_cast<double>(used) - 3.0);
  s.seen = true;
  s.c_L_m = c;
  s.cov_L_m2 = range_noise_m * range_noise_m * std::max(1.0, chi2 / dof) * lu.inverse();
  s.frames = kept;
  s.frames_dropped = static_cast<int>(n) - kept;
  s.rings = rings / kept;
  return s;
}

}  // namespace

bool read_stations(const std::string& path, std::vector<StationRow>& out, std::string& error) {
  out.clear();
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    error = "cannot read " + path + " (expected STATIONS.csv: t_start,t_end,x,y,z[,yaw_deg,pitch_deg])";
    return false;
  }
  // The adjustment is dense (6 parameters a station): a hundred stations take seconds, a thousand
  // would take gigabytes. A commissioning makes 4-20.
  constexpr size_t kMaxBytes = 1 << 20, kMaxStations = 100;
  std::vector<StationRow> rows;
  std::string line;
  int n = 0;
  size_t bytes = 0;
  auto fail = [&](int at, const std::string& what) {
    error = path + ":" + std::to_string(at) + ": " + what;
    return false;
  };
  bool header = false;
  bool with_attitude = false;
  while (std::getline(in, line)) {
    ++n;
    bytes += line.size() + 1;
    if (bytes > kMaxBytes) return fail(n, "the file passes 1 MB; expected at most 100 stations");
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string> cells = split(line);
    if (!header) {
      const std::string h5 = "t_start,t_end,x,y,z", h7 = h5 + ",yaw_deg,pitch_deg";
      std::string joined;
      for (size_t i = 0; i < cells.size(); ++i) joined += (i ? "," : "") + cells[i];
      if (joined != h5 && joined != h7)
        return fail(n, "found header '" + line + "', expected '" + h5 + "' or '" + h7 + "'");
      with_attitude = joined == h7;
      header = true;
      continue;
    }
    const size_t want = with_attitude ? 7 : 5;
    // A station without a surveyed attitude leaves its last two cells empty.
    const bool blank_attitude = with_attitude && cells.size() == 7 && cells[5].empty() && cells[6].empty();
    if (cells.size() != want)
      return fail(n, "found " + std::to_string(cells.size()) + " cells, expected " + std::to_string(want));
    StationRow r;
    r.line = n;
    double v[7] = {0, 0, 0, 0, 0, 0, 0};
    static const char* names[7] = {"t_start", "t_end", "x", "y", "z", "yaw_deg", "pitch_deg"};
    for (size_t i = 0; i < want; ++i) {
      if (i >= 5 && blank_attitude) continue;
      if (!parse_number(cells[i], v[i]))
        return fail(n, std::string(names[i]) + ": found '" + cells[i] + "', expected a number");
    }
    r.t_start_s = v[0];
    r.t_end_s = v[1];
    r.x_m = v[2];
    r.y_m = v[3];
    r.z_m = v[4];
    if (with_attitude && !blank_attitude) {
      if (std::abs(v[6]) > 45) return fail(n, "pitch_deg: found " + cells[6] + ", expected -45..45");
      r.yaw_deg = fusion::wrap_deg(v[5]);
      r.pitch_deg = v[6];
    }
    if (!(r.t_end_s > r.t_start_s)) return fail(n, "t_end must be after t_start");
    if (std::abs(r.x_m) > 1e4 || std::abs(r.y_m) > 1e4 || std::abs(r.z_m) > 1e4)
      return fail(n, "x, y, z: expected tunnel coordinates within 10 km of the target");
    if (!rows.empty() && r.t_start_s < rows.back().t_end_s)
      return fail(n, "this station starts before the one above ends; expected stations in time order, apart");
    rows.push_back(r);
    if (rows.size() > kMaxStations) return fail(n, "more than 100 stations; expected 4-20 (docs/commissioning.md)");
  }
  if (!header) {
    error = path + ": empty; expected the header t_start,t_end,x,y,z[,yaw_deg,pitch_deg] and a row per station";
    return false;
  }
  out = std::move(rows);
  return true;
}

bool gather_observations(const GatherOptions& o, AdjustmentInput& out, GatherSummary& summary, std::string& error) {
  // A 16-line unit puts two lines on a 0.3 m sphere to about 6 m; the reference point is a few
  // metres ahead of the units.
  constexpr double kTargetReachM = 12.0;
  namespace fs = std::filesystem;
  out = {};
  summary = {};
  const fs::path run(o.run_dir);
  std::error_code ec;
  if (!fs::is_directory(run, ec)) {
    error = o.run_dir + ": not a directory (expected a recorded run folder: lidar.pcap, ins.log, config.yaml)";
    return false;
  }
  const config::LoadResult loaded = config::load_config_file((run / "config.yaml").string());
  if (!loaded.ok()) {
    error = config::format_errors(loaded.errors, (run / "config.yaml").string());
    return false;
  }
  config::Config cfg = loaded.config;
  if (cfg.survey.targets.empty()) {
    error = (run / "config.yaml").string() + ": survey.targets is empty (expected the target the stations see)";
    return false;
  }
  if (!read_stations(o.stations_csv, summary.stations, error)) return false;
  if (summary.stations.size() < 4) {
    error = o.stations_csv + ": " + std::to_string(summary.stations.size()) +
            " station(s); expected at least 4 (docs/commissioning.md)";
    return false;
  }
  summary.config = cfg;
  const size_t units = cfg.lidar.units.size();
  for (const auto& u : cfg.lidar.units) {
    out.unit_names.push_back(u.name);
    out.nominal_units.push_back(u.extrinsics);
  }
  out.nominal_ins = cfg.ins.extrinsics.rotation_deg;
  out.ref_B_m = fusion::vec3(cfg.body.reference_point_m);

  const auto& first = cfg.survey.targets.front();
  const auto& tn = cfg.survey.tunnel;
  const fusion::TunnelFrame tunnel = fusion::TunnelFrame::from_survey(
      first.latitude_deg, first.longitude_deg, first.altitude_m, tn.azimuth_deg, tn.grade_deg, tn.cross_fall_deg);
  std::vector<Vector3d> targets_T;
  for (const auto& t : cfg.survey.targets)
    targets_T.push_back(tunnel.p_T_from_lla(t.latitude_deg, t.longitude_deg, t.altitude_m));
  targets_T.front().setZero();

  const size_t K = summary.stations.size();
  out.stations.resize(K);
  for (size_t k = 0; k < K; ++k) {
    const StationRow& r = summary.stations[k];
    StationObservation& s = out.stations[k];
    s.line = r.line;
    s.t_start_s = r.t_start_s;
    s.t_end_s = r.t_end_s;
    s.p_T_ref_m = {r.x_m, r.y_m, r.z_m};
    s.yaw_deg = r.yaw_deg;
    s.pitch_deg = r.pitch_deg;
    // The targets in view: every surveyed one a unit can put two lines on from here.
    for (size_t i = 0; i < targets_T.size(); ++i)
      if ((targets_T[i] - s.p_T_ref_m).norm() < kTargetReachM) {
        TargetSighting t;
        t.target_T_m = targets_T[i];
        t.target_id = cfg.survey.targets[i].id;
        t.units.resize(units);
        s.targets.push_back(t);
      }
  }
  auto station_at = [&](double t_s) -> int {
    for (size_t k = 0; k < K; ++k)
      if (t_s >= summary.stations[k].t_start_s && t_s <= summary.stations[k].t_end_s) return static_cast<int>(k);
    return -1;
  };

  // INS: the attitude over each station, averaged on the rotation group.
  std::vector<std::vector<Eigen::Quaterniond>> attitudes(K);
  const ins::DecoderOptions dopt = ins::DecoderOptions::from_config(cfg.ins);
  const auto ins_summary = ins::decode_capture_file(
      (run / "ins.log").string(), dopt,
      [&](const ins::Decoded& d, bool timed) {
        if (!timed || d.outcome != ins::Outcome::kUsed || !d.has_nav || !d.nav.has_attitude) return;
        const int k = station_at(d.t_s);
        if (k < 0) return;
        const Matrix3d R_T_I =
            fusion::R_T_B_from_ins(tunnel, d.nav.heading_deg, d.nav.pitch_deg, d.nav.roll_deg, Matrix3d::Identity());
        attitudes[k].emplace_back(R_T_I);
      },
      error);
  if (!ins_summary) return false;
  if (ins_summary->format != ins::CaptureFormat::kInsLog) {
    error = (run / "ins.log").string() + ": lines have no receive-time prefix (expected '<seconds>.<microseconds> <sentence>')";
    return false;
  }
  for (size_t k = 0; k < K; ++k) {
    StationObservation& s = out.stations[k];
    const auto& q = attitudes[k];
    if (q.size() < 2) {
      error = o.stations_csv + ":" + std::to_string(s.line) + ": the INS gave " + std::to_string(q.size()) +
              " attitude(s) in this station's time; expected its samples (are the times on the run's clock?)";
      return false;
    }
    Eigen::Vector4d sum = Eigen::Vector4d::Zero();
    for (const auto& x : q) sum += (x.coeffs().dot(q.front().coeffs()) < 0 ? -1.0 : 1.0) * x.coeffs();
    Eigen::Quaterniond mean;
    mean.coeffs() = sum.normalized();
    Vector3d sq = Vector3d::Zero();
    for (const auto& x : q) {
      const Eigen::AngleAxisd d(mean.inverse() * x);
      sq += (d.angle() * d.axis()).cwiseAbs2();
    }
    s.R_T_I = mean.toRotationMatrix();
    s.ins_samples = static_cast<int>(q.size());
    const double n = static_cast<double>(q.size());
    s.ins_mean_std_deg = std::sqrt(sq.maxCoeff() / (n - 1) / n) * fusion::kRadToDeg;
  }

  // LiDAR: each unit's revolutions in a station, through the extraction alone, one unit a frame.
  const perception::PerceptionStageParams stage = config::perception_stage_params(cfg);
  perception::TargetParams params = stage.perception;
  params.mode = perception::PerceptionMode::kRefined;  // the known-radius fit and its covariance
  const Matrix3d R_I_B_nominal =
      fusion::rotation_from_ypr({out.nominal_ins.yaw, out.nominal_ins.pitch, out.nominal_ins.roll});
  std::vector<std::vector<std::vector<UnitFrames>>> frames(K);  // by station, target, unit
  for (size_t k = 0; k < K; ++k) frames[k].assign(out.stations[k].targets.size(), std::vector<UnitFrames>(units));
  summary.revolutions.assign(units, 0);
  summary.fixes.assign(units, 0);
  perception::ExtractionWorkspace workspace;
  perception::TargetFix fix;
  lidar::PcapSource pcap(cfg.lidar, cfg.logging.repeat_interval_s);
  if (!pcap.open((run / "lidar.pcap").string(), error)) return false;
  const double t_first = summary.stations.front().t_start_s, t_last = summary.stations.back().t_end_s;
  const lidar::RevolutionSink sink = [&](perception::Revolution& r) {
    if (r.unit < 0 || static_cast<size_t>(r.unit) >= units || r.points.empty()) return;
    const int k = station_at(r.t_start_s);
    if (k < 0 || station_at(r.t_end_s) != k) return;
    const auto u = static_cast<size_t>(r.unit);
    ++summary.revolutions[u];
    const StationObservation& s = out.stations[static_cast<size_t>(k)];
    const perception::UnitScan scan{&r, stage.T_B_L[u]};
    perception::TargetFrame frame;
    frame.units = std::span<const perception::UnitScan>(&scan, 1);
    frame.R_T_B = s.R_T_I * R_I_B_nominal;
    const Vector3d p_T_B = s.p_T_ref_m - frame.R_T_B * out.ref_B_m;
    frame.prediction_gate_m = 0.5;  // the nominal rig is within a degree and a few centimetres
    const Eigen::Isometry3d T_L_B = stage.T_B_L[u].inverse();
    for (size_t t = 0; t < s.targets.size(); ++t) {
      frame.predicted_c_B_m = frame.R_T_B.transpose() * (s.targets[t].target_T_m - p_T_B);
      perception::extract_target(frame, stage.target, params, workspace, fix);
      if (!fix.valid || fix.rings_total < 2 || fix.method == perception::FixMethod::kPaperAlgebraic) continue;
      if ((fix.c_B_m - *frame.predicted_c_B_m).norm() > frame.prediction_gate_m) continue;
      ++summary.fixes[u];
      UnitFrames& f = frames[static_cast<size_t>(k)][t][u];
      f.c_L.push_back(T_L_B * fix.c_B_m);
      f.rings.push_back(fix.rings_total);
      f.first_point.push_back(f.points_L.size());
      // Every return near the frame's sphere, not only those its fit kept (their choice follows
      // the frame's own error).
      const Vector3d c_L = T_L_B * fix.c_B_m;
      const double near_m = stage.target.radius_m + 0.1;
      for (const auto& p : r.points) {
        const Vector3d q(p.x_m, p.y_m, p.z_m);
        if ((q - c_L).squaredNorm() < near_m * near_m) f.points_L.push_back(q);
      }
    }
  };
  double next_progress_s = 0;
  while (pcap.step(sink)) {
    const double t = pcap.last_time_s();
    if (o.on_progress && t - t_first >= next_progress_s) {
      o.on_progress(std::clamp(t - t_first, 0.0, t_last - t_first), t_last - t_first);
      next_progress_s = t - t_first + 1.0;
    }
    if (t > t_last + 1.0) break;  // nothing after the last station is used
  }
  uint64_t revolutions = 0;
  for (uint64_t n : summary.revolutions) revolutions += n;
  if (!pcap.reader_error().empty() && revolutions == 0) {
    error = (run / "lidar.pcap").string() + ": " + pcap.reader_error();
    return false;
  }
  for (size_t k = 0; k < K; ++k)
    for (size_t t = 0; t < out.stations[k].targets.size(); ++t)
      for (size_t u = 0; u < units; ++u)
        out.stations[k].targets[t].units[u] = pooled_fit(frames[k][t][u], stage.target.radius_m, params.range_noise_m);
  return true;
}

}  // namespace rhpos::calib
