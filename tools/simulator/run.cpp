#include "tools/simulator/run.hpp"

#include "fusion/guidance/guide.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <memory>
#include <time.h>

#include "config/loader.hpp"
#include "config/rig_fragment.hpp"
#include "drivers/ins/ins_log.hpp"
#include "drivers/lidar/pcap.hpp"

#ifndef RHPOS_VERSION
#define RHPOS_VERSION "unknown"
#endif

namespace rhpos::sim {

LidarNoise lidar_noise_from(const ScenarioParams& p) {
  LidarNoise n;
  n.range_noise_m = p.get("range_noise_m");
  n.max_range_m = p.get("max_range_m");
  n.min_range_m = p.get("min_range_m");
  n.dust_dropout = p.get("dust_dropout");
  n.dust_spurious = p.get("dust_spurious");
  n.dust_spurious_max_m = p.get("dust_spurious_max_m");
  n.target_reflectivity = p.get("target_reflectivity");
  n.latency_s = p.get("lidar_latency_s");
  return n;
}

InsErrorParams ins_errors_from(const ScenarioParams& p) {
  InsErrorParams e;
  e.rate_hz = p.get("ins_rate_hz");
  e.accel_bias_mps2 = p.get("ins_accel_bias_mps2");
  e.gm_sigma_mps2 = p.get("ins_gm_sigma_mps2");
  e.gm_time_s = p.get("ins_gm_time_s");
  e.accel_noise_mps2 = p.get("ins_accel_noise_mps2");
  e.attitude_noise_deg = p.get("ins_attitude_noise_deg");
  e.attitude_bias_deg = p.get("ins_attitude_bias_deg");
  e.heading_bias_deg = p.get("ins_heading_bias_deg");
  e.gyro_noise_dps = p.get("ins_gyro_noise_dps");
  e.gyro_bias_dps = p.get("ins_gyro_bias_dps");
  e.align_s = p.get("ins_align_s");
  e.latency_s = p.get("ins_latency_s");
  e.receive_jitter_s = p.get("ins_receive_jitter_s");
  // A random world draws the constant biases themselves (scenario.hpp, make_random_scenario).
  if (p.has("ins_accel_bias_e_mps2")) {
    e.fixed_biases = true;
    e.accel_bias_value_mps2 = {p.get("ins_accel_bias_e_mps2"), p.get("ins_accel_bias_n_mps2"),
                               p.get("ins_accel_bias_u_mps2")};
    e.heading_bias_value_deg = p.get("ins_heading_bias_value_deg");
    e.pitch_bias_value_deg = p.get("ins_pitch_bias_value_deg");
    e.roll_bias_value_deg = p.get("ins_roll_bias_value_deg");
  }
  return e;
}

TruthRow truth_at(const SimulationSetup& setup, double t) {
  const BodyPose pose = setup.trajectory->at(t);
  const auto& r = setup.config.body.reference_point_m;
  const Eigen::Vector3d p = pose.T_T_B * Eigen::Vector3d(r[0], r[1], r[2]);
  return {setup.start_time_s + t, p.x(), p.y(), p.z(), pose.ypr_deg.yaw, pose.ypr_deg.pitch, pose.ypr_deg.roll};
}

namespace {

/// The live outputs: one UDP socket to 127.0.0.1, a pseudo-terminal master, the real-time pacing.
class LiveSink {
 public:
  ~LiveSink() {
    if (sock_ >= 0) ::close(sock_);
    if (master_ >= 0) ::close(master_);
    if (!link_.empty()) std::filesystem::remove(link_);
  }

  bool open(const std::string& pty_link, std::string& error) {
    sock_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (sock_ < 0) {
      error = std::string("cannot open a UDP socket: ") + std::strerror(errno);
      return false;
    }
    master_ = ::posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (master_ < 0 || ::grantpt(master_) != 0 || ::unlockpt(master_) != 0) {
      error = std::string("cannot create a pseudo-terminal: ") + std::strerror(errno);
      return false;
    }
    const char* name = ::ptsname(master_);
    if (!name) {
      error = "cannot name the pseudo-terminal";
      return false;
    }
    path_ = name;
    // Raw line discipline: the sentences arrive byte for byte, CR LF untouched, no echo.
    termios tio{};
    if (::tcgetattr(master_, &tio) == 0) {
      ::cfmakeraw(&tio);
      ::tcsetattr(master_, TCSANOW, &tio);
    }
    if (!pty_link.empty()) {
      std::error_code ec;
      std::filesystem::remove(pty_link, ec);
      std::filesystem::create_symlink(path_, pty_link, ec);
      if (ec) {
        error = "cannot create the symlink " + pty_link + " -> " + path_ + ": " + ec.message();
        return false;
      }
      link_ = pty_link;
    }
    ::clock_gettime(CLOCK_MONOTONIC, &start_);
    return true;
  }

