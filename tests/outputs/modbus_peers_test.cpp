// The Modbus server read and written by real third-party clients: pymodbus (Debian python3-pymodbus)
// and mbpoll (Debian), on a loopback ephemeral port.

#include <poll.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <atomic>
#include <cmath>
#include <sstream>

#include "tests/outputs/modbus_test_support.hpp"

namespace rhpos::modbus {
namespace {

using testing::known_pose;
using testing::run_command;
using testing::RunningServer;

const std::string kPeer = std::string(RHPOS_DEBIAN_PYTHON) + " " + RHPOS_SOURCE_DIR + "/tests/outputs/modbus_peer.py";

YAML::Node peer(const std::string& args) {
  int status = 0;
  const std::string out = run_command(kPeer + " " + args + " 2>&1", status);
  EXPECT_EQ(status, 0) << out;
  try {
    return YAML::Load(out);
  } catch (const std::exception& e) {
    ADD_FAILURE() << "pymodbus peer printed no JSON: " << out;
    return {};
  }
}

void expect_known_pose(const YAML::Node& b, int order_flag) {
  const auto p = known_pose();
  ASSERT_TRUE(b.IsMap());
  EXPECT_EQ(b["x_mm"].as<long>(), 123456);
  EXPECT_EQ(b["y_mm"].as<long>(), -2345678);
  EXPECT_EQ(b["z_mm"].as<long>(), -900);
  EXPECT_EQ(b["yaw_cdeg"].as<int>(), -13525);
  EXPECT_EQ(b["pitch_cdeg"].as<int>(), 150);
  EXPECT_EQ(b["roll_cdeg"].as<int>(), -75);
  EXPECT_EQ(b["vx_mmps"].as<int>(), 12);
  EXPECT_EQ(b["vy_mmps"].as<int>(), -34);
  EXPECT_EQ(b["vz_mmps"].as<int>(), 1);
  EXPECT_EQ(b["std_x_mm"].as<int>(), 11);
  EXPECT_EQ(b["std_y_mm"].as<int>(), 22);
  EXPECT_EQ(b["std_z_mm"].as<int>(), 33);
  EXPECT_EQ(b["status"].as<int>(), 0x07 | (3 << 8));
  EXPECT_EQ(b["fix_age_ms"].as<long>(), 125);
  EXPECT_EQ(b["heartbeat"].as<long>(), 42);
  EXPECT_EQ(b["target_id"].as<int>(), 3);
  // float32 carries about 7 digits: -2345.678 m is good to 0.25 mm.
  EXPECT_NEAR(b["x_m"].as<double>(), p.x_m, 1e-5);
  EXPECT_NEAR(b["y_m"].as<double>(), p.y_m, 3e-4);
  EXPECT_NEAR(b["z_m"].as<double>(), p.z_m, 1e-6);
  EXPECT_NEAR(b["yaw_deg"].as<double>(), p.yaw_deg, 1e-5);
  EXPECT_NEAR(b["pitch_deg"].as<double>(), p.pitch_deg, 1e-6);
  EXPECT_NEAR(b["roll_deg"].as<double>(), p.roll_deg, 1e-6);
  EXPECT_NEAR(b["vx_mps"].as<double>(), p.vx_mps, 1e-7);
  EXPECT_NEAR(b["vy_mps"].as<double>(), p.vy_mps, 1e-7);
  EXPECT_NEAR(b["vz_mps"].as<double>(), p.vz_mps, 1e-7);
  EXPECT_NEAR(b["std_x_m"].as<double>(), p.std_x_m, 1e-7);
  EXPECT_NEAR(b["std_y_m"].as<double>(), p.std_y_m, 1e-7);
  EXPECT_NEAR(b["std_z_m"].as<double>(), p.std_z_m, 1e-7);
  EXPECT_NEAR(b["fix_age_s"].as<double>(), 0.125, 1e-7);
  EXPECT_NEAR(b["test_float"].as<double>(), 123.456, 1e-5);
  EXPECT_EQ(b["test_int32"].as<long>(), 0x01020304);
  EXPECT_EQ(b["map_version"].as<int>(), 1);
  EXPECT_EQ(b["word_order"].as<int>(), order_flag);
}

TEST(ModbusPeers, PymodbusReadsEveryFieldAbcd) {
  RunningServer server;
  const auto out = peer("read " + std::to_string(server.port()) + " 1 abcd");
  ASSERT_FALSE(out["error"]) << out["error"].as<std::string>();
  expect_known_pose(out["holding"], 0);
  expect_known_pose(out["input"], 0);
}

TEST(ModbusPeers, PymodbusReadsEveryFieldCdab) {
  config::Modbus cfg;
  cfg.float_word_order = config::FloatWordOrder::kCdab;
  cfg.unit_id = 17;
  RunningServer server(cfg);
  const auto out = peer("read " + std::to_string(server.port()) + " 17 cdab");
  ASSERT_FALSE(out["error"]);
  expect_known_pose(out["holding"], 1);
  // Decoded with the wrong word order the test register is not 123.456: the check a PLC engineer does.
  const auto wrong = peer("read " + std::to_string(server.port()) + " 17 abcd");
  EXPECT_GT(std::abs(wrong["holding"]["test_float"].as<double>() - 123.456), 1.0);
}

TEST(ModbusPeers, TwentyClientsAtOnceEachGetConsistentPoses) {
  // Every call publishes a new pose whose fields all derive from its sequence number.
  std::atomic<uint64_t> n{0};
  config::Modbus cfg;
  cfg.max_clients_per_address = cfg.max_clients;  // twenty clients, all from this host
  RunningServer server(cfg, [&](fusion::FusedPose& p) {
    p = known_pose();
    p.sequence = ++n;
    p.x_m = static_cast<double>(p.sequence) / 1000.0;
    p.y_m = 2.0 * static_cast<double>(p.sequence) / 1000.0;
    return true;
  });
  const auto out = peer("clients " + std::to_string(server.port()) + " 1 20 25 abcd");
  EXPECT_EQ(out["ok"].as<int>(), 20 * 25) << out["failures"];
  EXPECT_EQ(out["failed"].as<int>(), 0);
  EXPECT_GE(server.server().counters().clients_accepted, 20u);
  EXPECT_EQ(server.server().counters().exceptions, 0u);
}

TEST(ModbusPeers, PymodbusGetsExceptionsForBadRequests) {
  config::Modbus cfg;
  cfg.writes_enabled = true;  // off by default
  RunningServer server(cfg);
  const std::string port = std::to_string(server.port());
  EXPECT_EQ(peer("raw " + port + " 1 3 100 20")["exception"].as<int>(), 2);  // beyond the map
  EXPECT_EQ(peer("raw " + port + " 1 4 190 20")["exception"].as<int>(), 2);  // into the guidance block from outside
  EXPECT_EQ(peer("raw " + port + " 1 4 240 10")["exception"].as<int>(), 2);  // the guidance block ends at 244
  EXPECT_EQ(peer("raw " + port + " 1 4 66 1")["exception"].as<int>(), 2);    // input block ends at 65
  EXPECT_EQ(peer("raw " + port + " 1 3 100 3")["registers"].size(), 3u);     // command block reads
  EXPECT_EQ(peer("raw " + port + " 9 3 0 2")["exception"].as<int>(), 0x0B);  // another unit id
  EXPECT_EQ(peer("raw " + port + " 0 3 64 1")["registers"][0].as<int>(), 1);  // unit 0, pymodbus's default
  EXPECT_EQ(peer("write " + port + " 1 0 5")["exception"].as<int>(), 2);     // pose registers are read only
  EXPECT_EQ(peer("write " + port + " 1 102 5")["exception"].as<int>(), 2);   // command counter is read only
  EXPECT_EQ(peer("write " + port + " 1 100 7")["exception"].as<int>(), 3);   // target 7 is not surveyed
  EXPECT_EQ(peer("write " + port + " 1 101 2")["exception"].as<int>(), 3);   // re-initialise takes 0 or 1
  EXPECT_TRUE(server.commands().empty());
  EXPECT_EQ(server.server().counters().writes_rejected, 4u);
  EXPECT_EQ(server.server().counters().exceptions, 9u);
}

// The guidance block as pymodbus reads it, decoded by the documented map (docs/modbus-registers.csv),
// and boom readings written by pymodbus as a cutting controller writes them.
TEST(ModbusPeers, PymodbusReadsGuidanceAndWritesTheBoom) {
  config::Modbus cfg;
  cfg.writes_enabled = true;
  RunningServer server(cfg, nullptr, true);
  const std::string port = std::to_string(server.port());
  const std::string csv = std::string(RHPOS_SOURCE_DIR) + "/docs/modbus-registers.csv";
  const auto g = testing::known_guidance();
  for (const char* fc : {"3", "4"}) {
    const YAML::Node b = peer("csv " + port + " 1 " + fc + " 200 45 " + csv);
    ASSERT_TRUE(b.IsMap());
    EXPECT_EQ(b.size(), 31u);  // every documented register of the block
    EXPECT_EQ(b["guidance_status"]["raw"].as<int>(), static_cast<int>(g.status));
    EXPECT_EQ(b["boom_age_ms"]["raw"].as<int>(), 80);
    EXPECT_EQ(b["guidance_heartbeat"]["raw"].as<long>(), 42);
    EXPECT_EQ(b["chainage_mm"]["raw"].as<long>(), 2512345);
    EXPECT_EQ(b["lateral_offset_mm"]["raw"].as<long>(), -31);
    EXPECT_EQ(b["vertical_offset_mm"]["raw"].as<long>(), 12);
    EXPECT_EQ(b["heading_deviation_mdeg"]["raw"].as<int>(), 250);
    EXPECT_EQ(b["pitch_deviation_mdeg"]["raw"].as<int>(), -500);
    EXPECT_EQ(b["predicted_lateral_mm"]["raw"].as<long>(), -47);
    EXPECT_EQ(b["std_lateral_mm"]["raw"].as<int>(), 8);
    EXPECT_EQ(b["std_heading_deviation_mdeg"]["raw"].as<int>(), 30);
    EXPECT_EQ(b["head_y_mm"]["raw"].as<long>(), 2350250);
    EXPECT_EQ(b["head_z_mm"]["raw"].as<long>(), -1750);
    EXPECT_EQ(b["head_profile_distance_mm"]["raw"].as<long>(), 21);
    EXPECT_NEAR(b["head_profile_distance_mm"]["value"].as<double>(), 0.021, 1e-12);
    EXPECT_EQ(b["std_head_profile_distance_mm"]["raw"].as<int>(), 15);
  }
  // Slew -12.5 deg (two's complement), lift 20 deg, stroke 0.45 m, in one write of three registers.
  EXPECT_TRUE(peer("write " + port + " 1 110 64286 2000 450")["exception"].IsNull());
  EXPECT_EQ(peer("write " + port + " 1 110 4100 0 0")["exception"].as<int>(), 3);  // beyond the slew limit
  EXPECT_EQ(peer("write " + port + " 1 111 0")["exception"].as<int>(), 2);          // a part of a reading
  // The refused reading is handed on too: the boom is not where the last good reading says.
  const auto c = server.commands();
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c[0].kind, Command::Kind::kBoom);
  EXPECT_EQ(c[1].kind, Command::Kind::kBoomOutOfRange);
  EXPECT_NEAR(c[0].boom.slew_rad, -12.5 * 3.14159265358979323846 / 180, 1e-9);
  EXPECT_NEAR(c[0].boom.stroke_m, 0.45, 1e-12);
  // A reading is not a command: the command count stays.
  EXPECT_EQ(peer("raw " + port + " 1 3 102 1")["registers"][0].as<int>(), 0);
  const auto readback = peer("raw " + port + " 1 3 110 3")["registers"];
  EXPECT_EQ(readback[0].as<int>(), 64286);
  EXPECT_EQ(readback[2].as<int>(), 450);
}

TEST(ModbusPeers, PymodbusWritesCommands) {
  config::Modbus cfg;
  cfg.writes_enabled = true;  // off by default
  RunningServer server(cfg);
  const std::string port = std::to_string(server.port());
  EXPECT_TRUE(peer("write " + port + " 1 100 2")["exception"].IsNull());
  EXPECT_TRUE(peer("write " + port + " 1 101 1")["exception"].IsNull());
  EXPECT_TRUE(peer("write " + port + " 1 100 0 1")["exception"].IsNull());
  const auto regs = peer("raw " + port + " 1 3 100 3")["registers"];
  EXPECT_EQ(regs[0].as<int>(), 0);  // the last selection: automatic
  EXPECT_EQ(regs[1].as<int>(), 0);  // the request register reads 0
  EXPECT_EQ(regs[2].as<int>(), 4);  // four commands accepted
  const auto c = server.commands();
  ASSERT_EQ(c.size(), 4u);
  EXPECT_EQ(c[0].kind, Command::Kind::kSelectTarget);
  EXPECT_EQ(c[0].target_id, 2);
  EXPECT_EQ(c[1].kind, Command::Kind::kReinitialise);
  EXPECT_EQ(c[2].kind, Command::Kind::kSelectTarget);
  EXPECT_EQ(c[2].target_id, 0);
  EXPECT_EQ(c[3].kind, Command::Kind::kReinitialise);
  // Register 103: a disturbed target acknowledged; it reads 0 again, and 2 is refused.
  EXPECT_TRUE(peer("write " + port + " 1 103 1")["exception"].IsNull());
  EXPECT_EQ(peer("write " + port + " 1 103 2")["exception"].as<int>(), 3);
  EXPECT_EQ(peer("raw " + port + " 1 3 103 1")["registers"][0].as<int>(), 0);
  const auto d = server.commands();
  ASSERT_EQ(d.size(), 5u);
  EXPECT_EQ(d[4].kind, Command::Kind::kAcknowledgeTargets);
}

TEST(ModbusPeers, WritesRefusedWhenDisabled) {
  config::Modbus cfg;
  cfg.writes_enabled = false;
  RunningServer server(cfg);
  EXPECT_EQ(peer("write " + std::to_string(server.port()) + " 1 100 2")["exception"].as<int>(), 2);
  EXPECT_TRUE(server.commands().empty());
}

/// mbpoll's "[ref]: value" lines, by reference.
std::map<int, std::string> mbpoll(int port, const std::string& args) {
  int status = 0;
  const std::string out =
      run_command("mbpoll -m tcp -p " + std::to_string(port) + " -0 -1 -o 2 " + args + " 127.0.0.1 2>&1", status);
  EXPECT_EQ(status, 0) << out;
  std::map<int, std::string> values;
  std::istringstream in(out);
  for (std::string l; std::getline(in, l);) {
    // "[60]: \t123.456"
    const size_t open = l.find('['), close = l.find("]:");
    if (open != 0 || close == std::string::npos) continue;
    const std::string ref = l.substr(1, close - 1);
    if (ref.empty() || ref.find_first_not_of("0123456789") != std::string::npos) continue;
    std::istringstream value(l.substr(close + 2));
    std::string v;
    if (value >> v) values[std::stoi(ref)] = v;
  }
  EXPECT_FALSE(values.empty()) << out;
  return values;
}

TEST(ModbusPeers, MbpollReadsIntegersAndFloatsInBothWordOrders) {
  {
    RunningServer server;  // ABCD: mbpoll needs -B (big-endian word order)
    auto ints = mbpoll(server.port(), "-a 1 -t 4:int -B -r 0 -c 3");
    EXPECT_EQ(ints[0], "123456");
    EXPECT_EQ(ints[2], "-2345678");
    EXPECT_EQ(ints[4], "-900");
    auto words = mbpoll(server.port(), "-a 1 -t 3 -r 6 -c 10");  // mbpoll shows 16-bit registers unsigned
    EXPECT_EQ(static_cast<int16_t>(std::stoi(words[6])), -13525);
    EXPECT_EQ(words[7], "150");
    EXPECT_EQ(static_cast<int16_t>(std::stoi(words[8])), -75);
    EXPECT_EQ(words[15], "775");
    auto floats = mbpoll(server.port(), "-a 1 -t 4:float -B -r 32 -c 3");
    EXPECT_NEAR(std::stod(floats[32]), 123.456, 1e-3);
    EXPECT_NEAR(std::stod(floats[34]), -2345.678, 5e-3);  // mbpoll prints 6 significant digits
    auto test = mbpoll(server.port(), "-a 1 -t 4:float -B -r 60 -c 1");
    EXPECT_NEAR(std::stod(test[60]), 123.456, 1e-4);
    auto test_int = mbpoll(server.port(), "-a 1 -t 3:int -B -r 62 -c 1");
    EXPECT_EQ(test_int[62], "16909060");
  }
  {
    config::Modbus cfg;
    cfg.float_word_order = config::FloatWordOrder::kCdab;
    cfg.unit_id = 5;
    RunningServer server(cfg);  // CDAB is mbpoll's default word order
    auto test = mbpoll(server.port(), "-a 5 -t 4:float -r 60 -c 1");
    EXPECT_NEAR(std::stod(test[60]), 123.456, 1e-4);
    auto floats = mbpoll(server.port(), "-a 5 -t 3:float -r 38 -c 3");
    EXPECT_NEAR(std::stod(floats[38]), -135.25, 1e-4);
    EXPECT_NEAR(std::stod(floats[40]), 1.5, 1e-5);
    EXPECT_NEAR(std::stod(floats[42]), -0.75, 1e-5);
    auto heartbeat = mbpoll(server.port(), "-a 5 -t 4:int -r 18 -c 1");
    EXPECT_EQ(heartbeat[18], "42");
  }
}

TEST(ModbusPeers, MbpollWritesATargetSelection) {
  config::Modbus cfg;
  cfg.writes_enabled = true;  // off by default
  RunningServer server(cfg);
  int status = 0;
  const std::string out = run_command(
      "mbpoll -m tcp -p " + std::to_string(server.port()) + " -0 -1 -a 1 -t 4 -r 100 127.0.0.1 3 2>&1", status);
  EXPECT_EQ(status, 0) << out;
  const auto c = server.commands();
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].target_id, 3);
  // A value outside the survey: mbpoll reports the server's exception and fails.
  run_command("mbpoll -m tcp -p " + std::to_string(server.port()) + " -0 -1 -a 1 -t 4 -r 100 127.0.0.1 9 2>&1",
              status);
  EXPECT_NE(status, 0);
  EXPECT_EQ(server.commands().size(), 1u);
}

