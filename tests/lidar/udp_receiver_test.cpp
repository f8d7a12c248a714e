// The live receive path over loopback with real sockets.

#include "drivers/lidar/udp_receiver.hpp"

#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <vector>

#include "tests/lidar/synthetic_stream.hpp"
#include "config/clock.hpp"

using namespace rhpos;
using namespace rhpos::lidar;
using rhpos::lidar::testing::SyntheticStream;

namespace {

class Sender {
 public:
  Sender() : fd_(::socket(AF_INET, SOCK_DGRAM, 0)) {}
  /// Sends from `address` (loopback takes any 127/8 source) and port (0: any free one).
  Sender(const char* address, uint16_t port) : Sender() {
    sockaddr_in from{};
    from.sin_family = AF_INET;
    from.sin_port = htons(port);
    inet_pton(AF_INET, address, &from.sin_addr);
    bound_ = ::bind(fd_, reinterpret_cast<const sockaddr*>(&from), sizeof from) == 0;
    socklen_t len = sizeof from;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&from), &len);
    port_ = ntohs(from.sin_port);
  }
  ~Sender() { ::close(fd_); }
  bool bound() const { return bound_; }
  uint16_t port() const { return port_; }
  bool send(uint16_t port, const std::vector<uint8_t>& payload) const {
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(port);
    to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    return ::sendto(fd_, payload.data(), payload.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to) ==
           static_cast<ssize_t>(payload.size());
  }

 private:
  int fd_;
  bool bound_ = false;
  uint16_t port_ = 0;
};

/// A port that was free a moment ago (the configuration needs a fixed one).
int free_port() {
  UdpReceiver probe;
  std::string err;
  if (!probe.open("127.0.0.1", 0, 65536, err)) return 0;
  return probe.local_port();
}

bool wait_readable(int fd, int timeout_ms) {
  pollfd p{fd, POLLIN, 0};
  return ::poll(&p, 1, timeout_ms) == 1;
}

config::LidarUnit vlp16_unit(int port) {
  config::LidarUnit u;
  u.name = "loop" + std::to_string(port);
  u.profile = config::LidarProfile::kVlp16;
  u.bind_address = "127.0.0.1";
  u.port = port;
  u.source_address = "127.0.0.1";
  return u;
}

}  // namespace

TEST(UdpReceiver, ReceivesBatchesWithMonotonicStamps) {
  UdpReceiver rx;
  std::string err;
  ASSERT_TRUE(rx.open("127.0.0.1", 0, 8 << 20, err)) << err;
  ASSERT_GE(rx.fd(), 0);
  ASSERT_NE(rx.local_port(), 0);
  EXPECT_GT(rx.receive_buffer_bytes(), 0);
  // Non-blocking: nothing queued returns at once.
  EXPECT_EQ(rx.receive_batch(), 0);

  UnitDecoder dec(vlp16_unit(rx.local_port()), 0);
  SyntheticStream stream{timing_profile(config::LidarProfile::kVlp16)};
  Sender tx;
  const double before = clock::monotonic_s();
  for (int i = 0; i < 100; ++i) {
    double t = 0;
    ASSERT_TRUE(tx.send(rx.local_port(), stream.next(t)));
  }
  ASSERT_TRUE(tx.send(rx.local_port(), std::vector<uint8_t>(512, 0)));   // position packet
  ASSERT_TRUE(tx.send(rx.local_port(), std::vector<uint8_t>(3000, 0)));  // larger than any LiDAR payload
  ASSERT_TRUE(wait_readable(rx.fd(), 2000));

  std::vector<perception::Revolution> revs;
  size_t got = 0;
  for (int tries = 0; tries < 50 && got < 101; ++tries) {
    got += rx.drain(dec, [&](perception::Revolution& r) { revs.push_back(r); });
    if (got < 101) wait_readable(rx.fd(), 100);
  }
  const double after = clock::monotonic_s();
  EXPECT_EQ(got, 101u);  // the oversized one is counted, not handed on
  const auto c = rx.counters();
  EXPECT_EQ(c.datagrams, 101u);
  EXPECT_EQ(c.truncated, 1u);
  EXPECT_GE(c.batches, 4u);  // at most 32 per recvmmsg
  EXPECT_EQ(c.errors, 0u);
  if (rx.kernel_timestamps()) {
    EXPECT_EQ(c.kernel_stamps, 101u);
  }
  EXPECT_EQ(dec.counters()[Counter::kPackets], 100u);
  EXPECT_EQ(dec.counters()[Counter::kSkippedNonData], 1u);
  EXPECT_EQ(dec.counters()[Counter::kOutOfOrder], 0u);
  // 100 packets start at 0 degree and cover 1.3 turns: one cut at 0.
  ASSERT_EQ(revs.size(), 1u);
  EXPECT_GT(revs[0].points.size(), 74u * 384u);
  EXPECT_LT(revs[0].points.size(), 77u * 384u);
  // Point times are on CLOCK_MONOTONIC, between the first send and the last read.
  EXPECT_GE(revs[0].t_start_s, before - 0.2);
  EXPECT_LE(revs[0].t_end_s, after + 0.2);
  EXPECT_LT(revs[0].t_start_s, revs[0].t_end_s);
}

