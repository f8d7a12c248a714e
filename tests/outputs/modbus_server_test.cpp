// The Modbus server under hostile and awkward clients: silent, half frames, garbage, pipelined and split
// frames, malformed PDUs; and Modbus RTU over a pseudo-terminal.

#include <arpa/inet.h>
#include <fcntl.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <poll.h>
#include <pty.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <thread>
#include <functional>

#include "tests/outputs/modbus_test_support.hpp"

namespace rhpos::modbus {
namespace {

using testing::RunningServer;
using Bytes = std::vector<uint8_t>;

int connect_raw(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  EXPECT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  return fd;
}

void send_all(int fd, const Bytes& b) { ASSERT_EQ(send(fd, b.data(), b.size(), MSG_NOSIGNAL), static_cast<ssize_t>(b.size())); }

/// Reads what arrives within `wait_ms`; stops early once `want` bytes are in. Sets `closed` on EOF.
Bytes receive(int fd, size_t want, int wait_ms, bool* closed = nullptr) {
  Bytes out;
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(wait_ms);
  while (out.size() < want) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now());
    if (left.count() <= 0) break;
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, static_cast<int>(left.count())) <= 0) break;
    uint8_t buf[512];
    const ssize_t n = read(fd, buf, sizeof buf);
    if (n == 0) {
      if (closed) *closed = true;
      break;
    }
    if (n < 0) break;
    out.insert(out.end(), buf, buf + n);
  }
  return out;
}

