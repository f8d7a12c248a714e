#include "tools/replay/evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#ifdef RHPOS_HAVE_PLOT
#include "config/json.hpp"
#include "tools/plot/plot.hpp"
#endif

namespace rhpos::replay {

namespace {

TrackFigures figures(const TimedPath& est, const TimedPath& truth) {
  TrackFigures f;
  f.points = est.size();
  if (est.empty() || truth.empty()) return f;
  // The true path over the estimate's own time span (the paper measures the path the machine drove
  // while the method ran).
  std::vector<Eigen::Vector3d> truth_span;
  for (size_t i = 0; i < truth.size(); ++i)
    if (truth.t_s[i] >= est.t_s.front() && truth.t_s[i] <= est.t_s.back()) truth_span.push_back(truth.p_m[i]);
  if (truth_span.empty()) truth_span = truth.p_m;
  f.hausdorff_yx_m = mean_hausdorff_m(est.p_m, truth_span, Plane::kYX);
  f.hausdorff_yz_m = mean_hausdorff_m(est.p_m, truth_span, Plane::kYZ);
  f.hausdorff_xyz_m = mean_hausdorff_m(est.p_m, truth_span, Plane::kXYZ);
  f.ate = absolute_trajectory_error(est, truth);
  return f;
}

std::string cm(double m) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", m * 100.0);
  return b;
}

/// The cells of one line of a CSV file the replay wrote (no quoting).
void split_csv(const std::string& line, std::vector<std::string>& cells) {
  cells.clear();
  std::stringstream ss(line);
  for (std::string cell; std::getline(ss, cell, ',');) cells.push_back(cell);
}

/// When the filter took its first fix (fixes.csv: the first row accepted, at t_applied); infinity
/// when none was or the file says nothing readable.
double first_accepted_fix_s(const std::string& fixes_file) {
  std::ifstream in(fixes_file);
  std::string line;
  if (!std::getline(in, line)) return std::numeric_limits<double>::infinity();
  std::vector<std::string> header;
  split_csv(line, header);
  const auto status_it = std::find(header.begin(), header.end(), "status");
  const auto applied_it = std::find(header.begin(), header.end(), "t_applied");
  if (status_it == header.end() || applied_it == header.end()) return std::numeric_limits<double>::infinity();
  const size_t c_status = static_cast<size_t>(status_it - header.begin());
  const size_t c_applied = static_cast<size_t>(applied_it - header.begin());
  std::vector<std::string> cells;
  while (std::getline(in, line)) {
    split_csv(line, cells);
    if (cells.size() <= std::max(c_status, c_applied) || cells[c_status] != "accepted") continue;
    char* end = nullptr;
    const double t = std::strtod(cells[c_applied].c_str(), &end);
    if (end != cells[c_applied].c_str() && std::isfinite(t)) return t;
  }
  return std::numeric_limits<double>::infinity();
}

}  // namespace

