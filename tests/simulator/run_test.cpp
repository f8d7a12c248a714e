// A short simulated run end to end: packets decode to the cast points, INS sentences verify, the
// frames chain agrees with truth, the same seed gives the same bytes, tshark reads the capture.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <thread>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "config/loader.hpp"
#include "drivers/ins/gpfpd.hpp"
#include "drivers/ins/ins_log.hpp"
#include "drivers/ins/sentence.hpp"
#include "drivers/lidar/decoder.hpp"
#include "drivers/lidar/pcap.hpp"
#include "fusion/frames.hpp"
#include "tools/simulator/inspect.hpp"
#include "tools/simulator/run.hpp"

namespace rhpos::sim {
namespace {

namespace fs = std::filesystem;

config::Config rig() {
  const auto r = config::load_config_file(std::string(RHPOS_SOURCE_DIR) + "/config/ebz200s-paper-rig.yaml");
  EXPECT_TRUE(r.ok()) << config::format_errors(r.errors, "rig");
  return r.config;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

struct SimRun {
  fs::path dir;
  SimulationSetup setup;
  RunSummary summary;
  std::vector<CastRecord> cast;
};

void simulate(const std::string& scenario, double duration_s, uint64_t seed, const fs::path& dir, SimRun& run,
              bool capture = false, const std::vector<std::string>& sets = {}) {
  Scenario sc;
  std::string error;
  ASSERT_TRUE(make_scenario(scenario, sc, error)) << error;
  ASSERT_TRUE(sc.params.set("duration_s", std::to_string(duration_s), error)) << error;
  for (const auto& s : sets) ASSERT_TRUE(sc.params.set_assignment(s, error)) << error;
  ASSERT_TRUE(build_setup(sc, rig(), seed, run.setup, error)) << error;
  RunOptions opt;
  opt.out_dir = dir.string();
  opt.seed = seed;
  opt.rig_source = "ebz200s-paper-rig.yaml";
  if (capture) opt.capture = &run.cast;
  fs::remove_all(dir);
  ASSERT_TRUE(simulate_run(sc, run.setup, opt, run.summary, error)) << error;
  run.dir = dir;
}

/// This process's temporary folders: named by its pid (parallel runs never meet), all removed
/// when the tests end, passed or failed.
std::string temp_prefix() { return "rhpos_sim_" + std::to_string(::getpid()) + "_"; }
fs::path temp(const std::string& name) { return fs::temp_directory_path() / (temp_prefix() + name); }
class RemoveTemporaryFolders : public ::testing::Environment {
 public:
  void TearDown() override {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(fs::temp_directory_path(), ec))
      if (e.path().filename().string().rfind(temp_prefix(), 0) == 0) fs::remove_all(e.path(), ec);
  }
};
[[maybe_unused]] ::testing::Environment* const kRemoveTemporaryFolders =
    ::testing::AddGlobalTestEnvironment(new RemoveTemporaryFolders);

TEST(SimulatedRun, WritesTheRecordedRunFolder) {
  SimRun run;
  simulate("s-curve", 1.0, 5, temp("folder"), run);
  for (const char* f : {"lidar.pcap", "ins.log", "config.yaml", "truth.csv", "manifest.yaml"})
    EXPECT_TRUE(fs::exists(run.dir / f)) << f;
  // config.yaml is a complete, valid daemon configuration.
  const auto cfg = config::load_config_file((run.dir / "config.yaml").string());
  EXPECT_TRUE(cfg.ok()) << config::format_errors(cfg.errors, "config.yaml");
  EXPECT_EQ(cfg.config.lidar.units.size(), 3u);
  // truth at 100 Hz.
  TruthTrack truth;
  std::string error;
  ASSERT_TRUE(truth.load((run.dir / "truth.csv").string(), error)) << error;
  EXPECT_EQ(truth.rows().size(), 101u);
  EXPECT_NEAR(truth.rows()[1].t_s - truth.rows()[0].t_s, 0.01, 1e-6);
  const std::string manifest = slurp(run.dir / "manifest.yaml");
  EXPECT_NE(manifest.find("scenario: s-curve"), std::string::npos);
  EXPECT_NE(manifest.find("seed: 5"), std::string::npos);
}

TEST(SimulatedRun, PacketsDecodeToTheCastPoints) {
  SimRun run;
  simulate("static-grid", 0.5, 9, temp("decode"), run, true);
  const auto& cfg = run.setup.config;
  std::map<int, std::vector<const CastRecord*>> cast_by_unit;
  for (const auto& r : run.cast)
    if (r.range_m > 0) cast_by_unit[r.unit].push_back(&r);
  std::vector<std::unique_ptr<lidar::UnitDecoder>> dec;
  std::map<int, int> unit_of_port;
  for (size_t i = 0; i < cfg.lidar.units.size(); ++i) {
    dec.push_back(std::make_unique<lidar::UnitDecoder>(cfg.lidar.units[i], static_cast<int>(i)));
    unit_of_port[cfg.lidar.units[i].port] = static_cast<int>(i);
  }
  std::map<int, std::vector<perception::LidarPoint>> decoded;
  auto sink = [&](perception::Revolution& rev) {
    auto& v = decoded[rev.unit];
    v.insert(v.end(), rev.points.begin(), rev.points.end());
  };
  lidar::PcapReader reader;
  std::string error;
  ASSERT_TRUE(reader.open((run.dir / "lidar.pcap").string(), error)) << error;
  lidar::PcapDatagram dg;
  while (reader.next(dg)) dec[unit_of_port.at(dg.dst_port)]->push(dg.payload, dg.t_s, sink);
  for (auto& d : dec) d->flush(sink);
  ASSERT_EQ(decoded.size(), 3u);
  for (auto& [unit, points] : decoded) {
    const auto& cast = cast_by_unit[unit];
    ASSERT_EQ(points.size(), cast.size()) << "unit " << unit;
    double worst_range = 0, worst_xyz = 0, worst_t = 0;
    for (size_t k = 0; k < points.size(); ++k) {
      const auto& p = points[k];
      const CastRecord& c = *cast[k];
      ASSERT_EQ(p.ring, c.laser);
      worst_range = std::max(worst_range, std::abs(p.range_m - c.range_m));
      const auto q = lidar::unit_frame_point(c.range_m, c.elevation_deg, c.azimuth_deg);
      // Block azimuths are whole 0.01 degree: the interpolated record azimuth is within about that.
      const double allowed = 0.0011 + c.range_m * 0.012 * fusion::kDegToRad;
      worst_xyz = std::max(worst_xyz, (Eigen::Vector3d(p.x_m, p.y_m, p.z_m) - Eigen::Vector3d(q.x_m, q.y_m, q.z_m)).norm() / allowed);
      worst_t = std::max(worst_t, std::abs(p.t_s - (run.setup.start_time_s + c.t_s)));
    }
    // Ranges are quantised to 2 mm; floats keep about 1e-7 relative.
    EXPECT_LE(worst_range, 0.001 + 1e-5) << "unit " << unit;
    EXPECT_LE(worst_xyz, 1.0) << "unit " << unit;
    // Point times within the receive latency of the firing times.
    EXPECT_LE(worst_t, 0.001) << "unit " << unit;
  }
}

TEST(SimulatedRun, EveryInsSentenceVerifies) {
  for (const char* protocol : {"gpfpd", "nmea"}) {
    SimRun run;
    Scenario sc;
    std::string error;
    ASSERT_TRUE(make_scenario("ins-static", sc, error));
    ASSERT_TRUE(sc.params.set("duration_s", "1", error));
    config::Config r = rig();
    r.ins.protocol = std::string(protocol) == "nmea" ? config::InsProtocol::kNmea : config::InsProtocol::kGpfpd;
    ASSERT_TRUE(build_setup(sc, r, 2, run.setup, error)) << error;
    RunOptions opt;
    opt.out_dir = temp(std::string("ins_") + protocol).string();
    ASSERT_TRUE(simulate_run(sc, run.setup, opt, run.summary, error)) << error;
    std::ifstream in(fs::path(opt.out_dir) / "ins.log");
    std::string line;
    std::map<std::string, int> count;
    double last_t = 0;
    while (std::getline(in, line)) {
      const auto l = ins::parse_ins_log_line(line, &error);
      ASSERT_TRUE(l) << error << ": " << line;
      EXPECT_GE(l->t_s, last_t);
      last_t = l->t_s;
      ins::Fields f;
      ASSERT_EQ(ins::open_sentence(l->sentence, f, error), ins::EnvelopeStatus::kOk) << error << ": " << line;
      ++count[std::string(f.address())];
      if (f.address() == "GPFPD") {
        fusion::InsSample s;
        int week = 0;
        EXPECT_EQ(ins::parse_gpfpd(f, {}, s, week, error), ins::ParseStatus::kOk) << error;
      }
    }
    if (std::string(protocol) == "gpfpd") {
      EXPECT_EQ(count["GPFPD"], 100);
      EXPECT_EQ(count["GTIMU"], 100);
    } else {
      EXPECT_EQ(count["GPGGA"], 100);
      EXPECT_EQ(count["PASHR"], 100);
    }
    fs::remove_all(opt.out_dir);
  }
}

TEST(SimulatedRun, FramesChainAgreesWithTruth) {
  // The world is placed in T with the first target at the origin: the LiDAR fix chain of frames.md
  // (c_B -> p_T(B) = -R_T_B c_B) and the INS chain give the body origin that truth.csv implies.
  SimRun run;
  simulate("s-curve", 0.2, 1, temp("chain"), run, false,
           {"ins_accel_bias_mps2=0", "ins_gm_sigma_mps2=0", "ins_accel_noise_mps2=0", "ins_attitude_noise_deg=0",
            "ins_attitude_bias_deg=0", "ins_heading_bias_deg=0"});
  const auto& cfg = run.setup.config;
  const Eigen::Vector3d ref_B(cfg.body.reference_point_m[0], cfg.body.reference_point_m[1], cfg.body.reference_point_m[2]);
  const auto truth = truth_at(run.setup, 0.1);
  const Eigen::Isometry3d T_T_B = T_T_B_from_truth(truth, ref_B);
  const Eigen::Vector3d c_B = T_T_B.inverse() * Eigen::Vector3d::Zero();
  EXPECT_LT((fusion::lidar_fix_p_T_B(T_T_B.linear(), c_B) - T_T_B.translation()).norm(), 1e-9);
  // The target is where the rig expects it: about 1.2 m above the units and behind them.
  const Eigen::Vector3d c_L = (T_T_B * run.setup.true_T_B_L[1]).inverse() * Eigen::Vector3d::Zero();
  EXPECT_GT(c_L.y(), 2.0);
  // INS: the sentence's position through eqs. 10-14 lands on the true body origin.
  std::ifstream in(run.dir / "ins.log");
  std::string line, error;
  int checked = 0;
  while (std::getline(in, line)) {
    const auto l = ins::parse_ins_log_line(line, &error);
    ASSERT_TRUE(l);
    ins::Fields f;
    ASSERT_EQ(ins::open_sentence(l->sentence, f, error), ins::EnvelopeStatus::kOk);
    if (f.address() != "GPFPD") continue;
    fusion::InsSample s;
    int week = 0;
    ASSERT_EQ(ins::parse_gpfpd(f, {}, s, week, error), ins::ParseStatus::kOk);
    double sow0 = 0;
    int week0 = 0;
    gps_time_from_unix(run.setup.start_time_s, week0, sow0);
    const double t = s.gps_time_s - sow0;
    const auto tr = truth_at(run.setup, t);
    const Eigen::Isometry3d T = T_T_B_from_truth(tr, ref_B);
    const Eigen::Matrix3d R_T_B = fusion::R_T_B_from_ins(run.setup.tunnel, s.heading_deg, s.pitch_deg, s.roll_deg,
                                                         Eigen::Matrix3d::Identity());
    const auto& lever = cfg.ins.extrinsics.position_m;
    const Eigen::Vector3d p = fusion::ins_p_T_B(run.setup.tunnel, s.latitude_deg, s.longitude_deg, s.altitude_m,
                                                R_T_B, Eigen::Vector3d(lever[0], lever[1], lever[2]));
    // 7 decimals of a degree are about 1 cm; altitude has 2 decimals; attitude 0.001 degree.
    EXPECT_LT((p - T.translation()).norm(), 0.02) << line;
    const fusion::YprDeg ypr = fusion::ypr_from_rotation(R_T_B.transpose());
    EXPECT_NEAR(ypr.yaw, tr.yaw_deg, 0.003);
    EXPECT_NEAR(ypr.pitch, tr.pitch_deg, 0.003);
    EXPECT_NEAR(ypr.roll, tr.roll_deg, 0.003);
    ++checked;
  }
  EXPECT_EQ(checked, 20);
}

TEST(SimulatedRun, InsPositionErrorReachesTensOfCentimetres) {
  Scenario sc;
  std::string error;
  ASSERT_TRUE(make_scenario("ins-static", sc, error));
  std::vector<double> err_60s;
  for (uint64_t seed = 1; seed <= 9; ++seed) {
    SimulationSetup setup;
    ASSERT_TRUE(build_setup(sc, rig(), seed, setup, error)) << error;
    InsSimulator ins(setup.config, setup.tunnel, *setup.trajectory, ins_errors_from(sc.params), Random(seed), 0);
    std::vector<TimedSentence> out;
    while (ins.next_sample_time_s() <= 60.0) {
      out.clear();
      ins.next(out);
    }
    err_60s.push_back(ins.position_error_N_m().norm());
  }
  std::sort(err_60s.begin(), err_60s.end());
  std::printf("INS position error after 60 s over 9 seeds: min %.3f m, median %.3f m, max %.3f m\n", err_60s.front(),
              err_60s[4], err_60s.back());
  // The paper's INS-only error is below 70 cm over its static tests.
  EXPECT_GT(err_60s[4], 0.05);
  EXPECT_LT(err_60s[4], 1.0);
}

TEST(SimulatedRun, SameSeedSameBytes) {
  SimRun a, b, c;
  simulate("cutting", 1.0, 42, temp("det_a"), a);
  simulate("cutting", 1.0, 42, temp("det_b"), b);
  simulate("cutting", 1.0, 43, temp("det_c"), c);
  for (const char* f : {"lidar.pcap", "ins.log", "config.yaml", "truth.csv", "manifest.yaml"})
    EXPECT_TRUE(slurp(a.dir / f) == slurp(b.dir / f)) << f << " differs between two runs with one seed";
  EXPECT_FALSE(slurp(a.dir / "lidar.pcap") == slurp(c.dir / "lidar.pcap"));
  EXPECT_FALSE(slurp(a.dir / "ins.log") == slurp(c.dir / "ins.log"));
  for (auto* r : {&a, &b, &c}) fs::remove_all(r->dir);
}

TEST(SimulatedRun, TsharkCountsThePacketsPerPort) {
  if (std::system("command -v tshark >/dev/null 2>&1") != 0) GTEST_SKIP() << "tshark not installed (tools/install-deps)";
  SimRun run;
  simulate("target-handover", 1.0, 3, temp("tshark"), run);
  const std::string cmd = "tshark -r " + (run.dir / "lidar.pcap").string() + " -T fields -e udp.dstport 2>/dev/null";
  std::FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::map<int, uint64_t> per_port;
  char buf[64];
  while (std::fgets(buf, sizeof buf, p)) ++per_port[std::atoi(buf)];
  ASSERT_EQ(pclose(p), 0);
  ASSERT_EQ(per_port.size(), 3u);
  for (const auto& u : run.summary.units) {
    EXPECT_EQ(per_port[u.port], u.packets) << u.name;
    EXPECT_NEAR(static_cast<double>(u.packets), 1.0 / (24 * 51e-6), 2.0) << u.name;  // gu16: 1224 us a packet
  }
  // The hand-over run surveys a second target.
  EXPECT_EQ(run.setup.config.survey.targets.size(), 2u);
  fs::remove_all(run.dir);
}

TEST(SimulatedRun, InspectSeesTheTargetAsTheClosedFormSays) {
  SimRun run;
  simulate("static-grid", 2.0, 4, temp("inspect"), run);
  InspectResult r;
  std::string error;
  ASSERT_TRUE(inspect_run(run.dir.string(), r, error)) << error;
  ASSERT_EQ(r.units.size(), 3u);
  double rings = 0, rings_cf = 0;
  int n = 0;
  for (const auto& u : r.units) {
    EXPECT_GE(u.revolutions, 19u);
    EXPECT_GT(u.points, 100000u);
  }
  for (const auto& t : r.targets) {
    rings += t.rings;
    rings_cf += t.expected_rings;
    ++n;
  }
  ASSERT_GT(n, 50);
  EXPECT_NEAR(rings / n, rings_cf / n, 0.35);
  EXPECT_GT(rings_cf / n, 1.0);
  ASSERT_TRUE(write_inspect_plot(r, (run.dir / "inspect.png").string(), error)) << error;
  EXPECT_GT(fs::file_size(run.dir / "inspect.png"), 1000u);
  fs::remove_all(run.dir);
}

TEST(SimulatedRun, LivePlaysToUdpAndThePseudoTerminal) {
  config::Config r = rig();
  // Ports of their own, so other tests listening on the rig's ports are not disturbed.
  std::vector<int> socks;
  for (size_t i = 0; i < r.lidar.units.size(); ++i) {
    const int s = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK, 0);
    ASSERT_GE(s, 0);
    // Room for the whole half second, so a descheduled reader loses nothing.
    const int bytes = 4 << 20;
    if (::setsockopt(s, SOL_SOCKET, SO_RCVBUFFORCE, &bytes, sizeof bytes) != 0)
      ::setsockopt(s, SOL_SOCKET, SO_RCVBUF, &bytes, sizeof bytes);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = 0;
    ASSERT_EQ(::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    socklen_t len = sizeof a;
    ASSERT_EQ(::getsockname(s, reinterpret_cast<sockaddr*>(&a), &len), 0);
    r.lidar.units[i].port = ntohs(a.sin_port);
    socks.push_back(s);
  }
  Scenario sc;
  std::string error;
  ASSERT_TRUE(make_scenario("s-curve", sc, error));
  ASSERT_TRUE(sc.params.set("duration_s", "0.5", error));
  SimulationSetup setup;
  ASSERT_TRUE(build_setup(sc, r, 1, setup, error)) << error;
  const fs::path link = temp("live_pty");
  RunOptions opt;
  opt.live = true;
  opt.pty_link = link.string();
  std::atomic<bool> done{false};
  std::string received;
  std::vector<uint64_t> datagrams(socks.size(), 0);
  std::thread reader;
  opt.on_pty_ready = [&](const std::string& path) {
    EXPECT_EQ(fs::read_symlink(link).string(), path);
    const int fd = ::open(path.c_str(), O_RDONLY | O_NOCTTY | O_NONBLOCK);
    ASSERT_GE(fd, 0);
    reader = std::thread([&, fd] {
      char buf[4096];
      while (true) {
        std::vector<pollfd> p{{fd, POLLIN, 0}};
        for (int s : socks) p.push_back({s, POLLIN, 0});
        const bool finishing = done.load();
        ::poll(p.data(), p.size(), 50);
        ssize_t n;
        while ((n = ::read(fd, buf, sizeof buf)) > 0) received.append(buf, n);
        for (size_t i = 0; i < socks.size(); ++i)
          while (::recv(socks[i], buf, sizeof buf, 0) > 0) ++datagrams[i];
        if (finishing) break;
      }
      ::close(fd);
    });
  };
  SimRun run;
  ASSERT_TRUE(simulate_run(sc, setup, opt, run.summary, error)) << error;
  done = true;
  if (reader.joinable()) reader.join();
  for (int s : socks) ::close(s);
  EXPECT_FALSE(fs::exists(link));  // removed when the run ends
  for (size_t i = 0; i < socks.size(); ++i) {
    EXPECT_GE(datagrams[i], run.summary.units[i].packets * 98 / 100) << "unit " << i;
    EXPECT_LE(datagrams[i], run.summary.units[i].packets) << "unit " << i;
    EXPECT_GT(datagrams[i], 350u);
  }
  // The sentences arrive whole, CR LF terminated, and verify.
  size_t lines = 0, pos = 0;
  while (true) {
    const size_t end = received.find("\r\n", pos);
    if (end == std::string::npos) break;
    ins::Fields f;
    EXPECT_EQ(ins::open_sentence(std::string_view(received).substr(pos, end - pos), f, error), ins::EnvelopeStatus::kOk)
        << error;
    ++lines;
    pos = end + 2;
  }
  EXPECT_EQ(lines, run.summary.ins_sentences);
  EXPECT_EQ(lines, 100u);
}

}  // namespace
}  // namespace rhpos::sim
