#include "fusion/target_pair.hpp"

#include <algorithm>
#include <cmath>

#include "fusion/ins_error_eskf.hpp"

namespace rhpos::fusion {

namespace {
/// The measured distance between the centres may differ from the surveyed one by this many of its
/// stds (and kLengthSlackM more) before the pair is taken for two other spheres.
constexpr double kLengthSigmas = 5.0;
constexpr double kLengthSlackM = 0.05;
}  // namespace

std::optional<PairAttitude> pair_attitude(const TargetPairSighting& s, const Eigen::Matrix3d& R_T_B,
                                          const PairParams& params, PairRefusal& refusal) {
  refusal = PairRefusal::kNone;
  const Eigen::Vector3d d_T = s.second_T_m - s.first_T_m;
  const Eigen::Vector3d u = R_T_B * (s.second_c_B_m - s.first_c_B_m);
  const double baseline_m = d_T.norm();
  if (!(baseline_m >= params.min_baseline_m) || !u.allFinite()) {
    refusal = PairRefusal::kShortBaseline;
    return std::nullopt;
  }
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d C_T = R_T_B * (s.first_cov_B_m2 + s.second_cov_B_m2) * R_T_B.transpose();
  const double survey2 = 2 * params.survey_sigma_m * params.survey_sigma_m;
  const Eigen::Vector3d along = u.normalized();
  const double length_sigma_m = std::sqrt(std::max(0.0, along.dot(C_T * along)) + survey2);
  if (!(std::abs(u.norm() - baseline_m) <= kLengthSigmas * length_sigma_m + kLengthSlackM)) {
    refusal = PairRefusal::kLengthMismatch;
    return std::nullopt;
  }
  PairAttitude out;
  out.baseline_m = baseline_m;
  out.length_residual_m = u.norm() - baseline_m;
  out.length_sigma_m = length_sigma_m;
  AttitudeMeasurement& m = out.measurement;
  m.t_s = s.t_s;
  // Directions only: a scale error of the ranges along the pair says nothing of the attitude.
  m.z = d_T * (u.norm() / baseline_m) - u;
  m.H_attitude = -InsErrorEskf::skew(u);
  // The share of the perception error the next frames repeat joins R, as for a fix; the survey's
  // is the same in every frame and is what the estimate keeps.
  const double rho = std::clamp(params.correlated_fraction, 0.0, 1.0);
  out.bias_cov_m2 = survey2 * I;
  m.R = (1 + rho) * C_T + out.bias_cov_m2;
  return out;
}

void PairBias::add(const PairAttitude& pair, const Eigen::Matrix3d& P) {
  const AttitudeMeasurement& m = pair.measurement;
  const Eigen::Matrix3d H = m.H_attitude;
  const Eigen::Matrix3d S = H * P * H.transpose() + m.R;
  const Eigen::Matrix3d K = P * H.transpose() * S.ldlt().solve(Eigen::Matrix3d::Identity());
  M_ = (Eigen::Matrix3d::Identity() - K * H) * M_ + K;
  B_m2_ = pair.bias_cov_m2;
}

}  // namespace rhpos::fusion