bool evaluate_trajectories(const std::string& run_dir, const std::string& replay_dir, TrajectoryEvaluation& out,
                           std::string& error) {
  namespace fs = std::filesystem;
  const fs::path run(run_dir), rep(replay_dir);
  TimedPath truth, poses, fixes, ins;
  if (!read_path_csv((run / "truth.csv").string(), truth, error)) {
    error += " (a simulated run's truth.csv is needed to evaluate)";
    return false;
  }
  if (truth.empty()) {
    error = (run / "truth.csv").string() + ": no rows";
    return false;
  }
  if (!read_path_csv((rep / "poses.csv").string(), poses, error)) return false;
  if (!read_path_csv((rep / "fixes.csv").string(), fixes, error)) return false;
  if (!read_path_csv((rep / "ins.csv").string(), ins, error)) return false;

  // Status column of poses.csv: drop the initialising poses from before the filter's first fix (INS
  // alone); those after it (the filter converging, not yet valid) are the fused track's. The stated
  // std of each kept pose goes with it (the Fig. 5 error panels draw it as a band).
  const double first_fix_s = first_accepted_fix_s((rep / "fixes.csv").string());
  {
    const std::string poses_file = (rep / "poses.csv").string();
    std::ifstream in(poses_file);
    std::string line;
    std::getline(in, line);
    std::vector<std::string> header;
    split_csv(line, header);
    auto col = [&](const char* name) {
      const auto it = std::find(header.begin(), header.end(), name);
      return it == header.end() ? -1 : static_cast<int>(it - header.begin());
    };
    const int c_sx = col("std_x"), c_sy = col("std_y"), c_sz = col("std_z"), c_status = col("status");
    if (c_sx < 0 || c_sy < 0 || c_sz < 0 || c_status < 0) {
      error = poses_file + ":1: header '" + line + "' lacks std_x, std_y, std_z or status (rhpos replay writes them)";
      return false;
    }
    const int need = std::max({c_sx, c_sy, c_sz, c_status});
    TimedPath fused;
    size_t i = 0;
    int line_no = 1;
    std::vector<std::string> cells;
    while (std::getline(in, line) && i < poses.size()) {
      ++line_no;
      if (line.empty()) continue;
      split_csv(line, cells);
      if (static_cast<int>(cells.size()) <= need) {
        error = poses_file + ":" + std::to_string(line_no) + ": " + std::to_string(cells.size()) +
                " columns, expected " + std::to_string(header.size());
        return false;
      }
      const unsigned long status = std::strtoul(cells[static_cast<size_t>(c_status)].c_str(), nullptr, 10);
      if (!(status & (1u << 6)) || poses.t_s[i] >= first_fix_s) {  // 6: fusion::kStatusInitialising
        fused.t_s.push_back(poses.t_s[i]);
        fused.p_m.push_back(poses.p_m[i]);
        out.fused_std_m.emplace_back(std::strtod(cells[static_cast<size_t>(c_sx)].c_str(), nullptr),
                                     std::strtod(cells[static_cast<size_t>(c_sy)].c_str(), nullptr),
                                     std::strtod(cells[static_cast<size_t>(c_sz)].c_str(), nullptr));
      }
      ++i;
    }
    if (poses.size() > 1) {
      out.output_rate_hz = static_cast<double>(poses.size() - 1) / (poses.t_s.back() - poses.t_s.front());
      for (size_t k = 1; k < poses.size(); ++k)
        out.max_pose_interval_s = std::max(out.max_pose_interval_s, poses.t_s[k] - poses.t_s[k - 1]);
    }
    poses = std::move(fused);
  }
  out.lidar = figures(fixes, truth);
  out.ins = figures(ins, truth);
  out.fused = figures(poses, truth);
  out.truth_path = std::move(truth);
  out.lidar_path = std::move(fixes);
  out.ins_path = std::move(ins);
  out.fused_path = std::move(poses);

  // The replay's own summary.json, read as the untrusted file it is: a value missing or of
  // another type leaves the figure at its default.
  std::ifstream sj((rep / "summary.json").string());
  if (sj) {
    const json::Value j = json::Value::parse(sj, nullptr, false);
    if (j.is_object()) {
      out.fixes_rejected = j.value("fixes_rejected", 0L);
      out.fixes_accepted = j.value("fixes_accepted", 0L);
      if (j.contains("max_pose_age_s") && j["max_pose_age_s"].is_number()) out.max_pose_age_s = j["max_pose_age_s"];
      out.mode = j.value("mode", std::string());
      out.perception = j.value("perception", std::string());
    }
  }
  return true;
}

