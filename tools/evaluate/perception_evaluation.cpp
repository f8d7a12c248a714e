#include "tools/evaluate/perception_evaluation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <optional>

#include <Eigen/Geometry>

#include "config/loader.hpp"
#include "drivers/ins/ins_log.hpp"
#include "drivers/ins/sentence_decoder.hpp"
#include "drivers/lidar/pcap_source.hpp"
#include "fusion/frames.hpp"
#include "perception/sphere_fit.hpp"
#include "perception/target_extraction.hpp"
#include "perception/target_tracker.hpp"
#include "tools/simulator/truth.hpp"

namespace rhpos::evaluate {

using perception::PerceptionMode;

const char* mode_name(PerceptionMode mode) { return mode == PerceptionMode::kPaper ? "paper" : "refined"; }

namespace {

/// The INS navigation samples of a run, interpolated in time.
class InsTrack {
 public:
  void add(const fusion::InsSample& s) {
    if (s.has_attitude) samples_.push_back(s);
  }
  void finish() {
    std::stable_sort(samples_.begin(), samples_.end(), [](const auto& a, const auto& b) { return a.t_s < b.t_s; });
  }
  bool empty() const { return samples_.empty(); }

  /// Linear interpolation at t (heading along the shorter way round); clamps at the ends.
  fusion::InsSample at(double t_s) const {
    auto it = std::lower_bound(samples_.begin(), samples_.end(), t_s,
                               [](const fusion::InsSample& s, double t) { return s.t_s < t; });
    if (it == samples_.begin()) return samples_.front();
    if (it == samples_.end()) return samples_.back();
    const fusion::InsSample& b = *it;
    const fusion::InsSample& a = *(it - 1);
    const double u = b.t_s > a.t_s ? (t_s - a.t_s) / (b.t_s - a.t_s) : 0.0;
    fusion::InsSample s = a;
    s.t_s = t_s;
    s.heading_deg = a.heading_deg + u * fusion::wrap_deg(b.heading_deg - a.heading_deg);
    s.pitch_deg = a.pitch_deg + u * (b.pitch_deg - a.pitch_deg);
    s.roll_deg = a.roll_deg + u * (b.roll_deg - a.roll_deg);
    s.has_position = a.has_position && b.has_position;
    s.latitude_deg = a.latitude_deg + u * (b.latitude_deg - a.latitude_deg);
    s.longitude_deg = a.longitude_deg + u * (b.longitude_deg - a.longitude_deg);
    s.altitude_m = a.altitude_m + u * (b.altitude_m - a.altitude_m);
    s.has_velocity = a.has_velocity && b.has_velocity;
    s.ve_mps = a.ve_mps + u * (b.ve_mps - a.ve_mps);
    s.vn_mps = a.vn_mps + u * (b.vn_mps - a.vn_mps);
    s.vu_mps = a.vu_mps + u * (b.vu_mps - a.vu_mps);
    return s;
  }

