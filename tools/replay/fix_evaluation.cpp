// The fix and pose part of `rhpos evaluate`: fixes.csv, frames.csv and poses.csv of a replay against
// truth.csv. Only the replay's output is scored; lidar.pcap is read for the truth labels alone.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <limits>

#include <Eigen/Geometry>

#include "config/loader.hpp"
#include "config/json.hpp"
#include "fusion/pose.hpp"
#include "tools/replay/evaluation.hpp"
#include "tools/replay/replay.hpp"
#include "tools/replay/truth_labels.hpp"
#include "tools/simulator/truth.hpp"

namespace rhpos::replay {

namespace {

/// A CSV file with a header line and no quoted fields (what the replay writes).
struct CsvTable {
  std::string path;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::vector<size_t> line_of_row;

  bool load(const std::string& file, std::string& error) {
    path = file;
    std::ifstream in(file);
    if (!in) {
      error = "cannot read " + file;
      return false;
    }
    std::string line;
    if (!std::getline(in, line)) {
      error = file + ": empty (expected a header line)";
      return false;
    }
    header = split(line);
    size_t n = 1;
    while (std::getline(in, line)) {
      ++n;
      if (line.empty() || line == "\r") continue;
      rows.push_back(split(line));
      line_of_row.push_back(n);
    }
    return true;
  }
  static std::vector<std::string> split(const std::string& line) {
    std::vector<std::string> f;
    std::string cur;
    for (char ch : line) {
      if (ch == ',') {
        f.push_back(cur);
        cur.clear();
      } else if (ch != '\r') {
        cur += ch;
      }
    }
    f.push_back(cur);
    return f;
  }
  /// Column indices by name; false with `error` naming the first missing one.
  bool columns(const std::vector<std::string>& names, std::vector<size_t>& idx, std::string& error) const {
    idx.clear();
    for (const auto& name : names) {
      const auto it = std::find(header.begin(), header.end(), name);
      if (it == header.end()) {
        error = path + ": no column '" + name + "' (replay with this version of rhpos to get it)";
        return false;
      }
      idx.push_back(static_cast<size_t>(it - header.begin()));
    }
    return true;
  }
  bool number(size_t row, size_t col, double& out, std::string& error) const {
    const auto& r = rows[row];
    if (col >= r.size()) {
      error = path + ":" + std::to_string(line_of_row[row]) + ": " + std::to_string(r.size()) +
              " fields, expected at least " + std::to_string(col + 1);
      return false;
    }
    const std::string& s = r[col];
    char* end = nullptr;
    out = std::strtod(s.c_str(), &end);
    if (s.empty() || end != s.c_str() + s.size()) {
      error = path + ":" + std::to_string(line_of_row[row]) + ": column '" + header[col] + "' is '" + s +
              "', expected a number";
      return false;
    }
    return true;
  }
  const std::string& text(size_t row, size_t col) const {
    static const std::string empty;
    return col < rows[row].size() ? rows[row][col] : empty;
  }
};

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const auto k = static_cast<size_t>(std::ceil(q * static_cast<double>(v.size())));
  return v[std::min(v.size() - 1, k == 0 ? 0 : k - 1)];
}

/// Accumulates squared error/std per axis.
struct AxisAccumulator {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  size_t n = 0;
  void add(const Eigen::Vector3d& error, const Eigen::Vector3d& std) {
    if (!(std.minCoeff() > 0) || !error.allFinite()) return;
    sum += error.cwiseQuotient(std).cwiseAbs2();
    ++n;
  }
  AxisRms result() const {
    AxisRms r;
    r.samples = n;
    if (n == 0) return r;
    const Eigen::Vector3d rms = (sum / static_cast<double>(n)).cwiseSqrt();
    r.x = rms.x();
    r.y = rms.y();
    r.z = rms.z();
    return r;
  }
};

FixGroup make_group(const std::vector<const ScoredFix*>& list) {
  FixGroup g;
  g.fixes = static_cast<int>(list.size());
  std::vector<double> e, b, q;
  AxisAccumulator acc;
  for (const ScoredFix* f : list) {
    e.push_back(100 * f->error_m);
    if (std::isfinite(f->crlb_m)) b.push_back(100 * f->crlb_m);
    if (f->crlb_m > 0 && std::isfinite(f->crlb_m)) q.push_back(f->error_m / f->crlb_m);
    acc.add(f->error_T_m, f->std_T_m);
  }
  g.median_cm = median(e);
  g.p95_cm = percentile(e, 0.95);
  g.crlb_median_cm = median(b);
  g.ratio_median = median(q);
  g.error_over_std = acc.result();
  return g;
}

const char* ring_class(int rings) { return rings <= 2 ? "1-2" : rings <= 4 ? "3-4" : "5+"; }

std::string num(double v, int decimals = 4) {
  if (!std::isfinite(v)) return "null";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}

json::Value rounded(double v, int decimals = 4) { return json::rounded(v, decimals); }

json::Value axis_json(const AxisRms& a) { return {{"x", rounded(a.x)}, {"y", rounded(a.y)}, {"z", rounded(a.z)}}; }

json::Value group_json(const FixGroup& g, bool by_rings) {
  json::Value o = by_rings ? json::Value{{"rings", g.rings}} : json::Value{{"range_m", rounded(g.range_m, 1)}};
  o.update(json::Value{{"fixes", g.fixes},
                       {"median", rounded(g.median_cm)},
                       {"p95", rounded(g.p95_cm)},
                       {"crlb_median", rounded(g.crlb_median_cm)},
                       {"ratio_median", rounded(g.ratio_median)},
                       {"error_over_std_rms", axis_json(g.error_over_std)}});
  return o;
}

/// One group's error/std by axis, for fix_error_over_std_rms.
json::Value group_ratio_json(const FixGroup& g, bool by_rings) {
  json::Value o = by_rings ? json::Value{{"rings", g.rings}} : json::Value{{"range_m", rounded(g.range_m, 1)}};
  o.update(json::Value{{"fixes", g.fixes}});
  o.update(axis_json(g.error_over_std));
  return o;
}

std::string axis_md(const AxisRms& a) { return num(a.x, 2) + " / " + num(a.y, 2) + " / " + num(a.z, 2); }

}  // namespace