json::Value trajectory_json(const TrajectoryEvaluation& e) {
  auto cm = [](double m) { return json::number(m * 100); };
  auto track = [&](const TrackFigures& f) {
    return json::Value{{"yx", cm(f.hausdorff_yx_m)}, {"yz", cm(f.hausdorff_yz_m)}, {"xyz", cm(f.hausdorff_xyz_m)}};
  };
  const double ratio = e.lidar.hausdorff_xyz_m > 0 ? e.fused.hausdorff_xyz_m / e.lidar.hausdorff_xyz_m : 0;
  return {{"mean_hausdorff_cm", {{"lidar", track(e.lidar)}, {"ins", track(e.ins)}, {"fused", track(e.fused)}}},
          {"ate_rmse_cm", {{"lidar", cm(e.lidar.ate.rmse_m)}, {"ins", cm(e.ins.ate.rmse_m)}, {"fused", cm(e.fused.ate.rmse_m)}}},
          {"max_error_cm", {{"lidar", cm(e.lidar.ate.max_m)}, {"ins", cm(e.ins.ate.max_m)}, {"fused", cm(e.fused.ate.max_m)}}},
          {"samples", {{"lidar", e.lidar.points}, {"ins", e.ins.points}, {"fused", e.fused.points}}},
          {"fused_over_lidar_xyz", json::number(ratio)},
          {"output_rate_hz", json::number(e.output_rate_hz)},
          {"max_pose_interval_s", json::number(e.max_pose_interval_s)},
          {"max_pose_age_s", json::number(e.max_pose_age_s)},
          {"fixes_accepted", e.fixes_accepted},
          {"fixes_rejected", e.fixes_rejected},
          {"fusion_mode", e.mode},
          {"perception_mode", e.perception}};
}

#ifdef RHPOS_HAVE_PLOT
std::vector<plot::Figure> fig5_panels(const TrajectoryEvaluation& e) {
  auto column = [](const TimedPath& p, int axis) {
    std::vector<double> v;
    v.reserve(p.size());
    for (const auto& q : p.p_m) v.push_back(q(axis));
    return v;
  };
  // The true path over the span the fused output covers.
  TimedPath truth;
  const double t0 = e.fused_path.empty() ? -1e300 : e.fused_path.t_s.front();
  const double t1 = e.fused_path.empty() ? 1e300 : e.fused_path.t_s.back();
  for (size_t i = 0; i < e.truth_path.size(); ++i)
    if (e.truth_path.t_s[i] >= t0 && e.truth_path.t_s[i] <= t1) {
      truth.t_s.push_back(e.truth_path.t_s[i]);
      truth.p_m.push_back(e.truth_path.p_m[i]);
    }
  std::vector<plot::Figure> panels;
  for (int axis : {0, 2}) {
    plot::Figure f;
    f.width_px = 900;
    f.height_px = 420;
    f.title = axis == 0 ? "Y-X plane" : "Y-Z plane";
    f.x_label = "Y (m)";
    f.y_label = axis == 0 ? "X (m)" : "Z (m)";
    f.add_line("true path", column(truth, 1), column(truth, axis));
    f.add_scatter("LiDAR", column(e.lidar_path, 1), column(e.lidar_path, axis)).marker_radius_px = 1.5;
    f.add_line("fused", column(e.fused_path, 1), column(e.fused_path, axis)).line_width_px = 1.5;
    panels.push_back(std::move(f));
  }
  // The fused error against time inside its own stated +-3 std: an honest filter stays inside the
  // band nearly always, and a band far wider than the error says the filter claims too little.
  constexpr double kSigmas = 3.0;
  const char* axis_name[3] = {"X", "Y", "Z"};
  // Time from the run's first truth row: epoch seconds would make ten-digit tick labels.
  const double t_start_s = e.truth_path.empty() ? 0.0 : e.truth_path.t_s.front();
  std::vector<double> t_s, err_cm[3], lo_cm[3], hi_cm[3];
  for (size_t i = 0; i < e.fused_path.size(); ++i) {
    Eigen::Vector3d p_true;
    if (!interpolate(e.truth_path, e.fused_path.t_s[i], p_true)) continue;
    const Eigen::Vector3d err_m = e.fused_path.p_m[i] - p_true;
    const Eigen::Vector3d std_m = i < e.fused_std_m.size() ? e.fused_std_m[i] : Eigen::Vector3d::Constant(NAN);
    t_s.push_back(e.fused_path.t_s[i] - t_start_s);
    for (int a = 0; a < 3; ++a) {
      err_cm[a].push_back(100 * err_m(a));
      lo_cm[a].push_back(-100 * kSigmas * std_m(a));
      hi_cm[a].push_back(100 * kSigmas * std_m(a));
    }
  }
  for (int a = 0; a < 3; ++a) {
    plot::Figure f;
    f.width_px = 900;
    f.height_px = 300;
    f.title = std::string("Fused error in ") + axis_name[a] + " against time";
    f.x_label = "time since the run's start (s)";
    f.y_label = std::string(axis_name[a]) + " error (cm)";
    f.add_band("±3σ (stated std)", t_s, lo_cm[a], hi_cm[a]).color = plot::Color{0, 114, 178};
    f.add_line("fused − true", t_s, err_cm[a]).line_width_px = 1.2;
    f.series.back().color = plot::Color{213, 94, 0};
    panels.push_back(std::move(f));
  }
  return panels;
}
#endif

