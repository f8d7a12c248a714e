// The commissioning adjustment on synthetic stations with a known rig: recovery within its own
// 1-sigma, a wrong station left out, undetermined parameters named, and bad input refused; the
// STATIONS.csv reader and the rig fragment.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include "config/rig_fragment.hpp"
#include "fusion/frames.hpp"
#include "tools/calibrate/commissioning_run.hpp"
#include "tools/calibrate/rig_adjustment.hpp"

namespace {

using namespace rhpos;
using Eigen::Matrix3d;
using Eigen::Vector3d;

struct Rig {
  std::vector<config::Extrinsics> units;
  config::RotationDeg ins;
};

Rig nominal_rig() {
  Rig r;
  config::Extrinsics e;
  e.position_m = {-0.8, -3.0, 1.0};
  e.rotation_deg = {180, 9.333, 0};
  r.units.push_back(e);
  e.position_m = {0.0, -3.1, 1.05};
  e.rotation_deg = {180, 10, 0};
  r.units.push_back(e);
  e.position_m = {0.8, -3.0, 1.0};
  e.rotation_deg = {180, 10.667, 0};
  r.units.push_back(e);
  return r;
}

Rig true_rig() {
  Rig r = nominal_rig();
  const double dp[3][3] = {{0.012, -0.021, 0.017}, {-0.025, 0.008, -0.011}, {0.019, 0.027, -0.029}};
  const double da[3][3] = {{-0.6, 0.4, -0.8}, {0.9, -0.7, 0.3}, {0.2, 0.95, -0.5}};
  for (int u = 0; u < 3; ++u) {
    for (int i = 0; i < 3; ++i) r.units[u].position_m[i] += dp[u][i];
    r.units[u].rotation_deg.yaw += da[u][0];
    r.units[u].rotation_deg.pitch += da[u][1];
    r.units[u].rotation_deg.roll += da[u][2];
  }
  r.ins = {0.21, -0.17, 0};
  return r;
}

const Vector3d kRef(0.0, -4.8, -0.9);

struct Pose {
  double x, y, z, yaw, pitch;
};

/// Stations as a commissioning engineer stands them, both targets seen by every unit, the
/// centres with `sigma_m` noise, the survey and INS with theirs.
calib::AdjustmentInput synthetic(const Rig& truth, const std::vector<Pose>& poses, double sigma_m, uint32_t seed,
                                 const std::vector<Vector3d>& targets = {Vector3d::Zero(),
                                                                         Vector3d(-1.6, 0.3, -1.0)}) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> n01(0, 1);
  calib::AdjustmentInput in;
  const Rig nom = nominal_rig();
  in.unit_names = {"left", "centre", "right"};
  in.nominal_units = nom.units;
  in.nominal_ins = nom.ins;
  in.ref_B_m = kRef;
  const Matrix3d R_I_B = fusion::rotation_from_ypr({truth.ins.yaw, truth.ins.pitch, truth.ins.roll});
  int line = 2;
  for (const Pose& p : poses) {
    calib::StationObservation s;
    s.line = line++;
    const Matrix3d R_B_T = fusion::rotation_from_ypr({p.yaw, p.pitch, 0});
    const Vector3d p_ref(p.x, p.y, p.z);
    s.p_T_ref_m = p_ref + 0.001 * Vector3d(n01(gen), n01(gen), n01(gen));
    s.yaw_deg = p.yaw + 0.005 * n01(gen);
    s.pitch_deg = p.pitch + 0.005 * n01(gen);
    const Vector3d ins_err = 0.002 * fusion::kDegToRad * Vector3d(n01(gen), n01(gen), n01(gen));
    s.R_T_I = R_B_T.transpose() * R_I_B.transpose() * Eigen::AngleAxisd(ins_err.norm(), ins_err.normalized()).toRotationMatrix();
    s.ins_samples = 700;
    for (size_t t = 0; t < targets.size(); ++t) {
      calib::TargetSighting ts;
      ts.target_T_m = targets[t];
      ts.target_id = static_cast<int>(t + 1);
      for (const auto& e : truth.units) {
        const Matrix3d R_L_B = fusion::rotation_from_ypr({e.rotation_deg.yaw, e.rotation_deg.pitch, e.rotation_deg.roll});
        calib::UnitSighting g;
        g.seen = true;
        g.c_L_m = R_L_B * (R_B_T * (targets[t] - p_ref) + kRef - fusion::vec3(e.position_m)) +
                  sigma_m * Vector3d(n01(gen), n01(gen), n01(gen));
        g.cov_L_m2 = sigma_m * sigma_m * Matrix3d::Identity();
        g.frames = 70;
        g.rings = 2;
        ts.units.push_back(g);
      }
      s.targets.push_back(ts);
    }
    in.stations.push_back(s);
  }
  in.noise.centre_floor_m = 0;
  in.noise.ins_attitude_std_deg = 0.002;
  return in;
}