bool evaluate_replay(const std::string& run_dir, const std::string& replay_dir, const EvaluationOptions& opt,
                     Evaluation& out, std::string& error) {
  namespace fs = std::filesystem;
  out = {};
  if (!evaluate_trajectories(run_dir, replay_dir, out.trajectory, error)) return false;
  const fs::path run(run_dir), rep(replay_dir);
  const std::string config_path = (run / "config.yaml").string();
  const config::LoadResult loaded = config::load_config_file(config_path);
  if (!loaded.ok()) {
    error = config::format_errors(loaded.errors, config_path);
    return false;
  }
  const config::Config& cfg = loaded.config;
  const std::vector<Eigen::Vector3d> targets = surveyed_targets_T(cfg);
  if (targets.empty()) {
    error = config_path + ": survey.targets is empty (expected at least the tunnel origin target)";
    return false;
  }
  const Eigen::Vector3d ref_B(cfg.body.reference_point_m[0], cfg.body.reference_point_m[1],
                              cfg.body.reference_point_m[2]);
  sim::TruthTrack truth;
  if (!truth.load((run / "truth.csv").string(), error)) return false;

  CsvTable fixes_csv, frames_csv, poses_csv;
  if (!fixes_csv.load((rep / "fixes.csv").string(), error)) return false;
  if (!frames_csv.load((rep / "frames.csv").string(), error)) {
    error += " (replay with this version of rhpos to get frames.csv)";
    return false;
  }
  if (!poses_csv.load((rep / "poses.csv").string(), error)) return false;

  // Truth labels of every revolution, then per frame.
  std::vector<RevolutionLabel> labels;
  std::function<void(double)> on_revolution;
  if (opt.on_progress)
    on_revolution = [&](double t_end_s) {
      opt.on_progress(std::max(0.0, t_end_s - truth.t_begin_s()), truth.t_end_s() - truth.t_begin_s());
    };
  if (!label_revolutions(cfg, (run / "lidar.pcap").string(), truth, opt.truth_surface_m, labels, error, on_revolution))
    return false;
  FixFigures& F = out.fixes;
  F.mode = out.trajectory.perception.empty() ? perception::name(cfg.perception.mode) : out.trajectory.perception;
  struct Frame {
    double t_s;
    std::string result;
    int truth_rings;
    bool detected = false;
  };
  std::vector<Frame> frames;
  std::vector<double> found_times_s;  ///< frames where perception found the target, and fix arrivals
  {
    std::vector<size_t> c;
    if (!frames_csv.columns({"t", "result"}, c, error)) return false;
    for (size_t i = 0; i < frames_csv.rows.size(); ++i) {
      double t = 0;
      if (!frames_csv.number(i, c[0], t, error)) return false;
      const std::string& result = frames_csv.text(i, c[1]);
      frames.push_back({t, result, frame_truth_rings(labels, cfg.lidar.units.size(), t, opt.frame_join_s)});
      ++F.frame_results[result];
      if (result == "fix" || result == "tracker_refused") found_times_s.push_back(t);
    }
  }
  F.frames = static_cast<int>(frames.size());
  for (const Frame& f : frames) F.eligible_frames += f.truth_rings >= opt.min_truth_rings;

  // Every fix of fixes.csv against the truth at its time.
  {
    std::vector<size_t> c;
    if (!fixes_csv.columns({"t", "x", "y", "z", "std_x", "std_y", "std_z", "status", "rings", "points", "t_applied",
                            "c_x", "c_y", "c_z", "crlb_m"},
                           c, error))
      return false;
    for (size_t i = 0; i < fixes_csv.rows.size(); ++i) {
      double v[15] = {};
      for (size_t k = 0; k < c.size(); ++k) {
        if (k == 7) continue;  // status: text
        if (!fixes_csv.number(i, c[k], v[k], error)) return false;
      }
      ++F.fixes;
      found_times_s.push_back(v[10]);
      ScoredFix s;
      s.t_s = v[0];
      s.outcome = fixes_csv.text(i, c[7]);
      s.rings = static_cast<int>(v[8]);
      s.points = static_cast<int>(v[9]);
      s.crlb_m = v[14];
      s.std_T_m = {v[4], v[5], v[6]};
      sim::TruthRow row;
      if (!truth.at(s.t_s, row)) continue;  // outside the truth: not scored
      const Eigen::Isometry3d T_T_B = sim::T_T_B_from_truth(row, ref_B);
      const Eigen::Vector3d ref_T(row.x_m, row.y_m, row.z_m);
      const Eigen::Vector3d c_B(v[11], v[12], v[13]);
      double best = std::numeric_limits<double>::infinity();
      size_t k_best = 0;
      for (size_t k = 0; k < targets.size(); ++k) {
        const double e = (c_B - T_T_B.inverse() * targets[k]).norm();
        if (e < best) {
          best = e;
          k_best = k;
        }
      }
      s.error_m = best;
      s.distance_m = (ref_T - targets[k_best]).head<2>().norm();
      s.error_T_m = Eigen::Vector3d(v[1], v[2], v[3]) - ref_T;
      // Its frame: the first frame with a fix completed at or after the time the fix describes.
      auto it = std::lower_bound(frames.begin(), frames.end(), s.t_s - 1e-6,
                                 [](const Frame& f, double t) { return f.t_s < t; });
      while (it != frames.end() && it->result != "fix" && it->t_s < s.t_s + 0.3) ++it;
      Frame* frame = it != frames.end() && it->t_s < s.t_s + 0.3 ? &*it : nullptr;
      s.truth_rings = frame ? frame->truth_rings
                            : frame_truth_rings(labels, cfg.lidar.units.size(), s.t_s + 0.05, opt.frame_join_s);
      s.off_target = best > opt.false_fix_m;
      s.hidden = !s.off_target && s.truth_rings < opt.min_truth_rings;
      if (frame && !s.off_target && !s.hidden) frame->detected = true;
      F.scored.push_back(s);
    }
  }
  F.fixes_scored = static_cast<int>(F.scored.size());
  for (const Frame& f : frames) {
    F.detected += f.detected && f.truth_rings >= opt.min_truth_rings;
    if (!f.detected && f.truth_rings >= opt.min_truth_rings) ++F.missed_results[f.result];
  }
  F.detection_rate = F.eligible_frames ? static_cast<double>(F.detected) / F.eligible_frames : 0.0;

  std::map<double, std::vector<const ScoredFix*>> by_bin;
  std::map<std::string, std::vector<const ScoredFix*>> by_rings;
  std::vector<const ScoredFix*> all;
  for (const ScoredFix& s : F.scored) {
    F.fixes_off_target += s.off_target;
    F.fixes_while_hidden += s.hidden;
    all.push_back(&s);
    by_bin[2.0 * std::floor(s.distance_m / 2.0) + 1.0].push_back(&s);
    by_rings[ring_class(s.rings)].push_back(&s);
    const bool good = s.error_T_m.norm() <= opt.good_fix_m &&
                      (s.error_T_m.cwiseAbs().array() <= opt.good_fix_sigmas * s.std_T_m.array()).all();
    if (good) {
      ++F.good_fixes;
      F.good_fixes_refused_count += s.outcome == "rejected_gate";
    }
  }
  F.false_fixes = F.fixes_off_target + F.fixes_while_hidden;
  F.good_fixes_refused = F.good_fixes ? static_cast<double>(F.good_fixes_refused_count) / F.good_fixes : 0.0;
  const FixGroup overall = make_group(all);
  F.median_cm = overall.median_cm;
  F.p95_cm = overall.p95_cm;
  F.crlb_ratio_median = overall.ratio_median;
  F.error_over_std = overall.error_over_std;
  for (const auto& [centre, list] : by_bin) {
    FixGroup g = make_group(list);
    g.range_m = centre;
    F.by_distance.push_back(g);
  }
  for (const char* cls : {"1-2", "3-4", "5+"}) {
    const auto it = by_rings.find(cls);
    if (it == by_rings.end()) continue;
    FixGroup g = make_group(it->second);
    g.rings = cls;
    F.by_rings.push_back(g);
  }

  // Poses: the valid ones against the truth; availability where a fix was just found. What the
  // controller acts on is what the outputs carried (outputs.csv), each pose against the truth at
  // the moment it went out, so a valid pose that describes an older moment counts with its age;
  // a replay from before outputs.csv existed is scored on poses.csv at the poses' own times.
  std::sort(found_times_s.begin(), found_times_s.end());
  {
    CsvTable outputs_csv;
    const bool outputs = fs::exists(rep / "outputs.csv");
    if (outputs && !outputs_csv.load((rep / "outputs.csv").string(), error)) return false;
    const CsvTable& poses_csv_scored = outputs ? outputs_csv : poses_csv;
    out.valid_pose.scored_on = outputs ? "outputs.csv" : "poses.csv";
    std::vector<size_t> c;
    if (!poses_csv_scored.columns({outputs ? "t_out" : "t", "x", "y", "z", "std_x", "std_y", "std_z", "status"}, c,
                                  error))
      return false;
    ValidPoseFigures& P = out.valid_pose;
    AxisAccumulator acc;
    size_t over = 0, expected = 0, expected_valid = 0;
    for (size_t i = 0; i < poses_csv_scored.rows.size(); ++i) {
      double v[8] = {};
      for (size_t k = 0; k < c.size(); ++k)
        if (!poses_csv_scored.number(i, c[k], v[k], error)) return false;
      const auto status = static_cast<uint32_t>(v[7]);
      const bool valid = (status & fusion::kStatusFusedValid) != 0;
      const auto it = std::upper_bound(found_times_s.begin(), found_times_s.end(), v[0] + 1e-9);
      if (it != found_times_s.begin() && v[0] - *(it - 1) <= opt.availability_window_s) {
        ++expected;
        expected_valid += valid;
      }
      if (!valid) continue;
      sim::TruthRow row;
      if (!truth.at(v[0], row)) continue;
      const Eigen::Vector3d e = Eigen::Vector3d(v[1], v[2], v[3]) - Eigen::Vector3d(row.x_m, row.y_m, row.z_m);
      const Eigen::Vector3d sd(v[4], v[5], v[6]);
      ++P.poses;
      P.max_error_m = std::max(P.max_error_m, e.norm());
      over += (e.cwiseAbs().array() > opt.pose_sigmas * sd.array()).any();
      acc.add(e, sd);
    }
    P.over_3sigma_fraction = P.poses ? static_cast<double>(over) / static_cast<double>(P.poses) : 0.0;
    P.error_over_std = acc.result();
    P.availability_poses = expected;
    P.availability = expected ? static_cast<double>(expected_valid) / static_cast<double>(expected) : 0.0;
  }
  return evaluate_guidance(run_dir, replay_dir, out.guidance, error);
}

