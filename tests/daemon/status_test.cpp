#include <gtest/gtest.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <vector>
#include <thread>

#include "daemon/health.hpp"
#include "daemon/heartbeat.hpp"
#include "daemon/notify.hpp"
#include "daemon/status_socket.hpp"
#include "config/json.hpp"
#include "config/schema.hpp"

namespace rhpos::daemon {
namespace {

Health sample_health() {
  Health h;
  h.rates_measured = true;
  h.units = {{"left", 754.2, 7542, 3, 100, 0, false, 0, "", 0, false, false},
             {"centre", 0, 0, 0, 0, 0, true, 0, "", 0, false, false}};
  h.ins_rate_hz = 100.04;
  h.ins_errors = 2;
  h.fix_rate_hz = 9.9;
  h.fixes = 99;
  h.last_fix_age_s = 0.042;
  h.poses = 1000;
  h.pose.status = fusion::kStatusFusedValid | fusion::kStatusLidarFixFresh | fusion::kStatusInsOk;
  h.pose.x_m = 0.125;
  h.modbus_enabled = true;
  h.modbus_requests = 12;
  h.modbus_clients = 1;
  h.can_enabled = false;
  return h;
}

TEST(Health, TheLineNamesEveryUnitAndTheFilterMode) {
  const std::string line = format_health_line(sample_health());
  EXPECT_NE(line.find("left 754 pkt/s 3 err"), std::string::npos) << line;
  EXPECT_NE(line.find("centre 0 pkt/s 0 err QUIET"), std::string::npos) << line;
  EXPECT_NE(line.find("INS 100.0 Hz 2 err"), std::string::npos) << line;
  EXPECT_NE(line.find("fixes 9.9/s, last 0.04 s ago"), std::string::npos) << line;
  EXPECT_NE(line.find("filter fused"), std::string::npos) << line;
  EXPECT_NE(line.find("modbus 12 req 1 cli"), std::string::npos) << line;
  EXPECT_NE(line.find("can off"), std::string::npos) << line;
  EXPECT_EQ(line.find('\n'), std::string::npos);
}

TEST(Health, RatesBeforeTheFirstIntervalAreUnknownNotZero) {
  Health h = sample_health();
  h.rates_measured = false;
  const std::string line = format_health_line(h);
  EXPECT_NE(line.find("left -- pkt/s 3 err"), std::string::npos) << line;
  EXPECT_NE(line.find("INS -- Hz 2 err"), std::string::npos) << line;
  EXPECT_NE(line.find("fixes --/s"), std::string::npos) << line;
  const json::Value j = json::Value::parse(format_health_json(h));
  EXPECT_TRUE(j["ins"]["rate_hz"].is_null());
  EXPECT_TRUE(j["fixes"]["rate_hz"].is_null());
  EXPECT_TRUE(j["units"][0]["packets_per_s"].is_null());
  h.rates_measured = true;
  const json::Value k = json::Value::parse(format_health_json(h));
  EXPECT_DOUBLE_EQ(k["ins"]["rate_hz"].get<double>(), 100.04);
}

TEST(Health, TheSphereAndEachUnitsShareOfTheNewestFixAreShown) {
  Health h = sample_health();
  json::Value j = json::Value::parse(format_health_json(h));
  // No fix yet: nothing measured, shown as null, not as zeros.
  EXPECT_TRUE(j["fixes"]["sphere"]["free_radius_m"].is_null());
  EXPECT_TRUE(j["fixes"]["sphere"]["share_with_fix"].is_null());
  EXPECT_TRUE(j["units"][0]["rig"]["fix_rings"].is_null());
  h.sphere = {true, 0.15, 0.162, 0.008, 200, 150};
  h.units[0].fix_rings = 3;
  h.units[0].fix_points = 71;
  h.units[1].moved = true;
  j = json::Value::parse(format_health_json(h));
  EXPECT_DOUBLE_EQ(j["fixes"]["sphere"]["radius_m"].get<double>(), 0.15);
  EXPECT_DOUBLE_EQ(j["fixes"]["sphere"]["free_radius_m"].get<double>(), 0.162);
  EXPECT_DOUBLE_EQ(j["fixes"]["sphere"]["free_radius_sigma_m"].get<double>(), 0.008);
  EXPECT_DOUBLE_EQ(j["fixes"]["sphere"]["share_with_fix"].get<double>(), 0.75);
  EXPECT_EQ(j["units"][0]["rig"]["fix_rings"].get<int>(), 3);
  EXPECT_EQ(j["units"][0]["rig"]["fix_points"].get<int>(), 71);
  EXPECT_TRUE(j["units"][1]["rig"]["moved"].get<bool>());
  EXPECT_NE(format_health_line(h).find("centre 0 pkt/s 0 err QUIET MOVED"), std::string::npos) << format_health_line(h);
}

TEST(Health, FilterModeFollowsTheStatusBits) {
  EXPECT_EQ(filter_mode_name(0, 0), "no pose");
  EXPECT_EQ(filter_mode_name(fusion::kStatusInitialising, 1), "initialising");
  EXPECT_EQ(filter_mode_name(fusion::kStatusDeadReckoning | fusion::kStatusDegraded, 1), "dead-reckoning");
  EXPECT_EQ(filter_mode_name(fusion::kStatusLidarOnly, 1), "lidar-only");
  EXPECT_EQ(filter_mode_name(fusion::kStatusFusedValid | fusion::kStatusDegraded, 1), "fused-degraded");
}

TEST(Health, JsonCarriesTheCounters) {
  auto h = sample_health();
  h.units[0].name = "a\"b";
  h.fixes_rejected = 5;
  h.fixes_rejected_motion = 3;
  h.fixes_rejected_uninformative = 2;
  h.poses_aged = 7;
  const std::string j = format_health_json(h);
  EXPECT_EQ(j.front(), '{');
  EXPECT_EQ(j.back(), '}');
  EXPECT_NE(j.find("\"name\":\"a\\\"b\""), std::string::npos) << j;
  EXPECT_NE(j.find("\"packets\":7542"), std::string::npos) << j;
  EXPECT_NE(j.find("\"filter_mode\":\"fused\""), std::string::npos) << j;
  EXPECT_NE(j.find("\"last_fix_age_s\":0.042"), std::string::npos) << j;
  EXPECT_NE(j.find("\"foreign_packets\":0,\"last_foreign_sender\":null"), std::string::npos) << j;
  EXPECT_NE(j.find("\"rejected\":5,\"rejected_motion\":3,\"rejected_uninformative\":2"), std::string::npos) << j;
  EXPECT_NE(j.find("\"count\":1000,\"aged\":7"), std::string::npos) << j;
}

TEST(Health, ForeignSendersAndSenderConflictsAreShown) {
  auto h = sample_health();
  h.units[1].foreign_packets = 57;
  h.units[1].last_foreign_sender = "127.0.0.2:40000";
  h.units[1].sender_conflicts = 2;
  h.units[1].sender_conflict = true;
  h.units[0].profile_mismatch = true;
  const std::string j = format_health_json(h);
  EXPECT_NE(j.find("\"foreign_packets\":57,\"last_foreign_sender\":\"127.0.0.2:40000\",\"sender_conflicts\":2,"
                   "\"sender_conflict\":true,\"profile_mismatch\":false"),
            std::string::npos)
      << j;
  EXPECT_NE(j.find("\"profile_mismatch\":true"), std::string::npos) << j;
  const std::string line = format_health_line(h);
  EXPECT_NE(line.find("centre 0 pkt/s 0 err QUIET 57 foreign (last 127.0.0.2:40000) SENDER CONFLICT"),
            std::string::npos)
      << line;
  EXPECT_NE(line.find("left 754 pkt/s 3 err PROFILE MISMATCH"), std::string::npos) << line;
}

TEST(Health, ReloadOutcomesAreReported) {
  auto h = sample_health();
  EXPECT_EQ(format_health_line(h).find("reloads"), std::string::npos) << "nothing to say before the first reload";
  h.reloads_accepted = 1;
  h.reloads_refused = 2;
  h.last_reload = "refused: outputs.modbus.port: 502 -> 1502";
  EXPECT_NE(format_health_line(h).find(" | reloads 1 ok 2 refused"), std::string::npos) << format_health_line(h);
  const std::string j = format_health_json(h);
  EXPECT_NE(j.find("\"reload\":{\"accepted\":1,\"refused\":2,\"last\":\"refused: outputs.modbus.port: 502 -> 1502\"}"),
            std::string::npos) << j;
}

TEST(StatusSocket, AnswersTextAndJsonAndReplacesAStaleSocket) {
  const std::string path = testing::TempDir() + "rhpos-status-test.sock";
  { StatusSocket stale(path); }  // leaves nothing behind
  struct stat st{};
  EXPECT_NE(lstat(path.c_str(), &st), 0);
  // A stale socket file from a crashed run:
  {
    const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::snprintf(a.sun_path, sizeof(a.sun_path), "%s", path.c_str());
    ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
    close(fd);
  }
  StatusSocket server(path);
  ASSERT_GE(server.fd(), 0) << server.error();
  server.publish("the line", "{\"a\":1}");
  std::string reply, error;
  ASSERT_TRUE(query_status(path, "text", reply, error)) << error;
  EXPECT_EQ(reply, "the line");
  ASSERT_TRUE(query_status(path, "json", reply, error)) << error;
  EXPECT_EQ(reply, "{\"a\":1}");
  // Any local user may read the health, whatever the umask.
  ASSERT_EQ(lstat(path.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  EXPECT_EQ(st.st_mode & 0777, 0666u);
  EXPECT_EQ(server.counters().served, 2u);
}

/// A client connected to `path` that has sent `bytes` and nothing more.
int trickling_client(const std::string& path, const std::string& bytes) {
  const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::snprintf(a.sun_path, sizeof(a.sun_path), "%s", path.c_str());
  EXPECT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
  if (!bytes.empty()) {
    EXPECT_EQ(send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL), static_cast<ssize_t>(bytes.size()));
  }
  return fd;
}

TEST(StatusSocket, SlowClientsNeitherDelayOthersNorOutliveTheirDeadline) {
  const std::string path = testing::TempDir() + "rhpos-status-slow.sock";
  StatusSocket server(path);
  ASSERT_GE(server.fd(), 0) << server.error();
  server.publish("the line", "{}");
  std::vector<int> slow;
  for (int i = 0; i < 4; ++i) slow.push_back(trickling_client(path, "js"));
  std::string reply, error;
  for (int i = 0; i < 5; ++i) {
    ASSERT_TRUE(query_status(path, "text", reply, error)) << error;
    EXPECT_EQ(reply, "the line");
  }
  // Each slow client is answered and closed at its deadline, however it trickles.
  for (int fd : slow) {
    char buf[64];
    pollfd p{fd, POLLIN, 0};
    ASSERT_EQ(poll(&p, 1, 10'000), 1);
    const ssize_t n = recv(fd, buf, sizeof buf, 0);
    EXPECT_EQ(std::string(buf, n > 0 ? static_cast<size_t>(n) : 0), "the line\n");
    close(fd);
  }
  EXPECT_EQ(server.counters().timed_out, 4u);
}

TEST(StatusSocket, ClientsBeyondTheLimitAreClosedAndTheDestructorDoesNotWaitForAny) {
  const std::string path = testing::TempDir() + "rhpos-status-many.sock";
  auto server = std::make_unique<StatusSocket>(path);
  ASSERT_GE(server->fd(), 0) << server->error();
  std::vector<int> held;
  for (int i = 0; i < kMaxStatusClients + 4; ++i) held.push_back(trickling_client(path, ""));
  for (int i = 0; i < 200 && server->counters().refused < 4; ++i) usleep(10'000);
  EXPECT_EQ(server->counters().refused, 4u);
  server.reset();  // with kMaxStatusClients clients mid-request
  for (int fd : held) close(fd);
  struct stat st{};
  EXPECT_NE(lstat(path.c_str(), &st), 0);
}

TEST(StatusSocket, ANameThatIsNotASocketIsNeverReplacedNorFollowed) {
  const std::string target = testing::TempDir() + "rhpos-status-target";
  const std::string path = testing::TempDir() + "rhpos-status-link.sock";
  unlink(path.c_str());
  { std::ofstream(target) << "not yours"; }
  chmod(target.c_str(), 0600);
  ASSERT_EQ(symlink(target.c_str(), path.c_str()), 0);
  StatusSocket server(path);
  EXPECT_LT(server.fd(), 0);
  EXPECT_NE(server.error().find("something other than a socket"), std::string::npos) << server.error();
  struct stat st{};
  ASSERT_EQ(stat(target.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);  // the file the link points to is untouched
  ASSERT_EQ(lstat(path.c_str(), &st), 0);
  EXPECT_TRUE(S_ISLNK(st.st_mode));
  unlink(path.c_str());
  unlink(target.c_str());
}

TEST(StatusSocket, EveryPathTheConfigurationAcceptsCanBeBound) {
  // The longest folder --check accepts, and the longest name in it: the private folder the socket is
  // bound in first still fits sun_path.
  std::string folder = testing::TempDir() + "rhpos-long-";
  const size_t longest_folder = config::kMaxSocketPathBytes - config::kStatusSocketPrivateDir.size() - 3;
  ASSERT_LT(folder.size(), longest_folder);
  folder += std::string(longest_folder - folder.size(), 'f');
  std::filesystem::remove_all(folder);
  ASSERT_TRUE(std::filesystem::create_directory(folder));
  const std::string path = folder + "/" + std::string(config::kMaxSocketPathBytes - folder.size() - 1, 's');
  ASSERT_EQ(path.size(), config::kMaxSocketPathBytes);
  EXPECT_EQ(config::status_socket_bind_bytes(path), config::kMaxSocketPathBytes) << "accepted by the check";
  {
    StatusSocket server(path);
    ASSERT_GE(server.fd(), 0) << server.error();
    server.publish("the line", "{}");
    std::string reply, error;
    ASSERT_TRUE(query_status(path, "text", reply, error)) << error;
    EXPECT_EQ(reply, "the line");
  }
  EXPECT_GT(config::status_socket_bind_bytes(folder + "f/s"), config::kMaxSocketPathBytes)
      << "a folder one byte longer is refused by the check, though the path itself fits";
  std::filesystem::remove_all(folder);
}

TEST(StatusSocket, NoDaemonGivesAClearError) {
  std::string reply, error;
  EXPECT_FALSE(query_status(testing::TempDir() + "no-such-rhposd.sock", "text", reply, error));
  EXPECT_NE(error.find("cannot reach rhposd"), std::string::npos) << error;
}

TEST(Heartbeat, StaleThreadsAreNamed) {
  Heartbeat a, b;
  const int64_t now = 10'000'000'000;
  a.beat(now - 100'000'000);
  b.beat(now - 3'000'000'000);
  EXPECT_EQ(stale_heartbeats({{"a", &a}, {"b", &b}}, 1.0, now), "b");
  EXPECT_EQ(stale_heartbeats({{"a", &a}}, 1.0, now), "");
  Heartbeat never;
  EXPECT_EQ(stale_heartbeats({{"never", &never}}, 1.0, now), "never");
}

// The real libsystemd sd_notify against a datagram socket standing in for systemd's.
TEST(Notifier, SendsTheProtocolMessagesToNotifySocket) {
  const std::string path = testing::TempDir() + "rhpos-notify-test.sock";
  unlink(path.c_str());
  const int fd = socket(AF_UNIX, SOCK_DGRAM, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::snprintf(a.sun_path, sizeof(a.sun_path), "%s", path.c_str());
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
  setenv("NOTIFY_SOCKET", path.c_str(), 1);
  setenv("WATCHDOG_USEC", "2000000", 1);
  setenv("WATCHDOG_PID", std::to_string(getpid()).c_str(), 1);
  Notifier n;
  EXPECT_TRUE(n.under_systemd());
  EXPECT_EQ(n.watchdog_usec(), 2000000u);
  n.ready();
  n.status("all good");
  n.watchdog();
  n.stopping();
  auto next = [&] {
    char buf[512] = {};
    const ssize_t k = recv(fd, buf, sizeof(buf) - 1, 0);
    return std::string(buf, k > 0 ? static_cast<size_t>(k) : 0);
  };
  EXPECT_EQ(next(), "READY=1");
  EXPECT_EQ(next(), "STATUS=all good");
  EXPECT_EQ(next(), "WATCHDOG=1");
  EXPECT_EQ(next(), "STOPPING=1");
  unsetenv("NOTIFY_SOCKET");
  unsetenv("WATCHDOG_USEC");
  unsetenv("WATCHDOG_PID");
  close(fd);
  unlink(path.c_str());
}

}  // namespace
}  // namespace rhpos::daemon
