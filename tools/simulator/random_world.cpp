// The `random` scenario: a whole world drawn from a seed (docs/random-worlds.md has every distribution
// and why). Each part of the world draws from its own stream, so a redraw in one part (a motion that
// leaves the tunnel, a look-alike in the line of sight) does not shift the others.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "config/loader.hpp"
#include "tools/simulator/random.hpp"
#include "tools/simulator/random_world.hpp"

namespace rhpos::sim {

namespace {

constexpr double kMinDistance_m = 2.5;   // reference point to target, horizontal: the wanted band
constexpr double kMaxDistance_m = 11.0;
constexpr double kHalfFov_deg = 14.0;    // a 16-line unit sees +-15 degree; 1 degree for the sphere's size
constexpr double kCheckStep_s = 0.25;    // motion checks sample the run this often
constexpr int kMotionAttempts = 64;
constexpr int kClutterAttempts = 200;
constexpr double kVibrationLeverM = 6.0;  // pivot (crawlers) to the far end of the machine

std::string fmt(const char* f, double a, double b) {
  char buf[96];
  std::snprintf(buf, sizeof buf, f, a, b);
  return buf;
}

/// Draws into the parameters, each with its distribution in the doc (the manifest and --list show it).
class Drawer {
 public:
  explicit Drawer(ScenarioParams& p) : p_(p) {}
  double uniform(Random& r, const std::string& key, double lo, double hi, const std::string& doc) {
    return put(key, r.uniform(lo, hi), doc + fmt("; U(%g, %g)", lo, hi));
  }
  double log_uniform(Random& r, const std::string& key, double lo, double hi, const std::string& doc) {
    return put(key, std::exp(r.uniform(std::log(lo), std::log(hi))), doc + fmt("; log-U(%g, %g)", lo, hi));
  }
  /// 1 with probability `prob`, else 0.
  bool chance(Random& r, const std::string& key, double prob, const std::string& doc) {
    return put(key, r.uniform() < prob ? 1 : 0, doc + fmt("; 1 with p = %g", prob, 0)) != 0;
  }
  /// A whole number in lo..hi, each equally likely.
  int pick(Random& r, const std::string& key, int lo, int hi, const std::string& doc) {
    const int v = std::min(hi, lo + static_cast<int>(std::floor(r.uniform() * (hi - lo + 1))));
    return static_cast<int>(put(key, v, doc + fmt("; integer U{%g..%g}", lo, hi)));
  }
  double put(const std::string& key, double v, const std::string& doc) {
    p_.define(key, v, doc);
    return v;
  }
  double get(const std::string& key) const { return p_.get(key); }

