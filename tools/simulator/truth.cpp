#include "tools/simulator/truth.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "fusion/frames.hpp"

namespace rhpos::sim {

std::string format_truth_row(const TruthRow& r) {
  char buf[192];
  std::snprintf(buf, sizeof buf, "%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f", r.t_s, r.x_m, r.y_m, r.z_m, r.yaw_deg,
                r.pitch_deg, r.roll_deg);
  return buf;
}

bool TruthTrack::load(const std::string& path, std::string& error) {
  rows_.clear();
  std::ifstream in(path);
  if (!in) {
    error = "cannot read '" + path + "'";
    return false;
  }
  std::string line;
  if (!std::getline(in, line)) {
    error = path + ": empty file, expected the header '" + std::string(kTruthHeader) + "'";
    return false;
  }
  if (!line.empty() && line.back() == '\r') line.pop_back();
  if (line != kTruthHeader) {
    error = path + ":1: found '" + line + "', expected the header '" + std::string(kTruthHeader) + "'";
    return false;
  }
  std::vector<TruthRow> rows;
  int n = 1;
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    double v[7];
    const char* p = line.c_str();
    int k = 0;
    for (; k < 7; ++k) {
      char* end = nullptr;
      v[k] = std::strtod(p, &end);
      if (end == p || !std::isfinite(v[k])) break;
      p = end;
      if (k < 6) {
        if (*p != ',') break;
        ++p;
      }
    }
    if (k < 7 || *p != '\0') {
      error = path + ":" + std::to_string(n) + ": found '" + line + "', expected seven comma-separated numbers";
      return false;
    }
    if (!rows.empty() && v[0] <= rows.back().t_s) {
      error = path + ":" + std::to_string(n) + ": time " + std::to_string(v[0]) +
              " does not increase, expected rows in time order";
      return false;
    }
    rows.push_back({v[0], v[1], v[2], v[3], v[4], v[5], v[6]});
  }
  if (rows.empty()) {
    error = path + ": no rows after the header";
    return false;
  }
  rows_ = std::move(rows);
  return true;
}

bool TruthTrack::at(double t, TruthRow& out) const {
  if (rows_.empty() || t < rows_.front().t_s || t > rows_.back().t_s) return false;
  auto it = std::lower_bound(rows_.begin(), rows_.end(), t, [](const TruthRow& r, double x) { return r.t_s < x; });
  if (it == rows_.begin() || it->t_s == t) {
    out = *it;
    return true;
  }
  const TruthRow& b = *it;
  const TruthRow& a = *(it - 1);
  const double s = (t - a.t_s) / (b.t_s - a.t_s);
  auto lerp = [s](double x, double y) { return x + (y - x) * s; };
  auto lerp_angle = [s](double x, double y) { return fusion::wrap_deg(x + fusion::wrap_deg(y - x) * s); };
  out = {t, lerp(a.x_m, b.x_m), lerp(a.y_m, b.y_m), lerp(a.z_m, b.z_m), lerp_angle(a.yaw_deg, b.yaw_deg),
         lerp_angle(a.pitch_deg, b.pitch_deg), lerp_angle(a.roll_deg, b.roll_deg)};
  return true;
}

Eigen::Isometry3d T_T_B_from_truth(const TruthRow& r, const Eigen::Vector3d& ref_B) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = fusion::rotation_from_ypr({r.yaw_deg, r.pitch_deg, r.roll_deg}).transpose();
  T.translation() = Eigen::Vector3d(r.x_m, r.y_m, r.z_m) - T.linear() * ref_B;
  return T;
}

}  // namespace rhpos::sim
