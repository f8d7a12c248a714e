// Heading from two surveyed targets in one frame (fusion/target_pair.hpp): the measurement is the
// INS attitude error across the pair, refused for pairs that are not the surveyed two, and the
// survey's error, the same in every frame, stays under the published std.

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "fusion/frames.hpp"
#include "fusion/ins_error_eskf.hpp"
#include "fusion/target_pair.hpp"

namespace rhpos::fusion {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

Matrix3d rotation(const Vector3d& theta_rad) {
  return theta_rad.norm() > 0 ? Eigen::AngleAxisd(theta_rad.norm(), theta_rad.normalized()).toRotationMatrix()
                              : Matrix3d::Identity();
}

struct Scene {
  Matrix3d R_ins = (Eigen::AngleAxisd(20 * kDegToRad, Vector3d::UnitZ()) *
                    Eigen::AngleAxisd(2 * kDegToRad, Vector3d::UnitX()))
                       .toRotationMatrix();
  Vector3d p_T_m{0.3, 8.0, -2.5};
  Vector3d first_T_m = Vector3d::Zero();
  Vector3d second_T_m{0.2, -4.0, 0.1};

  /// What the units see with the INS attitude wrong by `theta_rad` (R_true = exp([theta]x) R_ins).
  TargetPairSighting sighting(const Vector3d& theta_rad, double sigma_m = 0.003) const {
    const Matrix3d R_true = rotation(theta_rad) * R_ins;
    TargetPairSighting s;
    s.t_s = 1.0;
    s.first_c_B_m = R_true.transpose() * (first_T_m - p_T_m);
    s.second_c_B_m = R_true.transpose() * (second_T_m - p_T_m);
    s.first_cov_B_m2 = s.second_cov_B_m2 = sigma_m * sigma_m * Matrix3d::Identity();
    s.first_T_m = first_T_m;
    s.second_T_m = second_T_m;
    return s;
  }
};

TEST(TargetPair, MeasuresTheInsAttitudeErrorAcrossThePair) {
  const Scene scene;
  const Vector3d theta(0.0002, -0.0001, 0.0005);  // rad, heading the largest
  PairRefusal why = PairRefusal::kNone;
  const auto pair = pair_attitude(scene.sighting(theta), scene.R_ins, PairParams{}, why);
  ASSERT_TRUE(pair.has_value());
  EXPECT_EQ(why, PairRefusal::kNone);
  const AttitudeMeasurement& m = pair->measurement;
  // z = H dtheta to first order (|u| |theta|^2, about 1e-6 m, is left).
  EXPECT_GT(m.z.norm(), 1e-3);
  EXPECT_LT((m.z - m.H_attitude * theta).norm(), 2e-6);
  // Nothing is seen of a rotation about the pair's own direction.
  const Vector3d u = scene.second_T_m - scene.first_T_m;
  EXPECT_LT((m.H_attitude * u.normalized()).norm(), 1e-3 * u.norm());
  EXPECT_NEAR(pair->baseline_m, (scene.second_T_m - scene.first_T_m).norm(), 1e-12);
  // An exact INS attitude measures zero.
  const auto exact = pair_attitude(scene.sighting(Vector3d::Zero()), scene.R_ins, PairParams{}, why);
  ASSERT_TRUE(exact.has_value());
  EXPECT_LT(exact->measurement.z.norm(), 1e-12);
}

TEST(TargetPair, RefusesPairsThatAreNotTheSurveyedTwo) {
  Scene scene;
  PairRefusal why = PairRefusal::kNone;
  // The centres 0.5 m farther apart than the survey: another sphere.
  TargetPairSighting s = scene.sighting(Vector3d::Zero());
  s.second_c_B_m += 0.5 * (s.second_c_B_m - s.first_c_B_m).normalized();
  EXPECT_FALSE(pair_attitude(s, scene.R_ins, PairParams{}, why).has_value());
  EXPECT_EQ(why, PairRefusal::kLengthMismatch);
  // Two targets 0.6 m apart say too little about heading.
  scene.second_T_m = {0.6, 0, 0};
  EXPECT_FALSE(pair_attitude(scene.sighting(Vector3d::Zero()), scene.R_ins, PairParams{}, why).has_value());
  EXPECT_EQ(why, PairRefusal::kShortBaseline);
}

// Many frames of one pair average the perception noise away, not the survey's error: over many
// surveys the heading error of the filter against its own std (with PairBias) is about 1; the
// filter's covariance alone would promise several times too much.
TEST(TargetPair, TheSurveysErrorStaysInThePublishedStd) {
  const Scene scene;
  const double survey_sigma_m = 0.001, fix_sigma_m = 0.003;
  FilterParams fp;
  fp.attitude_error_sigma_deg = 0.05;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n01;
  double sum_ratio2 = 0, sum_ratio2_filter_only = 0;
  const int trials = 300, frames = 200;
  for (int trial = 0; trial < trials; ++trial) {
    const Vector3d theta = fp.attitude_error_sigma_deg * kDegToRad * Vector3d(n01(rng), n01(rng), n01(rng));
    TargetPairSighting s = scene.sighting(theta, fix_sigma_m);
    // The survey puts the second target off where it hangs.
    s.second_T_m += survey_sigma_m * Vector3d(n01(rng), n01(rng), n01(rng));
    s.first_T_m += survey_sigma_m * Vector3d(n01(rng), n01(rng), n01(rng));
    InsErrorEskf filter(fp);
    PairBias bias;
    PairParams pp;
    pp.survey_sigma_m = survey_sigma_m;
    for (int k = 0; k < frames; ++k) {
      TargetPairSighting noisy = s;
      noisy.first_c_B_m += fix_sigma_m * Vector3d(n01(rng), n01(rng), n01(rng));
      noisy.second_c_B_m += fix_sigma_m * Vector3d(n01(rng), n01(rng), n01(rng));
      PairRefusal why = PairRefusal::kNone;
      const auto pair = pair_attitude(noisy, scene.R_ins, pp, why);
      ASSERT_TRUE(pair.has_value());
      const AttitudeMeasurement& m = pair->measurement;
      const Matrix3d P_before = filter.attitude_cov_rad2();
      ASSERT_TRUE(filter.update(m.z, m.R, 0.0, Matrix3d::Zero(), m.H_attitude).accepted);
      bias.add(*pair, P_before);
    }
    const Matrix3d P = filter.attitude_cov_rad2();
    const double err = filter.attitude_error_rad().z() - theta.z();  // heading
    sum_ratio2 += err * err / (P(2, 2) + bias.attitude_cov_rad2()(2, 2));
    sum_ratio2_filter_only += err * err / P(2, 2);
  }
  const double ratio = std::sqrt(sum_ratio2 / trials);
  EXPECT_GT(ratio, 0.8);
  EXPECT_LT(ratio, 1.25);
  EXPECT_GT(std::sqrt(sum_ratio2_filter_only / trials), 2.0);
}

// Hours of pairs at one station: the attitude walks, the filter's covariance levels off, and the
// survey's share of the estimate stays about the survey's own rotation across the pair (it must
// not grow with the number of pairs).
TEST(TargetPair, TheSurveysShareStaysBoundedOverHoursOfPairs) {
  const Scene scene;
  const double survey_sigma_m = 0.002;
  FilterParams fp;
  InsErrorEskf filter(fp);
  PairBias bias;
  PairParams pp;
  pp.survey_sigma_m = survey_sigma_m;
  PairRefusal why = PairRefusal::kNone;
  const auto pair = pair_attitude(scene.sighting(Vector3d::Zero(), 0.003), scene.R_ins, pp, why);
  ASSERT_TRUE(pair.has_value());
  const double survey_rotation_rad = std::sqrt(2.0) * survey_sigma_m / pair->baseline_m;
  double at_100_s = 0;
  for (int k = 1; k <= 36000; ++k) {  // 1 h at 10 Hz
    filter.predict(0.1);
    const Matrix3d P_before = filter.attitude_cov_rad2();
    const AttitudeMeasurement& m = pair->measurement;
    ASSERT_TRUE(filter.update(m.z, m.R, 0.0, Matrix3d::Zero(), m.H_attitude).accepted);
    bias.add(*pair, P_before);
    if (k == 1000) at_100_s = std::sqrt(bias.attitude_cov_rad2()(2, 2));
  }
  const double after_1_h = std::sqrt(bias.attitude_cov_rad2()(2, 2));
  EXPECT_GT(at_100_s, 0.7 * survey_rotation_rad);
  EXPECT_LT(after_1_h, 1.1 * survey_rotation_rad);
  EXPECT_GT(after_1_h, 0.7 * survey_rotation_rad);
}

}  // namespace
}  // namespace rhpos::fusion