 private:
  ScenarioParams& p_;
};

/// What the checks of a draw need: the tunnel, the kept units' true mountings, the machine.
struct Geometry {
  TunnelShape shape;
  std::vector<Eigen::Isometry3d> T_B_L;
  Eigen::Vector3d ref_B_m = Eigen::Vector3d::Zero();
  ContactGeometry contact;
  Box body_bounds_B;
  double target_radius_m = 0.15;
  double duration_s = 60;
};

std::string unit_key(const config::LidarUnit& u, const char* what) { return "unit_" + u.name + "_" + what; }

void draw_world(Random& r, Drawer& d) {
  d.uniform(r, "tunnel_width_m", 4.0, 6.0, "tunnel width, m");
  d.uniform(r, "tunnel_height_m", 3.2, 4.5, "tunnel height, floor to crown, m");
  const bool arched = r.uniform() < 0.5;
  const double rise = r.uniform(0.3, 0.8);
  d.put("roof_arch_rise_m", arched ? rise : 0.0,
        "crown of the arched roof above the wall tops, m (0: flat roof); flat or arched with p = 0.5, rise U(0.3, 0.8)");
  d.uniform(r, "roof_above_target_m", 0.35, 0.6, "the target hangs this far below the roof (crown), m");
  d.uniform(r, "target_radius_m", 0.10, 0.20, "target sphere radius (config target.radius_m), m");
}

void draw_rig(Random& r, Drawer& d, const config::Config& rig) {
  const int n = static_cast<int>(rig.lidar.units.size());
  const bool drop = n >= 2 && r.uniform() < 0.4;
  const int dropped = std::min(n - 1, static_cast<int>(std::floor(r.uniform() * n)));
  for (int i = 0; i < n; ++i) {
    const auto& u = rig.lidar.units[static_cast<size_t>(i)];
    const auto& pos = u.extrinsics.position_m;
    d.put(unit_key(u, "on"), drop && i == dropped ? 0 : 1,
          "unit " + u.name + " kept (0/1); with p = 0.4 one unit of the rig, each equally likely, is dropped");
    d.uniform(r, unit_key(u, "x_m"), pos[0] - 0.3, pos[0] + 0.3, "its true position x in B (rig +-0.3), m");
    d.uniform(r, unit_key(u, "y_m"), pos[1] - 0.3, pos[1] + 0.3, "its true position y in B (rig +-0.3), m");
    d.uniform(r, unit_key(u, "z_m"), pos[2] - 0.15, pos[2] + 0.15, "its true position z in B (rig +-0.15), m");
    d.uniform(r, unit_key(u, "yaw_deg"), 175, 185, "its true mounting yaw, degree");
    d.uniform(r, unit_key(u, "pitch_deg"), 4, 12, "its true mounting pitch, degree");
    d.uniform(r, unit_key(u, "roll_deg"), -2, 2, "its true mounting roll, degree");
  }
}

/// One draw of the motion; `angle_scale` (1, or less after many refused draws) narrows the heading,
/// pitch and roll so that a narrow tunnel still gets a motion that fits.
void draw_motion(Random& r, Drawer& d, double duration_s, double angle_scale) {
  const bool stations = d.chance(r, "motion", 0.5, "0: S-drive, 1: stations");
  d.uniform(r, "vibration_accel_mps2", 0, 10, "peak body acceleration while cutting, m/s^2");
  d.uniform(r, "vibration_hz", 8, 30, "main vibration frequency while cutting, Hz");
  // The angles shake the whole machine about its crawlers: 0.05 degree at 30 Hz would accelerate
  // the published point, 5-6 m from them, at 17 g. The draw is capped so that the angular part
  // stays within the drawn peak acceleration 6 m from the pivot (the machine's length).
  const double angle_drawn_deg = r.uniform(0, 0.05);
  const double angle_cap_deg = Vibration::angle_for_peak_accel_deg(d.get("vibration_accel_mps2"), d.get("vibration_hz"),
                                                                    kVibrationLeverM);
  d.put("vibration_deg", std::min(angle_drawn_deg, angle_cap_deg),
        "vibration amplitude of the body angles while cutting, degree; U(0, 0.05), at most what keeps its "
        "peak acceleration 6 m from the pivot within vibration_accel_mps2");
  d.put("vibration_m", Vibration::position_for_peak_accel_m(d.get("vibration_accel_mps2"), d.get("vibration_hz")),
        "derived: vibration amplitude of the body position, from vibration_accel_mps2 and vibration_hz, m");
  if (!stations) {
    const double v = d.uniform(r, "sdrive_speed_mps", 0.05, 0.2, "S-drive cruise speed, m/s");
    d.uniform(r, "sdrive_heading_deg", 0, 25 * angle_scale, "largest heading of the S, degree");
    const double d0 = d.uniform(r, "sdrive_start_distance_m", 2.5, 7.0, "reference point to target at the start, m");
    d.uniform(r, "sdrive_x_m", -0.3, 0.3, "body origin x at the start, m");
    const double start = d.uniform(r, "sdrive_start_s", 2, 10, "standing before the drive, s");
    const double stand = d.uniform(r, "sdrive_end_stand_s", 0, 15, "standing at the end of the run, s");
    d.uniform(r, "sdrive_pitch_deg", 0, 6 * angle_scale, "pitch undulation amplitude while driving, degree");
    d.uniform(r, "sdrive_roll_deg", 0, 6 * angle_scale, "roll undulation amplitude while driving, degree");
    d.chance(r, "sdrive_cut_at_end", 0.5, "cutting (vibrating) while standing at the end");
    // The drive fills the run between the stands at the drawn speed, 2 m at least, and ends before
    // the target is farther than 11 m (3 s speed ramps at either end).
    constexpr double kRamp_s = 3;
    const double length = std::clamp(v * (duration_s - start - stand - kRamp_s), 2.0, kMaxDistance_m - 0.3 - d0);
    d.put("sdrive_length_m", length, "derived: distance driven, speed x (run - stands - ramp), clamped to 2 .. 10.7 - start distance, m");
    d.put("sdrive_drive_s", length / v + kRamp_s, "derived: duration of the drive with its 3 s ramps, s");
  } else {
    const int n = d.pick(r, "stations", 3, 6, "stations the machine stands at");
    d.uniform(r, "station_speed_mps", 0.05, 0.2, "fastest crawler speed between stations, m/s");
    d.uniform(r, "station_turn_dps", 5, 15, "fastest turn (heading, pitch, roll) between stations, degree/s");
    for (int k = 1; k <= n; ++k) {
      const std::string s = "station" + std::to_string(k) + "_";
      d.uniform(r, s + "hold_s", 4, 10, "standing at station " + std::to_string(k) + ", s");
      if (k == 1)
        d.uniform(r, s + "distance_m", 2.5, 8.0, "reference point to target at the first station, m");
      else
        d.uniform(r, s + "advance_m", 0, 2.0, "driven forward from the station before, m");
      d.uniform(r, s + "x_m", -0.4, 0.4, "body origin x, m");
      d.uniform(r, s + "yaw_deg", -25 * angle_scale, 25 * angle_scale, "heading (yaw of B in T), degree");
      d.uniform(r, s + "pitch_deg", -6 * angle_scale, 6 * angle_scale, "pitch, degree");
      d.uniform(r, s + "roll_deg", -6 * angle_scale, 6 * angle_scale, "roll, degree");
      d.chance(r, s + "cut", 0.5, "cutting (vibrating) while standing there");
    }
  }
}

/// The motion every draw can fall back to: standing level 6 m from the target for the whole run.
void standing_motion(Drawer& d, double duration_s) {
  d.put("motion", 1, "0: S-drive, 1: stations; fallback after refused draws: one level station");
  d.put("vibration_accel_mps2", 0, "peak body acceleration while cutting, m/s^2");
  d.put("vibration_hz", 12, "main vibration frequency while cutting, Hz");
  d.put("vibration_deg", 0, "vibration amplitude of the body angles while cutting, degree");
  d.put("vibration_m", 0, "vibration amplitude of the body position while cutting, m");
  d.put("stations", 1, "stations the machine stands at");
  d.put("station_speed_mps", 0.1, "fastest crawler speed between stations, m/s");
  d.put("station_turn_dps", 10, "fastest turn between stations, degree/s");
  d.put("station1_hold_s", duration_s, "standing at station 1, s");
  d.put("station1_distance_m", 6, "reference point to target at the first station, m");
  for (const char* k : {"x_m", "yaw_deg", "pitch_deg", "roll_deg", "cut"})
    d.put(std::string("station1_") + k, 0, "fallback: level, on the centre line");
}

/// Poses sampled over the run, for the checks.
std::vector<BodyPose> sample_poses(const ScenarioParams& p, const Geometry& g) {
  std::vector<std::pair<double, double>> cutting;
  const auto path = random_world_path(p, g.ref_B_m, g.contact, g.shape.floor_z(), cutting);
  const Trajectory trajectory(path, g.contact, Vibration{}, g.shape.floor_z());
  std::vector<BodyPose> poses;
  for (double t = 0; t <= g.duration_s + 1e-9; t += kCheckStep_s) poses.push_back(trajectory.at(t));
  return poses;
}

struct MotionScore {
  bool fits = true;            ///< every unit inside the tunnel, the target never under the machine
  double in_band = 0;          ///< fraction of the run at 2.5-11 m
  double in_view = 0;          ///< fraction of the run some unit has the target in its field of view
};

MotionScore score_motion(const std::vector<BodyPose>& poses, const Geometry& g) {
  MotionScore s;
  if (poses.empty()) return s;
  const TunnelShape& sh = g.shape;
  int band = 0, view = 0;
  for (const auto& pose : poses) {
    bool seen = false;
    for (const auto& T_B_L : g.T_B_L) {
      const Eigen::Isometry3d T_T_L = pose.T_T_B * T_B_L;
      const Eigen::Vector3d o = T_T_L.translation();
      // A unit outside the tunnel (or within 0.3 m of a wall, 0.2 m of the roof) would see nothing real.
      if (std::abs(o.x()) > sh.wall_x() - 0.3 || o.z() > sh.roof_z_at(std::clamp(o.x(), -sh.wall_x(), sh.wall_x())) - 0.2)
        s.fits = false;
      const Eigen::Vector3d c_L = T_T_L.inverse() * Eigen::Vector3d::Zero();
      const double elevation_deg = std::atan2(c_L.z(), std::hypot(c_L.x(), c_L.y())) * fusion::kRadToDeg;
      seen = seen || (std::abs(elevation_deg) <= kHalfFov_deg && c_L.norm() < 20.0);
    }
    // The rear corners of the body stay clear of the target: it hangs behind the machine.
    for (double x : {g.body_bounds_B.min_m.x(), g.body_bounds_B.max_m.x()}) {
      const Eigen::Vector3d corner = pose.T_T_B * Eigen::Vector3d(x, g.body_bounds_B.min_m.y(), g.body_bounds_B.max_m.z());
      if (corner.y() < g.target_radius_m + 0.3) s.fits = false;
    }
    const Eigen::Vector3d ref = pose.T_T_B * g.ref_B_m;
    const double distance_m = std::hypot(ref.x(), ref.y());
    band += distance_m >= kMinDistance_m && distance_m <= kMaxDistance_m;
    view += seen;
  }
  s.in_band = static_cast<double>(band) / poses.size();
  s.in_view = static_cast<double>(view) / poses.size();
  return s;
}

/// Distance of point c to the segment a-b.
double segment_distance(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a;
  const double u = std::clamp((c - a).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
  return (a + u * ab - c).norm();
}

bool inside_box(const Eigen::Vector3d& p, const Box& b, double margin) {
  for (int i = 0; i < 3; ++i)
    if (p[i] < b.min_m[i] - margin || p[i] > b.max_m[i] + margin) return false;
  return true;
}

/// The duct's axis in the tunnel's cross-section, as build_setup places it.
Eigen::Vector2d duct_axis_xz(const TunnelShape& sh, double side, double r) {
  double x = side * (sh.wall_x() - r - 0.1), z = sh.roof_z() - r - 0.15;
  if (sh.arched()) {
    x = side * (sh.wall_x() - r - 0.15);
    const double inner = sh.arch_radius_m() - r - 0.15;
    z = std::min(z, sh.arch_centre_z() + std::sqrt(std::max(0.0, inner * inner - x * x)));
  }
  return {x, z};
}

bool lookalike_fits(const Eigen::Vector3d& c, double r, const Geometry& g, const std::vector<BodyPose>& poses,
                    const ScenarioParams& p) {
  const TunnelShape& sh = g.shape;
  if (std::abs(c.x()) > sh.wall_x() - r - 0.15) return false;
  if (c.z() < sh.floor_z() + r + 0.3 || c.z() > sh.roof_z_at(c.x()) - r - 0.1) return false;
  if (p.flag("duct")) {
    const double dr = p.get("duct_radius_m");
    const Eigen::Vector2d axis = duct_axis_xz(sh, p.get("duct_side") < 0 ? -1.0 : 1.0, dr);
    if ((Eigen::Vector2d(c.x(), c.z()) - axis).norm() < dr + r + 0.05) return false;
  }
  if (c.x() < -sh.wall_x() + 0.2 + r) return false;  // the cables on the left wall
  for (const auto& pose : poses) {
    if (inside_box(pose.T_T_B.inverse() * c, g.body_bounds_B, r + 0.1)) return false;
    // Not in the line of sight: every ray from a unit to the target passes it by more than both radii.
    for (const auto& T_B_L : g.T_B_L) {
      const Eigen::Vector3d o = pose.T_T_B * T_B_L.translation();
      if (segment_distance(o, Eigen::Vector3d::Zero(), c) < r + g.target_radius_m + 0.05) return false;
    }
  }
  return true;
}

bool person_fits(double x, double y, double t0, double t1, const Geometry& g, const std::vector<BodyPose>& poses,
                 const ScenarioParams& p) {
  if (std::hypot(x, y) < 0.5) return false;  // not under the target
  const Eigen::Vector3d l(p.get("lookalike_x_m"), p.get("lookalike_y_m"), p.get("lookalike_z_m"));
  if (std::hypot(l.x() - x, l.y() - y) < p.get("lookalike_radius_m") + 0.35 && l.z() < g.shape.floor_z() + 2.0)
    return false;
  for (size_t k = 0; k < poses.size(); ++k) {
    const double t = k * kCheckStep_s;
    if (t < t0 || t > t1) continue;
    const Eigen::Vector3d feet_B = poses[k].T_T_B.inverse() * Eigen::Vector3d(x, y, g.shape.floor_z() + 0.8);
    if (std::abs(feet_B.x()) < g.body_bounds_B.max_m.x() + 0.4 && feet_B.y() > g.body_bounds_B.min_m.y() - 0.4 &&
        feet_B.y() < g.body_bounds_B.max_m.y() + 0.4)
      return false;
  }
  return true;
}

void draw_clutter(Random& r, Drawer& d, ScenarioParams& p, const Geometry& g, const std::vector<BodyPose>& poses) {
  d.chance(r, "duct", 0.6, "ventilation duct along an upper wall");
  d.put("duct_side", r.uniform() < 0.5 ? -1 : 1, "wall of the duct: 1 right (+X), -1 left; each with p = 0.5");
  d.pick(r, "cables", 0, 6, "cable bundles on the left wall");
  d.chance(r, "mesh", 0.7, "welded mesh on roof and upper walls");
  d.chance(r, "bolts", 0.7, "bolt plates on roof and walls");

  // The look-alike: 0.8-1.3 target radii, 1-3 m from the target in any direction from 60 degree below
  // to 20 degree above it, inside the tunnel and out of every unit's line of sight to the target.
  Random lr = r.fork(1);
  const double scale = d.uniform(lr, "lookalike_scale", 0.8, 1.3, "look-alike radius over target radius");
  const double radius = scale * g.target_radius_m;
  d.put("lookalike", 1, "a sphere-like object near the target (always, in a random world)");
  d.put("lookalike_radius_m", radius, "derived: lookalike_scale x target_radius_m, m");
  Eigen::Vector3d c;
  double distance = 0;
  int draws = 0;
  bool found = false;
  for (; draws < kClutterAttempts && !found; ++draws) {
    distance = lr.uniform(1.0, 3.0);
    const double azimuth = lr.uniform(0, 2 * M_PI);
    const double elevation = lr.uniform(-60, 20) * fusion::kDegToRad;
    c = distance * Eigen::Vector3d(std::cos(elevation) * std::sin(azimuth), std::cos(elevation) * std::cos(azimuth),
                                   std::sin(elevation));
    found = lookalike_fits(c, radius, g, poses, p);
  }
  if (!found) {
    // Behind the target, seen from the machine, beside the wall: it cannot block the view.
    distance = 1.5;
    c = {0, -1.5, std::min(-0.3, g.shape.roof_z_at(0.0) - radius - 0.15)};
  }
  d.put("lookalike_distance_m", distance,
        "its centre's distance from the target centre, m; U(1, 3), direction U over azimuth, elevation -60..20 degree");
  d.put("lookalike_x_m", c.x(), "derived: its centre x in T, m");
  d.put("lookalike_y_m", c.y(), "derived: its centre y in T, m");
  d.put("lookalike_z_m", c.z(), "derived: its centre z in T, m");
  d.put("lookalike_draws", draws, "look-alike positions drawn until one fitted (fallback behind the target after 200)");

  // A person, sometimes, for part of the run, standing clear of the machine.
  Random pr = r.fork(2);
  const bool person = pr.uniform() < 0.4;
  const double t0 = pr.uniform(0, 0.7 * g.duration_s);
  const double t1 = t0 + pr.uniform(5, 20);
  double x = 0, y = 0;
  bool placed = false;
  int person_draws = 0;
  for (; person && person_draws < kClutterAttempts && !placed; ++person_draws) {
    x = pr.uniform(-g.shape.wall_x() + 0.4, g.shape.wall_x() - 0.4);
    y = pr.uniform(-2.0, 2.0);
    placed = person_fits(x, y, t0, t1, g, poses, p);
  }
  d.put("person", placed ? 1 : 0, "a person in the tunnel; p = 0.4 (0 when no place clear of the machine was found)");
  d.put("person_x_m", x, "where the person stands, x in T, m; U(-width/2 + 0.4, width/2 - 0.4)");
  d.put("person_y_m", y, "where the person stands, y in T, m; U(-2, 2)");
  d.put("person_start_s", t0, "the person appears, s; U(0, 0.7 run)");
  d.put("person_end_s", t1, "the person leaves, s; start + U(5, 20)");
}

void draw_sensors(Random& lr, Random& ir, Drawer& d) {
  d.uniform(lr, "range_noise_m", 0.015, 0.035, "LiDAR range noise sigma (config perception.range_noise_m), m");
  d.uniform(lr, "dust_dropout", 0, 0.10, "probability that dust swallows a return");
  d.uniform(lr, "dust_spurious", 0, 0.01, "probability of a spurious short-range return off dust");

  const bool nmea = d.chance(ir, "ins_protocol", 0.25, "INS protocol: 0 gpfpd ($GPFPD), 1 nmea (GGA + PASHR)");
  const bool imu = ir.uniform() < 0.6;
  d.put("ins_use_imu", !nmea && imu ? 1 : 0, "the INS sends $GTIMU (config ins.use_imu); p = 0.6 with gpfpd, never with nmea");
  d.log_uniform(ir, "ins_gm_sigma_mps2", 1e-4, 1e-3, "steady-state sigma of the Gauss-Markov acceleration error, m/s^2");
  d.uniform(ir, "ins_gm_time_s", 10, 60, "correlation time of the Gauss-Markov acceleration error, s");
  for (const char* axis : {"e", "n", "u"})
    d.uniform(ir, std::string("ins_accel_bias_") + axis + "_mps2", -5e-4, 5e-4,
              std::string("constant accelerometer bias, ") + axis + " axis, m/s^2 (replaces the ins_accel_bias_mps2 draw)");
  d.uniform(ir, "ins_heading_bias_value_deg", -0.03, 0.03, "constant heading bias, degree");
  d.uniform(ir, "ins_pitch_bias_value_deg", -0.03, 0.03, "constant pitch bias, degree");
  d.uniform(ir, "ins_roll_bias_value_deg", -0.03, 0.03, "constant roll bias, degree");
  d.uniform(ir, "ins_latency_s", 0, 0.005, "receive delay of a sentence before its bytes on the line, s");
  d.uniform(ir, "ins_receive_jitter_s", 0, 0.001, "extra receive delay of each INS sample (host side), uniform in [0, this), s");
}

void draw_occlusion(Random& r, Drawer& d, int units, double duration_s) {
  // Every value is drawn whatever the coin says, so that the coins do not shift later draws.
  const bool cover = r.uniform() < 0.3;
  const double cover_s = r.uniform(2, 10);
  const double cover_start = r.uniform(0, std::max(0.0, duration_s - cover_s));
  d.put("occlusion_start_s", cover ? cover_start : 0,
        "a cover hides the target from this time, s; p = 0.3, start U(0, run - length)");
  d.put("occlusion_end_s", cover ? cover_start + cover_s : 0, "until this time, s; length U(2, 10)");
  const bool blind = r.uniform() < 0.35;
  const int count = units >= 2 && r.uniform() < 0.5 ? 2 : 1;
  const int first = std::min(units - 1, static_cast<int>(std::floor(r.uniform() * units)));
  const int second = units >= 2 ? (first + 1 + std::min(units - 2, static_cast<int>(std::floor(r.uniform() * (units - 1))))) % units : first;
  const char* names[2] = {"a", "b"};
  for (int k = 0; k < 2; ++k) {
    const double len = r.uniform(1, 10);
    const double start = r.uniform(0, std::max(0.0, duration_s - len));
    const bool on = blind && k < count;
    const std::string key = std::string("blind_") + names[k];
    d.put(key + "_unit", on ? (k == 0 ? first : second) : -1,
          "a unit (index in lidar.units) that sees nothing of the target, -1: none; p = 0.35 of one or two, "
          "each unit equally likely");
    d.put(key + "_start_s", on ? start : 0, "from this time, s; U(0, run - length)");
    d.put(key + "_end_s", on ? start + len : 0, "until this time, s; length U(1, 10)");
  }
}

}  // namespace

std::shared_ptr<PosePath> random_world_path(const ScenarioParams& p, const Eigen::Vector3d& ref_B,
                                            const ContactGeometry& contact, double floor_z,
                                            std::vector<std::pair<double, double>>& cutting_s) {
  const double duration = p.get("duration_s");
  if (!p.flag("motion")) {
    SCurvePath::Params sp;
    sp.length_m = std::max(0.1, p.get("sdrive_length_m"));
    sp.amplitude_m = std::tan(p.get("sdrive_heading_deg") * fusion::kDegToRad) * sp.length_m / (2 * M_PI);
    sp.start_s = p.get("sdrive_start_s");
    sp.drive_s = p.get("sdrive_drive_s");
    sp.ramp_s = 3;
    sp.pitch_amplitude_deg = p.get("sdrive_pitch_deg");
    sp.roll_amplitude_deg = p.get("sdrive_roll_deg");
    const double yaw0 = std::atan2(-sp.amplitude_m * 2 * M_PI / sp.length_m, 1.0) * fusion::kRadToDeg;
    const FloorPose start =
        floor_pose_at_distance(p.get("sdrive_start_distance_m"), p.get("sdrive_x_m"), yaw0, 0, 0, ref_B, contact, floor_z);
    sp.x0_m = start.x_m;
    sp.y0_m = start.y_m;
    const double end = sp.start_s + sp.drive_s;
    if (p.flag("sdrive_cut_at_end") && end < duration) cutting_s.emplace_back(end, duration);
    return std::make_shared<SCurvePath>(sp);
  }
  std::vector<KeyframePath::Key> keys;
  const int n = std::max(1, static_cast<int>(p.get("stations")));
  const double speed = std::max(0.01, p.get("station_speed_mps"));
  const double turn = std::max(0.1, p.get("station_turn_dps"));
  double t = 0;
  FloorPose pose;
  for (int k = 1; k <= n; ++k) {
    const std::string s = "station" + std::to_string(k) + "_";
    FloorPose next{p.get(s + "x_m"), 0, p.get(s + "yaw_deg"), p.get(s + "pitch_deg"), p.get(s + "roll_deg")};
    if (k == 1) {
      next = floor_pose_at_distance(p.get(s + "distance_m"), next.x_m, next.yaw_deg, next.pitch_deg, next.roll_deg,
                                    ref_B, contact, floor_z);
    } else {
      next.y_m = pose.y_m + p.get(s + "advance_m");
      // A smootherstep move peaks at 1.875 times its mean rate: the fastest turn and speed bound it.
      const double angle = std::max({std::abs(next.yaw_deg - pose.yaw_deg), std::abs(next.pitch_deg - pose.pitch_deg),
                                     std::abs(next.roll_deg - pose.roll_deg)});
      const double travel = std::hypot(next.x_m - pose.x_m, next.y_m - pose.y_m);
      t += std::max({2.0, 1.875 * angle / turn, 1.875 * travel / speed});
    }
    pose = next;
    keys.push_back({t, pose});
    const double hold = p.get(s + "hold_s");
    if (p.flag(s + "cut")) cutting_s.emplace_back(t, t + hold);
    t += hold;
    keys.push_back({t, pose});
  }
  return std::make_shared<KeyframePath>(std::move(keys));
}

bool random_world_config(const ScenarioParams& p, const config::Config& rig, config::Config& out, std::string& error) {
  out = config::Config{};
  out.survey = rig.survey;
  out.target.radius_m = p.get("target_radius_m");
  for (const auto& u : rig.lidar.units) {
    if (!p.flag(unit_key(u, "on"))) continue;
    config::LidarUnit v = u;
    v.extrinsics.position_m = {p.get(unit_key(u, "x_m")), p.get(unit_key(u, "y_m")), p.get(unit_key(u, "z_m"))};
    v.extrinsics.rotation_deg = {p.get(unit_key(u, "yaw_deg")), p.get(unit_key(u, "pitch_deg")),
                                 p.get(unit_key(u, "roll_deg"))};
    out.lidar.units.push_back(v);
  }
  if (out.lidar.units.empty()) {
    error = "random world: every unit_*_on is 0; expected at least one unit kept";
    return false;
  }
  // The machine as it is: where its reference point, body and INS are (measured, not tuned).
  out.body = rig.body;
  out.perception.body_mask = rig.perception.body_mask;
  out.perception.body_mask_count = rig.perception.body_mask_count;
  out.ins.extrinsics = rig.ins.extrinsics;
  out.ins.flip_pitch = rig.ins.flip_pitch;
  out.ins.flip_roll = rig.ins.flip_roll;
  out.ins.baud = rig.ins.baud;
  // What the sensors are set up as.
  out.ins.protocol = p.flag("ins_protocol") ? config::InsProtocol::kNmea : config::InsProtocol::kGpfpd;
  out.ins.use_imu = p.flag("ins_use_imu");
  out.ins.expected_rate_hz = p.get("ins_rate_hz");
  out.perception.range_noise_m = p.get("range_noise_m");
  return true;
}

bool make_random_scenario(uint64_t seed, double duration_s, const config::Config& rig, Scenario& out,
                          config::Config& rig_out, std::string& error) {
  if (!(duration_s > 0)) {
    error = "duration: found " + std::to_string(duration_s) + ", expected a positive number of seconds";
    return false;
  }
  if (rig.lidar.units.empty() || rig.survey.targets.empty()) {
    error = "the rig to draw from needs at least one unit under lidar.units and one target under survey.targets";
    return false;
  }
  out = {};
  out.name = "random";
  ScenarioParams& p = out.params;
  define_common_parameters(p);
  Drawer d(p);
  d.put("duration_s", duration_s, "length of the run, s (--duration)");

  // One stream per part of the world, salted apart from the run's own noise streams (run.cpp).
  Random master(seed ^ 0x52414E444F4D5744ull);
  Random world_rng = master.fork(1), rig_rng = master.fork(2), motion_rng = master.fork(3),
         clutter_rng = master.fork(4), lidar_rng = master.fork(5), ins_rng = master.fork(6),
         occlusion_rng = master.fork(7);
  draw_world(world_rng, d);
  draw_rig(rig_rng, d, rig);

  Geometry g;
  g.shape.width_m = p.get("tunnel_width_m");
  g.shape.height_m = p.get("tunnel_height_m");
  g.shape.roof_above_target_m = p.get("roof_above_target_m");
  g.shape.arch_rise_m = p.get("roof_arch_rise_m");
  g.target_radius_m = p.get("target_radius_m");
  g.duration_s = duration_s;
  g.ref_B_m = {rig.body.reference_point_m[0], rig.body.reference_point_m[1], rig.body.reference_point_m[2]};
  g.body_bounds_B = MachineBody::ebz200s().bounds;
  for (const auto& u : rig.lidar.units)
    if (p.flag(unit_key(u, "on")))
      g.T_B_L.push_back(fusion::T_B_S_from_extrinsics(
          {p.get(unit_key(u, "x_m")), p.get(unit_key(u, "y_m")), p.get(unit_key(u, "z_m"))},
          {p.get(unit_key(u, "yaw_deg")), p.get(unit_key(u, "pitch_deg")), p.get(unit_key(u, "roll_deg"))}));

  // The motion: the first draw that fits the tunnel and keeps the target in the band and in view for
  // most of the run; else the best that fits; else standing level at 6 m.
  ScenarioParams best;
  double best_score = -1;
  int draws = 0;
  bool accepted = false;
  for (; draws < kMotionAttempts && !accepted; ++draws) {
    Random r = motion_rng.fork(static_cast<uint64_t>(draws));
    ScenarioParams trial = p;
    Drawer td(trial);
    const double scale = draws < kMotionAttempts / 2 ? 1.0 : 1.0 - (draws - kMotionAttempts / 2 + 1.0) / (kMotionAttempts / 2);
    draw_motion(r, td, duration_s, scale);
    const MotionScore s = score_motion(sample_poses(trial, g), g);
    if (!s.fits) continue;
    if (s.in_band >= 0.9 && s.in_view >= 0.75) {
      best = trial;
      accepted = true;
    } else if (s.in_band + s.in_view > best_score) {
      best_score = s.in_band + s.in_view;
      best = trial;
    }
  }
  if (accepted || best_score >= 0) {
    p = best;
  } else {
    standing_motion(d, duration_s);
  }
  d.put("motion_draws", draws,
        "motions drawn until one fitted (after 32 refused draws the angle ranges narrow; 64: the best fitting one, "
        "else standing level at 6 m)");

  const std::vector<BodyPose> poses = sample_poses(p, g);
  draw_clutter(clutter_rng, d, p, g, poses);
  draw_sensors(lidar_rng, ins_rng, d);
  draw_occlusion(occlusion_rng, d, static_cast<int>(g.T_B_L.size()), duration_s);
  return random_world_config(p, rig, rig_out, error);
}

bool make_random_scenario(uint64_t seed, Scenario& out, config::Config& rig_out, std::string& error) {
  const std::string path = default_rig_path();
  const config::LoadResult rig = config::load_config_file(path);
  if (!rig.ok()) {
    error = config::format_errors(rig.errors, path);
    return false;
  }
  return make_random_scenario(seed, 60.0, rig.config, out, rig_out, error);
}

}  // namespace rhpos::sim
