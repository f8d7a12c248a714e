#include "tools/simulator/scenario.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "config/schema.hpp"
#include "tools/simulator/random.hpp"
#include "tools/simulator/random_world.hpp"

namespace rhpos::sim {

void ScenarioParams::define(const std::string& key, double value, const std::string& doc) {
  if (Param* p = find(key)) {
    p->value = value;
    p->doc = doc;
    return;
  }
  params_.push_back({key, value, doc});
}

Param* ScenarioParams::find(const std::string& key) {
  for (auto& p : params_)
    if (p.key == key) return &p;
  return nullptr;
}

void ScenarioParams::set_default(const std::string& key, double value) {
  Param* p = find(key);
  if (!p) throw std::out_of_range("scenario parameter '" + key + "' is not defined");
  p->value = value;
}

double ScenarioParams::get(const std::string& key) const {
  for (const auto& p : params_)
    if (p.key == key) return p.value;
  throw std::out_of_range("scenario parameter '" + key + "' is not defined");
}

bool ScenarioParams::has(const std::string& key) const {
  for (const auto& p : params_)
    if (p.key == key) return true;
  return false;
}

bool ScenarioParams::set(const std::string& key, const std::string& text, std::string& error) {
  Param* p = find(key);
  if (!p) {
    error = "unknown scenario parameter '" + key + "'; expected one of:";
    for (const auto& q : params_) error += " " + q.key;
    return false;
  }
  const bool yes = text == "true" || text == "on" || text == "yes";
  const bool no = text == "false" || text == "off" || text == "no";
  const std::string t = yes ? std::string(1, '1') : no ? std::string(1, '0') : text;
  char* end = nullptr;
  const double v = std::strtod(t.c_str(), &end);
  if (t.empty() || end != t.c_str() + t.size() || !std::isfinite(v)) {
    error = "scenario parameter '" + key + "': found '" + text + "', expected a number (" + p->doc + ")";
    return false;
  }
  p->value = v;
  return true;
}

bool ScenarioParams::set_assignment(const std::string& a, std::string& error) {
  const auto eq = a.find('=');
  if (eq == std::string::npos || eq == 0) {
    error = "--set: found '" + a + "', expected key=value";
    return false;
  }
  return set(a.substr(0, eq), a.substr(eq + 1), error);
}

bool ScenarioParams::load_file(const std::string& path, std::string& error) {
  std::ifstream in(path);
  if (!in) {
    error = "cannot read scenario file '" + path + "'";
    return false;
  }
  std::string line, errors;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    auto trim = [](std::string s) {
      const auto a = s.find_first_not_of(" \t\r");
      if (a == std::string::npos) return std::string();
      const auto b = s.find_last_not_of(" \t\r");
      return s.substr(a, b - a + 1);
    };
    line = trim(line);
    if (line.empty()) continue;
    const auto colon = line.find(':');
    std::string e;
    if (colon == std::string::npos) {
      e = "found '" + line + "', expected 'key: value'";
    } else if (!set(trim(line.substr(0, colon)), trim(line.substr(colon + 1)), e)) {
    } else {
      continue;
    }
    errors += (errors.empty() ? "" : "\n") + path + ":" + std::to_string(n) + ": " + e;
  }
  if (!errors.empty()) {
    error = errors;
    return false;
  }
  return true;
}

std::string default_rig_path() {
  const char* local = "config/ebz200s-paper-rig.yaml";
  if (std::ifstream(local).good()) return local;
#ifdef RHPOS_DEFAULT_RIG
  return RHPOS_DEFAULT_RIG;
#else
  return local;
#endif
}

const std::vector<std::string>& scenario_names() {
  static const std::vector<std::string> names = {"static-grid", "ins-static", "s-curve", "cutting", "target-handover",
                                                 "commissioning", "curved-roadway"};
  return names;
}