/// Waits (up to 10 s, not a timing assertion) until `done` holds.
bool eventually(const std::function<bool()>& done) {
  for (int i = 0; i < 1000; ++i) {
    if (done()) return true;
    usleep(10'000);
  }
  return done();
}

Bytes mbap(uint16_t tid, uint8_t unit, const Bytes& pdu) {
  const auto len = static_cast<uint16_t>(pdu.size() + 1);
  Bytes b(7 + pdu.size());
  b[0] = static_cast<uint8_t>(tid >> 8);
  b[1] = static_cast<uint8_t>(tid);
  b[4] = static_cast<uint8_t>(len >> 8);
  b[5] = static_cast<uint8_t>(len);
  b[6] = unit;
  std::copy(pdu.begin(), pdu.end(), b.begin() + 7);
  return b;
}

/// A libmodbus client read of the test float register; true when it reads 123.456.
bool client_reads_test_register(int port, int unit = 1) {
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", port);
  modbus_set_slave(ctx, unit);
  modbus_set_response_timeout(ctx, 2, 0);
  bool ok = false;
  if (modbus_connect(ctx) == 0) {
    uint16_t r[2];
    ok = modbus_read_registers(ctx, reg::kTestFloat, 2, r) == 2 && get_f32(r, config::FloatWordOrder::kAbcd) == kTestFloatValue;
  }
  modbus_close(ctx);
  modbus_free(ctx);
  return ok;
}

TEST(ModbusServer, SilentClientIsDroppedAfterIdleTimeoutAndBlocksNobody) {
  config::Modbus cfg;
  cfg.idle_timeout_s = 0.3;
  RunningServer server(cfg);
  const int silent = connect_raw(server.port());
  EXPECT_TRUE(client_reads_test_register(server.port()));
  ASSERT_TRUE(eventually([&] { return server.server().counters().idle_drops >= 1; }));
  bool closed = false;
  receive(silent, 1, 2000, &closed);
  EXPECT_TRUE(closed);
  close(silent);
  EXPECT_TRUE(client_reads_test_register(server.port()));
}

TEST(ModbusServer, HalfFrameNeverBlocksOthersAndIsAbandoned) {
  config::Modbus cfg;
  cfg.indication_timeout_s = 2.0;
  RunningServer server(cfg);
  const int half = connect_raw(server.port());
  const Bytes request = mbap(7, 1, {0x03, 0x00, 0x3C, 0x00, 0x02});
  send_all(half, Bytes(request.begin(), request.begin() + 5));
  ASSERT_TRUE(eventually([&] { return server.server().counters().clients_now == 1; }));
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(client_reads_test_register(server.port()));
  // All those reads were served while the half frame was pending.
  EXPECT_EQ(server.server().counters().timeouts, 0u);
  ASSERT_TRUE(eventually([&] { return server.server().counters().clients_now == 1; }));
  EXPECT_EQ(server.server().counters().timeouts, 0u);
  ASSERT_TRUE(eventually([&] { return server.server().counters().timeouts == 1; }));
  bool closed = false;
  receive(half, 1, 2000, &closed);
  EXPECT_TRUE(closed);
  close(half);
}

TEST(ModbusServer, GarbageBytesCloseThatClientOnly) {
  RunningServer server;
  const int other = connect_raw(server.port());
  const int bad = connect_raw(server.port());
  Bytes garbage;
  uint32_t s = 12345;
  for (int i = 0; i < 300; ++i) {
    s = s * 1103515245u + 12345u;
    garbage.push_back(static_cast<uint8_t>(s >> 16));
  }
  garbage[2] = 0x47;  // not protocol id 0
  send_all(bad, garbage);
  bool closed = false;
  receive(bad, 10000, 3000, &closed);
  EXPECT_TRUE(closed);
  close(bad);
  EXPECT_GE(server.server().counters().malformed, 1u);
  // The other connection still gets answers.
  send_all(other, mbap(1, 1, {0x04, 0x00, 0x3C, 0x00, 0x02}));
  const Bytes r = receive(other, 13, 2000);
  ASSERT_EQ(r.size(), 13u);
  EXPECT_EQ(r[7], 0x04);
  EXPECT_EQ(r[9], 0x42);
  EXPECT_EQ(r[10], 0xF6);
  close(other);
}

TEST(ModbusServer, MalformedPdusGetExceptionsAndTheConnectionLives) {
  RunningServer server;
  const int fd = connect_raw(server.port());
  struct Case {
    Bytes pdu;
    uint8_t function, code;
  };
  const std::vector<Case> cases = {
      {{0x03, 0x00, 0x00}, 0x83, 0x03},                          // read request too short
      {{0x03, 0x00, 0x00, 0x00, 0x00}, 0x83, 0x03},              // zero registers
      {{0x03, 0x00, 0x00, 0x00, 0x7E}, 0x83, 0x03},              // 126 registers
      {{0x04, 0xFF, 0xFF, 0x00, 0x02}, 0x84, 0x02},              // address beyond the map
      {{0x10, 0x00, 0x64, 0x00, 0x02, 0x02, 0x00, 0x01}, 0x90, 0x03},  // byte count disagrees
      {{0x10, 0x00, 0x64, 0x00, 0x01, 0x02, 0x00}, 0x90, 0x03},  // data cut short
      {{0x01, 0x00, 0x00, 0x00, 0x01}, 0x81, 0x01},              // coils: not served
      {{0x2B, 0x0E, 0x01, 0x00}, 0xAB, 0x01},                    // device identification: not served
      {{0x16, 0x00, 0x64, 0xFF, 0xFF, 0x00, 0x00}, 0x96, 0x01},  // mask write: not served
  };
  uint16_t tid = 100;
  for (const auto& c : cases) {
    send_all(fd, mbap(++tid, 1, c.pdu));
    const Bytes r = receive(fd, 9, 2000);
    ASSERT_EQ(r.size(), 9u) << "function " << int(c.pdu[0]);
    EXPECT_EQ((r[0] << 8) | r[1], tid);
    EXPECT_EQ(r[7], c.function);
    EXPECT_EQ(r[8], c.code) << "function " << int(c.pdu[0]);
  }
  EXPECT_EQ(server.server().counters().exceptions, cases.size());
  close(fd);
}

TEST(ModbusServer, PipelinedAndSplitFramesAreAnswered) {
  RunningServer server;
  const int fd = connect_raw(server.port());
  Bytes two = mbap(1, 1, {0x03, 0x00, 0x3C, 0x00, 0x02});
  const Bytes second = mbap(2, 0xFF, {0x03, 0x00, 0x40, 0x00, 0x02});
  two.insert(two.end(), second.begin(), second.end());
  send_all(fd, two);
  const Bytes r = receive(fd, 26, 2000);
  ASSERT_EQ(r.size(), 26u);
  EXPECT_EQ(r[1], 1);
  EXPECT_EQ(r[13 + 1], 2);
  EXPECT_EQ((r[13 + 9] << 8) | r[13 + 10], kMapVersionValue);
  EXPECT_EQ((r[13 + 11] << 8) | r[13 + 12], 0);  // word order ABCD
  // One frame in three pieces.
  const Bytes f = mbap(3, 1, {0x04, 0x00, 0x10, 0x00, 0x02});
  send_all(fd, Bytes(f.begin(), f.begin() + 2));
  usleep(30'000);
  send_all(fd, Bytes(f.begin() + 2, f.begin() + 8));
  usleep(30'000);
  send_all(fd, Bytes(f.begin() + 8, f.end()));
  const Bytes r3 = receive(fd, 13, 2000);
  ASSERT_EQ(r3.size(), 13u);
  EXPECT_EQ((r3[9] << 24) | (r3[10] << 16) | (r3[11] << 8) | r3[12], 125);  // fix age 125 ms
  close(fd);
}

TEST(ModbusServer, MaxClientsRefusesTheExtraOne) {
  config::Modbus cfg;
  cfg.max_clients = 2;
  RunningServer server(cfg);
  const int a = connect_raw(server.port()), b = connect_raw(server.port());
  ASSERT_TRUE(eventually([&] { return server.server().counters().clients_now == 2; }));
  const int c = connect_raw(server.port());
  bool closed = false;
  receive(c, 1, 2000, &closed);
  EXPECT_TRUE(closed);
  EXPECT_EQ(server.server().counters().clients_rejected, 1u);
  close(a);
  close(b);
  close(c);
}

/// A connection to the server from the loopback address 127.a.b.c: Linux accepts any 127/8 source
/// bound before connect(), so one test can be many hosts. -1 when the server closed it at once.
int connect_from(int port, uint8_t a, uint8_t b, uint8_t c) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in src{};
  src.sin_family = AF_INET;
  src.sin_addr.s_addr = htonl((127u << 24) | (uint32_t{a} << 16) | (uint32_t{b} << 8) | c);
  EXPECT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&src), sizeof src), 0) << std::strerror(errno);
  sockaddr_in dst{};
  dst.sin_family = AF_INET;
  dst.sin_port = htons(static_cast<uint16_t>(port));
  dst.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  EXPECT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&dst), sizeof dst), 0) << std::strerror(errno);
  return fd;
}

