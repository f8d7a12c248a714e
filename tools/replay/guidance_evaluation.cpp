#include "tools/replay/guidance_evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace rhpos::replay {
namespace {

/// A CSV of numbers with a header, read as the untrusted file it is (every field a number or nan).
bool read_numeric_csv(const std::filesystem::path& file, std::vector<std::string>& header,
                      std::vector<std::vector<double>>& rows, std::string& error) {
  std::error_code ec;
  constexpr uintmax_t kMaxBytes = 512u << 20;  // a day of guidance at 100 Hz is about 250 MiB
  if (const uintmax_t size = std::filesystem::file_size(file, ec); ec || size > kMaxBytes) {
    error = file.string() + ": " + (ec ? ec.message() : std::to_string(size) + " bytes, expected at most 512 MiB");
    return false;
  }
  std::ifstream in(file);
  std::string line;
  if (!in || !std::getline(in, line)) {
    error = file.string() + ": cannot read its header";
    return false;
  }
  std::stringstream hs(line);
  for (std::string name; std::getline(hs, name, ',');) header.push_back(name);
  for (int n = 2; std::getline(in, line); ++n) {
    if (line.empty()) continue;
    std::vector<double> row;
    std::stringstream ls(line);
    for (std::string field; std::getline(ls, field, ',');) {
      char* end = nullptr;
      const double v = std::strtod(field.c_str(), &end);
      if (end == field.c_str() || *end != '\0') {
        error = file.string() + ":" + std::to_string(n) + ": found '" + field.substr(0, 30) + "', expected a number";
        return false;
      }
      row.push_back(v);
    }
    if (row.size() != header.size()) {
      error = file.string() + ":" + std::to_string(n) + ": " + std::to_string(row.size()) + " fields, expected " +
              std::to_string(header.size());
      return false;
    }
    rows.push_back(std::move(row));
  }
  return true;
}

int column(const std::vector<std::string>& header, const std::string& name) {
  const auto it = std::find(header.begin(), header.end(), name);
  return it == header.end() ? -1 : static_cast<int>(it - header.begin());
}

}  // namespace

