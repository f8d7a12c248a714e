#include "tools/replay/trajectory_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <numeric>
#include <sstream>

namespace rhpos::replay {

namespace {

Eigen::Vector3d project(const Eigen::Vector3d& p, Plane plane) {
  switch (plane) {
    case Plane::kYX: return {p.x(), p.y(), 0};
    case Plane::kYZ: return {0, p.y(), p.z()};
    case Plane::kXYZ: return p;
  }
  return p;
}

/// mean over a of the distance to the nearest point of b. b is sorted by y so that the search
/// stops once |dy| exceeds the best distance (the paths run along the tunnel's Y).
double directed_mean(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b_sorted) {
  double sum = 0;
  for (const Eigen::Vector3d& f : a) {
    auto it = std::lower_bound(b_sorted.begin(), b_sorted.end(), f.y(),
                               [](const Eigen::Vector3d& q, double y) { return q.y() < y; });
    double best2 = std::numeric_limits<double>::infinity();
    for (auto up = it; up != b_sorted.end(); ++up) {
      const double dy = up->y() - f.y();
      if (dy * dy >= best2) break;
      best2 = std::min(best2, (*up - f).squaredNorm());
    }
    for (auto dn = it; dn != b_sorted.begin();) {
      --dn;
      const double dy = f.y() - dn->y();
      if (dy * dy >= best2) break;
      best2 = std::min(best2, (*dn - f).squaredNorm());
    }
    sum += std::sqrt(best2);
  }
  return sum / static_cast<double>(a.size());
}

}  // namespace

double mean_hausdorff_m(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b, Plane plane) {
  if (a.empty() || b.empty()) return 0;
  std::vector<Eigen::Vector3d> pa, pb;
  pa.reserve(a.size());
  pb.reserve(b.size());
  for (const auto& p : a) pa.push_back(project(p, plane));
  for (const auto& p : b) pb.push_back(project(p, plane));
  auto by_y = [](const Eigen::Vector3d& l, const Eigen::Vector3d& r) { return l.y() < r.y(); };
  std::vector<Eigen::Vector3d> sa = pa, sb = pb;
  std::sort(sa.begin(), sa.end(), by_y);
  std::sort(sb.begin(), sb.end(), by_y);
  return std::max(directed_mean(pa, sb), directed_mean(pb, sa));
}

bool interpolate(const TimedPath& truth, double t, Eigen::Vector3d& out) {
  if (truth.empty() || t < truth.t_s.front() || t > truth.t_s.back()) return false;
  auto hi = std::lower_bound(truth.t_s.begin(), truth.t_s.end(), t);
  size_t i = static_cast<size_t>(hi - truth.t_s.begin());
  if (i == 0) {
    out = truth.p_m.front();
    return true;
  }
  const double t0 = truth.t_s[i - 1], t1 = truth.t_s[i];
  const double u = t1 > t0 ? (t - t0) / (t1 - t0) : 0.0;
  out = (1 - u) * truth.p_m[i - 1] + u * truth.p_m[i];
  return true;
}

AteResult absolute_trajectory_error(const TimedPath& est, const TimedPath& truth) {
  AteResult r;
  double sq = 0, sum = 0;
  for (size_t i = 0; i < est.size(); ++i) {
    Eigen::Vector3d q;
    if (!interpolate(truth, est.t_s[i], q)) continue;
    const double e = (est.p_m[i] - q).norm();
    sq += e * e;
    sum += e;
    r.max_m = std::max(r.max_m, e);
    ++r.samples;
  }
  if (r.samples) {
    r.rmse_m = std::sqrt(sq / static_cast<double>(r.samples));
    r.mean_m = sum / static_cast<double>(r.samples);
  }
  return r;
}

bool read_path_csv(const std::string& path, TimedPath& out, std::string& error, const std::string& filter_column,
                   const std::string& filter_value) {
  std::ifstream in(path);
  if (!in) {
    error = "cannot read " + path;
    return false;
  }
  std::string line;
  if (!std::getline(in, line)) {
    error = path + ": empty file (expected a header line t,x,y,z,...)";
    return false;
  }
  std::vector<std::string> header;
  {
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) header.push_back(cell);
  }
  auto col = [&](const std::string& name) {
    auto it = std::find(header.begin(), header.end(), name);
    return it == header.end() ? -1 : static_cast<int>(it - header.begin());
  };
  const int ct = col("t"), cx = col("x"), cy = col("y"), cz = col("z");
  const int cf = filter_column.empty() ? -1 : col(filter_column);
  if (ct < 0 || cx < 0 || cy < 0 || cz < 0 || (!filter_column.empty() && cf < 0)) {
    error = path + ":1: header '" + line + "' lacks t, x, y or z" +
            (filter_column.empty() ? std::string() : " or " + filter_column);
    return false;
  }
  const int need = std::max({ct, cx, cy, cz, cf});
  int line_no = 1;
  std::vector<std::string> cells;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) continue;
    cells.clear();
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    if (static_cast<int>(cells.size()) <= need) {
      error = path + ":" + std::to_string(line_no) + ": " + std::to_string(cells.size()) + " columns, expected " +
              std::to_string(header.size());
      return false;
    }
    if (cf >= 0 && cells[static_cast<size_t>(cf)] != filter_value) continue;
    double v[4];
    const int idx[4] = {ct, cx, cy, cz};
    for (int k = 0; k < 4; ++k) {
      char* end = nullptr;
      const std::string& c = cells[static_cast<size_t>(idx[k])];
      v[k] = std::strtod(c.c_str(), &end);
      if (c.empty() || *end != '\0' || !std::isfinite(v[k])) {
        error = path + ":" + std::to_string(line_no) + ": column " + header[static_cast<size_t>(idx[k])] + " is '" +
                c + "', expected a number";
        return false;
      }
    }
    out.t_s.push_back(v[0]);
    out.p_m.emplace_back(v[1], v[2], v[3]);
  }
  return true;
}

}  // namespace rhpos::replay