void define_common_parameters(ScenarioParams& p) {
  p.define("duration_s", 60, "length of the run, s (shortens or extends the scenario)");
  p.define("start_time_s", 1767225600, "host clock at t = 0, s since the Unix epoch (2026-01-01 UTC)");
  p.define("rotation_hz", 10, "LiDAR rotation rate, Hz");
  p.define("range_noise_m", 0.02, "LiDAR range noise sigma, m");
  p.define("max_range_m", 50, "farthest return a unit reports, m");
  p.define("min_range_m", 0.3, "blind zone of a unit, m");
  p.define("dust_dropout", 0.02, "probability that dust swallows a return");
  p.define("dust_spurious", 0.002, "probability of a spurious short-range return off dust");
  p.define("dust_spurious_max_m", 2.5, "farthest spurious dust return, m");
  p.define("target_reflectivity", 20, "reflectivity byte of the dust-covered target (rock is 20-60)");
  p.define("mount_error_deg", 0, "sigma of each unit's true mounting rotation about the configured one, degree");
  p.define("lidar_latency_s", 0.0003, "receive time after the last firing of a packet, s");
  p.define("tunnel_width_m", 5.0, "tunnel width, m");
  p.define("tunnel_height_m", 3.6, "tunnel height, m");
  p.define("roof_above_target_m", 0.45, "roof above the first target's centre, m");
  p.define("relief_m", 0.04, "depth range of the rock relief behind the mesh, m");
  p.define("mesh", 1, "welded mesh on roof and upper walls (0/1)");
  p.define("bolts", 1, "bolt plates on roof and walls (0/1)");
  p.define("duct", 1, "ventilation duct along the upper wall (0/1)");
  p.define("duct_radius_m", 0.4, "ventilation duct radius, m");
  p.define("duct_side", 1, "wall of the duct: 1 right (+X), -1 left");
  p.define("cables", 3, "cable bundles on the left wall (0-6)");
  p.define("lookalike", 1, "a sphere-like object off the centre line (0/1)");
  p.define("lookalike_x_m", -1.7, "its centre x in T, m");
  p.define("lookalike_y_m", 2.0, "its centre y in T, m");
  p.define("lookalike_z_m", -0.35, "its centre z in T, m");
  p.define("lookalike_radius_m", 0.14, "its radius, m");
  p.define("lookalike_start_s", 0, "the look-alike appears, s");
  p.define("lookalike_end_s", 1e9, "the look-alike is taken away, s");
  p.define("occlusion_start_s", 0, "a cover hides the first target from this time, s");
  p.define("occlusion_end_s", 0, "until this time, s (end <= start: never hidden)");
  p.define("person", 0, "a person standing between machine and target (0/1)");
  p.define("person_x_m", 1.0, "where the person stands, x in T, m");
  p.define("person_y_m", 1.0, "where the person stands, y in T, m");
  p.define("person_start_s", 0, "the person appears, s");
  p.define("person_end_s", 1e9, "the person leaves, s");
  p.define("ins_rate_hz", 100, "INS sentence rate, Hz");
  p.define("ins_accel_bias_mps2", 1e-4, "sigma of the constant accelerometer bias per axis, m/s^2");
  p.define("ins_gm_sigma_mps2", 5e-5, "steady-state sigma of the Gauss-Markov acceleration error, m/s^2");
  p.define("ins_gm_time_s", 60, "correlation time of the Gauss-Markov acceleration error, s");
  p.define("ins_accel_noise_mps2", 2e-3, "white acceleration noise per sample, m/s^2");
  p.define("ins_attitude_noise_deg", 0.01, "white noise on heading, pitch, roll, degree");
  p.define("ins_attitude_bias_deg", 0.02, "sigma of the constant pitch and roll bias, degree");
  p.define("ins_heading_bias_deg", 0.03, "sigma of the constant heading bias, degree");
  p.define("ins_gyro_noise_dps", 0.005, "white gyro noise per $GTIMU sample, degree/s");
  p.define("ins_gyro_bias_dps", 0.002, "sigma of the constant gyro bias, degree/s");
  p.define("ins_align_s", 0.5, "fine alignment at the start (status 2), then pure inertial (8), s");
  p.define("ins_latency_s", 0.001, "receive delay of a sentence before its bytes on the line, s");
  p.define("ins_receive_jitter_s", 0.001, "extra receive delay of each INS sample, uniform in [0, this), s (host side: not in the device time)");
  p.define("vibration_m", 0, "vibration amplitude of the body position while cutting, m");
  p.define("vibration_deg", 0, "vibration amplitude of the body angles while cutting, degree");
  p.define("vibration_hz", 12, "main vibration frequency, Hz");
  p.define("vibration_accel_mps2", 0, "peak vibration acceleration, m/s^2; > 0 sets vibration_m from it and vibration_hz");
  p.define("roof_arch_rise_m", 0, "crown of an arched roof above the wall tops, m (0: flat roof)");
  p.define("push_target", -1, "a target (index in survey.targets) pushed out of its survey, -1: none");
  p.define("push_at_s", 30, "when it is pushed, s");
  p.define("push_x_m", 0.05, "how far, along X of T, m");
  p.define("push_y_m", 0, "and along Y, m");
  p.define("push_z_m", 0, "and along Z, m");
  p.define("rig_error_rotation_deg", 0,
           "each unit's true mounting angles differ from the configured ones by a uniform draw in +-this, degree");
  p.define("rig_error_position_m", 0, "each unit's true position differs per axis by a uniform draw in +-this, m");
  p.define("ins_mount_error_deg", 0,
           "the INS's true mounting yaw and pitch differ from the configured ones by a uniform draw in +-this, degree");
  p.define("knock_unit", -1, "a unit (index in lidar.units) a rock knocks out of its mounting, -1: none");
  p.define("knock_at_s", 30, "when it is knocked, s");
  p.define("knock_pitch_deg", 0.5, "the knock's turn of the unit about its own X axis, degree");
  p.define("knock_yaw_deg", 0, "and about its own Z axis, degree");
  for (const char* k : {"a", "b"}) {
    const std::string key = std::string("blind_") + k;
    p.define(key + "_unit", -1, "a unit (index in lidar.units) that sees nothing of the target, -1: none");
    p.define(key + "_start_s", 0, "from this time, s");
    p.define(key + "_end_s", 0, "until this time, s (end <= start: never)");
  }
}

