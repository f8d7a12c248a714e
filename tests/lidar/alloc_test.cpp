// Steady state allocates nothing: every operator new of this binary is counted while enabled.

#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include "drivers/lidar/decoder.hpp"
#include "drivers/lidar/udp_receiver.hpp"
#include "tests/lidar/synthetic_stream.hpp"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<uint64_t> g_allocations{0};
}  // namespace

void* operator new(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

using namespace rhpos;
using namespace rhpos::lidar;
using rhpos::lidar::testing::SyntheticStream;

namespace {
struct Counting {
  Counting() {
    g_allocations = 0;
    g_counting = true;
  }
  ~Counting() { g_counting = false; }
};

config::LidarUnit unit_of(config::LidarProfile profile, config::ReturnMode keep = config::ReturnMode::kStrongest) {
  config::LidarUnit u;
  u.name = "alloc";
  u.profile = profile;
  u.return_mode = keep;
  u.bind_address = "127.0.0.1";
  u.cut_angle_deg = 45;
  return u;
}
}  // namespace

TEST(SteadyState, CountingWorks) {
  uint64_t n = 0;
  {
    Counting c;
    auto* v = new std::vector<int>(100);
    delete v;
    n = g_allocations;
  }
  EXPECT_EQ(n, 2u);  // the vector object and its storage: the probe sees allocations
}

TEST(SteadyState, DecoderAndAssemblyAllocateNothingPerPacket) {
  struct Case {
    config::LidarProfile profile;
    uint8_t mode;
    config::ReturnMode keep;
  };
  for (const Case c : {Case{config::LidarProfile::kVlp16, kReturnModeStrongest, config::ReturnMode::kStrongest},
                       Case{config::LidarProfile::kGu16, kReturnModeStrongest, config::ReturnMode::kStrongest},
                       Case{config::LidarProfile::kVlp16, kReturnModeDual, config::ReturnMode::kDual}}) {
    UnitDecoder dec(unit_of(c.profile, c.keep), 0);
    SyntheticStream stream{timing_profile(c.profile)};
    stream.return_mode = c.mode;
    std::vector<std::vector<uint8_t>> packets;
    std::vector<double> times;
    for (int i = 0; i < 1500; ++i) {
      double t = 0;
      packets.push_back(stream.next(t));
      times.push_back(t);
    }
    // The consumer keeps each revolution by swapping in a buffer of its own.
    std::vector<perception::LidarPoint> consumer;
    consumer.reserve(dec.reserved_points());
    uint64_t revolutions = 0, points = 0;
    const RevolutionSink sink = [&](perception::Revolution& r) {
      points += r.points.size();
      std::swap(r.points, consumer);
      ++revolutions;
    };
    for (int i = 0; i < 300; ++i) dec.push(packets[i], times[i], sink);  // warm-up: buffers, logger
    const uint64_t revs_before = revolutions;
    uint64_t allocations = 0;
    {
      Counting counting;
      for (size_t i = 300; i < packets.size(); ++i) dec.push(packets[i], times[i], sink);
      allocations = g_allocations;
    }
    EXPECT_EQ(allocations, 0u) << "profile " << timing_profile(c.profile).name << " mode " << int(c.mode);
    EXPECT_GE(revolutions - revs_before, 5u);
    EXPECT_GT(points, 0u);
    EXPECT_EQ(dec.counters()[Counter::kOverflowPoints], 0u);
  }
}

TEST(SteadyState, UdpReceivePathAllocatesNothing) {
  UdpReceiver rx;
  std::string err;
  ASSERT_TRUE(rx.open("127.0.0.1", 0, 4 << 20, err)) << err;
  UnitDecoder dec(unit_of(config::LidarProfile::kVlp16), 0);
  SyntheticStream stream{timing_profile(config::LidarProfile::kVlp16)};
  std::vector<std::vector<uint8_t>> packets;
  for (int i = 0; i < 600; ++i) {
    double t = 0;
    packets.push_back(stream.next(t));
  }
  const int tx = ::socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(tx, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(rx.local_port());
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  uint64_t revolutions = 0;
  const RevolutionSink sink = [&](perception::Revolution&) { ++revolutions; };
  size_t received = 0;
  uint64_t allocations = 0;
  for (size_t i = 0; i < packets.size(); i += 50) {
    for (size_t k = i; k < i + 50; ++k)
      ::sendto(tx, packets[k].data(), packets[k].size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
    pollfd p{rx.fd(), POLLIN, 0};
    ::poll(&p, 1, 1000);
    if (i < 200) {
      received += rx.drain(dec, sink);  // warm-up
      continue;
    }
    Counting counting;
    received += rx.drain(dec, sink);
    allocations += g_allocations;
  }
  for (int tries = 0; tries < 20 && received < packets.size(); ++tries) {
    pollfd p{rx.fd(), POLLIN, 0};
    ::poll(&p, 1, 50);
    Counting counting;
    received += rx.drain(dec, sink);
    allocations += g_allocations;
  }
  ::close(tx);
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(received, packets.size());
  EXPECT_GE(revolutions, 6u);
}