const std::vector<Pose> kStations = {{0, 1.2, -3.15, 0, 0},     {0, 3.4, -3.15, 0, 0},      {0.6, 2.2, -3.15, 12, 0},
                                     {-0.6, 2.2, -3.15, -12, 0}, {1.4, 0.9, -3.15, 12, 0},   {-1.4, 2.6, -3.15, -12, 0},
                                     {0, 2.0, -3.29, 0, 3},      {0, 2.6, -2.79, 0, -3}};

std::array<double, 6> params(const config::Extrinsics& e) {
  return {e.position_m[0], e.position_m[1], e.position_m[2], e.rotation_deg.yaw, e.rotation_deg.pitch,
          e.rotation_deg.roll};
}

TEST(RigAdjustment, RecoversAKnownRigWithinItsOwnSigma) {
  const Rig truth = true_rig();
  const calib::AdjustmentResult r = calib::adjust_rig(synthetic(truth, kStations, 0.0005, 7));
  ASSERT_TRUE(r.ok) << r.error;
  ASSERT_EQ(r.units.size(), 3u);
  for (size_t u = 0; u < 3; ++u) {
    const auto est = params(r.units[u].extrinsics), tru = params(truth.units[u]);
    for (int i = 0; i < 6; ++i) {
      const double err = i >= 3 ? fusion::wrap_deg(est[i] - tru[i]) : est[i] - tru[i];
      EXPECT_LT(std::abs(err), 3.5 * r.units[u].sigma[i]) << "unit " << u << " parameter " << calib::kUnitParameterNames[i];
      EXPECT_LT(r.units[u].sigma[i], i >= 3 ? 0.02 : 0.003) << "unit " << u << " parameter " << i;
      EXPECT_GT(r.units[u].sigma[i], 0);
    }
  }
  EXPECT_TRUE(r.ins_yaw_pitch_estimated);
  EXPECT_NEAR(r.ins_rotation_deg.yaw, truth.ins.yaw, 3.5 * r.ins_sigma_deg[0]);
  EXPECT_NEAR(r.ins_rotation_deg.pitch, truth.ins.pitch, 3.5 * r.ins_sigma_deg[1]);
  for (const auto& s : r.stations) EXPECT_TRUE(s.used) << s.note;
  // The noise model is the data's: chi-square per degree of freedom near 1.
  EXPECT_GT(r.chi2 / r.dof, 0.5);
  EXPECT_LT(r.chi2 / r.dof, 1.6);
  // Relative poses: the second unit in the first's frame matches the truth's.
  ASSERT_EQ(r.relative.size(), 2u);
  const auto& a = truth.units[0];
  const Matrix3d R_A_B = fusion::rotation_from_ypr({a.rotation_deg.yaw, a.rotation_deg.pitch, a.rotation_deg.roll});
  const Vector3d rel = R_A_B * (fusion::vec3(truth.units[1].position_m) - fusion::vec3(a.position_m));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(r.relative[0].position_m[i], rel[i], 3.5 * r.relative[0].sigma[i] + 1e-6);
}

TEST(RigAdjustment, LeavesOutAStationWhoseSurveyIsWrong) {
  const Rig truth = true_rig();
  calib::AdjustmentInput in = synthetic(truth, kStations, 0.0005, 8);
  in.stations[3].p_T_ref_m.x() += 0.05;  // the total station read 5 cm off
  const calib::AdjustmentResult r = calib::adjust_rig(in);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_FALSE(r.stations[3].used);
  EXPECT_NE(r.stations[3].note.find("left out"), std::string::npos);
  for (size_t k = 0; k < r.stations.size(); ++k) {
    if (k != 3) {
      EXPECT_TRUE(r.stations[k].used) << "station " << k;
    }
  }
  // Its survey residual shows the 5 cm; the rig is still recovered.
  EXPECT_NEAR(r.stations[3].survey_residual_m.x(), 0.05, 0.01);
  for (size_t u = 0; u < 3; ++u) {
    const auto est = params(r.units[u].extrinsics), tru = params(truth.units[u]);
    for (int i = 0; i < 6; ++i)
      EXPECT_LT(std::abs(i >= 3 ? fusion::wrap_deg(est[i] - tru[i]) : est[i] - tru[i]), 3.5 * r.units[u].sigma[i]);
  }
  bool warned = false;
  for (const auto& w : r.warnings) warned |= w.find("left out") != std::string::npos;
  EXPECT_TRUE(warned);
}