bool make_scenario(const std::string& name, Scenario& out, std::string& error) {
  out = {};
  out.name = name;
  ScenarioParams& p = out.params;
  define_common_parameters(p);
  if (name == "random") {
    error = "the random scenario draws its world from a seed: make it with make_random_scenario";
    return false;
  }
  if (name == "static-grid" || name == "ins-static") {
    const bool lidar = name == "static-grid";
    p.define("distance_min_m", lidar ? 3.37 : 2.69, "nearest reference-point-to-target distance (horizontal), m");
    p.define("distance_max_m", lidar ? 7.96 : 8.62, "farthest distance, m");
    p.define("distance_count", 5, "distances of the grid");
    p.define("yaw_min_deg", lidar ? -14.6 : -10.31, "most negative yaw of the body, degree");
    p.define("yaw_max_deg", lidar ? 15.42 : 12.26, "most positive yaw, degree");
    p.define("pitch_min_deg", lidar ? -5.89 : -4.03, "most negative pitch, degree");
    p.define("pitch_max_deg", lidar ? 6.82 : 5.83, "most positive pitch, degree");
    p.define("x_m", 0, "body origin x in T, m");
    p.define("hold_s", lidar ? 4 : 6, "each pose held, s");
    p.define("move_s", lidar ? 3 : 4, "time to move between poses at one distance, s");
    p.define("drive_speed_mps", 0.1, "crawler speed between distances, m/s");
    // Every pose held, moves within a distance, and (ins-static) drives between distances.
    const double n = p.get("distance_count");
    const double step = n > 1 ? (p.get("distance_max_m") - p.get("distance_min_m")) / (n - 1) : 0;
    const double drive = lidar ? p.get("move_s") : std::max(p.get("move_s"), 1.875 * step / p.get("drive_speed_mps"));
    p.define("duration_s", std::ceil(5 * n * p.get("hold_s") + 4 * n * p.get("move_s") + (n - 1) * drive),
             "length of the run, s (shortens or extends the scenario)");
  } else if (name == "s-curve") {
    p.define("start_distance_m", 1.5, "reference point to target at the start (horizontal), m");
    p.define("length_m", 8.5, "distance driven along Y, m");
    p.define("amplitude_m", 0.25, "sideways amplitude of the S, m");
    p.define("start_s", 5, "standing still before the drive, s");
    p.define("drive_s", 85, "duration of the drive, s");
    p.define("ramp_s", 5, "speed ramp at either end, s");
    p.define("pitch_amplitude_deg", 1.5, "pitch undulation while driving, degree");
    p.define("roll_amplitude_deg", 0.8, "roll undulation while driving, degree");
    p.define("person", 1, "a person standing between machine and target (0/1)");
    p.define("person_x_m", 1.0, "where the person stands, x in T, m");
    p.define("person_y_m", 0.6, "where the person stands, y in T, m");
    p.define("person_start_s", 30, "the person appears, s");
    p.define("person_end_s", 45, "the person leaves, s");
    p.define("duration_s", 100, "length of the run, s (shortens or extends the scenario)");
  } else if (name == "cutting") {
    p.define("start_distance_m", 3.0, "reference point to target at the start (horizontal), m");
    p.define("cycles", 3, "cut-and-advance cycles");
    p.define("cut_s", 30, "cutting (standing, vibrating) per cycle, s");
    p.define("advance_m", 0.6, "advance per cycle, m");
    p.define("advance_s", 8, "time of one advance, s");
    p.define("vibration_m", 0.0005, "vibration amplitude of the body position while cutting, m");
    p.define("vibration_deg", 0.03, "vibration amplitude of the body angles while cutting, degree");
    p.define("person", 1, "a person standing between machine and target (0/1)");
    p.define("person_x_m", -1.2, "where the person stands, x in T, m");
    p.define("person_y_m", 1.6, "where the person stands, y in T, m");
    p.define("person_start_s", 10, "the person appears, s");
    p.define("person_end_s", 40, "the person leaves, s");
    p.define("duration_s", 5 + 3 * (30 + 8), "length of the run, s (shortens or extends the scenario)");
  } else if (name == "target-handover") {
    p.define("start_distance_m", 7.0, "reference point to the first target at the start (horizontal), m");
    p.define("length_m", 6.0, "distance driven along Y, m");
    p.define("amplitude_m", 0.15, "sideways amplitude of the path, m");
    p.define("start_s", 5, "standing still before the drive, s");
    p.define("drive_s", 70, "duration of the drive, s");
    p.define("ramp_s", 5, "speed ramp at either end, s");
    p.define("pitch_amplitude_deg", 1.0, "pitch undulation while driving, degree");
    p.define("roll_amplitude_deg", 0.5, "roll undulation while driving, degree");
    p.define("target2_x_m", 0.0, "second surveyed target, x in T (used when the rig surveys one target), m");
    p.define("target2_y_m", 5.0, "second surveyed target, y in T, m");
    p.define("takedown_s", 40, "the first target is taken down, s");
    p.define("duration_s", 80, "length of the run, s (shortens or extends the scenario)");
  } else if (name == "curved-roadway") {
    // docs/guidance.md: a designed roadway turning in a clothoid and an arc, the walls on its axis.
    p.define("start_chainage_m", 1000, "design chainage of the axis's start, 40 m behind the target, m");
    p.define("straight_m", 44, "the straight from the axis's start to the first clothoid, m (the target is 40 m along it)");
    p.define("clothoid_m", 12, "length of each clothoid, m");
    p.define("curve_radius_m", 50, "radius of the arc, m");
    p.define("curve_side", 1, "1: the roadway turns right, -1: left");
    p.define("arc_m", 30, "length of the arc, m");
    p.define("start_distance_m", 3.0, "reference point to target at the start (horizontal), m");
    p.define("length_m", 9, "distance driven along the axis, m (the target stays within about 10 m, where its rings resolve it)");
    p.define("start_s", 5, "standing still before the drive, s");
    p.define("drive_s", 80, "duration of the drive, s");
    p.define("ramp_s", 5, "speed ramp at either end, s");
    p.define("wander_m", 0.06, "the machine's sideways wander off the axis, m");
    p.define("wander_wavelength_m", 12, "its wavelength along the axis, m");
    p.define("pitch_amplitude_deg", 1.0, "pitch undulation while driving, degree");
    p.define("roll_amplitude_deg", 0.5, "roll undulation while driving, degree");
    p.define("boom_rate_hz", 20, "boom readings the controller writes per second (boom.csv)");
    p.define("boom_noise_deg", 0.05, "noise of a reported boom angle, degree");
    p.define("boom_stroke_noise_m", 0.002, "noise of the reported stroke, m");
    p.define("boom_slew_deg", 30, "slew amplitude of the cutting cycle, degree");
    p.define("boom_slew_period_s", 12, "slew period, s");
    p.define("boom_lift_mid_deg", 5, "mean lift of the cycle, degree");
    p.define("boom_lift_deg", 18, "lift amplitude, degree");
    p.define("boom_lift_period_s", 37, "lift period, s");
    p.define("boom_stroke_m", 0.5, "sump stroke of the cycle, m");
    p.define("boom_sump_period_s", 23, "sump period, s");
    // A duct or cables along the axis would run straight through the curve's walls.
    for (const auto& [key, value] : {std::pair{"duct", 0.0}, std::pair{"cables", 0.0}}) p.set_default(key, value);
    p.define("target2", 0, "a second target hung behind the first, both in view at the start (0/1)");
    p.define("target2_x_m", 0.0, "its centre x in T (used when the rig surveys one target), m");
    p.define("target2_y_m", -4.0, "its centre y in T (behind the first, away from the machine), m");
    p.define("target2_z_m", 0.0, "its centre z in T, m");
    p.define("survey_target_std_m", 0.001, "std per axis of an added target's surveyed centre against where it hangs, m");
    p.define("duration_s", 95, "length of the run, s (shortens or extends the scenario)");
    p.define("draw_design", 0,
             "1: the seed draws the alignment, the drive and the boom cycle "
             "(docs/guidance.md, random curved roadways), overriding their parameters");
  } else if (name == "commissioning") {
    // docs/commissioning.md: the machine stands at surveyed stations; the rig is not as configured.
    p.define("stations", 8, "stations the machine stands at (at least 4 for rhpos calibrate)");
    p.define("distance_min_m", 1.2, "nearest reference-point-to-target distance (horizontal), m");
    p.define("distance_max_m", 3.4, "farthest distance, m (each unit needs two rings on the target)");
    p.define("lateral_m", 0.4, "sideways offset of the body origin at the off-centre stations, m");
    p.define("heading_deg", 12, "yaw of the body at the turned stations, degree");
    p.define("station_pitch_deg", 3, "pitch of the body at the tilted stations (a block under a crawler), degree");
    p.define("hold_s", 8, "time at each station, s");
    p.define("move_s", 6, "time to move between stations, s");
    p.define("station_margin_s", 0.5, "STATIONS.csv starts and ends this long inside each hold, s");
    p.define("survey_position_std_m", 0.001, "total-station noise of each station's reference point, m");
    p.define("survey_angle_std_deg", 0.005, "noise of each station's surveyed heading and pitch, degree");
    p.define("survey_blunder_station", -1, "a station (index) whose surveyed position is wrong, -1: none");
    p.define("survey_blunder_m", 0.05, "how far off that station's survey is (along X), m");
    // The rig is not as drawn. The survey's heading and pitch take in a constant INS attitude error
    // as mounting; a simulated one would only blur which of the two the truth is (commissioning.md).
    for (const auto& [key, value] : {std::pair{"rig_error_rotation_deg", 1.0}, std::pair{"rig_error_position_m", 0.03},
                                     std::pair{"ins_mount_error_deg", 0.3}, std::pair{"ins_attitude_bias_deg", 0.0},
                                     std::pair{"ins_heading_bias_deg", 0.0}, std::pair{"lookalike", 0.0}})
      p.set_default(key, value);
    p.define("target2", 1, "a temporary target on a stand for the commissioning, lower and to the left (0/1)");
    p.define("target2_x_m", -1.6, "its centre x in T (used when the rig surveys one target), m");
    p.define("target2_y_m", 0.3, "its centre y in T, m");
    p.define("target2_z_m", -1.0, "its centre z in T (below the roof target), m");
    p.define("target3", 1, "a second stand, lower still and to the right (0/1)");
    p.define("target3_x_m", 1.6, "its centre x in T (used when the rig surveys one target), m");
    p.define("target3_y_m", -0.5, "its centre y in T, m");
    p.define("target3_z_m", -1.5, "its centre z in T, m");
    p.define("duration_s", 0, "length of the run, s (0: as long as the stations need)");
  } else {
    error = "unknown scenario '" + name + "'; expected one of:";
    for (const auto& n : scenario_names()) error += " " + n;
    return false;
  }
  return true;
}