  const std::string& path() const { return path_; }

  void wait_until(double t_s) {
    timespec ts = start_;
    const double whole = std::floor(t_s);
    ts.tv_sec += static_cast<time_t>(whole);
    ts.tv_nsec += static_cast<long>((t_s - whole) * 1e9);
    if (ts.tv_nsec >= 1000000000L) {
      ts.tv_sec += 1;
      ts.tv_nsec -= 1000000000L;
    }
    while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
  }

  bool send_udp(uint16_t port, const uint8_t* data, size_t size) {
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(port);
    to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    return ::sendto(sock_, data, size, 0, reinterpret_cast<const sockaddr*>(&to), sizeof to) ==
           static_cast<ssize_t>(size);
  }

  /// False when the pty could not take the line now (no reader yet, or its buffer is full).
  bool write_line(const std::string& sentence) {
    std::string line = sentence + "\r\n";
    const ssize_t n = ::write(master_, line.data(), line.size());
    return n == static_cast<ssize_t>(line.size());
  }

 private:
  int sock_ = -1;
  int master_ = -1;
  std::string path_, link_;
  timespec start_{};
};

std::string yaml_number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

std::string yaml_quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

bool write_text(const std::filesystem::path& path, const std::string& text, std::string& error) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  out.close();
  if (!out) {
    error = "cannot write " + path.string();
    return false;
  }
  return true;
}

}  // namespace