TEST(RigAdjustment, NamesWhatTheStationsDoNotDetermineAndTheStationThatWould) {
  // Four stations, all straight behind at nearly one distance, one target: the units' pitch and
  // height cannot be told apart.
  const std::vector<Pose> poor = {{0, 2.0, -3.15, 0, 0}, {0, 2.05, -3.15, 0, 0}, {0, 2.1, -3.15, 0, 0},
                                  {0, 2.15, -3.15, 0, 0}};
  const calib::AdjustmentResult r = calib::adjust_rig(synthetic(true_rig(), poor, 0.0005, 9, {Vector3d::Zero()}));
  ASSERT_TRUE(r.ok) << r.error;
  int flagged = 0;
  for (const auto& w : r.warnings) flagged += w.find("determined") != std::string::npos && w.find("left.") == 0;
  EXPECT_GE(flagged, 2);
  ASSERT_FALSE(r.suggestions.empty());
  const calib::StationSuggestion& g = r.suggestions.front();
  EXPECT_LT(g.sigma_with, 0.9 * g.sigma_now);
  EXPECT_FALSE(g.parameter.empty());
}

TEST(RigAdjustment, RefusesTooFewStations) {
  calib::AdjustmentInput in = synthetic(true_rig(), kStations, 0.0005, 10);
  in.stations.resize(3);
  const calib::AdjustmentResult r = calib::adjust_rig(in);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("at least 4"), std::string::npos) << r.error;
  // Stations where no unit saw a target do not count.
  in = synthetic(true_rig(), kStations, 0.0005, 10);
  for (size_t k = 0; k < 5; ++k)
    for (auto& t : in.stations[k].targets)
      for (auto& u : t.units) u.seen = false;
  EXPECT_FALSE(calib::adjust_rig(in).ok);
}

TEST(RigAdjustment, WithoutASurveyedAttitudeTheInsMountingIsHeldAndSaid) {
  calib::AdjustmentInput in = synthetic(true_rig(), kStations, 0.0005, 11);
  for (auto& s : in.stations) s.yaw_deg.reset(), s.pitch_deg.reset();
  const calib::AdjustmentResult r = calib::adjust_rig(in);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_FALSE(r.ins_yaw_pitch_estimated);
  EXPECT_EQ(r.ins_rotation_deg.yaw, in.nominal_ins.yaw);
  bool said = false;
  for (const auto& w : r.warnings) said |= w.find("ins.rotation_deg is not determined") != std::string::npos;
  EXPECT_TRUE(said);
}

std::string write_temp(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() / ("rhpos_calib_" + std::to_string(::getpid()) + name);
  std::ofstream(path) << text;
  return path.string();
}

TEST(StationsCsv, ReadsRowsWithAndWithoutAttitude) {
  std::vector<calib::StationRow> rows;
  std::string error;
  ASSERT_TRUE(calib::read_stations(write_temp("a.csv", "t_start,t_end,x,y,z,yaw_deg,pitch_deg\n10,20,0.1,1.2,-3.1,12,-0.5\n"
                                                       "# a comment\n30,40,0,2,-3,,\n"),
                                   rows, error))
      << error;
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_DOUBLE_EQ(*rows[0].yaw_deg, 12);
  EXPECT_FALSE(rows[1].yaw_deg.has_value());
  EXPECT_EQ(rows[1].line, 4);
  ASSERT_TRUE(calib::read_stations(write_temp("b.csv", "t_start,t_end,x,y,z\r\n1,2,0,1,2\r\n"), rows, error)) << error;
  EXPECT_FALSE(rows[0].yaw_deg.has_value());
}