bool write_fig5_plot(const TrajectoryEvaluation& e, const std::string& path, std::string& error) {
#ifdef RHPOS_HAVE_PLOT
  return plot::save_grid(fig5_panels(e), 1, path, error);
#else
  (void)e;
  error = "cannot write " + path + ": this build has no plotting library";
  return false;
#endif
}

std::string trajectory_report_md(const TrajectoryEvaluation& e) {
  std::ostringstream o;
  o << "## Mean Hausdorff distance (paper eq. 30), cm — laid out like the paper's Table 1\n\n"
    << "Fusion mode `" << e.mode << "`, perception `" << e.perception << "`.\n\n"
    << "| trajectory space | LiDAR | INS | fused | paper LiDAR | paper fused |\n"
    << "| --- | --- | --- | --- | --- | --- |\n"
    << "| Y-X plane | " << cm(e.lidar.hausdorff_yx_m) << " | " << cm(e.ins.hausdorff_yx_m) << " | "
    << cm(e.fused.hausdorff_yx_m) << " | 4.6 | 3.8 |\n"
    << "| Y-Z plane | " << cm(e.lidar.hausdorff_yz_m) << " | " << cm(e.ins.hausdorff_yz_m) << " | "
    << cm(e.fused.hausdorff_yz_m) << " | 4.0 | 3.7 |\n"
    << "| 3-D | " << cm(e.lidar.hausdorff_xyz_m) << " | " << cm(e.ins.hausdorff_xyz_m) << " | "
    << cm(e.fused.hausdorff_xyz_m) << " | 6.6 | 5.8 |\n\n";
  const double ratio = e.lidar.hausdorff_xyz_m > 0 ? e.fused.hausdorff_xyz_m / e.lidar.hausdorff_xyz_m : 0;
  char b[64];
  std::snprintf(b, sizeof b, "%.3f", ratio);
  o << "Fused / LiDAR in 3-D: " << b << " (paper: 0.879).\n\n"
    << "## Time-aligned error (each estimate against the truth at its own time), cm\n\n"
    << "| | LiDAR | INS | fused |\n| --- | --- | --- | --- |\n"
    << "| ATE RMSE | " << cm(e.lidar.ate.rmse_m) << " | " << cm(e.ins.ate.rmse_m) << " | " << cm(e.fused.ate.rmse_m)
    << " |\n"
    << "| max error | " << cm(e.lidar.ate.max_m) << " | " << cm(e.ins.ate.max_m) << " | " << cm(e.fused.ate.max_m)
    << " |\n"
    << "| samples | " << e.lidar.points << " | " << e.ins.points << " | " << e.fused.points << " |\n\n";
  std::snprintf(b, sizeof b, "%.1f", e.output_rate_hz);
  o << "Output rate " << b << " Hz; largest interval between poses ";
  std::snprintf(b, sizeof b, "%.4f", e.max_pose_interval_s);
  o << b << " s; largest age of a pose at publication ";
  std::snprintf(b, sizeof b, "%.4f", e.max_pose_age_s);
  o << b << " s. Fixes accepted " << e.fixes_accepted << ", rejected by the innovation gate " << e.fixes_rejected
    << ".\n";
  return o.str();
}

}  // namespace rhpos::replay