FloorPose floor_pose_at_distance(double distance_m, double x_m, double yaw_deg, double pitch_deg, double roll_deg,
                                 const Eigen::Vector3d& ref_B, const ContactGeometry& contact, double floor_z_m) {
  FloorPose p{x_m, 0, yaw_deg, pitch_deg, roll_deg};
  const BodyPose at0 = body_pose_on_floor(p, contact, floor_z_m);
  const Eigen::Vector3d ref = at0.T_T_B * ref_B;  // with body y = 0; x and the attitude fix ref.x
  const double along = std::sqrt(std::max(0.0, distance_m * distance_m - ref.x() * ref.x()));
  p.y_m = along - ref.y();
  return p;
}

namespace {

/// The configuration's own rule (config::min_ins_baud), so the run's config.yaml passes --check.
int required_baud(config::InsProtocol protocol, double rate_hz, int configured) {
  static const int standard[] = {9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600};
  const double needed = config::min_ins_baud(protocol, rate_hz);
  if (configured >= needed) return configured;
  for (int b : standard)
    if (b >= needed) return b;
  return standard[7];
}

std::shared_ptr<PosePath> make_stop_and_go(const ScenarioParams& p, bool drive_between, const Eigen::Vector3d& ref_B,
                                           const ContactGeometry& contact, double floor_z) {
  std::vector<KeyframePath::Key> keys;
  const int n = std::max(1, static_cast<int>(p.get("distance_count")));
  const double d0 = p.get("distance_min_m"), d1 = p.get("distance_max_m");
  const double hold = p.get("hold_s"), move = p.get("move_s"), speed = std::max(0.01, p.get("drive_speed_mps"));
  const double attitudes[5][2] = {{0, 0},
                                  {p.get("yaw_min_deg"), 0},
                                  {p.get("yaw_max_deg"), 0},
                                  {0, p.get("pitch_min_deg")},
                                  {0, p.get("pitch_max_deg")}};
  double t = 0;
  for (int i = 0; i < n; ++i) {
    const double d = n == 1 ? d0 : d0 + (d1 - d0) * i / (n - 1);
    for (const auto& a : attitudes) {
      const FloorPose pose = floor_pose_at_distance(d, p.get("x_m"), a[0], a[1], 0, ref_B, contact, floor_z);
      if (!keys.empty()) {
        const double dy = std::abs(pose.y_m - keys.back().pose.y_m);
        // A smootherstep move peaks at 1.875 times the mean speed.
        t += drive_between ? std::max(move, 1.875 * dy / speed) : move;
      }
      keys.push_back({t, pose});
      t += hold;
      keys.push_back({t, pose});
    }
  }
  return std::make_shared<KeyframePath>(std::move(keys));
}

/// The commissioning stations: distances, sides, headings and tilts mixed so that every unit's six
/// mounting parameters are determined (docs/commissioning.md, "Where to stand").
std::shared_ptr<PosePath> make_stations(const ScenarioParams& p, const Eigen::Vector3d& ref_B,
                                        const ContactGeometry& contact, double floor_z,
                                        std::vector<SimulationSetup::StationWindow>& windows) {
  struct Pattern {
    double distance_fraction, side, heading, tilt;
  };
  static const Pattern pattern[] = {{0.0, 0, 0, 0},     {1.0, 0, 0, 0},      {0.5, -1, 1, 0}, {0.5, 1, -1, 0},
                                    {0.2, 1, 1, 0},     {0.8, -1, -1, 0},    {0.35, 0, 0, 1}, {0.65, 0, 0, -1}};
  const int n = std::max(1, static_cast<int>(p.get("stations")));
  const double d0 = p.get("distance_min_m"), d1 = p.get("distance_max_m");
  const double hold = p.get("hold_s"), move = p.get("move_s"), margin = p.get("station_margin_s");
  std::vector<KeyframePath::Key> keys;
  double t = 1;
  for (int i = 0; i < n; ++i) {
    const Pattern& a = pattern[i % 8];
    // Past eight stations the pattern repeats at distances shifted by a fraction of the span.
    const double f = std::fmod(a.distance_fraction + 0.37 * (i / 8), 1.0 + 1e-9);
    const double d = d0 + (d1 - d0) * f;
    const FloorPose pose = floor_pose_at_distance(d, a.side * p.get("lateral_m"), a.heading * p.get("heading_deg"),
                                                  a.tilt * p.get("station_pitch_deg"), 0, ref_B, contact, floor_z);
    if (!keys.empty()) t += move;
    keys.push_back({t, pose});
    windows.push_back({t + margin, t + hold - margin});
    t += hold;
    keys.push_back({t, pose});
  }
  return std::make_shared<KeyframePath>(std::move(keys));
}

/// The curved roadway's design (`design:` and `boom:` of the run's configuration): a straight from
/// 40 m behind the target along T's axis, a clothoid into the arc, the arc, a clothoid out and a
/// straight; level, the axis on the floor's centre line; the cross-section the simulated tunnel's.
bool curved_design(const ScenarioParams& p, const TunnelShape& shape, config::Config& cfg, std::string& error) {
  using fusion::guidance::ElementKind;
  const double radius = p.get("curve_radius_m") * (p.get("curve_side") < 0 ? -1.0 : 1.0);
  if (!(std::abs(radius) >= 20) || !(p.get("clothoid_m") >= 1) || !(p.get("arc_m") >= 1) || !(p.get("straight_m") >= 41)) {
    error = "curve_radius_m, clothoid_m, arc_m, straight_m: expected a radius of 20 m or more, elements of 1 m or more "
            "and a straight of 41 m or more (the target stands 40 m along it)";
    return false;
  }
  auto& d = cfg.design;
  d = {};
  d.enabled = true;
  d.start_x_m = 0;
  d.start_y_m = -40;
  d.start_bearing_deg = 0;
  d.start_chainage_m = p.get("start_chainage_m");
  d.advance_m = 1.0;
  d.horizontal = {{ElementKind::kLine, p.get("straight_m"), 0, 0, 0},
                  {ElementKind::kClothoid, p.get("clothoid_m"), 0, 0, radius},
                  {ElementKind::kArc, p.get("arc_m"), radius, 0, 0},
                  {ElementKind::kClothoid, p.get("clothoid_m"), 0, radius, 0},
                  {ElementKind::kLine, 60, 0, 0, 0}};
  const double end = d.start_chainage_m + p.get("straight_m") + 2 * p.get("clothoid_m") + p.get("arc_m") + 60;
  d.vertical = {{d.start_chainage_m, shape.floor_z(), 0}, {end, shape.floor_z(), 0}};
  d.section.shape = fusion::guidance::SectionShape::kRectangle;
  d.section.width_m = shape.width_m;
  d.section.height_m = shape.height_m;
  d.section.floor_m = 0;
  // An EBZ200S-like boom (docs/guidance.md): slew pivot ahead of the body origin, 4.2 m arm.
  auto& b = cfg.boom;
  b = {};
  b.enabled = true;
  b.slew_pivot_m = {0, 2.6, 0.2};
  b.lift_pivot_m = {0, 0.5, 0.1};
  b.arm_length_m = 4.2;
  b.stroke_max_m = 0.6;
  b.head_radius_m = 0.5;
  b.slew_limit_deg = 40;
  b.lift_min_deg = -25;
  b.lift_max_deg = 40;
  b.angle_sigma_deg = std::max(0.01, p.get("boom_noise_deg"));
  b.stroke_sigma_m = std::max(0.001, p.get("boom_stroke_noise_m"));
  return true;
}

/// The axis as lines and arcs for the simulated walls: lines and arcs as they are (arcs cut at
/// 0.5 rad), clothoids as 1 m arcs of their mid curvature from their exact start (off the clothoid
/// by k' L^3 / 24, below 0.01 mm here).
std::vector<AxisPiece> axis_pieces(const fusion::guidance::HorizontalAlignment& plan) {
  std::vector<AxisPiece> pieces;
  for (size_t i = 0; i < plan.element_count(); ++i) {
    const double s0 = plan.element_start_chainage_m(i);
    const double s1 = i + 1 < plan.element_count() ? plan.element_start_chainage_m(i + 1) : plan.end_chainage_m();
    const double k0 = plan.at(s0 + 1e-9).curvature_per_m, k1 = plan.at(s1 - 1e-9).curvature_per_m;
    const bool constant = std::abs(k1 - k0) < 1e-12;
    const double step = constant ? (k0 == 0 ? s1 - s0 : 0.5 / std::abs(k0)) : 1.0;
    const int n = std::max(1, static_cast<int>(std::ceil((s1 - s0) / step - 1e-9)));
    for (int j = 0; j < n; ++j) {
      const double a = s0 + (s1 - s0) * j / n, b = s0 + (s1 - s0) * (j + 1) / n;
      const fusion::guidance::PlanPoint start = plan.at(a);
      pieces.push_back({a, b, start.p_m, start.bearing_rad, constant ? k0 : plan.at(0.5 * (a + b)).curvature_per_m});
    }
  }
  return pieces;
}

}  // namespace