/// Two pseudo-terminals joined by a relay thread: a null-modem cable between two programs.
class PtyCable {
 public:
  PtyCable() {
    for (int i = 0; i < 2; ++i) {
      char name[256] = {};
      EXPECT_EQ(openpty(&master_[i], &slave_[i], name, nullptr, nullptr), 0);
      termios t{};
      tcgetattr(master_[i], &t);
      cfmakeraw(&t);
      tcsetattr(master_[i], TCSANOW, &t);
      names_[i] = name;
    }
    relay_ = std::thread([this] {
      while (!stop_) {
        pollfd p[2] = {{master_[0], POLLIN, 0}, {master_[1], POLLIN, 0}};
        if (poll(p, 2, 20) <= 0) continue;
        for (int i = 0; i < 2; ++i)
          if (p[i].revents & POLLIN) {
            uint8_t buf[512];
            const ssize_t n = read(master_[i], buf, sizeof buf);
            if (n > 0) [[maybe_unused]] ssize_t w = write(master_[1 - i], buf, static_cast<size_t>(n));
          }
      }
    });
  }
  ~PtyCable() {
    stop_ = true;
    relay_.join();
    for (int i = 0; i < 2; ++i) {
      close(master_[i]);
      close(slave_[i]);
    }
  }
  const std::string& end(int i) const { return names_[i]; }