bool simulate_run(const Scenario& scenario, const SimulationSetup& setup, const RunOptions& options,
                  RunSummary& summary, std::string& error) {
  summary = {};
  summary.duration_s = setup.duration_s;
  const auto& cfg = setup.config;
  const ScenarioParams& p = scenario.params;
  Random rng(options.seed);
  Random lidar_rng = rng.fork(11);
  Random ins_rng = rng.fork(12);

  // Units: each with its own phase and a rate a little off nominal (they are not synchronised).
  const LidarNoise noise = lidar_noise_from(p);
  std::vector<std::unique_ptr<UnitSimulator>> units;
  for (size_t i = 0; i < cfg.lidar.units.size(); ++i) {
    const double phase = lidar_rng.uniform(0, 360);
    const double rate = p.get("rotation_hz") * (1.0 + lidar_rng.normal(2e-4));
    units.push_back(std::make_unique<UnitSimulator>(cfg.lidar.units[i], static_cast<int>(i), setup.true_T_B_L[i],
                                                    setup.world, setup.body, *setup.trajectory, noise,
                                                    lidar_rng.fork(i), phase, rate));
    units.back()->capture = options.capture;
    if (static_cast<int>(p.get("knock_unit")) == static_cast<int>(i)) {
      const Eigen::Matrix3d turn =
          (Eigen::AngleAxisd(p.get("knock_yaw_deg") * fusion::kDegToRad, Eigen::Vector3d::UnitZ()) *
           Eigen::AngleAxisd(p.get("knock_pitch_deg") * fusion::kDegToRad, Eigen::Vector3d::UnitX()))
              .toRotationMatrix();
      Eigen::Isometry3d knocked = setup.true_T_B_L[i];
      knocked.linear() = knocked.linear() * turn;  // about the unit's own origin and axes
      units.back()->knock(p.get("knock_at_s"), knocked);
    }
    for (const char* k : {"a", "b"}) {
      const std::string key = std::string("blind_") + k;
      if (static_cast<int>(p.get(key + "_unit")) == static_cast<int>(i) && p.get(key + "_end_s") > p.get(key + "_start_s"))
        units.back()->target_blind_s.emplace_back(p.get(key + "_start_s"), p.get(key + "_end_s"));
    }
  }
  config::Config ins_truth = cfg;  // the INS as mounted, which may not be as configured
  ins_truth.ins.extrinsics = setup.true_ins;
  InsSimulator ins(ins_truth, setup.tunnel, *setup.trajectory, ins_errors_from(p), ins_rng, setup.start_time_s);

  const bool files = !options.out_dir.empty();
  const std::filesystem::path dir(options.out_dir);
  lidar::PcapWriter pcap;
  std::FILE* ins_log = nullptr;
  if (files) {
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) {
      error = "cannot create the run folder " + dir.string() + ": " + ec.message();
      return false;
    }
    if (!pcap.open((dir / "lidar.pcap").string(), error)) return false;
    ins_log = std::fopen((dir / "ins.log").string().c_str(), "wb");
    if (!ins_log) {
      error = "cannot write " + (dir / "ins.log").string() + ": " + std::strerror(errno);
      return false;
    }
  }
  std::unique_ptr<LiveSink> live;
  if (options.live) {
    live = std::make_unique<LiveSink>();
    if (!live->open(options.pty_link, error)) {
      if (ins_log) std::fclose(ins_log);
      return false;
    }
    summary.pty_path = live->path();
  }

  // The run's configuration first, so a daemon can be started on it while a live run plays; live, the
  // INS device is the pseudo-terminal (through its link when one was asked for).
  if (files) {
    config::Config run_cfg = cfg;
    if (live) run_cfg.ins.device = options.pty_link.empty() ? live->path() : options.pty_link;
    if (!write_text(dir / "config.yaml", config::dump_config(run_cfg), error)) {
      if (ins_log) std::fclose(ins_log);
      return false;
    }
  }

  if (live && options.on_pty_ready) options.on_pty_ready(live->path());

  uint32_t host_ip = 0;
  lidar::parse_ipv4("192.168.1.100", host_ip);
  std::deque<TimedSentence> pending;
  std::vector<TimedSentence> batch;
  uint8_t payload[lidar::kPacketBytes];
  const double end = setup.duration_s;
  double next_progress_s = 0;
  bool ok = true;
  while (ok) {
    size_t next_unit = units.size();
    double t_unit = kNever;
    for (size_t i = 0; i < units.size(); ++i) {
      const double t = units[i]->next_receive_time_s();
      if (t < t_unit) {
        t_unit = t;
        next_unit = i;
      }
    }
    if (t_unit > end) t_unit = kNever;
    if (options.on_progress && t_unit < kNever && t_unit >= next_progress_s) {
      options.on_progress(t_unit, end);
      next_progress_s = t_unit + 0.5;  // half a second of simulated time between calls
    }
    const double t_sample = ins.next_sample_time_s() < end ? ins.next_sample_time_s() : kNever;
    if (pending.empty() && t_sample <= t_unit && t_sample < kNever) {
      batch.clear();
      ins.next(batch);
      for (auto& s : batch) pending.push_back(std::move(s));
      continue;
    }
    const double t_line = pending.empty() ? kNever : pending.front().t_s;
    if (t_line == kNever && t_unit == kNever) break;
    if (t_line <= t_unit) {
      const TimedSentence& s = pending.front();
      if (ins_log) {
        const std::string line = ins::format_ins_log_line(setup.start_time_s + s.t_s, s.sentence);
        ok = std::fputs(line.c_str(), ins_log) >= 0 && std::fputc('\n', ins_log) != EOF;
      }
      if (live) {
        live->wait_until(s.t_s);
        if (!live->write_line(s.sentence)) ++summary.pty_dropped;
      }
      ++summary.ins_sentences;
      pending.pop_front();
    } else {
      UnitSimulator& u = *units[next_unit];
      u.next_packet(payload, setup.start_time_s);
      const uint16_t port = static_cast<uint16_t>(u.unit().port);
      if (files) {
        const uint32_t unit_ip = host_ip + 101 + static_cast<uint32_t>(next_unit);  // 192.168.1.201, ...
        ok = pcap.write_udp(setup.start_time_s + t_unit, unit_ip, host_ip, port, port, payload, lidar::kPacketBytes);
      }
      if (live) {
        live->wait_until(t_unit);
        if (!live->send_udp(port, payload, lidar::kPacketBytes)) ++summary.udp_send_errors;
      }
    }
  }
  if (ins_log && std::fclose(ins_log) != 0) ok = false;
  if (files && !pcap.close()) ok = false;
  if (!ok) {
    error = "writing the run folder " + dir.string() + " failed (disk full?)";
    return false;
  }
  for (const auto& u : units)
    summary.units.push_back({u->unit().name, u->unit().port, u->packets(), u->returns()});
  if (options.on_progress) options.on_progress(end, end);

  if (!files) return true;
  // Truth at 100 Hz (or the INS rate when faster), on the sample instants.
  const double truth_rate = std::max(100.0, p.get("ins_rate_hz"));
  std::string truth = std::string(kTruthHeader) + "\n";
  const auto rows = static_cast<uint64_t>(std::floor(end * truth_rate)) + 1;
  for (uint64_t k = 0; k < rows; ++k) truth += format_truth_row(truth_at(setup, k / truth_rate)) + "\n";
  summary.truth_rows = rows;
  if (!write_text(dir / "truth.csv", truth, error)) return false;

  std::vector<std::string> extra_files;
  if (setup.boom_cycle) {
    // The boom as the machine reports it (what the controller writes to Modbus 110..112), and the
    // guidance truth: the design figures of the true pose and the true boom.
    Random boom_rng = rng.fork(17);
    std::string boom = "t,slew_deg,lift_deg,stroke_m\n";
    char row[512];
    const double dt = 1.0 / setup.boom_rate_hz;
    for (uint64_t k = 0; k * dt <= end; ++k) {
      const double t = k * dt;
      const fusion::guidance::BoomReading r = setup.boom_cycle->at(t);
      // As the controller writes them: 0.01 degree and 1 mm steps, no stroke below 0 (uint16).
      const double slew = std::round(100 * (r.slew_rad * fusion::kRadToDeg + boom_rng.normal(setup.boom_angle_noise_deg))) / 100;
      const double lift = std::round(100 * (r.lift_rad * fusion::kRadToDeg + boom_rng.normal(setup.boom_angle_noise_deg))) / 100;
      const double stroke = std::max(0.0, std::round(1000 * (r.stroke_m + boom_rng.normal(setup.boom_stroke_noise_m))) / 1000);
      std::snprintf(row, sizeof row, "%.6f,%.2f,%.2f,%.3f\n", setup.start_time_s + t, slew, lift, stroke);
      boom += row;
    }
    if (!write_text(dir / "boom.csv", boom, error)) return false;
    const auto guide = fusion::guidance::Guide::build(cfg.design, cfg.boom, fusion::vec3(cfg.body.reference_point_m), 0.0, error);
    if (!guide) return false;
    std::string gt = std::string(kGuidanceTruthHeader) + "\n";
    for (uint64_t k = 0; k < rows; ++k) {
      const double t = k / truth_rate;
      const TruthRow tr = truth_at(setup, t);
      fusion::FusedPose pose;
      pose.t_s = tr.t_s;
      pose.x_m = tr.x_m;
      pose.y_m = tr.y_m;
      pose.z_m = tr.z_m;
      pose.yaw_deg = tr.yaw_deg;
      pose.pitch_deg = tr.pitch_deg;
      pose.roll_deg = tr.roll_deg;
      pose.status = fusion::kStatusFusedValid;
      fusion::guidance::BoomTrack b;
      b.take({setup.boom_cycle->at(t), tr.t_s});
      const fusion::guidance::GuidanceOutput g = guide->evaluate(pose, &b, tr.t_s);
      std::snprintf(row, sizeof row, "%.6f,%.5f,%.5f,%.5f,%.6f,%.6f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f\n", tr.t_s,
                    g.point.chainage_m, g.point.lateral_offset_m, g.point.vertical_offset_m,
                    g.point.heading_deviation_rad * fusion::kRadToDeg, g.point.pitch_deviation_rad * fusion::kRadToDeg,
                    g.head_x_m, g.head_y_m, g.head_z_m, g.head_chainage_m, g.head_lateral_m, g.head_vertical_m,
                    g.head_profile_distance_m);
      gt += row;
    }
    if (!write_text(dir / "guidance-truth.csv", gt, error)) return false;
    extra_files = {"boom.csv", "guidance-truth.csv"};
  }
  // Commissioning: the surveyor's stations (with the survey's noise) and the rig as it was built.
  if (!setup.stations.empty()) {
    Random survey_rng = rng.fork(13);
    const double sp = p.get("survey_position_std_m"), sa = p.get("survey_angle_std_deg");
    std::string csv = "t_start,t_end,x,y,z,yaw_deg,pitch_deg\n";
    for (size_t k = 0; k < setup.stations.size(); ++k) {
      const auto& w = setup.stations[k];
      const TruthRow r = truth_at(setup, 0.5 * (w.t_start_s + w.t_end_s));
      double x = r.x_m + survey_rng.normal(sp), y = r.y_m + survey_rng.normal(sp), z = r.z_m + survey_rng.normal(sp);
      const double yaw = r.yaw_deg + survey_rng.normal(sa), pitch = r.pitch_deg + survey_rng.normal(sa);
      if (static_cast<int>(p.get("survey_blunder_station")) == static_cast<int>(k)) x += p.get("survey_blunder_m");
      char row[256];
      std::snprintf(row, sizeof row, "%.3f,%.3f,%.4f,%.4f,%.4f,%.4f,%.4f\n", setup.start_time_s + w.t_start_s,
                    setup.start_time_s + w.t_end_s, x, y, z, yaw, pitch);
      csv += row;
    }
    if (!write_text(dir / "STATIONS.csv", csv, error)) return false;
    config::RigFragment rig;
    for (size_t i = 0; i < cfg.lidar.units.size(); ++i) rig.units.push_back({cfg.lidar.units[i].name, setup.true_units[i], {}});
    rig.ins_rotation_deg = setup.true_ins.rotation_deg;
    const std::string header =
        "The rig as simulated: each unit's true mounting and the INS's, in the form rhpos calibrate writes.\n"
        "config.yaml holds the nominal mounting the commissioning engineer starts from.";
    if (!write_text(dir / "rig-truth.yaml", config::format_rig_fragment(rig, header), error)) return false;
    extra_files.insert(extra_files.end(), {"STATIONS.csv", "rig-truth.yaml"});
  }

  std::string m;
  m += "# What made this run (formats.md). Re-run it with the same tool, scenario, parameters and seed.\n";
  m += "tool: rhpos simulate\n";
  m += "version: " + std::string(RHPOS_VERSION) + "\n";
  m += "scenario: " + scenario.name + "\n";
  m += "seed: " + std::to_string(options.seed) + "\n";
  m += "rig: " + yaml_quote(options.rig_source) + "\n";
  m += "duration_s: " + yaml_number(setup.duration_s) + "\n";
  m += "start_time_s: " + yaml_number(setup.start_time_s) + "\n";
  m += "parameters:\n";
  for (const auto& q : p.all()) m += "  " + q.key + ": " + yaml_number(q.value) + "   # " + q.doc + "\n";
  m += "run_changes:\n";
  if (setup.notes.empty()) m.back() = ' ', m += "[]\n";
  for (const auto& n : setup.notes) m += "  - " + yaml_quote(n) + "\n";
  m += "units:\n";
  for (const auto& u : summary.units)
    m += "  - {name: " + u.name + ", port: " + std::to_string(u.port) + ", packets: " + std::to_string(u.packets) +
         ", returns: " + std::to_string(u.returns) + "}\n";
  m += "ins_sentences: " + std::to_string(summary.ins_sentences) + "\n";
  m += "truth_rows: " + std::to_string(summary.truth_rows) + "\n";
  // The manifest's list and the summary's are one list: what this function wrote.
  std::vector<std::string> written = {"lidar.pcap", "ins.log", "config.yaml", "truth.csv"};
  written.insert(written.end(), extra_files.begin(), extra_files.end());
  written.push_back("manifest.yaml");
  m += "files: [";
  for (size_t i = 0; i < written.size(); ++i) m += (i ? ", " : "") + written[i];
  m += "]\n";
  if (!write_text(dir / "manifest.yaml", m, error)) return false;
  for (const auto& f : written) summary.files.push_back((dir / f).string());
  return true;
}

}  // namespace rhpos::sim
