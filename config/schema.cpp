#include "config/schema.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <net/if.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <set>
#include <sstream>

#include "config/loader.hpp"
#include "config/net_address.hpp"
#include "fusion/frames.hpp"

namespace rhpos::config {
namespace {

/// An allow-list names a few controllers and networks; thousands would be a mistake.
constexpr size_t kMaxAllowListEntries = 64;
constexpr const char* kUnitIdWhy =
    "0 is the broadcast address, which no server answers, and 248-255 are reserved by the Modbus specification";

void int_field(Visitor& v, const char* key, int& value, IntegerSpec spec) {
  long x = value;
  v.integer(key, x, spec);
  value = static_cast<int>(x);
}

void u32_field(Visitor& v, const char* key, uint32_t& value, IntegerSpec spec) {
  long x = static_cast<long>(value);
  v.integer(key, x, spec);
  value = static_cast<uint32_t>(x);
}

template <class E>
void enum_field(Visitor& v, const char* key, E& value, const std::vector<std::string>& names, const char* doc) {
  int i = static_cast<int>(value);
  v.choice(key, i, names, doc);
  value = static_cast<E>(i);
}

void vec3_field(Visitor& v, const char* key, std::array<double, 3>& value, double lo, double hi,
                const char* doc) {
  std::vector<double> x(value.begin(), value.end());
  v.numbers(key, x, {3, 3, lo, hi, "m", doc});
  if (x.size() == 3) std::copy(x.begin(), x.end(), value.begin());
}

void rotation_field(Visitor& v, RotationDeg& r, const char* doc) {
  v.map("rotation_deg", [&](Visitor& m) {
    m.number("yaw", r.yaw, {-360, 360, "deg", "eq. 2 yaw of the sensor relative to the body"});
    m.number("pitch", r.pitch, {-90, 90, "deg", "eq. 2 pitch"});
    m.number("roll", r.roll, {-180, 180, "deg", "eq. 2 roll"});
  }, false, doc);
}

void extrinsics_fields(Visitor& v, Extrinsics& e, const char* position_doc, const char* rotation_doc) {
  vec3_field(v, "position_m", e.position_m, -50, 50, position_doc);
  rotation_field(v, e.rotation_deg, rotation_doc);
}

void describe_survey(Visitor& v, Survey& s) {
  v.map("tunnel", [&](Visitor& t) {
    t.number("azimuth_deg", s.tunnel.azimuth_deg, {0, 360, "deg", "heading of the tunnel +Y, clockwise from north", true});
    t.number("grade_deg", s.tunnel.grade_deg, {-45, 45, "deg", "pitch of the tunnel +Y, rising positive", true});
    t.number("cross_fall_deg", s.tunnel.cross_fall_deg, {-45, 45, "deg", "roll of the tunnel", true});
  }, true, "surveyed tunnel axis (docs/frames.md)");
  size_t n = s.targets.size();
  v.list("targets", n, [&](size_t k) { s.targets.resize(k); }, [&](size_t i, Visitor& t) {
    auto& tg = s.targets[i];
    int_field(t, "id", tg.id, {1, 65535, "target id published with the pose", true});
    t.number("latitude_deg", tg.latitude_deg, {-90, 90, "deg", "WGS-84 latitude of the sphere centre", true});
    t.number("longitude_deg", tg.longitude_deg, {-180, 180, "deg", "WGS-84 longitude", true});
    t.number("altitude_m", tg.altitude_m, {-11000, 9000, "m", "ellipsoidal height", true});
  }, {1, 64}, "surveyed sphere targets; the first centre is the tunnel origin");
}

void describe_unit(Visitor& v, LidarUnit& u) {
  v.text("name", u.name, {"unit name used in logs and status", true});
  enum_field(v, "profile", u.profile, {"gu16", "vlp16"}, "firing-timing profile (docs/formats.md)");
  v.text("bind_address", u.bind_address, {"local address the UDP socket binds"});
  int_field(v, "port", u.port, {1, 65535, "UDP destination port of this unit", true});
  v.text("source_address", u.source_address,
         {"IPv4 address the unit sends from; datagrams from any other sender are dropped and counted", true});
  int_field(v, "source_port", u.source_port, {0, 65535, "UDP port the unit sends from, when fixed (0: any)"});
  v.number("cut_angle_deg", u.cut_angle_deg, {0, 360, "deg", "azimuth at which a revolution ends"});
  enum_field(v, "return_mode", u.return_mode, {"strongest", "last", "dual"},
             "returns kept when the unit sends dual returns");
  extrinsics_fields(v, u.extrinsics, "optical centre in the body frame",
                    "R_L_B by eq. 2; a unit looking backward has yaw 180");
  v.numbers("elevation_deg", u.elevation_deg,
            {0, 16, -30, 30, "deg", "per-laser elevation by laser id; empty: the docs/formats.md table"});
  v.number("azimuth_offset_deg", u.azimuth_offset_deg, {-10, 10, "deg", "added to every azimuth"});
  v.number("distance_offset_m", u.distance_offset_m, {-1, 1, "m", "added to every nonzero range"});
  v.number("silence_timeout_s", u.silence_timeout_s, {0.05, 60, "s", "no packet this long: unit reported quiet"});
}

void describe_perception(Visitor& v, perception::TargetParams& p) {
  enum_field(v, "mode", p.mode, {perception::kPerceptionModeNames.begin(), perception::kPerceptionModeNames.end()},
             "paper: docs/method.md steps 1-5; refined: ours");
  v.number("wall_gate_m", p.wall_gate_m, {0, 2, "m", "drop points this close to walls, roof, floor"});
  v.number("min_range_m", p.min_range_m, {0, 10, "m", "closer returns are dropped"});
  v.number("max_range_m", p.max_range_m, {1, 200, "m", "farther returns are dropped"});
  v.number("ring_eps_m", p.ring_eps_m, {0.005, 1, "m", "DBSCAN radius along a ring"});
  int_field(v, "ring_min_points", p.ring_min_points, {2, 100, "DBSCAN core size along a ring"});
  v.number("ring_max_circle_radius_m", p.ring_max_circle_radius_m, {0.05, 5, "m", "flatter ring arcs are not the target"});
  v.number("ring_min_circle_radius_m", p.ring_min_circle_radius_m, {0, 1, "m", "tighter ring arcs are not the target"});
  v.number("cluster_eps_m", p.cluster_eps_m, {0.01, 2, "m", "DBSCAN radius of merged candidates (paper: the diameter)"});
  int_field(v, "cluster_min_points", p.cluster_min_points, {3, 1000, "fewest points of a sphere candidate"});
  v.number("sphere_j_m", p.sphere_j_m, {0.001, 1, "m", "eq. 7 threshold J"});
  v.number("radius_tolerance_m", p.radius_tolerance_m, {0.001, 1, "m", "allowed |fitted radius - radius|"});
  v.number("range_noise_m", p.range_noise_m, {0.001, 0.5, "m", "range noise sigma for the fix covariance"});
  v.number("ransac_inlier_m", p.ransac_inlier_m, {0.001, 0.5, "m", "MSAC inlier band"});
  int_field(v, "ransac_iterations", p.ransac_iterations, {1, 10000, "MSAC hypotheses per candidate"});
  v.number("tracking_gate_m", p.tracking_gate_m, {0.05, 10, "m", "search radius around the predicted centre"});
  v.number("max_rms_residual_m", p.max_rms_residual_m, {0.001, 1, "m", "worse fits are look-alikes"});
  v.boolean("motion_compensation", p.motion_compensation, "bring target points to one time with the INS motion");
  v.boolean("trajectory_deskew", p.trajectory_deskew, "motion compensation through the INS poses at each point's time (false: constant velocity and turn rate)");
  v.boolean("ray_range_fit", p.ray_range_fit, "refined mode's final fit by each return's range along its ray (false: incidence-weighted orthogonal distance)");
  v.boolean("tracking", p.tracking, "search around the predicted target first");
  v.boolean("target_pairs", p.target_pairs, "refined mode with tracking: after a fix, look for a second surveyed target in the same frame; the pair's direction against the survey is the body's heading (fusion.target_pair_heading)");
  int_field(v, "min_rings", p.min_rings, {1, 64, "fewest distinct scan lines on a refined fix"});
  v.number("isolation_shell_m", p.isolation_shell_m, {0.05, 2, "m", "a hung target has nothing this far beyond its surface but its wire"});
  v.number("max_shell_fraction", p.max_shell_fraction, {0, 10, "", "more points in that shell per target point mark a look-alike"});
  v.number("track_lost_s", p.track_lost_s, {0.1, 600, "s", "no fix this long: the track is dropped and re-acquired"});
  int_field(v, "track_acquire_frames", p.track_acquire_frames, {1, 100, "consistent fixes before a new track publishes"});
  v.boolean("unit_check", p.unit_check, "compare each unit's own sphere centre with the other units' (a unit moved)");
  v.number("unit_moved_after_s", p.unit_moved_after_s, {0.1, 60, "s", "a unit disagreeing this long is flagged moved and left out of the fixes"});
  v.number("unit_disagreement_floor_m", p.unit_disagreement_floor_m, {0.001, 1, "m", "a unit's disagreement below this never counts"});
  size_t n = static_cast<size_t>(p.body_mask_count);
  v.list("body_mask", n, [&](size_t k) { p.body_mask_count = static_cast<int>(k); },
         [&](size_t i, Visitor& b) {
           vec3_field(b, "min_m", p.body_mask[i].min_m, -50, 50, "box corner in the body frame");
           vec3_field(b, "max_m", p.body_mask[i].max_m, -50, 50, "opposite corner");
         },
         {0, p.body_mask.size()}, "boxes of the machine's own body; points inside are dropped");
}

void describe_fusion(Visitor& v, fusion::FilterParams& f) {
  enum_field(v, "mode", f.mode, {fusion::kFilterModeNames.begin(), fusion::kFilterModeNames.end()},
             "paper: 12-state at the LiDAR rate; full: ours; strapdown: raw IMU");
  v.number("accel_correlation_time_s", f.accel_correlation_time_s, {0.1, 1e6, "s", "T_c of the Gauss-Markov acceleration error"});
  v.number("accel_error_sigma_mps2", f.accel_error_sigma_mps2, {0, 10, "m/s^2", "driving noise of the acceleration error"});
  v.number("accel_bias_sigma_mps2", f.accel_bias_sigma_mps2, {0, 10, "m/s^2", "initial std of the constant bias"});
  v.number("velocity_error_sigma_mps_per_sqrt_s", f.velocity_error_sigma_mps_per_sqrt_s, {0, 10, "m/s/sqrt(s)", "full mode: random walk of the INS velocity error"});
  v.number("initial_position_sigma_m", f.initial_position_sigma_m, {0.001, 100, "m", "initial position std"});
  v.number("initial_velocity_sigma_mps", f.initial_velocity_sigma_mps, {0.0001, 10, "m/s", "initial velocity std"});
  v.number("fix_sigma_m", f.fix_sigma_m, {0.001, 10, "m", "fix std when perception gives none"});
  v.number("fix_attitude_sigma_deg", f.fix_attitude_sigma_deg, {0, 10, "deg", "INS attitude error; moves a fix by range x angle, added to R"});
  v.number("fix_sigma_floor_m", f.fix_sigma_floor_m, {0, 1, "m", "added to every fix's std in R (extrinsics, timing)"});
  v.number("ins_position_smoothing_s", f.ins_position_smoothing_s, {0, 60, "s", "full mode: the INS's rounded position is averaged this long with its velocity (0: off)"});
  v.number("fix_correlation_length_m", f.fix_correlation_length_m, {0, 10, "m", "full mode: successive fixes share their perception error while the body moves less than about this; that share is added to R and kept under the published std (0: fixes independent)"});
  v.number("ins_jump_m", f.ins_jump_m, {0, 100, "m", "full mode: the INS position stepping this far from its velocity's prediction is a jump: the filter widens, the pose is not valid until a fix is taken (0: off)"});
  v.number("attitude_error_sigma_deg", f.attitude_error_sigma_deg, {0.0001, 10, "deg", "full mode: initial std of the INS attitude error state"});
  v.number("attitude_error_walk_deg_per_sqrt_s", f.attitude_error_walk_deg_per_sqrt_s, {0, 1, "deg/sqrt(s)", "full mode: random walk of the INS attitude error"});
  v.number("attitude_noise_deg", f.attitude_noise_deg, {0, 10, "deg", "full mode: white noise of each INS attitude sample, added to the published attitude's std (guidance's heading and pitch)"});
  v.boolean("target_pair_heading", f.target_pair_heading, "full mode: two surveyed targets in one frame (perception.target_pairs) measure the INS heading and pitch error from their direction against the survey");
  v.number("target_survey_sigma_m", f.target_survey_sigma_m, {0.0001, 1, "m", "std per axis of each surveyed target centre against the others; a pair's heading keeps this error (in the published attitude std)"});
  v.number("tilt_sigma_mps2", f.tilt_sigma_mps2, {0, 10, "m/s^2", "full mode: std of the 0.1 s mean specific force against the INS velocity change, for the tilt check (0: off)"});
  v.number("gate_chi2", f.gate_chi2, {0.1, 1e6, "", "innovation gate, chi-square 3 dof (11.34 = 99 %)"});
  v.boolean("adaptive_noise", f.adaptive_noise, "full mode: scale the process noise and the fix covariance by the innovations (the error level estimated online)");
  v.number("noise_scale_min", f.noise_scale_min, {0.01, 1, "", "full mode: smallest variance scale of process noise and fixes"});
  v.number("noise_scale_max", f.noise_scale_max, {1, 1e6, "", "full mode: largest variance scale of process noise and fixes"});
  v.number("reanchor_after_s", f.reanchor_after_s, {0, 600, "s", "full mode: fixes refused this long that agree with each other re-anchor the filter (0: never)"});
  int_field(v, "reanchor_fixes", f.reanchor_fixes, {2, 16, "full mode: refused fixes that must agree before a re-anchor"});
  v.number("reanchor_max_m", f.reanchor_max_m, {0.01, 10, "m", "full mode: largest correction a re-anchor may make"});
  v.number("reanchor_flag_s", f.reanchor_flag_s, {0, 600, "s", "the pose carries the re-anchored bit this long after one"});
  v.boolean("target_watch", f.target_watch, "while the INS says the machine stands, watch each target's fixes: moving together means the target was pushed (docs/modbus.md, target watch)");
  v.number("target_disturbed_m", f.target_disturbed_m, {0.005, 1, "m", "the fixes moving this far from where they put the standing machine flag their target disturbed: the pose is not valid until acknowledged"});
  v.number("history_s", f.history_s, {0.05, 10, "s", "history kept for delayed fixes"});
  v.number("valid_max_std_m", f.valid_max_std_m, {0, 100, "m", "the pose is fused valid only while the std of every axis is at most this: the accuracy the cutting controller acts on (0: no limit)"});
  v.number("valid_after_first_fix_s", f.valid_after_first_fix_s, {0, 60, "s", "the pose is fused valid only from this long after the first fix since start or re-initialisation (initialising until then)"});
  v.number("valid_max_pose_age_s", f.valid_max_pose_age_s, {0.005, 10, "s", "a pose is published fused valid only while the moment it describes (its INS sample) is at most this old: the controller has no pose time, and a machine moving 0.2 m/s is 1 cm elsewhere after 0.05 s"});
  v.number("fix_timeout_s", f.fix_timeout_s, {0.05, 600, "s", "no fix this long: dead reckoning"});
  v.number("ins_timeout_s", f.ins_timeout_s, {0.01, 60, "s", "no INS sample this long: INS lost"});
  v.number("gyro_noise_dps_per_sqrt_hz", f.gyro_noise_dps_per_sqrt_hz, {0, 10, "deg/s/sqrt(Hz)", "strapdown gyro white noise"});
  v.boolean("imu_device_time", f.imu_device_time, "integrate $GTIMU over the device's own time stamps (mapped to the host clock), not over receive times, so serial receive jitter never enters a step");
  v.boolean("ins_device_time", f.ins_device_time, "stamp $GPFPD samples with the device's own time (mapped to the host clock), not their receive time, so a backlog read at once after a stall keeps its real spacing");
  v.number("accel_noise_mps2_per_sqrt_hz", f.accel_noise_mps2_per_sqrt_hz, {0, 10, "m/s^2/sqrt(Hz)", "strapdown accelerometer white noise"});
  v.number("gyro_bias_sigma_dps", f.gyro_bias_sigma_dps, {0, 10, "deg/s", "strapdown initial gyro bias std"});
  v.number("accel_bias_walk_mps2_per_sqrt_s", f.accel_bias_walk_mps2_per_sqrt_s, {0, 1, "m/s^2/sqrt(s)", "strapdown accelerometer bias instability"});
  v.number("gyro_bias_walk_dps_per_sqrt_s", f.gyro_bias_walk_dps_per_sqrt_s, {0, 1, "deg/s/sqrt(s)", "strapdown gyro bias instability"});
  v.number("zupt_speed_mps", f.zupt_speed_mps, {0, 1, "m/s", "below this the machine stands still"});
  v.number("zupt_sigma_mps", f.zupt_sigma_mps, {1e-6, 1, "m/s", "zero-velocity update std"});
  v.number("handover_relax_mps", f.handover_relax_mps, {0, 1, "m/s", "a target re-anchored at a handover moves back to its survey this fast"});
}

void describe_outputs(Visitor& v, Outputs& o) {
  v.map("modbus", [&](Visitor& m) {
    auto& b = o.modbus;
    m.boolean("enabled", b.enabled, "serve the pose over Modbus");
    m.text("address", b.address, {"TCP listen address"});
    int_field(m, "port", b.port, {1, 65535, "TCP port (502 is the standard)"});
    int_field(m, "unit_id", b.unit_id, {1, 247, "Modbus unit (slave) id", false, kUnitIdWhy});
    enum_field(m, "float_word_order", b.float_word_order, {"abcd", "cdab"}, "float32 word order");
    int_field(m, "max_clients", b.max_clients, {1, 1000, "simultaneous TCP clients"});
    int_field(m, "max_clients_per_address", b.max_clients_per_address,
              {1, 1000, "simultaneous TCP clients from one IP address"});
    m.number("idle_timeout_s", b.idle_timeout_s, {0.1, 3600, "s", "a silent client is dropped after this"});
    m.number("indication_timeout_s", b.indication_timeout_s, {0.01, 60, "s", "a half frame is abandoned after this"});
    m.boolean("writes_enabled", b.writes_enabled, "controller may write the command registers (docs/modbus.md)");
    m.texts("readers", b.readers, kMaxAllowListEntries,
            "IPv4 addresses or CIDR networks that always get a connection slot (docs/modbus.md)");
    m.texts("writers", b.writers, kMaxAllowListEntries,
            "addresses or networks that always get a slot and alone may write; empty: any client may write");
    m.map("rtu", [&](Visitor& r) {
      r.text("device", b.rtu.device, {"RS-485 serial device; empty: no RTU"});
      int_field(r, "baud", b.rtu.baud, {1200, 921600, "serial baud rate"});
      std::string parity(1, b.rtu.parity);
      r.text("parity", parity, {"N, E or O"});
      if (parity == "N" || parity == "E" || parity == "O") b.rtu.parity = parity[0];
      else b.rtu.parity = '?';
      int_field(r, "data_bits", b.rtu.data_bits, {7, 8, "serial data bits"});
      int_field(r, "stop_bits", b.rtu.stop_bits, {1, 2, "serial stop bits"});
    }, false, "Modbus RTU on a serial line");
  }, false, "Modbus server for the cutting controller (docs/modbus.md)");
  v.map("can", [&](Visitor& c) {
    auto& b = o.can;
    c.boolean("enabled", b.enabled, "publish the pose over CAN");
    c.text("interface", b.interface, {"SocketCAN interface"});
    u32_field(c, "base_id", b.base_id, {0, 0x7F0, "first 11-bit frame id (docs/rhpos.dbc)"});
    c.number("rate_hz", b.rate_hz, {1, 1000, "Hz", "cyclic frame rate"});
    c.boolean("fd", b.fd, "send CAN FD frames");
    c.text("pcap_path", b.pcap_path, {"also write every frame to this pcap (tshark reads it); empty: none"});
  }, false, "CAN publisher for the machine PLC (docs/rhpos.dbc)");
}

void describe_design(Visitor& v, fusion::guidance::DesignParams& d) {
  v.boolean("enabled", d.enabled, "guidance against the designed roadway below (docs/guidance.md)");
  v.number("start_x_m", d.start_x_m, {-100000, 100000, "m", "the axis's start: x in the tunnel frame"});
  v.number("start_y_m", d.start_y_m, {-100000, 100000, "m", "the axis's start: y in the tunnel frame"});
  v.number("start_bearing_deg", d.start_bearing_deg,
           {-360, 360, "deg", "the axis's bearing at its start, in the tunnel frame from +Y toward +X"});
  v.number("start_chainage_m", d.start_chainage_m, {-1e7, 1e7, "m", "chainage of the axis's start"});
  v.number("advance_m", d.advance_m, {0, 100, "m", "the offsets are also predicted this far ahead on the current heading (the next sump)"});
  size_t n = d.horizontal.size();
  v.list("horizontal", n, [&](size_t k) { d.horizontal.resize(k); }, [&](size_t i, Visitor& e) {
    auto& el = d.horizontal[i];
    enum_field(e, "type", el.kind, {"line", "arc", "clothoid"}, "the element");
    e.number("length_m", el.length_m, {0, 5000, "m", "its length along the axis", true});
    e.number("radius_m", el.radius_m, {-1e6, 1e6, "m", "arc: its radius, positive curving right"});
    e.number("start_radius_m", el.start_radius_m, {-1e6, 1e6, "m", "clothoid: its radius at the start (0: straight)"});
    e.number("end_radius_m", el.end_radius_m, {-1e6, 1e6, "m", "clothoid: its radius at the end (0: straight)"});
  }, {0, 256}, "horizontal alignment from the start: lines, arcs and clothoids");
  size_t m = d.vertical.size();
  v.list("vertical", m, [&](size_t k) { d.vertical.resize(k); }, [&](size_t i, Visitor& e) {
    auto& pt = d.vertical[i];
    e.number("chainage_m", pt.chainage_m, {-1e7, 1e7, "m", "chainage of the point of intersection", true});
    e.number("elevation_m", pt.elevation_m, {-10000, 10000, "m", "the axis's z in the tunnel frame there", true});
    e.number("curve_length_m", pt.curve_length_m, {0, 100000, "m", "length of the parabolic vertical curve centred on it (0: none)"});
  }, {0, 256}, "vertical profile: points of intersection of the grades");
  v.map("cross_section", [&](Visitor& c) {
    auto& sec = d.section;
    enum_field(c, "shape", sec.shape, {"none", "rectangle", "arch", "polygon"},
               "the designed outline across the axis (none: no profile distance)");
    c.number("width_m", sec.width_m, {0, 1000, "m", "rectangle, arch: wall to wall"});
    c.number("height_m", sec.height_m, {0, 1000, "m", "rectangle: floor to roof"});
    c.number("wall_height_m", sec.wall_height_m, {0, 1000, "m", "arch: floor to the springing line"});
    c.number("rise_m", sec.rise_m, {0, 1000, "m", "arch: springing line to the crown (at most half the width)"});
    c.number("floor_m", sec.floor_m, {-1000, 1000, "m", "rectangle, arch: the floor's height above the axis (negative: below)"});
    size_t k = sec.points_m.size();
    c.list("points", k, [&](size_t n) { sec.points_m.resize(n, Eigen::Vector2d::Zero()); }, [&](size_t i, Visitor& e) {
      e.number("lateral_m", sec.points_m[i].x(), {-1000, 1000, "m", "right of the axis", true});
      e.number("vertical_m", sec.points_m[i].y(), {-1000, 1000, "m", "above the axis", true});
    }, {0, 256}, "polygon: the outline's corners in order");
  }, false, "the designed cross-section, relative to the axis");
}

void describe_boom(Visitor& v, fusion::guidance::BoomParams& b) {
  v.boolean("enabled", b.enabled, "the boom's readings give the cutting head's place (docs/guidance.md)");
  vec3_field(v, "slew_pivot_m", b.slew_pivot_m, -50, 50, "a point of the slew axis in the body frame");
  vec3_field(v, "lift_pivot_m", b.lift_pivot_m, -50, 50, "the lift pivot from the slew pivot, in the slewed frame");
  v.number("arm_length_m", b.arm_length_m, {0, 50, "m", "lift pivot to the head's centre at zero stroke"});
  v.number("stroke_max_m", b.stroke_max_m, {0, 10, "m", "the telescope's travel"});
  v.number("head_radius_m", b.head_radius_m, {0, 5, "m", "the cutting head's radius"});
  v.number("slew_limit_deg", b.slew_limit_deg, {0, 90, "deg", "a slew beyond +-this is out of range"});
  v.number("lift_min_deg", b.lift_min_deg, {-90, 90, "deg", "the lowest lift (negative: head down)"});
  v.number("lift_max_deg", b.lift_max_deg, {-90, 90, "deg", "the highest lift"});
  v.number("angle_sigma_deg", b.angle_sigma_deg, {0, 10, "deg", "std of a reported boom angle"});
  v.number("stroke_sigma_m", b.stroke_sigma_m, {0, 1, "m", "std of the reported stroke"});
  v.number("max_age_s", b.max_age_s, {0.01, 5, "s", "a boom reading older than this is not used"});
  v.number("max_angular_rate_deg_s", b.max_angular_rate_deg_s,
           {0.1, 360, "deg/s", "a faster slew or lift between two readings is two readings out of step: no head"});
  v.number("max_stroke_rate_mps", b.max_stroke_rate_mps,
           {0.01, 10, "m/s", "a faster stroke between two readings likewise"});
  v.number("max_angular_accel_deg_s2", b.max_angular_accel_deg_s2,
           {0, 1000, "deg/s^2", "the most a boom angle's rate changes per second (what it may have done since the newest reading, in the head's std)"});
}

void thread_rt(Visitor& v, const char* key, ThreadRt& t) {
  v.map(key, [&](Visitor& m) {
    int_field(m, "priority", t.priority, {0, 99, "SCHED_FIFO priority; 0: normal scheduler"});
    int_field(m, "cpu", t.cpu, {-1, 1023, "CPU to pin the thread to; -1: any"});
  }, false, "");
}

/// A number as the configuration printer writes it and reads it back: the design is checked on
/// these, so a file that loads prints as one that loads again (a chainage 1e-10 m past the one
/// before must not become equal to it in print).
double as_printed(double x) { return std::strtod(number_text(x).c_str(), nullptr); }

void validate_design(const fusion::guidance::DesignParams& d, std::vector<ConfigError>& errors) {
  using namespace fusion::guidance;
  std::vector<ElementSpec> horizontal = d.horizontal;
  for (auto& e : horizontal)
    for (double* x : {&e.length_m, &e.radius_m, &e.start_radius_m, &e.end_radius_m}) *x = as_printed(*x);
  std::vector<ProfilePoint> vertical = d.vertical;
  for (auto& p : vertical)
    for (double* x : {&p.chainage_m, &p.elevation_m, &p.curve_length_m}) *x = as_printed(*x);
  auto path = [](const char* list, const DesignError& e) {
    std::string p = "design.";
    p += list;
    if (!e.whole_list) {
      p += '[';
      p += std::to_string(e.index);
      p += ']';
    }
    return p;
  };
  DesignError e;
  if (!HorizontalAlignment::build({as_printed(d.start_x_m), as_printed(d.start_y_m)},
                                  as_printed(d.start_bearing_deg) * fusion::kDegToRad, as_printed(d.start_chainage_m),
                                  horizontal, e))
    errors.push_back({path("horizontal", e), 0, e.found, e.expected});
  if (!VerticalProfile::build(vertical, e)) errors.push_back({path("vertical", e), 0, e.found, e.expected});
  if (d.section.shape != SectionShape::kNone) {
    SectionSpec section = d.section;
    for (double* x : {&section.width_m, &section.height_m, &section.wall_height_m, &section.rise_m, &section.floor_m})
      *x = as_printed(*x);
    for (auto& p : section.points_m) p = {as_printed(p.x()), as_printed(p.y())};
    if (!CrossSection::build(section, e))
      errors.push_back({e.whole_list ? std::string("design.cross_section") : path("cross_section.points", e), 0, e.found,
                        e.expected});
  }
}

}  // namespace

std::string number_text(double value) {
  std::ostringstream v;
  v.precision(12);
  v << value;
  return v.str();
}

void describe_config(Visitor& v, Config& c) {
  v.map("survey", [&](Visitor& s) { describe_survey(s, c.survey); }, true, "mine survey of tunnel and targets");
  v.map("target", [&](Visitor& t) {
    t.number("radius_m", c.target.radius_m, {0.02, 1, "m", "sphere target radius"});
  }, true, "the sphere target");
  v.map("lidar", [&](Visitor& l) {
    size_t n = c.lidar.units.size();
    l.list("units", n, [&](size_t k) { c.lidar.units.resize(k); },
           [&](size_t i, Visitor& u) { describe_unit(u, c.lidar.units[i]); }, {1, 8}, "the LiDAR units");
    int_field(l, "receive_buffer_bytes", c.lidar.receive_buffer_bytes, {65536, 256 << 20, "SO_RCVBUF per unit"});
  }, true, "LiDAR units (GUL50 family, Velodyne-compatible packets)");
  v.map("ins", [&](Visitor& i) {
    auto& s = c.ins;
    i.text("device", s.device, {"serial device of the INS"});
    int_field(i, "baud", s.baud, {9600, 921600, "serial baud rate"});
    enum_field(i, "protocol", s.protocol, {"gpfpd", "nmea"}, "gpfpd: $GPFPD/$GTIMU; nmea: GGA + PASHR");
    extrinsics_fields(i, s.extrinsics, "lever arm: INS origin in the body frame",
                      "R_I_B mounting misalignment by eq. 2");
    i.boolean("flip_pitch", s.flip_pitch, "negate the INS pitch");
    i.boolean("flip_roll", s.flip_roll, "negate the INS roll");
    i.number("expected_rate_hz", s.expected_rate_hz, {1, 1000, "Hz", "navigation sentence rate"});
    i.number("timeout_s", s.timeout_s, {0.01, 60, "s", "no sample this long: INS lost"});
    i.boolean("use_imu", s.use_imu, "read $GTIMU raw IMU sentences (strapdown mode)");
    enum_field(i, "transport", s.transport, {"serial", "modbus_tcp"},
               "serial: sentences on device; modbus_tcp: SIRIUS-F002SP registers (unconfirmed layout)");
    i.map("modbus_tcp", [&](Visitor& m) {
      m.text("address", s.modbus_tcp.address, {"IP address of the INS"});
      int_field(m, "port", s.modbus_tcp.port, {1, 65535, "Modbus TCP port"});
      int_field(m, "unit_id", s.modbus_tcp.unit_id, {1, 247, "Modbus unit id of the INS", false, kUnitIdWhy});
      m.number("response_timeout_s", s.modbus_tcp.response_timeout_s, {0.01, 10, "s", "a poll without reply fails after this"});
    }, false, "the INS over Modbus TCP, polled at expected_rate_hz (transport modbus_tcp)");
    i.map("plausibility", [&](Visitor& p) {
      auto& q = s.plausibility;
      p.boolean("enabled", q.enabled, "refuse INS samples no roadheader motion explains (docs/faults.md)");
      p.number("max_speed_mps", q.max_speed_mps, {0.01, 20, "m/s", "reported speed above this: refused"});
      p.number("max_acceleration_mps2", q.max_acceleration_mps2,
               {0.1, 200, "m/s^2", "velocity change per second above this (vibration included): refused"});
      p.number("max_angular_rate_dps", q.max_angular_rate_dps,
               {1, 1000, "deg/s", "heading, pitch or roll change per second above this: refused"});
      p.number("position_noise_m", q.position_noise_m,
               {0.001, 10, "m", "position step allowed beyond max_speed_mps x dt (rounding, jitter)"});
      p.number("velocity_noise_mps", q.velocity_noise_mps,
               {0.001, 10, "m/s", "velocity step allowed beyond max_acceleration_mps2 x dt"});
      p.number("attitude_noise_deg", q.attitude_noise_deg,
               {0.001, 30, "deg", "attitude step allowed beyond max_angular_rate_dps x dt"});
      p.number("consistency_window_s", q.consistency_window_s,
               {0, 10, "s", "position change compared with the integrated velocity over this; 0: off"});
      p.number("max_velocity_mismatch_m", q.max_velocity_mismatch_m,
               {0.005, 10, "m", "position and integrated velocity differing by more than this: refused"});
      p.number("step_confirm_s", q.step_confirm_s,
               {0.05, 10, "s", "refused samples consistent with each other this long: a persistent step"});
      p.number("max_step_m", q.max_step_m,
               {0.01, 100, "m", "a persistent step is taken up only when the fixes move the estimate at most this"});
      p.number("max_step_attitude_deg", q.max_step_attitude_deg,
               {0, 30, "deg", "a persistent step is taken up only when the attitude stepped at most this"});
      p.number("step_timeout_s", q.step_timeout_s,
               {1, 3600, "s", "an unconfirmed persistent step within the bounds above is taken up after this"});
      p.number("restart_after_silence_s", q.restart_after_silence_s,
               {0.05, 3600, "s", "after an INS silence this long, a sample off the accepted track starts a new one (an INS jump)"});
    }, false, "INS samples checked against physical limits and the accepted track before fusion");
  }, true, "the strapdown INS on its serial line");
  v.map("body", [&](Visitor& b) {
    vec3_field(b, "reference_point_m", c.body.reference_point_m, -50, 50, "published point in the body frame");
  }, true, "the machine body");
  v.map("perception", [&](Visitor& p) { describe_perception(p, c.perception); }, true, "target extraction");
  v.map("fusion", [&](Visitor& f) { describe_fusion(f, c.fusion); }, true, "error-state Kalman filter");
  v.map("outputs", [&](Visitor& o) { describe_outputs(o, c.outputs); }, true, "what the daemon publishes");
  v.map("design", [&](Visitor& d) { describe_design(d, c.design); }, false, "the designed roadway, for guidance (docs/guidance.md)");
  v.map("boom", [&](Visitor& b) { describe_boom(b, c.boom); }, false, "the boom and its cutting head, for guidance (docs/guidance.md)");
  v.map("logging", [&](Visitor& l) {
    l.text("level", c.logging.level, {"trace, debug, info, warn, error, critical or off"});
    l.number("repeat_interval_s", c.logging.repeat_interval_s, {0, 3600, "s", "repeats of a message are summarised this often"});
  }, true, "logging");
  v.map("realtime", [&](Visitor& r) {
    r.boolean("mlockall", c.realtime.mlockall, "lock all memory (needs CAP_IPC_LOCK)");
    thread_rt(r, "lidar", c.realtime.lidar);
    thread_rt(r, "ins", c.realtime.ins);
    thread_rt(r, "perception", c.realtime.perception);
    thread_rt(r, "fusion", c.realtime.fusion);
    thread_rt(r, "modbus", c.realtime.modbus);
    thread_rt(r, "can", c.realtime.can);
  }, true, "real-time scheduling (needs CAP_SYS_NICE; runs without, and logs it)");
  v.map("status", [&](Visitor& s) {
    s.text("socket_path", c.status.socket_path, {"unix socket that `rhpos status` reads (1..107 bytes, its folder at most 90)"});
    s.number("log_period_s", c.status.log_period_s, {0.5, 3600, "s", "health line period in the log"});
  }, true, "health reporting");
  v.map("recording", [&](Visitor& r) {
    r.boolean("enabled", c.recording.enabled,
              "the black box: record the inputs, the controller's commands and the published poses as run folders");
    r.text("directory", c.recording.directory, {"folder of the black box's run folders (created)"});
    r.number("segment_s", c.recording.segment_s, {10, 86400, "s", "a new run folder this often"});
    r.number("max_total_mib", c.recording.max_total_mib,
             {32, 1048576, "MiB", "the oldest run folders are deleted to keep all of them within this"});
    r.number("min_free_mib", c.recording.min_free_mib,
             {0, 1048576, "MiB", "recording pauses rather than leave less free space than this"});
  }, false, "the black box (off unless enabled)");
  v.boolean("allow_reload_of_endpoints", c.allow_reload_of_endpoints,
            "a reload (SIGHUP) may change listen addresses, ports, devices and Modbus writes; true for one reload, then back to false");
}

double ins_bytes_per_sample(InsProtocol protocol) { return protocol == InsProtocol::kNmea ? 165 : 215; }

double min_ins_baud(InsProtocol protocol, double rate_hz) {
  return ins_bytes_per_sample(protocol) * rate_hz * 10.0 / 0.85;
}

double max_ins_rate_hz(InsProtocol protocol, int baud) {
  return baud * 0.85 / (10.0 * ins_bytes_per_sample(protocol));
}

namespace {

bool ipv4(const std::string& address) {
  in_addr a{};
  return inet_pton(AF_INET, address.c_str(), &a) == 1;
}

void check_address(const std::string& path, const std::string& address, std::vector<ConfigError>& errors) {
  if (!ipv4(address))
    errors.push_back({path, 0, "'" + address + "'", "an IPv4 address in dotted form (0.0.0.0: every local address)"});
}

}  // namespace

size_t status_socket_bind_bytes(std::string_view socket_path) {
  const size_t slash = socket_path.rfind('/');
  const size_t folder = slash == std::string_view::npos ? 1 : std::max<size_t>(slash, 1);  // "." or "/"
  return std::max(socket_path.size(), folder + 1 + kStatusSocketPrivateDir.size() + 2);
}

void validate_config(const Config& c, std::vector<ConfigError>& errors) {
  // Values the daemon would otherwise find wrong only when it opens them, in the field.
  for (size_t i = 0; i < c.lidar.units.size(); ++i)
    check_address("lidar.units[" + std::to_string(i) + "].bind_address", c.lidar.units[i].bind_address, errors);
  check_address("outputs.modbus.address", c.outputs.modbus.address, errors);
  check_address("ins.modbus_tcp.address", c.ins.modbus_tcp.address, errors);
  const std::string& socket_path = c.status.socket_path;
  if (socket_path.empty() || status_socket_bind_bytes(socket_path) > kMaxSocketPathBytes)
    errors.push_back({"status.socket_path", 0,
                      socket_path.empty() ? std::string("an empty path")
                                          : "a path of " + std::to_string(socket_path.size()) + " bytes, bound first at " +
                                                std::to_string(status_socket_bind_bytes(socket_path)) + " bytes",
                      "1.." + std::to_string(kMaxSocketPathBytes) +
                          " bytes (a unix socket address holds at most that: sun_path), its folder at most " +
                          std::to_string(kMaxSocketPathBytes - kStatusSocketPrivateDir.size() - 3) +
                          " (it is bound in a private folder beside it first, then renamed into place)"});
  if (c.recording.enabled && (c.recording.directory.empty() || c.recording.directory.front() != '/'))
    errors.push_back({"recording.directory", 0, "'" + c.recording.directory + "'",
                      "an absolute path (the daemon's working folder is not its own)"});
  if (c.outputs.can.interface.size() >= IFNAMSIZ)
    errors.push_back({"outputs.can.interface", 0,
                      "a name of " + std::to_string(c.outputs.can.interface.size()) + " characters",
                      "at most " + std::to_string(IFNAMSIZ - 1) + " characters (IFNAMSIZ), or empty for no bus"});
  if (c.outputs.modbus.enabled && !c.outputs.modbus.rtu.device.empty() && c.ins.transport == InsTransport::kSerial &&
      c.outputs.modbus.rtu.device == c.ins.device)
    errors.push_back({"outputs.modbus.rtu.device", 0, "'" + c.outputs.modbus.rtu.device + "', the INS device",
                      "a serial device of its own (the INS and Modbus RTU cannot share one line)"});
  std::map<int, size_t> ports;
  std::set<std::string> names;
  for (size_t i = 0; i < c.lidar.units.size(); ++i) {
    const auto& u = c.lidar.units[i];
    const std::string p = "lidar.units[" + std::to_string(i) + "]";
    if (!ports.emplace(u.port, i).second)
      errors.push_back({p + ".port", 0, "port " + std::to_string(u.port) + " already used by lidar.units[" +
                                          std::to_string(ports[u.port]) + "]", "a port of its own per unit"});
    in_addr source{};
    if (!u.source_address.empty() && inet_pton(AF_INET, u.source_address.c_str(), &source) != 1)
      errors.push_back({p + ".source_address", 0, "'" + u.source_address + "'",
                        "the unit's IPv4 address, e.g. 192.168.1.201 (127.0.0.1 for the simulator)"});
    if (!names.insert(u.name).second)
      errors.push_back({p + ".name", 0, "name '" + u.name + "' used twice", "a name of its own per unit"});
    if (!u.elevation_deg.empty() && u.elevation_deg.size() != 16)
      errors.push_back({p + ".elevation_deg", 0, std::to_string(u.elevation_deg.size()) + " values",
                        "16 values (one per laser id) or none"});
  }
  if (c.design.enabled) validate_design(c.design, errors);
  if (c.boom.enabled) {
    const auto& b = c.boom;
    if (!(b.lift_min_deg < b.lift_max_deg))
      errors.push_back({"boom.lift_max_deg", 0, number_text(b.lift_max_deg) + " deg, lift_min_deg " + number_text(b.lift_min_deg) + " deg",
                        "a lift range: lift_max_deg above lift_min_deg"});
    if (!(b.arm_length_m > 0))
      errors.push_back({"boom.arm_length_m", 0, number_text(b.arm_length_m) + " m", "the arm's length, above 0"});
  }
  std::set<int> ids;
  for (size_t i = 0; i < c.survey.targets.size(); ++i)
    if (!ids.insert(c.survey.targets[i].id).second)
      errors.push_back({"survey.targets[" + std::to_string(i) + "].id", 0,
                        "id " + std::to_string(c.survey.targets[i].id) + " used twice", "a unique target id"});
  static const std::set<std::string> levels = {"trace", "debug", "info", "warn", "error", "critical", "off"};
  if (!levels.count(c.logging.level))
    errors.push_back({"logging.level", 0, "'" + c.logging.level + "'",
                      "one of trace, debug, info, warn, error, critical, off"});
  for (const auto* list : {&c.outputs.modbus.readers, &c.outputs.modbus.writers})
    for (size_t i = 0; i < list->size(); ++i) {
      Ipv4Network net;
      std::string why;
      if (!parse_ipv4_network((*list)[i], net, why))
        errors.push_back({std::string("outputs.modbus.") + (list == &c.outputs.modbus.readers ? "readers" : "writers") +
                              "[" + std::to_string(i) + "]",
                          0, "'" + (*list)[i] + "' (" + why + ")",
                          "an IPv4 address (10.0.0.5) or a CIDR network (10.0.1.0/24)"});
    }
  if (c.outputs.modbus.max_clients_per_address > c.outputs.modbus.max_clients)
    errors.push_back({"outputs.modbus.max_clients_per_address", 0,
                      std::to_string(c.outputs.modbus.max_clients_per_address) + ", more than max_clients (" +
                          std::to_string(c.outputs.modbus.max_clients) + ")",
                      "at most outputs.modbus.max_clients"});
  if (c.outputs.modbus.rtu.parity == '?')
    errors.push_back({"outputs.modbus.rtu.parity", 0, "an unknown parity", "N, E or O"});
  if (c.ins.transport == InsTransport::kSerial) {
    const double needed = min_ins_baud(c.ins.protocol, c.ins.expected_rate_hz);
    if (c.ins.baud < needed) {
      const bool nmea = c.ins.protocol == InsProtocol::kNmea;
      std::string next = "921600";
      for (int b : {19200, 38400, 57600, 115200, 230400, 460800, 921600})
        if (b >= needed) {
          next = std::to_string(b);
          break;
        }
      char rate[32];
      std::snprintf(rate, sizeof rate, "%g", c.ins.expected_rate_hz);
      char max_rate[32];
      std::snprintf(max_rate, sizeof max_rate, "%.0f", std::floor(max_ins_rate_hz(c.ins.protocol, c.ins.baud)));
      errors.push_back({"ins.baud", 0,
                        std::to_string(c.ins.baud) + ", which cannot carry " + rate + " Hz of " +
                            (nmea ? "GGA + PASHR (165" : "$GPFPD + $GTIMU (215") +
                            " bytes a sample, 8N1, 15 % of the line kept free)",
                        "at least " + std::to_string(static_cast<long>(std::ceil(needed))) + " baud (" + next +
                            "), or ins.expected_rate_hz at most " + max_rate + " Hz"});
    }
  }
  if (c.perception.min_range_m >= c.perception.max_range_m)
    errors.push_back({"perception.min_range_m", 0, "min_range_m >= max_range_m", "min_range_m < max_range_m"});
  for (int i = 0; i < c.perception.body_mask_count; ++i)
    for (int k = 0; k < 3; ++k)
      if (c.perception.body_mask[static_cast<size_t>(i)].min_m[static_cast<size_t>(k)] >
          c.perception.body_mask[static_cast<size_t>(i)].max_m[static_cast<size_t>(k)]) {
        errors.push_back({"perception.body_mask[" + std::to_string(i) + "]", 0, "min_m above max_m",
                          "min_m <= max_m on every axis"});
        break;
      }
}

std::vector<std::string> endpoint_changes(const Config& running, const Config& next) {
  std::vector<std::string> changes;
  auto text = [&](const std::string& key, const std::string& was, const std::string& now) {
    if (was != now) changes.push_back(key + ": '" + was + "' -> '" + now + "'");
  };
  auto number = [&](const std::string& key, long was, long now) {
    if (was != now) changes.push_back(key + ": " + std::to_string(was) + " -> " + std::to_string(now));
  };
  auto flag = [&](const std::string& key, bool was, bool now) {
    if (was != now) changes.push_back(key + ": " + (was ? "true" : "false") + " -> " + (now ? "true" : "false"));
  };
  const auto &a = running.outputs.modbus, &b = next.outputs.modbus;
  flag("outputs.modbus.enabled", a.enabled, b.enabled);
  text("outputs.modbus.address", a.address, b.address);
  number("outputs.modbus.port", a.port, b.port);
  text("outputs.modbus.rtu.device", a.rtu.device, b.rtu.device);
  flag("outputs.modbus.writes_enabled", a.writes_enabled, b.writes_enabled);
  auto list = [](const std::vector<std::string>& v) {
    std::string out = "[";
    for (const auto& e : v) out.append(out.size() > 1 ? ", " : "").append(e);
    return out + "]";
  };
  text("outputs.modbus.readers", list(a.readers), list(b.readers));
  text("outputs.modbus.writers", list(a.writers), list(b.writers));
  flag("outputs.can.enabled", running.outputs.can.enabled, next.outputs.can.enabled);
  text("outputs.can.interface", running.outputs.can.interface, next.outputs.can.interface);
  text("status.socket_path", running.status.socket_path, next.status.socket_path);
  flag("recording.enabled", running.recording.enabled, next.recording.enabled);
  text("recording.directory", running.recording.directory, next.recording.directory);
  auto transport = [](InsTransport t) { return std::string(t == InsTransport::kSerial ? "serial" : "modbus_tcp"); };
  text("ins.transport", transport(running.ins.transport), transport(next.ins.transport));
  text("ins.device", running.ins.device, next.ins.device);
  text("ins.modbus_tcp.address", running.ins.modbus_tcp.address, next.ins.modbus_tcp.address);
  number("ins.modbus_tcp.port", running.ins.modbus_tcp.port, next.ins.modbus_tcp.port);
  number("lidar.units (count)", static_cast<long>(running.lidar.units.size()), static_cast<long>(next.lidar.units.size()));
  for (size_t i = 0; i < running.lidar.units.size() && i < next.lidar.units.size(); ++i) {
    const std::string p = "lidar.units[" + std::to_string(i) + "]";
    text(p + ".bind_address", running.lidar.units[i].bind_address, next.lidar.units[i].bind_address);
    number(p + ".port", running.lidar.units[i].port, next.lidar.units[i].port);
    text(p + ".source_address", running.lidar.units[i].source_address, next.lidar.units[i].source_address);
    number(p + ".source_port", running.lidar.units[i].source_port, next.lidar.units[i].source_port);
  }
  return changes;
}

}  // namespace rhpos::config