/// A curved roadway drawn from the seed (draw_design 1): its alignment, drive and boom cycle, each
/// uniform in the range given (docs/guidance.md); the INS's and LiDARs' errors are the seed's draws
/// as in every scenario. Its own stream, so the run's other draws are those of the same seed
/// without it. The values drawn go to `notes`.
static void draw_curved_roadway(ScenarioParams& p, uint64_t seed, std::vector<std::string>& notes) {
  Random r(seed ^ 0x4355525645445244ull);
  std::string drawn = "drawn from the seed:";
  auto put = [&](const char* key, double value) {
    char text[32];
    std::snprintf(text, sizeof text, "%.6g", value);
    std::string ignored;
    p.set(key, text, ignored);
    drawn += std::string(" ") + key + "=" + text;
  };
  put("curve_radius_m", std::exp(r.uniform(std::log(30.0), std::log(300.0))));
  put("curve_side", r.uniform() < 0.5 ? -1 : 1);
  put("clothoid_m", r.uniform(5, 20));
  put("arc_m", r.uniform(10, 40));
  put("straight_m", r.uniform(41, 48));  // the curve begins 1-8 m ahead of the target
  // The machine ends at most 10.5 m from the target: farther, on some rigs, one ring crosses the
  // sphere and there is no fix until the next target is hung (docs/guidance.md).
  put("start_distance_m", r.uniform(2.5, 3.5));
  put("length_m", r.uniform(4, 7));
  const double free_s = p.get("duration_s") - p.get("start_s") - 2;
  put("drive_s", std::max(1.0, r.uniform(0.5, 0.9) * free_s));
  put("wander_m", r.uniform(0, 0.1));
  put("wander_wavelength_m", r.uniform(8, 20));
  put("pitch_amplitude_deg", r.uniform(0, 2));
  put("roll_amplitude_deg", r.uniform(0, 1));
  put("boom_slew_deg", r.uniform(10, 35));
  put("boom_slew_period_s", r.uniform(8, 16));
  notes.push_back(drawn);
}