std::string evaluation_json(const Evaluation& e) {
  const FixFigures& F = e.fixes;
  json::Value by_distance = json::Value::array(), by_rings = json::Value::array();
  json::Value ratio_by_distance = json::Value::array(), ratio_by_rings = json::Value::array();
  for (const FixGroup& g : F.by_distance) {
    by_distance.push_back(group_json(g, false));
    ratio_by_distance.push_back(group_ratio_json(g, false));
  }
  for (const FixGroup& g : F.by_rings) {
    by_rings.push_back(group_json(g, true));
    ratio_by_rings.push_back(group_ratio_json(g, true));
  }
  json::Value frame_results = json::Value::object(), missed_results = json::Value::object();
  for (const auto& [name, n] : F.frame_results) frame_results[name] = n;
  for (const auto& [name, n] : F.missed_results) missed_results[name] = n;
  json::Value perception = {
      {"fix_error_cm",
       {{"median", rounded(F.median_cm)}, {"p95", rounded(F.p95_cm)}, {"by_distance", by_distance}, {"by_rings", by_rings}}},
      {"crlb_ratio_median", rounded(F.crlb_ratio_median)},
      {"detection_rate", rounded(F.detection_rate, 6)},
      {"false_fixes", F.false_fixes},
      {"fixes_off_target", F.fixes_off_target},
      {"fixes_while_hidden", F.fixes_while_hidden},
      {"frames", F.frames},
      {"eligible_frames", F.eligible_frames},
      {"detected", F.detected},
      {"fixes", F.fixes},
      {"fixes_scored", F.fixes_scored},
      {"frame_results", frame_results},
      {"missed_results", missed_results}};
  json::Value ratio = axis_json(F.error_over_std);
  ratio["fixes"] = F.error_over_std.samples;
  ratio["by_distance"] = ratio_by_distance;
  ratio["by_rings"] = ratio_by_rings;
  const ValidPoseFigures& P = e.valid_pose;
  json::Value j = trajectory_json(e.trajectory);
  j["perception"] = json::Value{{F.mode, perception}};
  j["fix_error_over_std_rms"] = ratio;
  j["good_fixes_refused"] = rounded(F.good_fixes_refused);
  j["good_fixes"] = F.good_fixes;
  j["good_fixes_refused_count"] = F.good_fixes_refused_count;
  j["valid_pose"] = {{"scored_on", P.scored_on},
                     {"poses", P.poses},
                     {"max_error_cm", rounded(100 * P.max_error_m)},
                     {"over_3sigma_fraction", rounded(P.over_3sigma_fraction, 6)},
                     {"error_over_std_rms", axis_json(P.error_over_std)}};
  j["availability"] = rounded(P.availability, 6);
  j["availability_poses"] = P.availability_poses;
  if (e.guidance.present) {
    json::Value figures = json::Value::object();
    for (const GuidanceFigure& f : e.guidance.figures)
      figures[f.name] = {{"unit", f.unit},
                         {"samples", f.samples},
                         {"rms", rounded(f.rms, 6)},
                         {"max_abs", rounded(f.max_abs, 6)},
                         {"error_over_std_rms", rounded(f.error_over_std_rms)},
                         {"over_3sigma_fraction", rounded(f.over_3sigma_fraction, 6)}};
    j["guidance"] = {{"rows", e.guidance.rows},
                     {"valid_rows", e.guidance.valid_rows},
                     {"head_valid_rows", e.guidance.head_valid_rows},
                     {"head_position_rms_cm", rounded(100 * e.guidance.head_position_rms_m)},
                     {"figures", figures}};
  }
  return json::dump(j, 2) + "\n";
}