TEST(UdpReceiver, ClearErrorsForBadAddresses) {
  UdpReceiver rx;
  std::string err;
  EXPECT_FALSE(rx.open("not-an-address", 2368, 65536, err));
  EXPECT_NE(err.find("expected an IPv4 address"), std::string::npos) << err;
  EXPECT_FALSE(rx.open("192.0.2.77", 0, 65536, err));  // TEST-NET-1: no local interface has it
  EXPECT_NE(err.find("bind()"), std::string::npos) << err;
  EXPECT_NE(err.find("192.0.2.77"), std::string::npos) << err;
  EXPECT_EQ(rx.fd(), -1);
}

TEST(LidarInput, PollsEveryUnitAndReportsAQuietOne) {
  const int port_a = free_port(), port_b = free_port();
  ASSERT_NE(port_a, 0);
  ASSERT_NE(port_b, 0);
  ASSERT_NE(port_a, port_b);
  config::Lidar lidar;
  lidar.units = {vlp16_unit(port_a), vlp16_unit(port_b)};
  for (auto& u : lidar.units) u.silence_timeout_s = 0.2;
  lidar.receive_buffer_bytes = 1 << 20;
  LidarInput input(lidar);
  std::string err;
  ASSERT_TRUE(input.open(err)) << err;

  SyntheticStream stream{timing_profile(config::LidarProfile::kVlp16)};
  Sender tx;
  for (int i = 0; i < 20; ++i) {
    double t = 0;
    ASSERT_TRUE(tx.send(static_cast<uint16_t>(port_a), stream.next(t)));
  }
  int received = 0;
  const double start = clock::monotonic_s();
  // Unit b never sends: after 0.2 s of silence it is reported quiet; unit a is not (it sent lately).
  while (clock::monotonic_s() - start < 0.35) {
    const int n = input.poll_once(50, {});
    ASSERT_GE(n, 0);
    received += n;
    if (received == 20 && clock::monotonic_s() - start < 0.1) {
      // keep a alive while b's silence grows
      double t = 0;
      ASSERT_TRUE(tx.send(static_cast<uint16_t>(port_a), stream.next(t)));
    }
  }
  EXPECT_GE(received, 20);
  EXPECT_GE(input.decoder(0).counters()[Counter::kPackets], 20u);
  EXPECT_TRUE(input.decoder(1).quiet());
  EXPECT_EQ(input.decoder(1).counters()[Counter::kQuiet], 1u);
  const auto lines = input.status_lines();
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_NE(lines[1].find("QUIET"), std::string::npos) << lines[1];
  // Unit b wakes up.
  double t = 0;
  ASSERT_TRUE(tx.send(static_cast<uint16_t>(port_b), stream.next(t)));
  for (int i = 0; i < 20 && input.decoder(1).counters()[Counter::kPackets] == 0; ++i) input.poll_once(50, {});
  EXPECT_EQ(input.decoder(1).counters()[Counter::kPackets], 1u);
  EXPECT_FALSE(input.decoder(1).quiet());
}

TEST(LidarInput, OpenFailureNamesTheUnit) {
  config::Lidar lidar;
  lidar.units = {vlp16_unit(2368)};
  lidar.units[0].bind_address = "192.0.2.77";
  LidarInput input(lidar);
  std::string err;
  EXPECT_FALSE(input.open(err));
  EXPECT_NE(err.find("lidar.units[0]"), std::string::npos) << err;
}