 private:
  std::vector<fusion::InsSample> samples_;
};

double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const auto k = static_cast<size_t>(std::ceil(q * static_cast<double>(v.size()))) ;
  return v[std::min(v.size() - 1, k == 0 ? 0 : k - 1)];
}

double median(const std::vector<double>& v) {
  if (v.empty()) return 0;
  std::vector<double> s = v;
  std::sort(s.begin(), s.end());
  const size_t n = s.size();
  return n % 2 ? s[n / 2] : 0.5 * (s[n / 2 - 1] + s[n / 2]);
}

struct RunContext {
  config::Config cfg;
  fusion::TunnelFrame tunnel;
  std::vector<Eigen::Vector3d> targets_T;  ///< surveyed target centres in T
  std::vector<perception::UnitScan> scans;
  Eigen::Matrix3d R_I_B = Eigen::Matrix3d::Identity();
  Eigen::Vector3d lever_B = Eigen::Vector3d::Zero();
  Eigen::Vector3d ref_B = Eigen::Vector3d::Zero();
  InsTrack ins;
  sim::TruthTrack truth;
};

Eigen::Matrix3d R_T_B_at(const RunContext& c, double t_s) {
  const fusion::InsSample s = c.ins.at(t_s);
  return fusion::R_T_B_from_ins(c.tunnel, s.heading_deg, s.pitch_deg, s.roll_deg, c.R_I_B);
}

/// Body motion from the INS: angular rate from the attitude around t, velocity of the body origin
/// from the INS velocity and the lever arm.
perception::BodyMotion motion_at(const RunContext& c, double t_s, Eigen::Vector3d& velocity_T_mps) {
  const double h = 0.05;
  const Eigen::Matrix3d R0 = R_T_B_at(c, t_s - h), R1 = R_T_B_at(c, t_s + h), R = R_T_B_at(c, t_s);
  const Eigen::AngleAxisd aa(R0.transpose() * R1);
  perception::BodyMotion m;
  m.angular_rate_B_radps = aa.axis() * aa.angle() / (2 * h);
  const fusion::InsSample s = c.ins.at(t_s);
  Eigen::Vector3d v_T = Eigen::Vector3d::Zero();
  if (s.has_velocity) v_T = c.tunnel.R_T_N * Eigen::Vector3d(s.ve_mps, s.vn_mps, s.vu_mps);
  const Eigen::Vector3d v_B_ins = R.transpose() * v_T;
  m.velocity_B_mps = v_B_ins - m.angular_rate_B_radps.cross(c.lever_B);
  velocity_T_mps = R * m.velocity_B_mps;
  return m;
}

/// The centre of target k predicted from the INS position and the survey, if the INS has a position.
std::optional<Eigen::Vector3d> ins_prior_c_B(const RunContext& c, double t_s, size_t k) {
  const fusion::InsSample s = c.ins.at(t_s);
  if (!s.has_position) return std::nullopt;
  const Eigen::Matrix3d R = R_T_B_at(c, t_s);
  const Eigen::Vector3d p_T_B = fusion::ins_p_T_B(c.tunnel, s.latitude_deg, s.longitude_deg, s.altitude_m, R, c.lever_B);
  return Eigen::Vector3d(R.transpose() * (c.targets_T[k] - p_T_B));
}

bool true_T_T_B(const RunContext& c, double t_s, Eigen::Isometry3d& T) {
  sim::TruthRow row;
  if (!c.truth.at(t_s, row)) return false;
  T = sim::T_T_B_from_truth(row, c.ref_B);
  return true;
}

/// Distinct (unit, ring) pairs with at least two points within `surface_m` of target k's true
/// surface, each unit taken at the time it swept the target.
int truth_rings(const RunContext& c, std::span<const perception::Revolution> latest, std::span<const bool> have,
                size_t k, double surface_m) {
  const double R = c.cfg.target.radius_m;
  int rings = 0;
  for (size_t u = 0; u < latest.size(); ++u) {
    if (!have[u]) continue;
    const auto& rev = latest[u];
    Eigen::Isometry3d T;
    if (!true_T_T_B(c, 0.5 * (rev.t_start_s + rev.t_end_s), T)) continue;
    Eigen::Vector3d cb = T.inverse() * c.targets_T[k];
    // The time this unit looked at the target: the median time of points near it.
    std::vector<double> times;
    for (const auto& p : rev.points) {
      const Eigen::Vector3d pb = c.scans[u].T_B_L * Eigen::Vector3d(p.x_m, p.y_m, p.z_m);
      if ((pb - cb).squaredNorm() < 0.16) times.push_back(p.t_s);
    }
    if (times.empty()) continue;
    if (!true_T_T_B(c, median(times), T)) continue;
    cb = T.inverse() * c.targets_T[k];
    std::array<int, 64> count{};
    for (const auto& p : rev.points) {
      const Eigen::Vector3d pb = c.scans[u].T_B_L * Eigen::Vector3d(p.x_m, p.y_m, p.z_m);
      if (std::abs((pb - cb).norm() - R) < surface_m) ++count[p.ring % 64];
    }
    for (int n : count) rings += n >= 2;
  }
  return rings;
}

struct ModeState {
  PerceptionMode mode;
  perception::TargetParams params;
  perception::ExtractionWorkspace ws;
  perception::TargetTracker tracker;
  std::vector<perception::TargetTracker> trackers;  ///< one per surveyed target
  perception::TargetFix fix;
  ModeReport report;
  std::vector<double> errors_cm, ratios;
  double total_ms = 0;
  ModeState(PerceptionMode m, const perception::TargetParams& p) : mode(m), params(p), tracker(p) {
    params.mode = m;
    report.mode = m;
  }
};

}  // namespace