std::string fix_report_md(const Evaluation& e) {
  const FixFigures& F = e.fixes;
  const ValidPoseFigures& P = e.valid_pose;
  std::ostringstream o;
  o << "## Fixes of the replay against the truth (perception `" << F.mode << "`)\n\n"
    << "| frames | eligible (>= 2 true rings) | detected | detection | fixes | false (off target / while hidden) "
       "| median cm | p95 cm | median error / bound |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n"
    << "| " << F.frames << " | " << F.eligible_frames << " | " << F.detected << " | "
    << num(100 * F.detection_rate, 2) << " % | " << F.fixes << " | " << F.false_fixes << " (" << F.fixes_off_target
    << " / " << F.fixes_while_hidden << ") | " << num(F.median_cm, 2) << " | " << num(F.p95_cm, 2) << " | "
    << num(F.crlb_ratio_median, 2) << " |\n\n";
  o << "Frames by result:";
  for (const auto& [name, n] : F.frame_results) o << " " << name << " " << n << ";";
  o << "\n\nEligible frames missed, by result:";
  for (const auto& [name, n] : F.missed_results) o << " " << name << " " << n << ";";
  o << "\n\nError / std fusion used, RMS per T axis x / y / z (1 is honest, above 1 overconfident): "
    << axis_md(F.error_over_std) << " over " << F.error_over_std.samples << " fixes.\n\n";
  auto table = [&](const char* title, const std::vector<FixGroup>& groups, bool rings) {
    o << "| " << title << " | fixes | median cm | bound cm | error / bound | p95 cm | error/std RMS x / y / z |\n"
      << "| --- | --- | --- | --- | --- | --- | --- |\n";
    for (const FixGroup& g : groups)
      o << "| " << (rings ? g.rings : num(g.range_m, 0) + " m") << " | " << g.fixes << " | " << num(g.median_cm, 2)
        << " | " << num(g.crlb_median_cm, 2) << " | " << num(g.ratio_median, 2) << " | " << num(g.p95_cm, 2)
        << " | " << axis_md(g.error_over_std) << " |\n";
    o << "\n";
  };
  table("range (2 m bins)", F.by_distance, false);
  table("rings", F.by_rings, true);
  o << "Good fixes (within " << 3 << " cm and 3 std) refused by the gate: " << F.good_fixes_refused_count << " of "
    << F.good_fixes << " (" << num(100 * F.good_fixes_refused, 2) << " %).\n\n";
  o << "## Poses flagged fused valid against the truth\n\n"
    << (P.scored_on == "outputs.csv"
            ? "What the outputs carried (outputs.csv), each pose against the truth when it went out.\n\n"
            : "The localizer's poses (poses.csv: the replay has no outputs.csv), against the truth at their "
              "times.\n\n")
    << "| valid poses | max error cm | over 3 std (any axis) | error/std RMS x / y / z | availability |\n"
    << "| --- | --- | --- | --- | --- |\n"
    << "| " << P.poses << " | " << num(100 * P.max_error_m, 2) << " | " << num(100 * P.over_3sigma_fraction, 3)
    << " % | " << axis_md(P.error_over_std) << " | " << num(100 * P.availability, 2) << " % of "
    << P.availability_poses << " |\n\n"
    << "Availability: of the poses with a fix found within 0.3 s before them, the fraction flagged valid. "
    << "Fused / LiDAR-only 3-D mean Hausdorff "
    << num(e.trajectory.lidar.hausdorff_xyz_m > 0
               ? e.trajectory.fused.hausdorff_xyz_m / e.trajectory.lidar.hausdorff_xyz_m
               : 0.0,
           3)
    << ", fused ATE RMSE " << num(100 * e.trajectory.fused.ate.rmse_m, 2) << " cm.\n";
  return o.str();
}

