#include "tools/calibrate/rig_adjustment.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include "fusion/frames.hpp"

namespace rhpos::calib {

namespace {

using Eigen::Matrix3d;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;
using fusion::kDegToRad;
using fusion::kRadToDeg;

Matrix3d rot(double yaw_rad, double pitch_rad, double roll_rad) {
  return fusion::rotation_from_ypr({yaw_rad * kRadToDeg, pitch_rad * kRadToDeg, roll_rad * kRadToDeg});
}

Vector3d log_so3(const Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

/// Upper chi-square quantile at p = 0.001 (Wilson-Hilferty; within a few percent from 1 dof up).
double chi2_limit(int dof) {
  const double k = std::max(1, dof), z = 3.0902;
  const double a = 2.0 / (9.0 * k);
  return k * std::pow(1.0 - a + z * std::sqrt(a), 3);
}

/// The problem as a function of the parameter vector: the whitened residuals, each with its station.
class Problem {
 public:
  Problem(const AdjustmentInput& in, std::vector<bool> used) : in_(in), used_(std::move(used)) {
    units_ = in.unit_names.size();
    ins_estimated_ = true;
    for (size_t k = 0; k < in.stations.size(); ++k)
      if (used_[k] && (!in.stations[k].yaw_deg || !in.stations[k].pitch_deg)) ins_estimated_ = false;
    size_t n = 6 * units_ + (ins_estimated_ ? 2 : 0);
    for (size_t k = 0; k < in.stations.size(); ++k) {
      station_offset_.push_back(used_[k] ? static_cast<int>(n) : -1);
      if (used_[k]) n += 6;
    }
    params_ = n;
    whiten_.resize(in.stations.size());
    for (size_t k = 0; k < in.stations.size(); ++k)
      for (const TargetSighting& t : in.stations[k].targets) {
        whiten_[k].emplace_back();
        for (size_t u = 0; u < units_; ++u) {
          Matrix3d cov = t.units[u].cov_L_m2;
          cov.diagonal().array() += in.noise.centre_floor_m * in.noise.centre_floor_m;
          whiten_[k].back().push_back(Eigen::LLT<Matrix3d>(cov).matrixL().solve(Matrix3d::Identity()));
        }
      }
  }

  size_t params() const { return params_; }
  bool ins_estimated() const { return ins_estimated_; }
  int station_offset(size_t k) const { return station_offset_[k]; }

  VectorXd initial() const {
    VectorXd x = VectorXd::Zero(static_cast<Eigen::Index>(params_));
    for (size_t u = 0; u < units_; ++u) {
      const auto& e = in_.nominal_units[u];
      x.segment<6>(6 * u) << e.position_m[0], e.position_m[1], e.position_m[2], e.rotation_deg.yaw * kDegToRad,
          e.rotation_deg.pitch * kDegToRad, e.rotation_deg.roll * kDegToRad;
    }
    if (ins_estimated_) x.segment<2>(6 * units_) << in_.nominal_ins.yaw * kDegToRad, in_.nominal_ins.pitch * kDegToRad;
    const Matrix3d R_I_B = R_I_B_of(x);
    for (size_t k = 0; k < in_.stations.size(); ++k) {
      if (station_offset_[k] < 0) continue;
      const StationObservation& s = in_.stations[k];
      const fusion::YprDeg a = fusion::ypr_from_rotation((s.R_T_I * R_I_B).transpose());
      x.segment<6>(station_offset_[k]) << s.p_T_ref_m, a.yaw * kDegToRad, a.pitch * kDegToRad, a.roll * kDegToRad;
    }
    return x;
  }

  /// Carries the estimate of shared parameters over to another station set.
  void take_shared(const VectorXd& from, const Problem& other, VectorXd& x) const {
    const auto units = static_cast<Eigen::Index>(6 * units_);
    x.head(units) = from.head(units);
    if (ins_estimated_ && other.ins_estimated_) x.segment<2>(units) = from.segment<2>(units);
    for (size_t k = 0; k < station_offset_.size() && k < other.station_offset_.size(); ++k)
      if (station_offset_[k] >= 0 && other.station_offset_[k] >= 0)
        x.segment<6>(station_offset_[k]) = from.segment<6>(other.station_offset_[k]);
  }

  Matrix3d R_I_B_of(const VectorXd& x) const {
    if (!ins_estimated_)
      return fusion::rotation_from_ypr({in_.nominal_ins.yaw, in_.nominal_ins.pitch, in_.nominal_ins.roll});
    const auto i = static_cast<Eigen::Index>(6 * units_);
    return rot(x[i], x[i + 1], in_.nominal_ins.roll * kDegToRad);
  }

  /// The unit's centre in L predicted at station k for a target at target_T.
  Vector3d predict(const VectorXd& x, size_t k, size_t u, const Vector3d& target_T) const {
    const auto o = station_offset_[k];
    const Vector3d p_ref = x.segment<3>(o);
    const Matrix3d R_B_T = rot(x[o + 3], x[o + 4], x[o + 5]);
    const auto q = x.segment<6>(6 * u);
    const Matrix3d R_L_B = rot(q[3], q[4], q[5]);
    return R_L_B * (R_B_T * (target_T - p_ref) + in_.ref_B_m - Vector3d(q[0], q[1], q[2]));
  }

  /// Whitened residuals; `station` gets each row's station (-1: a prior).
  VectorXd residuals(const VectorXd& x, std::vector<int>* station = nullptr) const {
    std::vector<double> r;
    r.reserve(256);
    auto push = [&](double v, int k) {
      r.push_back(v);
      if (station) station->push_back(k);
    };
    if (station) station->clear();
    const AdjustmentNoise& n = in_.noise;
    for (size_t u = 0; u < units_; ++u) {
      const auto& e = in_.nominal_units[u];
      const auto q = x.segment<6>(6 * u);
      for (int i = 0; i < 3; ++i) push((q[i] - e.position_m[i]) / n.prior_position_std_m, -1);
      const double nominal[3] = {e.rotation_deg.yaw, e.rotation_deg.pitch, e.rotation_deg.roll};
      for (int i = 0; i < 3; ++i)
        push(fusion::wrap_deg(q[3 + i] * kRadToDeg - nominal[i]) / n.prior_rotation_std_deg, -1);
    }
    if (ins_estimated_) {
      const auto i = static_cast<Eigen::Index>(6 * units_);
      push(fusion::wrap_deg(x[i] * kRadToDeg - in_.nominal_ins.yaw) / n.prior_ins_std_deg, -1);
      push(fusion::wrap_deg(x[i + 1] * kRadToDeg - in_.nominal_ins.pitch) / n.prior_ins_std_deg, -1);
    }
    const Matrix3d R_B_I = R_I_B_of(x).transpose();
    for (size_t k = 0; k < in_.stations.size(); ++k) {
      const int o = station_offset_[k];
      if (o < 0) continue;
      const StationObservation& s = in_.stations[k];
      const int ks = static_cast<int>(k);
      for (int i = 0; i < 3; ++i) push((x[o + i] - s.p_T_ref_m[i]) / n.survey_position_std_m, ks);
      if (s.yaw_deg && s.pitch_deg) {
        push(fusion::wrap_deg(x[o + 3] * kRadToDeg - *s.yaw_deg) / n.survey_angle_std_deg, ks);
        push(fusion::wrap_deg(x[o + 4] * kRadToDeg - *s.pitch_deg) / n.survey_angle_std_deg, ks);
      }
      const Matrix3d R_T_B = rot(x[o + 3], x[o + 4], x[o + 5]).transpose();
      const double ins_std_rad =
          std::hypot(n.ins_attitude_std_deg, s.ins_mean_std_deg) * kDegToRad;
      const Vector3d e_ins = log_so3(s.R_T_I.transpose() * R_T_B * R_B_I);
      for (int i = 0; i < 3; ++i) push(e_ins[i] / ins_std_rad, ks);
      for (size_t t = 0; t < s.targets.size(); ++t)
        for (size_t u = 0; u < units_; ++u) {
          const UnitSighting& sight = s.targets[t].units[u];
          if (!sight.seen) continue;
          const Vector3d w = whiten_[k][t][u] * (sight.c_L_m - predict(x, k, u, s.targets[t].target_T_m));
          for (int i = 0; i < 3; ++i) push(w[i], ks);
        }
    }
    return Eigen::Map<const VectorXd>(r.data(), static_cast<Eigen::Index>(r.size()));
  }

  MatrixXd jacobian(const VectorXd& x, Eigen::Index rows) const {
    MatrixXd J(rows, x.size());
    VectorXd xp = x;
    for (Eigen::Index j = 0; j < x.size(); ++j) {
      const double h = 1e-6;
      xp[j] = x[j] + h;
      const VectorXd rp = residuals(xp);
      xp[j] = x[j] - h;
      const VectorXd rm = residuals(xp);
      xp[j] = x[j];
      J.col(j) = (rp - rm) / (2 * h);
    }
    return J;
  }

  /// Station k's own pose fitted to its observations, every other parameter held (a station left
  /// out is shown against the rig adjusted without it).
  void fit_station(VectorXd& x, size_t k) const {
    const int o = station_offset_[k];
    if (o < 0) return;
    for (int it = 0; it < 8; ++it) {
      const VectorXd r = residuals(x);
      Eigen::MatrixXd J(r.size(), 6);
      VectorXd xp = x;
      for (int j = 0; j < 6; ++j) {
        const double h = 1e-6;
        xp[o + j] = x[o + j] + h;
        const VectorXd rp = residuals(xp);
        xp[o + j] = x[o + j] - h;
        const VectorXd rm = residuals(xp);
        xp[o + j] = x[o + j];
        J.col(j) = (rp - rm) / (2 * h);
      }
      const Eigen::Matrix<double, 6, 1> dx = (J.transpose() * J).ldlt().solve(-J.transpose() * r);
      if (!dx.allFinite()) return;
      x.segment<6>(o) += dx;
      if (dx.lpNorm<Eigen::Infinity>() < 1e-10) return;
    }
  }

  const AdjustmentInput& input() const { return in_; }

 private:
  const AdjustmentInput& in_;
  std::vector<bool> used_;
  size_t units_ = 0, params_ = 0;
  bool ins_estimated_ = false;
  std::vector<int> station_offset_;
  /// By station, target and unit: the inverse Cholesky factor of the centre's covariance.
  std::vector<std::vector<std::vector<Matrix3d>>> whiten_;
};

struct Solution {
  VectorXd x;
  MatrixXd covariance;
  std::vector<int> row_station;
  VectorXd r;
  int iterations = 0;
  bool ok = false;
};

Solution solve(const Problem& pb, VectorXd x) {
  Solution s;
  for (int it = 0; it < 30; ++it) {
    s.r = pb.residuals(x, &s.row_station);
    const MatrixXd J = pb.jacobian(x, s.r.size());
    const MatrixXd H = J.transpose() * J;
    const VectorXd dx = H.ldlt().solve(-J.transpose() * s.r);
    if (!dx.allFinite()) return s;
    x += dx;
    s.iterations = it + 1;
    if (dx.lpNorm<Eigen::Infinity>() < 1e-10) break;
  }
  s.r = pb.residuals(x, &s.row_station);
  const MatrixXd J = pb.jacobian(x, s.r.size());
  s.covariance = (J.transpose() * J).ldlt().solve(MatrixXd::Identity(x.size(), x.size()));
  s.x = x;
  s.ok = s.covariance.allFinite();
  return s;
}

std::string fmt(const char* f, double a, double b = 0, double c = 0, double d = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a, b, c, d);
  return buf;
}

double sigma_of(const MatrixXd& P, Eigen::Index i, bool angle) {
  const double s = std::sqrt(std::max(0.0, P(i, i)));
  return angle ? s * kRadToDeg : s;
}

}  // namespace

AdjustmentResult adjust_rig(const AdjustmentInput& in) {
  AdjustmentResult out;
  const size_t units = in.unit_names.size();
  if (units == 0 || in.nominal_units.size() != units) {
    out.error = "no unit to calibrate";
    return out;
  }
  for (const auto& s : in.stations)
    for (const auto& t : s.targets)
      if (t.units.size() != units) {
        out.error = "a station has sightings of " + std::to_string(t.units.size()) + " units, expected " +
                    std::to_string(units);
        return out;
      }
  auto sightings = [](const StationObservation& s) {
    int seen = 0;
    for (const auto& t : s.targets)
      for (const auto& u : t.units) seen += u.seen;
    return seen;
  };
  std::vector<bool> used(in.stations.size(), true);
  size_t used_count = in.stations.size();
  for (size_t k = 0; k < in.stations.size(); ++k) {
    if (sightings(in.stations[k]) == 0) {
      used[k] = false;
      --used_count;
    }
  }
  if (used_count < 4) {
    out.error = std::to_string(used_count) + " station(s) where a unit measured the target; expected at least 4 "
                "(docs/commissioning.md)";
    return out;
  }

  // Solve, then leave out the worst station while one is beyond chance and four remain.
  std::vector<std::string> notes(in.stations.size());
  for (size_t k = 0; k < in.stations.size(); ++k)
    if (!used[k]) notes[k] = "no unit measured the target here";
  auto problem = std::make_unique<Problem>(in, used);
  Solution sol = solve(*problem, problem->initial());
  // A sighting beyond chance (a unit's centre of one target at one station: a return off
  // something else near the sphere, a stand knocked) is left out by itself; a station most of whose
  // sightings are beyond chance, or whose survey alone is, was surveyed wrong and is left out whole.
  AdjustmentInput work = in;
  std::vector<std::vector<std::vector<std::string>>> sighting_notes(in.stations.size());
  for (size_t k = 0; k < in.stations.size(); ++k)
    sighting_notes[k].assign(in.stations[k].targets.size(), std::vector<std::string>(units));
  const double sighting_limit = chi2_limit(3);
  while (sol.ok) {
    std::vector<double> chi2(in.stations.size(), 0);
    std::vector<int> rows(in.stations.size(), 0);
    for (Eigen::Index i = 0; i < sol.r.size(); ++i)
      if (sol.row_station[i] >= 0) {
        chi2[sol.row_station[i]] += sol.r[i] * sol.r[i];
        ++rows[sol.row_station[i]];
      }
    int worst = -1;
    double worst_ratio = 1;
    for (size_t k = 0; k < in.stations.size(); ++k) {
      if (!used[k]) continue;
      const double ratio = chi2[k] / chi2_limit(std::max(1, rows[k] - 6));
      if (ratio > worst_ratio) {
        worst_ratio = ratio;
        worst = static_cast<int>(k);
      }
    }
    // Every sighting against the rig as it stands: the worst, and how many of each station's are
    // beyond chance.
    double worst_sighting = 0;
    size_t wk = 0, wt = 0, wu = 0;
    std::vector<int> beyond(in.stations.size(), 0), seen(in.stations.size(), 0);
    for (size_t k = 0; k < in.stations.size(); ++k) {
      if (!used[k]) continue;
      const StationObservation& ws = work.stations[k];
      for (size_t t = 0; t < ws.targets.size(); ++t)
        for (size_t u = 0; u < units; ++u) {
          const UnitSighting& g = ws.targets[t].units[u];
          if (!g.seen) continue;
          const Vector3d d = g.c_L_m - problem->predict(sol.x, k, u, ws.targets[t].target_T_m);
          Matrix3d cov = g.cov_L_m2;
          cov.diagonal().array() += in.noise.centre_floor_m * in.noise.centre_floor_m;
          const double c2 = d.dot(cov.ldlt().solve(d));
          ++seen[k];
          beyond[k] += c2 > sighting_limit;
          if (c2 > worst_sighting) {
            worst_sighting = c2;
            wk = k;
            wt = t;
            wu = u;
          }
        }
    }
    const bool station_bad = worst >= 0 && 2 * beyond[static_cast<size_t>(worst)] >= seen[static_cast<size_t>(worst)];
    if (station_bad && used_count > 4) {
      used[worst] = false;
      --used_count;
      notes[worst] = fmt("left out: chi-square %.0f over %.0f rows, beyond chance (limit %.0f)", chi2[worst],
                         rows[worst], chi2_limit(std::max(1, rows[worst] - 6)));
    } else if (worst_sighting > sighting_limit) {
      work.stations[wk].targets[wt].units[wu].seen = false;
      sighting_notes[wk][wt][wu] =
          fmt("left out: chi-square %.0f over 3, beyond chance (limit %.0f)", worst_sighting, sighting_limit);
    } else if (worst >= 0 && used_count > 4) {
      // The station's residuals together are beyond chance though no sighting alone is: its survey.
      used[worst] = false;
      --used_count;
      notes[worst] = fmt("left out: chi-square %.0f over %.0f rows, beyond chance (limit %.0f)", chi2[worst],
                         rows[worst], chi2_limit(std::max(1, rows[worst] - 6)));
    } else {
      break;
    }
    auto next = std::make_unique<Problem>(work, used);
    VectorXd x = next->initial();
    next->take_shared(sol.x, *problem, x);
    problem = std::move(next);
    sol = solve(*problem, x);
  }
  if (!sol.ok) {
    out.error = "the adjustment did not converge (check STATIONS.csv against the run's times and the survey)";
    return out;
  }
  const Problem& pb = *problem;
  const VectorXd& x = sol.x;
  const MatrixXd& P = sol.covariance;
  out.iterations = sol.iterations;
  out.ins_yaw_pitch_estimated = pb.ins_estimated();

  for (size_t u = 0; u < units; ++u) {
    UnitEstimate e;
    const auto q = x.segment<6>(6 * u);
    e.extrinsics.position_m = {q[0], q[1], q[2]};
    e.extrinsics.rotation_deg = {fusion::wrap_deg(q[3] * kRadToDeg), q[4] * kRadToDeg,
                                 fusion::wrap_deg(q[5] * kRadToDeg)};
    for (int i = 0; i < 6; ++i) e.sigma[i] = sigma_of(P, static_cast<Eigen::Index>(6 * u + i), i >= 3);
    for (size_t k = 0; k < in.stations.size(); ++k) {
      bool seen = false;
      for (const auto& t : work.stations[k].targets) seen |= t.units[u].seen;
      e.stations_seen += used[k] && seen;
    }
    out.units.push_back(e);
  }
  out.ins_rotation_deg = in.nominal_ins;
  if (pb.ins_estimated()) {
    const auto i = static_cast<Eigen::Index>(6 * units);
    out.ins_rotation_deg.yaw = fusion::wrap_deg(x[i] * kRadToDeg);
    out.ins_rotation_deg.pitch = x[i + 1] * kRadToDeg;
    out.ins_sigma_deg = {sigma_of(P, i, true), sigma_of(P, i + 1, true), 0};
  }

  // Residuals per station: chi-square, the survey's and each unit's.
  std::vector<int> rows_station;
  const VectorXd r = pb.residuals(x, &rows_station);
  out.stations.resize(in.stations.size());
  for (size_t k = 0; k < in.stations.size(); ++k) {
    StationResidual& sr = out.stations[k];
    sr.used = used[k];
    sr.note = notes[k];
    sr.sighting_notes = sighting_notes[k];
    sr.residual_L_m.assign(in.stations[k].targets.size(), std::vector<std::optional<Vector3d>>(units));
    sr.normalised.assign(in.stations[k].targets.size(),
                         std::vector<double>(units, std::numeric_limits<double>::quiet_NaN()));
  }
  for (Eigen::Index i = 0; i < r.size(); ++i)
    if (rows_station[i] >= 0) {
      out.stations[rows_station[i]].chi2 += r[i] * r[i];
      ++out.stations[rows_station[i]].rows;
    }
  // Stations left out are shown against the adjusted rig too, with their own best pose.
  {
    std::vector<bool> all(in.stations.size(), false);
    for (size_t k = 0; k < in.stations.size(); ++k) all[k] = sightings(in.stations[k]) > 0;
    Problem shown(in, all);
    VectorXd xs = shown.initial();
    shown.take_shared(x, pb, xs);
    for (size_t k = 0; k < in.stations.size(); ++k)
      if (all[k] && !used[k]) shown.fit_station(xs, k);
    for (size_t k = 0; k < in.stations.size(); ++k) {
      const int o = shown.station_offset(k);
      if (o < 0) continue;
      StationResidual& sr = out.stations[k];
      sr.survey_residual_m = in.stations[k].p_T_ref_m - xs.segment<3>(o);
      for (size_t t = 0; t < in.stations[k].targets.size(); ++t)
        for (size_t u = 0; u < units; ++u) {
          const UnitSighting& s = in.stations[k].targets[t].units[u];
          if (!s.seen) continue;
          const Vector3d d = s.c_L_m - shown.predict(xs, k, u, in.stations[k].targets[t].target_T_m);
          sr.residual_L_m[t][u] = d;
          Matrix3d cov = s.cov_L_m2;
          cov.diagonal().array() += in.noise.centre_floor_m * in.noise.centre_floor_m;
          sr.normalised[t][u] = std::sqrt(d.dot(cov.ldlt().solve(d)) / 3.0);
        }
    }
  }
  out.chi2 = r.squaredNorm();
  out.dof = static_cast<int>(r.size()) - static_cast<int>(x.size());

  // Each unit after the first in the first's frame, with its covariance carried through.
  auto relative_params = [&](const VectorXd& xv, size_t u) {
    const auto a = xv.segment<6>(0), b = xv.segment<6>(6 * u);
    const Matrix3d R_A_B = rot(a[3], a[4], a[5]), R_U_B = rot(b[3], b[4], b[5]);
    const Vector3d p = R_A_B * (Vector3d(b[0], b[1], b[2]) - Vector3d(a[0], a[1], a[2]));
    const fusion::YprDeg ypr = fusion::ypr_from_rotation(R_U_B * R_A_B.transpose());
    Eigen::Matrix<double, 6, 1> v;
    v << p, ypr.yaw * kDegToRad, ypr.pitch * kDegToRad, ypr.roll * kDegToRad;
    return v;
  };
  for (size_t u = 1; u < units; ++u) {
    const Eigen::Matrix<double, 6, 1> v0 = relative_params(x, u);
    MatrixXd Jr(6, x.size());
    VectorXd xp = x;
    for (Eigen::Index j = 0; j < x.size(); ++j) {
      xp[j] = x[j] + 1e-7;
      Eigen::Matrix<double, 6, 1> d = relative_params(xp, u) - v0;
      for (int i = 3; i < 6; ++i) d[i] = std::remainder(d[i], 2 * M_PI);
      Jr.col(j) = d / 1e-7;
      xp[j] = x[j];
    }
    const MatrixXd Pr = Jr * P * Jr.transpose();
    RelativePose rp;
    rp.from = 0;
    rp.to = static_cast<int>(u);
    rp.position_m = v0.head<3>();
    rp.rotation_deg = {v0[3] * kRadToDeg, v0[4] * kRadToDeg, v0[5] * kRadToDeg};
    for (int i = 0; i < 6; ++i) rp.sigma[i] = sigma_of(Pr, i, i >= 3);
    out.relative.push_back(rp);
  }

  // Observability: a parameter the stations leave near its prior is not determined; one above the
  // commissioning tolerance is weakly determined. For the worst, the extra station that helps most.
  struct Flag {
    size_t index;
    double ratio;
  };
  std::vector<Flag> flags;
  for (size_t u = 0; u < units; ++u)
    for (int i = 0; i < 6; ++i) {
      const double s = out.units[u].sigma[i];
      const bool angle = i >= 3;
      const double prior = angle ? in.noise.prior_rotation_std_deg : in.noise.prior_position_std_m;
      const double tol = angle ? kToleranceRotationDeg : kTolerancePositionM;
      const std::string name = in.unit_names[u] + "." + kUnitParameterNames[i];
      if (s > 0.3 * prior) {
        out.warnings.push_back(name + " is not determined by the stations (1-sigma " +
                               fmt(angle ? "%.3f degree" : "%.1f mm", angle ? s : s * 1e3) +
                               "); the configured value is kept in effect");
      } else if (s > tol) {
        out.warnings.push_back(name + " is weakly determined: 1-sigma " +
                               fmt(angle ? "%.4f degree" : "%.2f mm", angle ? s : s * 1e3) +
                               ", above the commissioning tolerance of " +
                               fmt(angle ? "%.2f degree" : "%.0f mm", angle ? tol : tol * 1e3));
      } else {
        continue;
      }
      flags.push_back({6 * u + static_cast<size_t>(i), s / tol});
    }
  for (size_t u = 0; u < units; ++u)
    if (out.units[u].stations_seen < 4)
      out.warnings.push_back(in.unit_names[u] + " measured the target at " + std::to_string(out.units[u].stations_seen) +
                             " station(s); at least 4 determine its six parameters (it needs two of its lines on "
                             "the target: stand closer)");
  if (!flags.empty()) {
    std::sort(flags.begin(), flags.end(), [](const Flag& a, const Flag& b) { return a.ratio > b.ratio; });
    // Candidate stations around those made: the same floor height, a spread of places and headings.
    double z = 0, d_lo = 1e9, d_hi = 0;
    size_t n = 0;
    for (size_t k = 0; k < in.stations.size(); ++k) {
      if (!used[k]) continue;
      if (in.stations[k].targets.empty()) continue;
      const Vector3d rel = in.stations[k].p_T_ref_m - in.stations[k].targets.front().target_T_m;
      z += rel.z();
      ++n;
      const double d = std::hypot(rel.x(), rel.y());
      d_lo = std::min(d_lo, d);
      d_hi = std::max(d_hi, d);
    }
    z /= static_cast<double>(n);
    const size_t first = static_cast<size_t>(std::find(used.begin(), used.end(), true) - used.begin());
    const Flag& f = flags.front();
    const bool angle = f.index % 6 >= 3;
    StationSuggestion best;
    best.parameter = in.unit_names[f.index / 6] + "." + kUnitParameterNames[f.index % 6];
    best.sigma_now = out.units[f.index / 6].sigma[f.index % 6];
    best.sigma_with = best.sigma_now;
    for (double d = std::max(0.8, d_lo - 0.5); d <= d_hi + 0.51; d += 0.5)
      for (double side : {-0.5, 0.0, 0.5})
        for (double heading : {-15.0, 0.0, 15.0})
          for (double pitch : {-3.0, 0.0, 3.0}) {
            // The sightings the adjustment kept: an outlier left out must not look like information.
            AdjustmentInput more = work;
            StationObservation c = work.stations[first];
            c.p_T_ref_m = c.targets.front().target_T_m + Vector3d(side, std::sqrt(std::max(0.0, d * d - side * side)), z);
            c.yaw_deg = heading;
            c.pitch_deg = pitch;
            const Matrix3d R_B_T = fusion::rotation_from_ypr({heading, pitch, 0});
            c.R_T_I = R_B_T.transpose() * pb.R_I_B_of(x).transpose();
            c.ins_mean_std_deg = 0;
            for (size_t t = 0; t < c.targets.size(); ++t)
              for (size_t u = 0; u < units; ++u) {
                // Each unit as well measured as at its median station.
                std::vector<std::pair<double, Matrix3d>> covs;
                for (size_t k = 0; k < work.stations.size(); ++k)
                  for (const auto& ts : work.stations[k].targets)
                    if (used[k] && ts.units[u].seen) covs.emplace_back(ts.units[u].cov_L_m2.trace(), ts.units[u].cov_L_m2);
                UnitSighting& s = c.targets[t].units[u];
                s.seen = !covs.empty();
                if (!s.seen) continue;
                std::nth_element(covs.begin(), covs.begin() + static_cast<long>(covs.size() / 2), covs.end(),
                                 [](const auto& a, const auto& b) { return a.first < b.first; });
                s.cov_L_m2 = covs[covs.size() / 2].second;
              }
            more.stations.push_back(c);
            std::vector<bool> more_used = used;
            more_used.push_back(true);
            Problem pm(more, more_used);
            VectorXd xm = pm.initial();
            pm.take_shared(x, pb, xm);
            for (auto& ts : more.stations.back().targets)
              for (size_t u = 0; u < units; ++u)
                if (ts.units[u].seen) ts.units[u].c_L_m = pm.predict(xm, more.stations.size() - 1, u, ts.target_T_m);
            const VectorXd rm = pm.residuals(xm);
            const MatrixXd Jm = pm.jacobian(xm, rm.size());
            const MatrixXd Pm = (Jm.transpose() * Jm).ldlt().solve(MatrixXd::Identity(xm.size(), xm.size()));
            const double s = sigma_of(Pm, static_cast<Eigen::Index>(f.index), angle);
            if (s < best.sigma_with) {
              best.sigma_with = s;
              best.x_m = c.p_T_ref_m.x();
              best.y_m = c.p_T_ref_m.y();
              best.distance_m = d;
              best.heading_deg = heading;
              best.pitch_deg = pitch;
            }
          }
    if (best.sigma_with < 0.9 * best.sigma_now) out.suggestions.push_back(best);
  }
  if (!pb.ins_estimated())
    out.warnings.push_back("ins.rotation_deg is not determined: STATIONS.csv gives no heading and pitch at every "
                           "station used; the configured mounting is kept and the units are calibrated against it");
  out.warnings.push_back("ins.rotation_deg.roll is held at the configured " + fmt("%.4f", in.nominal_ins.roll) +
                         " degree: a survey of heading and pitch cannot see it, and the units' rolls are relative to "
                         "it (docs/commissioning.md)");
  if (out.dof > 0 && out.chi2 / out.dof > 3)
    out.warnings.push_back(fmt("the residuals are %.1f times the noise model (chi-square per degree of freedom "
                               "%.1f): the 1-sigma values are too small; check the survey and its times",
                               std::sqrt(out.chi2 / out.dof), out.chi2 / out.dof));
  size_t left_out = 0, sightings_left_out = 0;
  for (const auto& s : out.stations) {
    left_out += !s.used;
    for (const auto& t : s.sighting_notes)
      for (const auto& n : t) sightings_left_out += !n.empty();
  }
  if (left_out)
    out.warnings.push_back(std::to_string(left_out) + " station(s) left out (see the residuals)");
  if (sightings_left_out)
    out.warnings.push_back(std::to_string(sightings_left_out) + " unit sighting(s) of a target left out (see the "
                           "residuals)");
  out.ok = true;
  return out;
}

}  // namespace rhpos::calib