 private:
  int master_[2] = {-1, -1}, slave_[2] = {-1, -1};
  std::string names_[2];
  std::atomic<bool> stop_{false};
  std::thread relay_;
};

TEST(ModbusPeers, MbpollReadsOverRtu) {
  PtyCable cable;
  config::Modbus cfg;
  cfg.unit_id = 7;
  cfg.rtu.device = cable.end(0);
  cfg.rtu.baud = 19200;
  cfg.writes_enabled = true;  // off by default; a write is part of the test
  RunningServer server(cfg);
  const std::string line = "mbpoll -m rtu -b 19200 -P none -a 7 -0 -1 -o 2 ";
  int status = 0;
  std::string out = run_command(line + "-t 4:float -B -r 60 -c 1 " + cable.end(1) + " 2>&1", status);
  ASSERT_EQ(status, 0) << out;
  EXPECT_NE(out.find("[60]: \t123.456"), std::string::npos) << out;
  out = run_command(line + "-t 3:int -B -r 0 -c 3 " + cable.end(1) + " 2>&1", status);
  ASSERT_EQ(status, 0) << out;
  EXPECT_NE(out.find("[0]: \t123456"), std::string::npos) << out;
  EXPECT_NE(out.find("[2]: \t-2345678"), std::string::npos) << out;
  out = run_command(line + "-t 4 -r 100 " + cable.end(1) + " 1 2>&1", status);
  EXPECT_EQ(status, 0) << out;
  ASSERT_EQ(server.commands().size(), 1u);
  EXPECT_EQ(server.commands()[0].target_id, 1);
  EXPECT_EQ(server.server().counters().malformed, 0u);
}

}  // namespace
}  // namespace rhpos::modbus