std::vector<HeadlineFigure> headline_figures(const Evaluation& e) {
  const FixFigures& F = e.fixes;
  const ValidPoseFigures& P = e.valid_pose;
  const TrajectoryEvaluation& T = e.trajectory;
  const double ratio = T.lidar.hausdorff_xyz_m > 0 ? T.fused.hausdorff_xyz_m / T.lidar.hausdorff_xyz_m : 0.0;
  std::vector<HeadlineFigure> out = {
      {"fix_error_cm.median", F.median_cm, true},
      {"fix_error_cm.p95", F.p95_cm, true},
      {"crlb_ratio_median", F.crlb_ratio_median, true},
      {"detection_rate", F.detection_rate, false},
      {"false_fixes", static_cast<double>(F.false_fixes), true},
      {"fix_error_over_std_rms.x", F.error_over_std.x, true},
      {"fix_error_over_std_rms.y", F.error_over_std.y, true},
      {"fix_error_over_std_rms.z", F.error_over_std.z, true},
      {"good_fixes_refused", F.good_fixes_refused, true},
      {"mean_hausdorff_cm.lidar.xyz", 100 * T.lidar.hausdorff_xyz_m, true},
      {"mean_hausdorff_cm.fused.xyz", 100 * T.fused.hausdorff_xyz_m, true},
      {"fused_over_lidar_xyz", ratio, true},
      {"ate_rmse_cm.fused", 100 * T.fused.ate.rmse_m, true},
      {"max_error_cm.fused", 100 * T.fused.ate.max_m, true},
      {"valid_pose.max_error_cm", 100 * P.max_error_m, true},
      {"valid_pose.over_3sigma_fraction", P.over_3sigma_fraction, true},
      {"valid_pose.error_over_std_rms.x", P.error_over_std.x, true},
      {"valid_pose.error_over_std_rms.y", P.error_over_std.y, true},
      {"valid_pose.error_over_std_rms.z", P.error_over_std.z, true},
      {"availability", P.availability, false},
      {"output_rate_hz", T.output_rate_hz, false},
      {"fixes_rejected", static_cast<double>(T.fixes_rejected), true},
  };
  if (!e.guidance.present) return out;
  // A curved roadway's guidance: each figure's RMS (cm or degree) and its error/std RMS.
  for (const GuidanceFigure& g : e.guidance.figures) {
    if (g.samples == 0) continue;
    const bool metres = g.unit == "m";
    out.push_back({"guidance." + g.name + (metres ? "_rms_cm" : "_rms_deg"), (metres ? 100 : 1) * g.rms, true});
    out.push_back({"guidance." + g.name + "_error_over_std_rms", g.error_over_std_rms, true});
  }
  // No head-valid row scores nothing (NaN is left out of the sweep), rather than a perfect 0.
  out.push_back({"guidance.head_position_rms_cm",
                 e.guidance.head_valid_rows ? 100 * e.guidance.head_position_rms_m : std::nan(""), true});
  out.push_back({"guidance.valid_fraction",
                 e.guidance.rows ? static_cast<double>(e.guidance.valid_rows) / static_cast<double>(e.guidance.rows) : 0.0,
                 false});
  return out;
}

}  // namespace rhpos::replay