/// True once the server has closed `fd` (EOF within `wait_ms`).
bool closed_by_server(int fd, int wait_ms = 2000) {
  bool closed = false;
  receive(fd, 1, wait_ms, &closed);
  return closed;
}

/// 64 idle clients, one from each of 127.0.1.1 .. 127.0.1.64, against 32 slots.
std::vector<int> fill_with_idle_clients(RunningServer& server) {
  std::vector<int> idle;
  for (int k = 1; k <= 64; ++k) idle.push_back(connect_from(server.port(), 0, 1, static_cast<uint8_t>(k)));
  EXPECT_TRUE(eventually([&] {
    const auto c = server.server().counters();
    return c.clients_now == 32 && c.clients_rejected == 32;
  })) << server.server().counters().clients_now << " connected, " << server.server().counters().clients_rejected
      << " refused";
  return idle;
}

TEST(ModbusServer, AListedControllerIsServedWhileIdleClientsHoldEverySlot) {
  config::Modbus cfg;
  cfg.max_clients = 32;
  cfg.readers = {"127.0.0.1"};
  RunningServer server(cfg);
  std::vector<int> idle = fill_with_idle_clients(server);
  // The controller (libmodbus, from 127.0.0.1) takes the slot of the client silent longest.
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(client_reads_test_register(server.port())) << "read " << i;
  // The first read made room; the controller's closed connection left that slot free for the rest.
  EXPECT_TRUE(eventually([&] { return server.server().counters().clients_now == 31; }));
  EXPECT_EQ(server.server().counters().clients_evicted, 1u);
  // Unlisted newcomers: the first takes the free slot, the next finds none.
  const int newcomer = connect_from(server.port(), 0, 2, 1);
  ASSERT_TRUE(eventually([&] { return server.server().counters().clients_now == 32; }));
  const int refused = connect_from(server.port(), 0, 2, 2);
  EXPECT_TRUE(closed_by_server(refused));
  EXPECT_TRUE(client_reads_test_register(server.port()));
  close(newcomer);
  close(refused);
  for (int fd : idle) close(fd);
}

