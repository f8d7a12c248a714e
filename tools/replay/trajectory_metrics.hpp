#pragma once
/// Trajectory metrics of the evaluation: the paper's mean Hausdorff distance (eq. 30, the
/// Dubuisson-Jain modified Hausdorff distance) in the Y-X plane, the Y-Z plane and 3-D, and the
/// time-aligned absolute trajectory error (eq. 30 ignores time, so it is reported next to it).

#include <string>
#include <vector>

#include <Eigen/Core>

namespace rhpos::replay {

/// A timed path of the output reference point in the tunnel frame.
struct TimedPath {
  std::vector<double> t_s;
  std::vector<Eigen::Vector3d> p_m;
  bool empty() const { return p_m.empty(); }
  size_t size() const { return p_m.size(); }
};

enum class Plane { kYX, kYZ, kXYZ };

/// Eq. 30: max(mean_{f in a} min_{b in b} d(f, b), mean_{b in b} min_{f in a} d(f, b)), with the
/// points projected on `plane` first. 0 when either set is empty.
double mean_hausdorff_m(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b, Plane plane);

/// Linear interpolation of `truth` at t; false outside its span.
bool interpolate(const TimedPath& truth, double t_s, Eigen::Vector3d& out);

struct AteResult {
  double rmse_m = 0, max_m = 0, mean_m = 0;
  size_t samples = 0;  ///< estimates inside the truth's time span
};

/// Every estimate against the truth interpolated to its time (same frame, no alignment fitted).
AteResult absolute_trajectory_error(const TimedPath& estimate, const TimedPath& truth);

/// Reads columns t,x,y,z (by header name) of a CSV; `filter_column`/`filter_value`, when given, keep
/// only rows whose column has that text. False with `error` naming the file, line and problem.
bool read_path_csv(const std::string& path, TimedPath& out, std::string& error, const std::string& filter_column = "",
                   const std::string& filter_value = "");

}  // namespace rhpos::replay
