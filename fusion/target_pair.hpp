#pragma once
/// The body's heading from two surveyed targets seen in one frame. One sphere fixes a point: a
/// constant heading error of the INS moves its fixes sideways by range x angle, which the filter
/// can equally explain as INS position drift, so heading stays as good as the INS's. Two spheres
/// in one frame fix a direction: the vector between their centres, measured in the body frame and
/// turned into T with the INS attitude, must point where the survey puts the second target from
/// the first. What it misses by is the INS attitude error about every axis across the pair:
/// d_T = exp([dtheta]x) R_T_B d_B, so z = d_T - R_T_B d_B = -[u]x dtheta with u = R_T_B d_B.
/// Position does not enter: the pair measures attitude alone.
///
/// The survey's own error of the two centres does not average away: it is the same in every
/// frame. The filter carries what it leaves in the estimate (PairBias) under the published
/// attitude std, as the share of the fix errors the next fixes repeat is kept under the position's.

#include <optional>

#include <Eigen/Core>

#include "fusion/gravity_tilt.hpp"

namespace rhpos::fusion {

struct TargetPairSighting {
  double t_s = 0;  ///< the frame's time
  Eigen::Vector3d first_c_B_m = Eigen::Vector3d::Zero();   ///< the fix's sphere centre, body frame
  Eigen::Matrix3d first_cov_B_m2 = Eigen::Matrix3d::Zero();
  Eigen::Vector3d second_c_B_m = Eigen::Vector3d::Zero();  ///< the other target's centre
  Eigen::Matrix3d second_cov_B_m2 = Eigen::Matrix3d::Zero();
  Eigen::Vector3d first_T_m = Eigen::Vector3d::Zero();     ///< their surveyed centres in T
  Eigen::Vector3d second_T_m = Eigen::Vector3d::Zero();
};

struct PairAttitude {
  AttitudeMeasurement measurement;  ///< z = H_attitude dtheta + noise, at the frame's time
  /// The covariance of the part of z's error every frame of these two targets repeats (their
  /// survey), m^2 in T.
  Eigen::Matrix3d bias_cov_m2 = Eigen::Matrix3d::Zero();
  double baseline_m = 0;  ///< surveyed distance between the two centres
  /// The measured distance between the centres less the surveyed one, and its std (the fixes'
  /// along the pair and the survey's): a small std and residual confirm the two surveys.
  double length_residual_m = 0, length_sigma_m = 0;
};

/// What a constant bias b of the pair measurements (their survey) leaves in a filter's attitude:
/// the estimate moves by M b, the sensitivity M carried through each update as the mean is,
/// M <- (I - K H) M + K with the attitude block's gain K (a consider state; the attitude walk
/// moves no mean, so M is constant between pairs). Its covariance is M B M^T: about the survey's
/// own rotation across the pair after many pairs, however long they go on.
class PairBias {
 public:
  /// One pair taken by a filter whose attitude covariance before it was `P_attitude_rad2`.
  void add(const PairAttitude& pair, const Eigen::Matrix3d& P_attitude_rad2);
  void reset() { *this = PairBias(); }
  Eigen::Matrix3d attitude_cov_rad2() const { return M_ * B_m2_ * M_.transpose(); }

 private:
  Eigen::Matrix3d M_ = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d B_m2_ = Eigen::Matrix3d::Zero();
};

enum class PairRefusal { kNone, kShortBaseline, kLengthMismatch };

struct PairParams {
  double survey_sigma_m = 0.002;    ///< std of each surveyed centre (per axis) against the others
  double min_baseline_m = 1.0;      ///< shorter pairs say little about heading
  double correlated_fraction = 0;   ///< share of the perception error the next frames repeat
};

/// The attitude measurement of one sighting, with `R_T_B` the INS attitude at its time; nullopt
/// (and `refusal`) when the two targets are too close together, or when the measured distance
/// between the centres disagrees with the surveyed one (not these two targets).
std::optional<PairAttitude> pair_attitude(const TargetPairSighting& s, const Eigen::Matrix3d& R_T_B,
                                          const PairParams& params, PairRefusal& refusal);

}  // namespace rhpos::fusion