namespace {
/// Datagrams queued on `rx` until none came for 200 ms.
size_t drain_all(UdpReceiver& rx, UnitDecoder& dec) {
  size_t got = 0;
  while (wait_readable(rx.fd(), 200)) got += rx.drain(dec, {});
  return got;
}

/// Binds a UDP socket to `address:port` the way a process trying to share the port would
/// (SO_REUSEADDR and SO_REUSEPORT set); returns errno, 0 when it was bound.
int try_steal(const char* address, uint16_t port) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  const int one = 1;
  ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  ::setsockopt(fd, SOL_SOCKET, SO_REUSEPORT, &one, sizeof one);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  inet_pton(AF_INET, address, &a.sin_addr);
  const int r = ::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0 ? 0 : errno;
  ::close(fd);
  return r;
}
}  // namespace

TEST(UdpReceiver, DropsDatagramsFromAForeignSender) {
  UdpReceiver rx;
  std::string err;
  ASSERT_TRUE(rx.open("0.0.0.0", 0, 8 << 20, err)) << err;
  EXPECT_FALSE(rx.set_source("loop", "localhost", 0, err));  // a name is not an address
  EXPECT_NE(err.find("expected the unit's IPv4 address"), std::string::npos) << err;
  ASSERT_TRUE(rx.set_source("loop", "127.0.0.1", 0, err)) << err;
  UnitDecoder dec(vlp16_unit(rx.local_port()), 0);
  SyntheticStream stream{timing_profile(config::LidarProfile::kVlp16)};
  Sender unit("127.0.0.1", 0), spoofer("127.0.0.2", 0);
  ASSERT_TRUE(unit.bound() && spoofer.bound());
  for (int i = 0; i < 30; ++i) {
    double t = 0;
    const auto wire = stream.next(t);
    ASSERT_TRUE(unit.send(rx.local_port(), wire));
    if (i % 3 == 0) {
      ASSERT_TRUE(spoofer.send(rx.local_port(), wire));
    }
  }
  EXPECT_EQ(drain_all(rx, dec), 30u);
  auto c = rx.counters();
  EXPECT_EQ(c.datagrams, 30u);
  EXPECT_EQ(c.foreign, 10u);
  EXPECT_EQ(format_ipv4(c.last_foreign_address, c.last_foreign_port),
            "127.0.0.2:" + std::to_string(spoofer.port()));
  EXPECT_EQ(dec.counters()[Counter::kPackets], 30u);
  EXPECT_EQ(dec.counters()[Counter::kRepeated], 0u);  // the copies never reached the decoder

  // With the unit's port fixed, the right address from another port is foreign too.
  ASSERT_TRUE(rx.set_source("loop", "127.0.0.1", unit.port(), err)) << err;
  Sender same_host("127.0.0.1", 0);
  for (int i = 0; i < 5; ++i) {
    double t = 0;
    const auto wire = stream.next(t);
    ASSERT_TRUE(unit.send(rx.local_port(), wire));
    ASSERT_TRUE(same_host.send(rx.local_port(), wire));
  }
  EXPECT_EQ(drain_all(rx, dec), 5u);
  c = rx.counters();
  EXPECT_EQ(c.foreign, 15u);
  EXPECT_EQ(c.last_foreign_port, same_host.port());
}

TEST(UdpReceiver, PortIsExclusive) {
  UdpReceiver rx;
  std::string err;
  ASSERT_TRUE(rx.open("0.0.0.0", 0, 65536, err)) << err;
  const uint16_t port = rx.local_port();
  // Neither the wildcard nor a specific address can be bound again, reuse options or not.
  EXPECT_EQ(try_steal("0.0.0.0", port), EADDRINUSE);
  EXPECT_EQ(try_steal("127.0.0.1", port), EADDRINUSE);
  // Nor from another process.
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) _exit(try_steal("127.0.0.1", port) == EADDRINUSE ? 0 : 1);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "another process bound port " << port;
  // A second receiver on the port is refused with a message naming the address and the port.
  UdpReceiver second;
  EXPECT_FALSE(second.open("0.0.0.0", port, 65536, err));
  EXPECT_NE(err.find("0.0.0.0:" + std::to_string(port)), std::string::npos) << err;
  EXPECT_NE(err.find("is taken by another socket"), std::string::npos) << err;
  // LidarInput names the unit too.
  config::Lidar lidar;
  lidar.units = {vlp16_unit(port)};
  lidar.units[0].bind_address = "0.0.0.0";
  LidarInput input(lidar);
  EXPECT_FALSE(input.open(err));
  EXPECT_NE(err.find("lidar.units[0] loop" + std::to_string(port)), std::string::npos) << err;
  EXPECT_NE(err.find("is taken by another socket"), std::string::npos) << err;
}