bool evaluate_perception(const RunFolder& run, std::span<const PerceptionMode> modes,
                         const PerceptionEvalOptions& options, PerceptionReport& out, std::string& error) {
  out = {};
  out.run_dir = run.dir;
  RunContext c;
  {
    auto loaded = config::load_config_file(run.config_yaml());
    if (!loaded.ok()) {
      error = config::format_errors(loaded.errors, run.config_yaml());
      return false;
    }
    c.cfg = std::move(loaded.config);
  }
  const auto& survey = c.cfg.survey;
  if (survey.targets.empty()) {
    error = run.config_yaml() + ": survey.targets is empty; expected at least one surveyed target";
    return false;
  }
  const auto& t0 = survey.targets.front();
  c.tunnel = fusion::TunnelFrame::from_survey(t0.latitude_deg, t0.longitude_deg, t0.altitude_m,
                                              survey.tunnel.azimuth_deg, survey.tunnel.grade_deg,
                                              survey.tunnel.cross_fall_deg);
  for (size_t i = 0; i < survey.targets.size(); ++i) {
    const auto& t = survey.targets[i];
    c.targets_T.push_back(i == 0 ? Eigen::Vector3d::Zero()
                                 : c.tunnel.p_T_from_lla(t.latitude_deg, t.longitude_deg, t.altitude_m));
  }
  for (const auto& u : c.cfg.lidar.units) {
    const auto& e = u.extrinsics;
    c.scans.push_back({nullptr, fusion::T_B_S_from_extrinsics({e.position_m[0], e.position_m[1], e.position_m[2]},
                                                              {e.rotation_deg.yaw, e.rotation_deg.pitch,
                                                               e.rotation_deg.roll})});
  }
  if (c.scans.empty() || c.scans.size() > static_cast<size_t>(perception::kMaxUnits)) {
    error = run.config_yaml() + ": " + std::to_string(c.scans.size()) + " LiDAR units; expected 1 to " +
            std::to_string(perception::kMaxUnits);
    return false;
  }
  const auto& ie = c.cfg.ins.extrinsics;
  c.R_I_B = fusion::rotation_from_ypr({ie.rotation_deg.yaw, ie.rotation_deg.pitch, ie.rotation_deg.roll});
  c.lever_B = {ie.position_m[0], ie.position_m[1], ie.position_m[2]};
  c.ref_B = {c.cfg.body.reference_point_m[0], c.cfg.body.reference_point_m[1], c.cfg.body.reference_point_m[2]};
  if (!c.truth.load(run.truth_csv(), error)) return false;
  {
    ins::InsLogReader reader(run.ins_log());
    if (!reader.ok()) {
      error = run.ins_log() + ": " + reader.error();
      return false;
    }
    ins::SentenceDecoder decoder(ins::DecoderOptions::from_config(c.cfg.ins));
    while (auto line = reader.next()) {
      const ins::Decoded& d = decoder.decode(line->sentence, line->t_s);
      if (d.has_nav) c.ins.add(d.nav);
    }
    c.ins.finish();
    if (c.ins.empty()) {
      error = run.ins_log() + ": no INS sentence with attitude; expected $GPFPD (or PASHR) lines";
      return false;
    }
  }
  out.range_noise_m = options.range_noise_m > 0 ? options.range_noise_m : c.cfg.perception.range_noise_m;

  std::vector<std::unique_ptr<ModeState>> states;
  for (PerceptionMode m : modes) states.push_back(std::make_unique<ModeState>(m, c.cfg.perception));

  const size_t n_units = c.scans.size();
  std::vector<perception::Revolution> latest(n_units);
  std::vector<bool> have_vec(n_units, false);
  std::vector<perception::UnitScan> frame_scans;
  const double radius = c.cfg.target.radius_m;
  perception::TargetModel model;
  model.radius_m = radius;

  auto process_frame = [&](double t_frame) {
    frame_scans.clear();
    std::array<bool, perception::kMaxUnits> have{};
    for (size_t u = 0; u < n_units; ++u) {
      // A unit's revolution belongs to this frame when it ended within one revolution before it.
      have[u] = have_vec[u] && latest[u].t_end_s > t_frame - 0.15 && latest[u].t_end_s <= t_frame + 1e-6;
      frame_scans.push_back({have[u] ? &latest[u] : nullptr, c.scans[u].T_B_L});
    }
    Eigen::Isometry3d T_true;
    if (!true_T_T_B(c, t_frame, T_true)) return;  // outside the truth
    int truth_ring_count = 0;
    for (size_t k = 0; k < c.targets_T.size(); ++k)
      truth_ring_count = std::max(truth_ring_count,
                                  truth_rings(c, latest, std::span<const bool>(have.data(), n_units), k,
                                              options.truth_surface_m));
    const bool eligible = truth_ring_count >= options.min_truth_rings;
    perception::TargetFrame frame;
    frame.units = frame_scans;
    frame.R_T_B = R_T_B_at(c, t_frame);
    Eigen::Vector3d v_T = Eigen::Vector3d::Zero();
    const perception::BodyMotion motion = motion_at(c, t_frame, v_T);
    for (auto& st : states) {
      ModeReport& rep = st->report;
      frame.motion.reset();
      frame.predicted_c_B_m.reset();
      frame.prediction_gate_m = std::numeric_limits<double>::infinity();
      const bool refined = st->mode == PerceptionMode::kRefined;
      int prediction = 0;
      double cpu_ms = 0;
      auto extract = [&] {
        const double a = thread_cpu_s();
        perception::extract_target(frame, model, st->params, st->ws, st->fix);
        cpu_ms += 1e3 * (thread_cpu_s() - a);
      };
      if (refined) frame.motion = motion;
      if (refined && st->params.tracking) {
        // One tracker per surveyed target, as the fused pose predicts each: the tracker's own
        // prediction when it holds a track, else the INS position's; the first target that gives a fix.
        if (st->trackers.size() != c.targets_T.size()) st->trackers.assign(c.targets_T.size(), st->tracker);
        for (size_t k = 0; k < c.targets_T.size(); ++k) {
          if (auto tp = st->trackers[k].predict(t_frame, frame.R_T_B, v_T)) {
            frame.predicted_c_B_m = *tp;
            frame.prediction_gate_m = st->params.tracking_gate_m;
            prediction = 1;
          } else if (auto q = ins_prior_c_B(c, t_frame, k)) {
            frame.predicted_c_B_m = *q;
            frame.prediction_gate_m = options.ins_prior_gate_m;
            prediction = 2;
          } else {
            continue;
          }
          extract();
          st->trackers[k].update(st->fix, R_T_B_at(c, st->fix.t_s), v_T);
          if (st->fix.valid) break;
        }
        if (prediction == 0) extract();
      } else {
        extract();
      }
      st->total_ms += cpu_ms;
      ++rep.frames;
      rep.eligible_frames += eligible;
      const perception::TargetFix& fix = st->fix;
      double prediction_error_cm = 0;
      if (frame.predicted_c_B_m) {
        prediction_error_cm = std::numeric_limits<double>::infinity();
        for (const auto& target : c.targets_T)
          prediction_error_cm = std::min(prediction_error_cm, 100 * (*frame.predicted_c_B_m - T_true.inverse() * target).norm());
      }
      if (!fix.valid) {
        ++rep.no_fix_reasons[perception::to_string(fix.reason)];
        FixRecord r;
        r.t_s = t_frame;
        r.distance_m = (T_true * c.ref_B - c.targets_T[0]).head<2>().norm();
        r.truth_rings = truth_ring_count;
        r.reason = fix.reason;
        r.detail = fix.detail;
        r.prediction = prediction;
        r.prediction_error_cm = prediction_error_cm;
        rep.records.push_back(std::move(r));
        continue;
      }
      ++rep.fixes;
      Eigen::Isometry3d T_fix;
      if (!true_T_T_B(c, fix.t_s, T_fix)) T_fix = T_true;
      double best = std::numeric_limits<double>::infinity();
      size_t k_best = 0;
      for (size_t k = 0; k < c.targets_T.size(); ++k) {
        const double e = (fix.c_B_m - T_fix.inverse() * c.targets_T[k]).norm();
        if (e < best) {
          best = e;
          k_best = k;
        }
      }
      const Eigen::Vector3d ref_T = T_fix * c.ref_B;
      FixRecord r;
      r.t_s = fix.t_s;
      r.distance_m = (ref_T - c.targets_T[k_best]).head<2>().norm();
      r.truth_rings = truth_ring_count;
      r.valid = true;
      r.error_cm = 100 * best;
      r.crlb_cm = 100 * perception::known_radius_crlb_m(fix.points_B, fix.c_B_m, out.range_noise_m);
      r.points = static_cast<int>(fix.points_B.size());
      r.rings = fix.rings_total;
      r.method = fix.method;
      r.free_radius_m = fix.free_radius_m;
      r.prediction = prediction;
      r.prediction_error_cm = prediction_error_cm;
      r.chi2_per_dof = fix.chi2_per_dof;
      if (best > options.false_fix_m) {
        ++rep.false_fixes;
      } else if (eligible) {
        ++rep.detected;
      }
      if (!eligible) ++rep.fixes_while_hidden;
      rep.records.push_back(r);
    }
  };

  lidar::PcapSource source(c.cfg.lidar);
  if (!source.open(run.lidar_pcap(), error)) {
    error = run.lidar_pcap() + ": " + error;
    return false;
  }
  const lidar::RevolutionSink sink = [&](perception::Revolution& rev) {
    if (rev.unit < 0 || static_cast<size_t>(rev.unit) >= n_units) return;
    const auto u = static_cast<size_t>(rev.unit);
    latest[u].unit = rev.unit;
    latest[u].index = rev.index;
    latest[u].t_start_s = rev.t_start_s;
    latest[u].t_end_s = rev.t_end_s;
    latest[u].points.assign(rev.points.begin(), rev.points.end());
    have_vec[u] = true;
    if (u == 0) process_frame(rev.t_end_s);
  };
  source.run(sink);

  for (auto& st : states) {
    ModeReport& rep = st->report;
    std::map<double, std::vector<const FixRecord*>> by_bin;
    std::vector<double> errors, ratios;
    for (const auto& r : rep.records) {
      if (!r.valid) continue;
      errors.push_back(r.error_cm);
      if (r.crlb_cm > 0 && std::isfinite(r.crlb_cm)) ratios.push_back(r.error_cm / r.crlb_cm);
      by_bin[2.0 * std::floor(r.distance_m / 2.0) + 1.0].push_back(&r);
    }
    rep.median_cm = median(errors);
    rep.p95_cm = percentile(errors, 0.95);
    rep.crlb_ratio_median = median(ratios);
    rep.detection_rate = rep.eligible_frames ? static_cast<double>(rep.detected) / rep.eligible_frames : 0.0;
    rep.mean_frame_ms = rep.frames ? st->total_ms / rep.frames : 0.0;
    for (const auto& [centre, list] : by_bin) {
      DistanceBin bin;
      bin.range_m = centre;
      bin.fixes = static_cast<int>(list.size());
      std::vector<double> e, b, q;
      for (const FixRecord* r : list) {
        e.push_back(r->error_cm);
        b.push_back(r->crlb_cm);
        if (r->crlb_cm > 0 && std::isfinite(r->crlb_cm)) q.push_back(r->error_cm / r->crlb_cm);
      }
      bin.median_cm = median(e);
      bin.p95_cm = percentile(e, 0.95);
      bin.crlb_median_cm = median(b);
      bin.ratio_median = median(q);
      rep.bins.push_back(bin);
    }
    out.modes.push_back(std::move(rep));
  }
  return true;
}