TEST(ModbusServer, WithoutTheListsIdleClientsDoKeepTheControllerOut) {
  // The same flood without readers: the controller is refused. This is what the lists are for, and
  // it shows the test above can fail.
  config::Modbus cfg;
  cfg.max_clients = 32;
  RunningServer server(cfg);
  std::vector<int> idle = fill_with_idle_clients(server);
  EXPECT_FALSE(client_reads_test_register(server.port()));
  EXPECT_EQ(server.server().counters().clients_evicted, 0u);
  for (int fd : idle) close(fd);
}

TEST(ModbusServer, OneAddressHoldsAtMostItsLimitAndAListedOneReplacesItsOldest) {
  config::Modbus cfg;
  cfg.max_clients_per_address = 2;
  cfg.readers = {"127.0.4.0/24"};
  RunningServer server(cfg);
  const int a = connect_from(server.port(), 0, 3, 1), b = connect_from(server.port(), 0, 3, 1);
  ASSERT_TRUE(eventually([&] { return server.server().counters().clients_now == 2; }));
  const int third = connect_from(server.port(), 0, 3, 1);
  EXPECT_TRUE(closed_by_server(third));
  EXPECT_EQ(server.server().counters().clients_rejected, 1u);
  const int other = connect_from(server.port(), 0, 3, 2);  // another address is not affected
  ASSERT_TRUE(eventually([&] { return server.server().counters().clients_now == 3; }));
  // A listed address at its limit: its oldest connection goes, the new one is served.
  const int l1 = connect_from(server.port(), 0, 4, 7);
  usleep(20'000);
  const int l2 = connect_from(server.port(), 0, 4, 7);
  ASSERT_TRUE(eventually([&] { return server.server().counters().clients_now == 5; }));
  const int l3 = connect_from(server.port(), 0, 4, 7);
  EXPECT_TRUE(closed_by_server(l1));
  send_all(l3, mbap(9, 1, {0x03, 0x00, 0x40, 0x00, 0x01}));
  const Bytes r = receive(l3, 11, 2000);
  ASSERT_EQ(r.size(), 11u);
  EXPECT_EQ((r[9] << 8) | r[10], kMapVersionValue);
  EXPECT_EQ(server.server().counters().clients_evicted, 1u);
  for (int fd : {a, b, third, other, l1, l2, l3}) close(fd);
}

TEST(ModbusServer, WithWritersSetOnlyTheyMayWrite) {
  config::Modbus cfg;
  cfg.writes_enabled = true;
  cfg.writers = {"127.0.0.9"};
  RunningServer server(cfg);
  const Bytes select_2 = mbap(5, 1, {0x06, 0x00, 0x64, 0x00, 0x02});
  const int stranger = connect_from(server.port(), 0, 0, 1);
  send_all(stranger, select_2);
  const Bytes refused = receive(stranger, 9, 2000);
  ASSERT_EQ(refused.size(), 9u);
  EXPECT_EQ(refused[7], 0x86);
  EXPECT_EQ(refused[8], 0x02);  // illegal data address, as with writes disabled
  // A stranger may still read.
  send_all(stranger, mbap(6, 1, {0x03, 0x00, 0x40, 0x00, 0x01}));
  EXPECT_EQ(receive(stranger, 11, 2000).size(), 11u);
  const int controller = connect_from(server.port(), 0, 0, 9);
  send_all(controller, select_2);
  EXPECT_EQ(receive(controller, 12, 2000), select_2);  // the echo of an accepted write-single
  ASSERT_EQ(server.commands().size(), 1u);
  EXPECT_EQ(server.commands()[0].target_id, 2);
  EXPECT_EQ(server.server().counters().writes_rejected, 1u);
  close(stranger);
  close(controller);
}

TEST(ModbusServer, ItsLoopTurnsWithoutAnyClient) {
  std::atomic<int> turns{0};
  config::Modbus cfg;
  cfg.address = "127.0.0.1";
  cfg.port = 0;
  Server server(cfg, {1}, nullptr, nullptr, [&] { turns.fetch_add(1); });
  std::string error;
  ASSERT_TRUE(server.open(error)) << error;
  std::thread loop([&] { server.run(); });
  EXPECT_TRUE(eventually([&] { return turns.load() >= 3; }));
  server.stop();
  loop.join();
}

TEST(ModbusServer, BeforeTheFirstPoseStatusReadsNotValid) {
  RunningServer server({}, [](fusion::FusedPose&) { return false; });
  const int fd = connect_raw(server.port());
  send_all(fd, mbap(1, 1, {0x03, 0x00, 0x0F, 0x00, 0x03}));
  const Bytes r = receive(fd, 15, 2000);
  ASSERT_EQ(r.size(), 15u);
  EXPECT_EQ((r[9] << 8) | r[10], 0);            // status
  EXPECT_EQ((r[11] << 8) | r[12], 0xFFFF);      // fix age high word: none
  close(fd);
}

TEST(ModbusServer, StopReturnsWithClientsConnected) {
  auto server = std::make_unique<RunningServer>();
  const int a = connect_raw(server->port());
  const int b = connect_raw(server->port());
  send_all(b, {0x00, 0x01, 0x00});
  ASSERT_TRUE(eventually([&] { return server->server().counters().clients_now == 2; }));
  server->stop();  // joins the serving thread
  bool closed = false;
  server.reset();
  receive(a, 1, 2000, &closed);
  EXPECT_TRUE(closed);
  close(a);
  close(b);
}

TEST(ModbusServer, RandomRequestsAlwaysGetOneReplyEach) {
  RunningServer server;
  const int fd = connect_raw(server.port());
  uint32_t seed = 2024;
  auto next = [&] {
    seed = seed * 1664525u + 1013904223u;
    return static_cast<uint8_t>(seed >> 24);
  };
  const uint8_t functions[] = {0x01, 0x03, 0x04, 0x06, 0x08, 0x10, 0x11, 0x16, 0x17, 0x2B, 0x00, 0x7F, 0x83, 0xFF};
  constexpr int kRequests = 2000;
  for (int i = 0; i < kRequests; ++i) {
    Bytes pdu = {functions[next() % sizeof functions]};
    const int n = next() % 24;
    for (int k = 0; k < n; ++k) pdu.push_back(next() % 4 == 0 ? next() : static_cast<uint8_t>(next() % 3));
    const auto tid = static_cast<uint16_t>(i);
    send_all(fd, mbap(tid, 1, pdu));
    Bytes reply = receive(fd, 7, 2000);
    ASSERT_GE(reply.size(), 7u) << "no reply to request " << i;
    EXPECT_EQ((reply[0] << 8) | reply[1], tid);
    const size_t total = 6u + static_cast<size_t>((reply[4] << 8) | reply[5]);
    if (reply.size() < total) {
      const Bytes more = receive(fd, total - reply.size(), 2000);
      reply.insert(reply.end(), more.begin(), more.end());
    }
    ASSERT_EQ(reply.size(), total);
    const Bytes body(reply.begin() + 7, reply.end());
    // Either the function echoed, or the function with bit 7 and an exception code 1-3.
    if (body[0] & 0x80 || pdu[0] & 0x80) {
      EXPECT_EQ(body[0], pdu[0] | 0x80);
      EXPECT_GE(body[1], 1);
      EXPECT_LE(body[1], 3);
    } else {
      EXPECT_EQ(body[0], pdu[0]);
    }
  }
  EXPECT_EQ(server.server().counters().requests, static_cast<uint64_t>(kRequests));
  EXPECT_EQ(server.server().counters().clients_now, 1u);
  close(fd);
}

Bytes rtu(const Bytes& body) {
  Bytes f = body;
  const uint16_t crc = crc16_modbus(f.data(), f.size());
  f.push_back(static_cast<uint8_t>(crc & 0xFF));
  f.push_back(static_cast<uint8_t>(crc >> 8));
  return f;
}

TEST(ModbusServer, CrcOfTheSpecificationExample) {
  // Modbus over serial line V1.02, 6.2.2: read 2 registers from 0x006B of slave 0x11 ends "76 87".
  const Bytes f = rtu({0x11, 0x03, 0x00, 0x6B, 0x00, 0x03});
  EXPECT_EQ(f[6], 0x76);
  EXPECT_EQ(f[7], 0x87);
}

TEST(ModbusServer, RtuOverAPseudoTerminal) {
  int master = -1, slave = -1;
  char name[256] = {};
  ASSERT_EQ(openpty(&master, &slave, name, nullptr, nullptr), 0);
  termios t{};
  tcgetattr(master, &t);
  cfmakeraw(&t);
  tcsetattr(master, TCSANOW, &t);
  config::Modbus cfg;
  cfg.rtu.device = name;
  cfg.rtu.baud = 115200;
  cfg.unit_id = 7;
  cfg.writes_enabled = true;  // off by default; the writes below are the test
  cfg.indication_timeout_s = 0.3;
  RunningServer server(cfg);

  const Bytes read_test = rtu({0x07, 0x03, 0x00, 0x3C, 0x00, 0x02});
  ASSERT_EQ(write(master, read_test.data(), read_test.size()), static_cast<ssize_t>(read_test.size()));
  Bytes r = receive(master, 9, 2000);
  ASSERT_EQ(r.size(), 9u);
  EXPECT_EQ(r, rtu({0x07, 0x03, 0x04, 0x42, 0xF6, 0xE9, 0x79}));

  // A bad CRC and a frame for another unit get no answer; the next good frame does.
  Bytes bad = read_test;
  bad[7] ^= 0xFF;
  ASSERT_EQ(write(master, bad.data(), bad.size()), 8);
  usleep(50'000);
  const Bytes other = rtu({0x08, 0x03, 0x00, 0x3C, 0x00, 0x02});
  ASSERT_EQ(write(master, other.data(), other.size()), 8);
  EXPECT_TRUE(receive(master, 1, 300).empty());
  EXPECT_TRUE(eventually([&] { return server.server().counters().malformed == 1; }));

  // A half frame is abandoned after the indication timeout; the line then serves again.
  ASSERT_EQ(write(master, read_test.data(), 3), 3);
  ASSERT_TRUE(eventually([&] { return server.server().counters().timeouts == 1; }));
  const Bytes write_target = rtu({0x07, 0x06, 0x00, 0x64, 0x00, 0x02});
  ASSERT_EQ(write(master, write_target.data(), write_target.size()), 8);
  r = receive(master, 8, 2000);
  EXPECT_EQ(r, write_target);  // a write-single reply echoes the request
  ASSERT_EQ(server.commands().size(), 1u);
  EXPECT_EQ(server.commands()[0].target_id, 2);
  // A target that is not surveyed: exception 3.
  const Bytes write_bad = rtu({0x07, 0x06, 0x00, 0x64, 0x00, 0x09});
  ASSERT_EQ(write(master, write_bad.data(), write_bad.size()), 8);
  r = receive(master, 5, 2000);
  EXPECT_EQ(r, rtu({0x07, 0x86, 0x03}));
  // The line goes away (adapter unplugged): counted, the RTU side closed, TCP served on.
  close(master);
  EXPECT_TRUE(eventually([&] { return server.server().counters().rtu_failures == 1; }));
  EXPECT_TRUE(client_reads_test_register(server.port(), 7));
  server.stop();
  close(slave);
}

}  // namespace
}  // namespace rhpos::modbus