bool evaluate_guidance(const std::string& run_dir, const std::string& replay_dir, GuidanceEvaluation& out,
                       std::string& error) {
  out = {};
  const std::filesystem::path truth_file = std::filesystem::path(run_dir) / "guidance-truth.csv";
  const std::filesystem::path est_file = std::filesystem::path(replay_dir) / "guidance.csv";
  std::error_code ec;
  if (!std::filesystem::exists(truth_file, ec) || !std::filesystem::exists(est_file, ec)) return true;
  std::vector<std::string> th, eh;
  std::vector<std::vector<double>> truth, est;
  if (!read_numeric_csv(truth_file, th, truth, error) || !read_numeric_csv(est_file, eh, est, error)) return false;
  if (truth.size() < 2) {
    error = truth_file.string() + ": fewer than two rows";
    return false;
  }
  const int t_truth = column(th, "t"), t_est = column(eh, "t"), status = column(eh, "status");
  if (t_truth < 0 || t_est < 0 || status < 0) {
    error = "guidance.csv or guidance-truth.csv: no column t or status";
    return false;
  }
  // Figure, its std column, unit, and whether it is the head's.
  struct Spec {
    const char* name;
    const char* std_name;
    const char* unit;
    bool head;
  };
  const Spec specs[] = {{"chainage", "std_chainage", "m", false},      {"lateral", "std_lateral", "m", false},
                        {"vertical", "std_vertical", "m", false},      {"heading_dev", "std_heading_dev", "deg", false},
                        {"pitch_dev", "std_pitch_dev", "deg", false},
                        {"head_x", "std_head_x", "m", true},           {"head_y", "std_head_y", "m", true},
                        {"head_z", "std_head_z", "m", true},           {"head_lateral", "std_head_lateral", "m", true},
                        {"head_vertical", "std_head_vertical", "m", true},
                        {"head_profile_distance", "std_head_profile_distance", "m", true}};
  for (size_t i = 1; i < truth.size(); ++i)
    if (!(truth[i][static_cast<size_t>(t_truth)] > truth[i - 1][static_cast<size_t>(t_truth)])) {
      error = truth_file.string() + ":" + std::to_string(i + 2) + ": time not after the row before; expected increasing times";
      return false;
    }
  out.present = true;
  out.rows = est.size();
  std::vector<double> sum2(std::size(specs), 0), max_abs(std::size(specs), 0), z2(std::size(specs), 0);
  std::vector<size_t> n(std::size(specs), 0), nz(std::size(specs), 0), beyond(std::size(specs), 0);
  double head2 = 0;
  size_t head_n = 0;
  for (size_t row = 0; row < est.size(); ++row) {
    const auto& r = est[row];
    const double status_value = r[static_cast<size_t>(status)];
    if (!(status_value >= 0 && status_value < 65536)) {
      error = est_file.string() + ":" + std::to_string(row + 2) + ": status " + std::to_string(status_value) +
              ", expected the guidance bits (0..65535)";
      return false;
    }
    const auto bits = static_cast<unsigned>(status_value);
    const bool valid = bits & 1u, head_valid = bits & 4u;
    out.valid_rows += valid;
    out.head_valid_rows += head_valid;
    const double t = r[static_cast<size_t>(t_est)];
    // The truth at the pose's time, linearly between its rows.
    const auto it = std::lower_bound(truth.begin(), truth.end(), t, [&](const std::vector<double>& row, double v) {
      return row[static_cast<size_t>(t_truth)] < v;
    });
    if (it == truth.begin() || it == truth.end()) continue;
    const auto& b = *it;
    const auto& a = *(it - 1);
    const double ta = a[static_cast<size_t>(t_truth)], tb = b[static_cast<size_t>(t_truth)];
    const double f = (t - ta) / (tb - ta);
    double head_err2 = 0;
    int head_axes = 0;
    for (size_t k = 0; k < std::size(specs); ++k) {
      const Spec& s = specs[k];
      if (s.head ? !head_valid : !valid) continue;
      const int ce = column(eh, s.name), cs = column(eh, s.std_name), ct = column(th, s.name);
      if (ce < 0 || cs < 0 || ct < 0) continue;
      const double truth_v = a[static_cast<size_t>(ct)] * (1 - f) + b[static_cast<size_t>(ct)] * f;
      const double e = r[static_cast<size_t>(ce)] - truth_v, sd = r[static_cast<size_t>(cs)];
      if (!std::isfinite(e)) continue;
      sum2[k] += e * e;
      max_abs[k] = std::max(max_abs[k], std::abs(e));
      ++n[k];
      // A std of 0 or none on a scored row promises what no figure keeps: counted beyond 3 std.
      if (sd > 0) {
        z2[k] += (e / sd) * (e / sd);
        ++nz[k];
      }
      beyond[k] += !(sd > 0) || std::abs(e) > 3 * sd;
      if (k >= 5 && k <= 7) {  // head_x, head_y, head_z
        head_err2 += e * e;
        ++head_axes;
      }
    }
    if (head_axes == 3) {
      head2 += head_err2;
      ++head_n;
    }
  }
  for (size_t k = 0; k < std::size(specs); ++k) {
    GuidanceFigure g;
    g.name = specs[k].name;
    g.unit = specs[k].unit;
    g.samples = n[k];
    if (n[k] > 0) {
      g.rms = std::sqrt(sum2[k] / static_cast<double>(n[k]));
      g.max_abs = max_abs[k];
      g.error_over_std_rms = nz[k] ? std::sqrt(z2[k] / static_cast<double>(nz[k])) : 0.0;
      g.over_3sigma_fraction = static_cast<double>(beyond[k]) / static_cast<double>(n[k]);
    }
    out.figures.push_back(g);
  }
  out.head_position_rms_m = head_n ? std::sqrt(head2 / static_cast<double>(head_n)) : 0;
  return true;
}

std::string guidance_report_md(const GuidanceEvaluation& g) {
  if (!g.present) return "";
  std::ostringstream o;
  o << "## Guidance against the truth (guidance.csv, guidance-truth.csv)\n\n"
    << g.rows << " rows, " << g.valid_rows << " valid, " << g.head_valid_rows << " with the head valid; the head "
    << "centre's 3-D error RMS " << (100 * g.head_position_rms_m) << " cm.\n\n"
    << "| figure | rows scored | RMS | max | error / std RMS | beyond 3 std |\n| --- | --- | --- | --- | --- | --- |\n";
  for (const auto& f : g.figures) {
    const double scale = f.unit == "m" ? 100.0 : 1.0;
    const char* unit = f.unit == "m" ? "cm" : "deg";
    char row[256];
    std::snprintf(row, sizeof row, "| %s | %zu | %.3f %s | %.3f %s | %.2f | %.2f %% |\n", f.name.c_str(), f.samples,
                  scale * f.rms, unit, scale * f.max_abs, unit, f.error_over_std_rms, 100 * f.over_3sigma_fraction);
    o << row;
  }
  return o.str();
}

}  // namespace rhpos::replay