bool build_setup(const Scenario& sc, const config::Config& rig, uint64_t seed, SimulationSetup& out, std::string& error) {
  ScenarioParams drawn_params;
  std::vector<std::string> drawn_notes;
  const bool draw = sc.name == "curved-roadway" && sc.params.flag("draw_design");
  if (draw) {
    drawn_params = sc.params;
    draw_curved_roadway(drawn_params, seed, drawn_notes);
  }
  const ScenarioParams& p = draw ? drawn_params : sc.params;
  out = {};
  out.notes = drawn_notes;
  out.config = rig;
  out.duration_s = p.get("duration_s");
  if (sc.name == "commissioning" && out.duration_s == 0) {
    const double n = std::max(1.0, p.get("stations"));
    out.duration_s = std::ceil(1 + n * p.get("hold_s") + (n - 1) * p.get("move_s") + 1);
  }
  out.start_time_s = p.get("start_time_s");
  if (!(out.duration_s > 0)) {
    error = "duration_s: found " + std::to_string(out.duration_s) + ", expected a positive number of seconds";
    return false;
  }
  if (rig.survey.targets.empty()) {
    error = "the configuration surveys no target; expected at least one under survey.targets";
    return false;
  }
  if (rig.lidar.units.empty()) {
    error = "the configuration has no LiDAR unit; expected at least one under lidar.units";
    return false;
  }
  struct Range {
    const char* key;
    double lo, hi;
  };
  // Values outside these would make no sense or no run (a unit that does not turn, no INS samples).
  const Range ranges[] = {{"rotation_hz", 5, 20},        {"ins_rate_hz", 1, 1000},   {"range_noise_m", 0, 1},
                          {"max_range_m", 1, 130},        {"min_range_m", 0, 5},      {"dust_dropout", 0, 1},
                          {"dust_spurious", 0, 1},        {"target_reflectivity", 1, 255},
                          {"ins_gm_time_s", 0.1, 1e6},    {"vibration_hz", 0.1, 100}, {"mount_error_deg", 0, 5},
                          {"rig_error_rotation_deg", 0, 5}, {"rig_error_position_m", 0, 0.2},
                          {"ins_mount_error_deg", 0, 5}};
  for (const auto& r : ranges) {
    const double v = p.get(r.key);
    if (v < r.lo || v > r.hi) {
      char buf[200];
      std::snprintf(buf, sizeof buf, "%s: found %g, expected a value in %g..%g", r.key, v, r.lo, r.hi);
      error = buf;
      return false;
    }
  }
  if (p.get("dust_dropout") + p.get("dust_spurious") > 1) {
    error = "dust_dropout + dust_spurious: expected at most 1 (they are probabilities of one return)";
    return false;
  }
  if (p.get("tunnel_width_m") < 3.0 || p.get("tunnel_height_m") < 2.5) {
    error = "tunnel_width_m / tunnel_height_m: expected at least 3.0 m x 2.5 m for the machine to fit";
    return false;
  }
  const double rise = p.get("roof_arch_rise_m");
  if (rise < 0 || rise > 0.5 * p.get("tunnel_width_m") || p.get("tunnel_height_m") - rise < 2.0) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "roof_arch_rise_m: found %g, expected 0 (flat) up to half the width (a semicircle) with walls "
                  "at least 2 m high", rise);
    error = buf;
    return false;
  }
  if (sc.name == "random") {
    // The world and its configuration are drawn together; another rig would not match the world.
    const bool radius_ok = std::abs(rig.target.radius_m - p.get("target_radius_m")) < 1e-9;
    size_t kept = 0;
    for (const auto& q : p.all())
      if (q.key.size() > 8 && q.key.compare(0, 5, "unit_") == 0 && q.key.compare(q.key.size() - 3, 3, "_on") == 0)
        kept += q.value != 0;
    if (!radius_ok || kept != rig.lidar.units.size()) {
      error = "the configuration does not match the random world (target.radius_m or the units kept); expected the "
              "configuration of make_random_scenario / random_world_config for these parameters";
      return false;
    }
  }
  Random rng(seed);
  Random world_rng = rng.fork(1);

  const auto& first = rig.survey.targets.front();
  const auto& tn = rig.survey.tunnel;
  out.tunnel = fusion::TunnelFrame::from_survey(first.latitude_deg, first.longitude_deg, first.altitude_m,
                                                tn.azimuth_deg, tn.grade_deg, tn.cross_fall_deg);

  // The run's configuration: a second surveyed target for the hand-over, a baud rate that carries the INS.
  // Extra surveyed targets: the hand-over's second, the commissioning's stands.
  auto add_target = [&](const std::string& key) {
    config::SurveyedTarget t;
    t.id = out.config.survey.targets.back().id + 1;
    const double z = p.has(key + "_z_m") ? p.get(key + "_z_m") : 0.0;
    const Eigen::Vector3d lla = out.tunnel.lla_from_p_T(Eigen::Vector3d(p.get(key + "_x_m"), p.get(key + "_y_m"), z));
    t.latitude_deg = lla.x();
    t.longitude_deg = lla.y();
    t.altitude_m = lla.z();
    out.config.survey.targets.push_back(t);
    out.notes.push_back("survey.targets: added target " + std::to_string(t.id) + " at T (" +
                        std::to_string(p.get(key + "_x_m")) + ", " + std::to_string(p.get(key + "_y_m")) + ", " +
                        std::to_string(z) + ")");
  };
  if (sc.name == "target-handover" && out.config.survey.targets.size() < 2) add_target("target2");
  if (sc.name == "curved-roadway" && out.config.survey.targets.size() < 2 && p.flag("target2")) add_target("target2");
  if (sc.name == "commissioning" && out.config.survey.targets.size() < 2) {
    if (p.flag("target2")) add_target("target2");
    if (p.flag("target3")) add_target("target3");
  }
  const int baud = required_baud(out.config.ins.protocol, p.get("ins_rate_hz"), out.config.ins.baud);
  if (baud != out.config.ins.baud) {
    out.notes.push_back("ins.baud: " + std::to_string(out.config.ins.baud) + " cannot carry " +
                        std::to_string(static_cast<int>(p.get("ins_rate_hz"))) + " Hz of sentences; the run uses " +
                        std::to_string(baud));
    out.config.ins.baud = baud;
  }
  out.config.ins.expected_rate_hz = p.get("ins_rate_hz");

  // The world.
  TunnelShape shape;
  shape.width_m = p.get("tunnel_width_m");
  shape.height_m = p.get("tunnel_height_m");
  shape.roof_above_target_m = p.get("roof_above_target_m");
  shape.relief_m = p.get("relief_m");
  shape.arch_rise_m = rise;
  shape.mesh = p.flag("mesh");
  shape.bolts = p.flag("bolts");
  out.world = World(shape, world_rng.next_u64());
  World& w = out.world;
  const double roof = shape.roof_z(), wall = shape.wall_x();
  for (size_t i = 0; i < out.config.survey.targets.size(); ++i) {
    const auto& t = out.config.survey.targets[i];
    const Eigen::Vector3d c = i == 0 ? Eigen::Vector3d::Zero()
                                     : out.tunnel.p_T_from_lla(t.latitude_deg, t.longitude_deg, t.altitude_m);
    double t_off = kNever;
    if (sc.name == "target-handover" && i == 0) t_off = p.get("takedown_s");
    w.add_target(c, out.config.target.radius_m, t.id, -kNever, t_off);
    if (static_cast<int>(p.get("push_target")) == static_cast<int>(i)) {
      Sphere& pushed = w.spheres[i];  // targets come first, in survey order
      pushed.moved_at_s = p.get("push_at_s");
      pushed.moved_by_m = {p.get("push_x_m"), p.get("push_y_m"), p.get("push_z_m")};
    }
  }
  if (p.has("survey_target_std_m") && p.get("survey_target_std_m") > 0) {
    // The survey of an added target is a total station's: off from where it hangs by millimetres.
    // The first target is the tunnel's origin by definition.
    Random survey_rng = rng.fork(5);
    for (size_t i = 1; i < out.config.survey.targets.size(); ++i) {
      auto& t = out.config.survey.targets[i];
      const Eigen::Vector3d c = out.tunnel.p_T_from_lla(t.latitude_deg, t.longitude_deg, t.altitude_m);
      const double sd = p.get("survey_target_std_m");
      const Eigen::Vector3d off(survey_rng.normal(sd), survey_rng.normal(sd), survey_rng.normal(sd));
      const Eigen::Vector3d lla = out.tunnel.lla_from_p_T(c + off);
      t.latitude_deg = lla.x();
      t.longitude_deg = lla.y();
      t.altitude_m = lla.z();
      char note[160];
      std::snprintf(note, sizeof note, "survey.targets: target %d surveyed (%.4f, %.4f, %.4f) m off where it hangs",
                    t.id, off.x(), off.y(), off.z());
      out.notes.push_back(note);
    }
    // The operator configures the survey's precision; the run's configuration states it.
    if (out.config.survey.targets.size() > 1) {
      out.config.fusion.target_survey_sigma_m = p.get("survey_target_std_m");
      out.notes.push_back("fusion.target_survey_sigma_m: " + std::to_string(p.get("survey_target_std_m")) +
                          " (the survey's precision)");
    }
  }
  if (p.flag("lookalike")) {
    Sphere s;
    s.centre_m = {p.get("lookalike_x_m"), p.get("lookalike_y_m"), p.get("lookalike_z_m")};
    s.radius_m = p.get("lookalike_radius_m");
    s.material = Material::kLookAlike;
    s.t_on_s = p.get("lookalike_start_s");
    s.t_off_s = p.get("lookalike_end_s");
    w.spheres.push_back(s);
  }
  if (p.get("occlusion_end_s") > p.get("occlusion_start_s")) {
    // A tarpaulin hung over the first target: a 0.8 m ball of rock, no sphere the size of a target.
    Sphere cover;
    cover.radius_m = 0.4;
    cover.material = Material::kRock;
    cover.t_on_s = p.get("occlusion_start_s");
    cover.t_off_s = p.get("occlusion_end_s");
    w.spheres.push_back(cover);
  }
  if (p.flag("person"))
    w.add_person(p.get("person_x_m"), p.get("person_y_m"), p.get("person_start_s"), p.get("person_end_s"));
  if (p.flag("duct")) {
    const double r = p.get("duct_radius_m");
    const double side = p.get("duct_side") < 0 ? -1.0 : 1.0;
    double x = side * (wall - r - 0.1), z = roof - r - 0.15;
    if (shape.arched()) {
      // Hung under the arch: its centre 0.15 m more than its radius inside the arch's circle.
      x = side * (wall - r - 0.15);
      const double inner = shape.arch_radius_m() - r - 0.15;
      z = std::min(z, shape.arch_centre_z() + std::sqrt(std::max(0.0, inner * inner - x * x)));
    }
    w.axial_cylinders.push_back({x, z, r, Material::kDuct});
  }
  const int cables = std::clamp(static_cast<int>(p.get("cables")), 0, 6);
  for (int i = 0; i < cables; ++i)
    w.axial_cylinders.push_back({-wall + 0.08, shape.wall_top_z() - 1.1 - 0.12 * i, 0.025 + 0.005 * (i % 3),
                                 Material::kCable});
  out.body = MachineBody::ebz200s();
  std::optional<fusion::guidance::HorizontalAlignment> plan;
  if (sc.name == "curved-roadway") {
    if (shape.arched()) {
      error = "roof_arch_rise_m: the curved roadway has a flat roof; expected 0";
      return false;
    }
    if (!curved_design(p, shape, out.config, error)) return false;
    fusion::guidance::DesignError e;
    const auto& d = out.config.design;
    plan = fusion::guidance::HorizontalAlignment::build({d.start_x_m, d.start_y_m}, d.start_bearing_deg * fusion::kDegToRad,
                                                        d.start_chainage_m, d.horizontal, e);
    if (!plan) {
      error = "the curved roadway's design: element " + std::to_string(e.index) + ": found " + e.found + ", expected " +
              e.expected;
      return false;
    }
    out.notes.push_back("design, boom: the curved roadway's design and the machine's boom (docs/guidance.md)");
  }

  // Each unit's true mounting: the configured one, turned by a small random error when asked, and
  // a rig not built as drawn (commissioning). The rig's draws have their own stream.
  Random mount_rng = rng.fork(3);
  // Not a fork of `rng`: a fork would shift every later draw of the runs made before this knob.
  Random rig_rng(seed ^ 0x5249475F4552524Full);
  const double rig_deg = p.get("rig_error_rotation_deg"), rig_m = p.get("rig_error_position_m");
  for (const auto& u : out.config.lidar.units) {
    config::Extrinsics e = u.extrinsics;
    const double s = p.get("mount_error_deg");
    e.rotation_deg.yaw += mount_rng.normal(s);
    e.rotation_deg.pitch += mount_rng.normal(s);
    e.rotation_deg.roll += mount_rng.normal(s);
    if (rig_deg > 0 || rig_m > 0) {
      e.rotation_deg.yaw += rig_rng.uniform(-rig_deg, rig_deg);
      e.rotation_deg.pitch += rig_rng.uniform(-rig_deg, rig_deg);
      e.rotation_deg.roll += rig_rng.uniform(-rig_deg, rig_deg);
      for (double& x : e.position_m) x += rig_rng.uniform(-rig_m, rig_m);
    }
    out.true_units.push_back(e);
    out.true_T_B_L.push_back(fusion::T_B_S_from_extrinsics(
        fusion::vec3(e.position_m), {e.rotation_deg.yaw, e.rotation_deg.pitch, e.rotation_deg.roll}));
  }
  // The INS's roll mounting stays as configured: no survey of heading and pitch can see it
  // (docs/commissioning.md), so a drawn one would make the rig's truth unknowable to the test.
  out.true_ins = out.config.ins.extrinsics;
  if (const double ins_deg = p.get("ins_mount_error_deg"); ins_deg > 0) {
    out.true_ins.rotation_deg.yaw += rig_rng.uniform(-ins_deg, ins_deg);
    out.true_ins.rotation_deg.pitch += rig_rng.uniform(-ins_deg, ins_deg);
  }

  // The trajectory.
  const ContactGeometry contact;
  const double floor_z = shape.floor_z();
  const Eigen::Vector3d ref_B(rig.body.reference_point_m[0], rig.body.reference_point_m[1],
                              rig.body.reference_point_m[2]);
  std::shared_ptr<PosePath> path;
  Vibration vib;
  if (sc.name == "static-grid" || sc.name == "ins-static") {
    path = make_stop_and_go(p, sc.name == "ins-static", ref_B, contact, floor_z);
  } else if (sc.name == "s-curve" || sc.name == "target-handover") {
    SCurvePath::Params sp;
    sp.length_m = p.get("length_m");
    sp.amplitude_m = p.get("amplitude_m");
    sp.start_s = p.get("start_s");
    sp.drive_s = p.get("drive_s");
    sp.ramp_s = p.get("ramp_s");
    sp.pitch_amplitude_deg = p.get("pitch_amplitude_deg");
    sp.roll_amplitude_deg = p.get("roll_amplitude_deg");
    const double yaw0 = std::atan2(-sp.amplitude_m * 2 * M_PI / sp.length_m, 1.0) * fusion::kRadToDeg;
    const FloorPose start = floor_pose_at_distance(p.get("start_distance_m"), 0, yaw0, 0, 0, ref_B, contact, floor_z);
    sp.x0_m = 0;
    sp.y0_m = start.y_m;
    path = std::make_shared<SCurvePath>(sp);
  } else if (sc.name == "cutting") {
    std::vector<KeyframePath::Key> keys;
    FloorPose pose = floor_pose_at_distance(p.get("start_distance_m"), 0, 0, 0, 0, ref_B, contact, floor_z);
    double t = 0;
    keys.push_back({t, pose});
    t += 5;
    const int cycles = std::max(1, static_cast<int>(p.get("cycles")));
    for (int c = 0; c < cycles; ++c) {
      keys.push_back({t, pose});
      vib.on_intervals_s.emplace_back(t, t + p.get("cut_s"));
      t += p.get("cut_s");
      keys.push_back({t, pose});
      pose.y_m += p.get("advance_m");
      t += p.get("advance_s");
      keys.push_back({t, pose});
    }
    path = std::make_shared<KeyframePath>(std::move(keys));
  } else if (sc.name == "commissioning") {
    if (p.get("stations") < 1) {
      error = "stations: found " + std::to_string(p.get("stations")) + ", expected at least 1";
      return false;
    }
    path = make_stations(p, ref_B, contact, floor_z, out.stations);
  } else if (sc.name == "random") {
    path = random_world_path(p, ref_B, contact, floor_z, vib.on_intervals_s);
  } else if (sc.name == "curved-roadway") {
    DesignPath::Params dp;
    // The start: on the straight, the reference point start_distance_m ahead of the target.
    const FloorPose start = floor_pose_at_distance(p.get("start_distance_m"), 0, 0, 0, 0, ref_B, contact, floor_z);
    dp.start_chainage_m = plan->station_offset({start.x_m, start.y_m}).chainage_m;
    dp.drive.length_m = p.get("length_m");
    dp.drive.start_s = p.get("start_s");
    dp.drive.drive_s = p.get("drive_s");
    dp.drive.ramp_s = p.get("ramp_s");
    dp.drive.pitch_amplitude_deg = p.get("pitch_amplitude_deg");
    dp.drive.roll_amplitude_deg = p.get("roll_amplitude_deg");
    dp.wander_m = p.get("wander_m");
    dp.wander_wavelength_m = std::max(1.0, p.get("wander_wavelength_m"));
    path = std::make_shared<DesignPath>(*plan, dp);
    BoomCycle b;
    b.slew_amplitude_deg = p.get("boom_slew_deg");
    b.slew_period_s = p.get("boom_slew_period_s");
    b.lift_mid_deg = p.get("boom_lift_mid_deg");
    b.lift_amplitude_deg = p.get("boom_lift_deg");
    b.lift_period_s = p.get("boom_lift_period_s");
    b.stroke_max_m = p.get("boom_stroke_m");
    b.sump_period_s = p.get("boom_sump_period_s");
    const auto& boom = out.config.boom;
    if (std::abs(b.slew_amplitude_deg) > boom.slew_limit_deg || b.lift_mid_deg - std::abs(b.lift_amplitude_deg) < boom.lift_min_deg ||
        b.lift_mid_deg + std::abs(b.lift_amplitude_deg) > boom.lift_max_deg || b.stroke_max_m < 0 ||
        b.stroke_max_m > boom.stroke_max_m || !(b.slew_period_s > 0 && b.lift_period_s > 0 && b.sump_period_s > 0)) {
      error = "boom_*: the cutting cycle leaves the boom's travel (slew within 40 deg, lift -25..40 deg, stroke "
              "0..0.6 m, positive periods)";
      return false;
    }
    out.boom_cycle = b;
    out.boom_rate_hz = p.get("boom_rate_hz");
    out.boom_angle_noise_deg = p.get("boom_noise_deg");
    out.boom_stroke_noise_m = p.get("boom_stroke_noise_m");
    if (!(out.boom_rate_hz >= 1 && out.boom_rate_hz <= 200) || !(out.boom_angle_noise_deg >= 0) ||
        !(out.boom_stroke_noise_m >= 0)) {
      error = "boom_rate_hz / boom_noise_deg / boom_stroke_noise_m: expected 1..200 Hz and noises of 0 or more";
      return false;
    }
  }
  if (!path) {
    error = "scenario '" + sc.name + "' has no trajectory";
    return false;
  }
  vib.position_m = p.get("vibration_m");
  vib.angle_deg = p.get("vibration_deg");
  vib.frequency_hz = p.get("vibration_hz");
  if (p.get("vibration_accel_mps2") > 0)
    vib.position_m = Vibration::position_for_peak_accel_m(p.get("vibration_accel_mps2"), vib.frequency_hz);
  Random vib_rng = rng.fork(2);
  for (double& ph : vib.phases_rad) ph = vib_rng.uniform(0, 2 * M_PI);
  out.trajectory = std::make_shared<Trajectory>(path, contact, vib, floor_z);

  // The face stands just ahead of the machine's farthest reach; the tunnel behind is open.
  double max_y = -kNever, max_chainage = -kNever;
  for (double t = 0; t <= out.duration_s + 1; t += 0.5) {
    const Eigen::Vector3d b = out.trajectory->at(t).T_T_B.translation();
    max_y = std::max(max_y, b.y());
    if (plan) max_chainage = std::max(max_chainage, plan->station_offset(b.head<2>()).chainage_m);
  }
  w.shape().face_y_m = max_y + 5.2 + 0.8;
  if (plan) w.set_curved_axis(axis_pieces(*plan), max_chainage + 5.2 + 0.8);
  const double start_y = out.trajectory->at(0).T_T_B.translation().y();
  if (start_y - 5.2 < 0.3) {
    error = "the machine's tail starts at y = " + std::to_string(start_y - 5.2) +
            " m, on top of the target; expected a start distance that leaves the target behind the machine";
    return false;
  }
  return true;
}

}  // namespace rhpos::sim
