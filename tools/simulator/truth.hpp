#pragma once
/// truth.csv of a simulated run (formats.md): `t,x,y,z,yaw_deg,pitch_deg,roll_deg`, the output
/// reference point in the tunnel frame T and the attitude of B relative to T (eq. 2), on the run's
/// host clock, at 100 Hz or faster. The reader validates the file and interpolates in time.

#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace rhpos::sim {

struct TruthRow {
  double t_s = 0;
  double x_m = 0, y_m = 0, z_m = 0;  ///< reference point in T
  double yaw_deg = 0, pitch_deg = 0, roll_deg = 0;  ///< B relative to T
};

constexpr const char* kTruthHeader = "t,x,y,z,yaw_deg,pitch_deg,roll_deg";
/// guidance-truth.csv of a simulated curved roadway (formats.md): the design figures of the true
/// pose and the true boom, on the truth's instants; angles in degree, lengths in metres.
constexpr const char* kGuidanceTruthHeader =
    "t,chainage,lateral,vertical,heading_dev,pitch_dev,head_x,head_y,head_z,head_chainage,head_lateral,head_vertical,"
    "head_profile_distance";
/// One CSV line without the line feed, 6 decimals.
std::string format_truth_row(const TruthRow& row);

class TruthTrack {
 public:
  /// Reads and checks truth.csv: the header, seven numbers a row, strictly increasing time. On failure
  /// `error` names the line and what was expected; nothing is kept.
  bool load(const std::string& path, std::string& error);
  void assign(std::vector<TruthRow> rows) { rows_ = std::move(rows); }

  const std::vector<TruthRow>& rows() const { return rows_; }
  bool empty() const { return rows_.empty(); }
  double t_begin_s() const { return rows_.empty() ? 0 : rows_.front().t_s; }
  double t_end_s() const { return rows_.empty() ? 0 : rows_.back().t_s; }

  /// The truth at `t_s`, linearly interpolated (angles along the shorter way round); false when t is
  /// outside [t_begin, t_end].
  bool at(double t_s, TruthRow& out) const;

 private:
  std::vector<TruthRow> rows_;
};

/// The body pose in T from a truth row and the reference point's body coordinates:
/// R_T_B = rotation_from_ypr(yaw, pitch, roll)^T, p_T(B) = p_T(ref) - R_T_B ref_B.
Eigen::Isometry3d T_T_B_from_truth(const TruthRow& row, const Eigen::Vector3d& ref_B_m);

}  // namespace rhpos::sim