bool evaluate_perception(const RunFolder& run, PerceptionReport& out, std::string& error) {
  const PerceptionMode both[] = {PerceptionMode::kPaper, PerceptionMode::kRefined};
  return evaluate_perception(run, both, PerceptionEvalOptions{}, out, error);
}

namespace {

std::string num(double v, int decimals = 3) {
  if (!std::isfinite(v)) return "null";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

std::string json_string(const std::string& s) {
  std::string o = "\"";
  for (char ch : s) {
    if (ch == '"' || ch == '\\') o += '\\';
    o += ch;
  }
  return o + "\"";
}

}  // namespace

std::string perception_json_member(const PerceptionReport& report) {
  std::string o = "\"perception\": {";
  for (size_t m = 0; m < report.modes.size(); ++m) {
    const ModeReport& r = report.modes[m];
    o += m ? ",\n    " : "\n    ";
    o += json_string(mode_name(r.mode)) + ": {\"fix_error_cm\": {\"median\": " + num(r.median_cm) +
         ", \"p95\": " + num(r.p95_cm) + ", \"by_distance\": [";
    for (size_t i = 0; i < r.bins.size(); ++i) {
      const DistanceBin& b = r.bins[i];
      o += (i ? ", " : "") + std::string("{\"range_m\": ") + num(b.range_m, 1) + ", \"median\": " + num(b.median_cm) +
           ", \"crlb_median\": " + num(b.crlb_median_cm) + ", \"ratio_median\": " + num(b.ratio_median) +
           ", \"p95\": " + num(b.p95_cm) + ", \"fixes\": " + std::to_string(b.fixes) + "}";
    }
    o += "]}, \"crlb_ratio_median\": " + num(r.crlb_ratio_median) + ", \"detection_rate\": " + num(r.detection_rate, 4) +
         ", \"false_fixes\": " + std::to_string(r.false_fixes) + ", \"frames\": " + std::to_string(r.frames) +
         ", \"eligible_frames\": " + std::to_string(r.eligible_frames) + ", \"fixes\": " + std::to_string(r.fixes) +
         ", \"fixes_while_hidden\": " + std::to_string(r.fixes_while_hidden) +
         ", \"mean_frame_ms\": " + num(r.mean_frame_ms) + ", \"no_fix_reasons\": {";
    size_t k = 0;
    for (const auto& [reason, n] : r.no_fix_reasons) o += (k++ ? ", " : "") + json_string(reason) + ": " + std::to_string(n);
    o += "}}";
  }
  o += "\n  }";
  return o;
}

std::string to_json(const PerceptionReport& report) { return "{\n  " + perception_json_member(report) + "\n}\n"; }

std::string perception_frames_csv(const PerceptionReport& report) {
  std::string o = "t_s,mode,valid,error_cm,crlb_cm,distance_m,truth_rings,points,rings,method,free_radius_m,chi2_per_dof,prediction,prediction_error_cm,reason,detail\n";
  for (const auto& m : report.modes)
    for (const auto& r : m.records)
      o += num(r.t_s, 4) + "," + mode_name(m.mode) + "," + (r.valid ? "1," : "0,") + num(r.error_cm) + "," +
           num(r.crlb_cm) + "," + num(r.distance_m, 2) + "," + std::to_string(r.truth_rings) + "," +
           std::to_string(r.points) + "," + std::to_string(r.rings) + "," + perception::to_string(r.method) + "," +
           num(r.free_radius_m, 4) + "," + num(r.chi2_per_dof, 2) + "," + std::to_string(r.prediction) + "," +
           num(r.prediction_error_cm, 1) + ",\"" + perception::to_string(r.reason) + "\",\"" +
           r.detail + "\"\n";
  return o;
}

std::string perception_report_md(const PerceptionReport& report) {
  std::string o = "## Perception (" + report.run_dir + ", range noise " + num(100 * report.range_noise_m, 1) + " cm)\n\n";
  o += "| mode | frames | fixes | detection | false fixes | fixes while hidden | median cm | p95 cm | error / bound | CPU ms/frame |\n";
  o += "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  for (const auto& r : report.modes)
    o += "| " + std::string(mode_name(r.mode)) + " | " + std::to_string(r.frames) + " | " + std::to_string(r.fixes) +
         " | " + num(100 * r.detection_rate, 2) + " % (" + std::to_string(r.detected) + "/" +
         std::to_string(r.eligible_frames) + ") | " + std::to_string(r.false_fixes) + " | " +
         std::to_string(r.fixes_while_hidden) + " | " + num(r.median_cm, 2) + " | " + num(r.p95_cm, 2) + " | " +
         num(r.crlb_ratio_median, 2) + " | " + num(r.mean_frame_ms, 2) + " |\n";
  o += "\nBy distance (reference point to target, horizontal; bins 2 m wide): median error / median bound (cm), ratio\n\n";
  o += "| mode | range m | fixes | median cm | bound cm | error / bound | p95 cm |\n| --- | --- | --- | --- | --- | --- | --- |\n";
  for (const auto& r : report.modes)
    for (const auto& b : r.bins)
      o += "| " + std::string(mode_name(r.mode)) + " | " + num(b.range_m, 0) + " | " + std::to_string(b.fixes) + " | " +
           num(b.median_cm, 2) + " | " + num(b.crlb_median_cm, 2) + " | " + num(b.ratio_median, 2) + " | " +
           num(b.p95_cm, 2) + " |\n";
  for (const auto& r : report.modes) {
    if (r.no_fix_reasons.empty()) continue;
    o += "\nNo fix (" + std::string(mode_name(r.mode)) + "):";
    for (const auto& [reason, n] : r.no_fix_reasons) o += " " + reason + " " + std::to_string(n) + ";";
    o += "\n";
  }
  return o;
}

}  // namespace rhpos::evaluate