TEST(StationsCsv, NamesTheLineAndWhatWasExpected) {
  struct Case {
    const char* text;
    const char* expect;
  };
  const Case cases[] = {
      {"t,x,y\n", "expected 't_start,t_end,x,y,z'"},
      {"t_start,t_end,x,y,z\n1,2,3,4\n", ":2: found 4 cells, expected 5"},
      {"t_start,t_end,x,y,z\n1,2,a,4,5\n", ":2: x: found 'a', expected a number"},
      {"t_start,t_end,x,y,z\n5,2,0,4,5\n", ":2: t_end must be after t_start"},
      {"t_start,t_end,x,y,z\n1,5,0,4,5\n3,6,0,4,5\n", ":3: this station starts before the one above ends"},
      {"t_start,t_end,x,y,z,yaw_deg,pitch_deg\n1,2,0,4,5,0,60\n", "pitch_deg: found 60, expected -45..45"},
      {"t_start,t_end,x,y,z\n1,2,nan,4,5\n", "x: found 'nan', expected a number"},
      {"", "empty"},
  };
  for (const auto& c : cases) {
    std::vector<calib::StationRow> rows;
    std::string error;
    EXPECT_FALSE(calib::read_stations(write_temp("c.csv", c.text), rows, error)) << c.text;
    EXPECT_NE(error.find(c.expect), std::string::npos) << "got: " << error;
    EXPECT_TRUE(rows.empty());
  }
  std::vector<calib::StationRow> rows;
  std::string error;
  EXPECT_FALSE(calib::read_stations("/nonexistent/STATIONS.csv", rows, error));
  EXPECT_NE(error.find("cannot read"), std::string::npos);
}

TEST(RigFragment, RoundTripsAndRefusesWhatIsNotAFragment) {
  config::RigFragment f;
  f.units.push_back({"left", {{-0.79, -3.03, 1.03}, {179.65, 9.49, -0.84}}, std::array<double, 6>{1e-3, 1e-3, 2e-3, 0.01, 0.02, 0.01}});
  f.ins_rotation_deg = config::RotationDeg{0.07, -0.05, 0};
  f.ins_sigma_deg = std::array<double, 3>{0.002, 0.002, 0};
  const std::string text = config::format_rig_fragment(f, "made by a test");
  EXPECT_NE(text.find("# made by a test"), std::string::npos);
  EXPECT_NE(text.find("1-sigma 1.0, 1.0, 2.0 mm"), std::string::npos) << text;
  config::RigFragment back;
  std::string error;
  ASSERT_TRUE(config::load_rig_fragment(write_temp("f.yaml", text), back, error)) << error;
  ASSERT_EQ(back.units.size(), 1u);
  EXPECT_EQ(back.units[0].name, "left");
  EXPECT_NEAR(back.units[0].extrinsics.rotation_deg.pitch, 9.49, 1e-9);
  ASSERT_TRUE(back.ins_rotation_deg.has_value());
  EXPECT_NEAR(back.ins_rotation_deg->yaw, 0.07, 1e-9);

  const std::pair<const char*, const char*> bad[] = {
      {"lidar:\n  units:\n    - name: left\n      position_m: [1, 2]\n      rotation_deg: {yaw: 0, pitch: 0, roll: 0}\n",
       "lidar.units[0].position_m: expected [x, y, z]"},
      {"lidar:\n  units:\n    - name: left\n      port: 2368\n", "unknown key 'port'"},
      {"ins:\n  rotation_deg: {yaw: x, pitch: 0, roll: 0}\n", "ins.rotation_deg.yaw: found 'x', expected a number"},
      {"lidar: [1, 2\n", "not YAML"},
      {"ins: {}\n", "ins.rotation_deg: missing"},
      {"lidar:\n  units:\n    - name: left\n      position_m: [1, 2, 3]\n", "lidar.units[0].rotation_deg: missing"},
  };
  for (const auto& [text_bad, expect] : bad) {
    EXPECT_FALSE(config::load_rig_fragment(write_temp("g.yaml", text_bad), back, error)) << text_bad;
    EXPECT_NE(error.find(expect), std::string::npos) << "got: " << error;
  }
  config::Config cfg;
  cfg.lidar.units.resize(1);
  cfg.lidar.units[0].name = "centre";
  EXPECT_FALSE(config::apply_rig_fragment(f, cfg, error));
  EXPECT_NE(error.find("'left' is not in the configuration"), std::string::npos);
  cfg.lidar.units[0].name = "left";
  ASSERT_TRUE(config::apply_rig_fragment(f, cfg, error)) << error;
  EXPECT_NEAR(cfg.lidar.units[0].extrinsics.position_m[1], -3.03, 1e-12);
  EXPECT_NEAR(cfg.ins.extrinsics.rotation_deg.yaw, 0.07, 1e-12);
}

}  // namespace
