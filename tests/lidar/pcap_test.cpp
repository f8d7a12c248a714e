#include "drivers/lidar/pcap.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "drivers/lidar/packet.hpp"

using namespace rhpos::lidar;

namespace {
std::string temp_path(const std::string& name) {
  return std::string(RHPOS_BINARY_DIR) + "/lidar_pcap_test_" + name;
}
std::vector<uint8_t> slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}
uint16_t be16(const uint8_t* p) { return static_cast<uint16_t>((p[0] << 8) | p[1]); }
}  // namespace

TEST(Pcap, Ipv4Text) {
  uint32_t a = 0;
  ASSERT_TRUE(parse_ipv4("192.168.1.200", a));
  EXPECT_EQ(a, 0xC0A801C8u);
  EXPECT_EQ(format_ipv4(a), "192.168.1.200");
  EXPECT_FALSE(parse_ipv4("192.168.1", a));
  EXPECT_FALSE(parse_ipv4("192.168.1.256", a));
  EXPECT_FALSE(parse_ipv4("192.168.1.2x", a));
  EXPECT_FALSE(parse_ipv4("", a));
}

TEST(Pcap, RealVlp16CaptureFramesAndPorts) {
  PcapReader r;
  std::string err;
  ASSERT_TRUE(r.open(std::string(RHPOS_REAL_DATA_DIR) + "/velodyne_vlp16.pcap", err)) << err;
  EXPECT_EQ(r.link_type(), 1u);
  PcapDatagram d;
  int data = 0, position = 0;
  double first_t = -1;
  while (r.next(d)) {
    if (first_t < 0) first_t = d.t_s;
    if (d.dst_port == 2368 && d.payload.size() == kPacketBytes) ++data;
    if (d.dst_port == 8308 && d.payload.size() == 512) ++position;
    EXPECT_EQ(format_ipv4(d.src_ip), "192.168.1.200");
  }
  EXPECT_EQ(data, 84);
  EXPECT_EQ(position, 16);
  EXPECT_EQ(r.counters().frames, 100u);
  EXPECT_EQ(r.counters().truncated, 0u);
  EXPECT_EQ(r.counters().skipped_non_udp, 0u);
  EXPECT_GT(first_t, 1e9);  // an epoch time stamp
}

TEST(Pcap, WriteThenReadBack) {
  const std::string path = temp_path("roundtrip.pcap");
  PcapWriter w;
  std::string err;
  ASSERT_TRUE(w.open(path, err)) << err;
  std::vector<uint8_t> payload(kPacketBytes);
  for (size_t i = 0; i < payload.size(); ++i) payload[i] = static_cast<uint8_t>(i * 7);
  uint32_t src = 0, dst = 0;
  ASSERT_TRUE(parse_ipv4("192.168.1.201", src));
  ASSERT_TRUE(parse_ipv4("192.168.1.255", dst));
  ASSERT_TRUE(w.write_udp(1700000000.123456, src, dst, 2368, 2368, payload.data(), payload.size()));
  ASSERT_TRUE(w.write_udp(1700000000.9999996, src, dst, 3368, 3368, payload.data(), 512));
  ASSERT_TRUE(w.close());

  const auto bytes = slurp(path);
  ASSERT_EQ(bytes.size(), 24u + 2 * 16 + 2 * 42 + kPacketBytes + 512);
  EXPECT_EQ(bytes[0], 0xD4);  // a1b2c3d4 little-endian
  EXPECT_EQ(bytes[3], 0xA1);
  // IPv4 header checksum of the first frame: the one's complement sum over the header is FFFF.
  const uint8_t* ip = bytes.data() + 24 + 16 + 14;
  uint32_t sum = 0;
  for (int i = 0; i < 20; i += 2) sum += be16(ip + i);
  while (sum >> 16) sum = (sum & 0xFFFF) + (sum >> 16);
  EXPECT_EQ(sum, 0xFFFFu);
  EXPECT_EQ(be16(ip + 2), 20 + 8 + kPacketBytes);

  PcapReader r;
  ASSERT_TRUE(r.open(path, err)) << err;
  PcapDatagram d;
  ASSERT_TRUE(r.next(d));
  EXPECT_NEAR(d.t_s, 1700000000.123456, 1e-6);
  EXPECT_EQ(d.src_ip, src);
  EXPECT_EQ(d.dst_ip, dst);
  EXPECT_EQ(d.dst_port, 2368);
  ASSERT_EQ(d.payload.size(), kPacketBytes);
  EXPECT_TRUE(std::equal(d.payload.begin(), d.payload.end(), payload.begin()));
  ASSERT_TRUE(r.next(d));
  EXPECT_NEAR(d.t_s, 1700000001.0, 1e-6);  // rounding carried into the seconds
  EXPECT_EQ(d.dst_port, 3368);
  EXPECT_EQ(d.payload.size(), 512u);
  EXPECT_FALSE(r.next(d));
  EXPECT_EQ(r.counters().udp_datagrams, 2u);
  EXPECT_EQ(r.counters().truncated, 0u);
  std::remove(path.c_str());
}

TEST(Pcap, TruncatedFileIsCountedNotFatal) {
  const auto real = slurp(std::string(RHPOS_REAL_DATA_DIR) + "/velodyne_vlp16.pcap");
  ASSERT_GT(real.size(), 5000u);
  const std::string path = temp_path("truncated.pcap");
  {
    std::ofstream f(path, std::ios::binary);
    f.write(reinterpret_cast<const char*>(real.data()), 5000);  // cuts the fourth frame
  }
  PcapReader r;
  std::string err;
  ASSERT_TRUE(r.open(path, err)) << err;
  PcapDatagram d;
  int n = 0;
  while (r.next(d)) ++n;
  EXPECT_GE(n, 3);
  EXPECT_LT(n, 5);
  EXPECT_EQ(r.counters().truncated, 1u);
  EXPECT_NE(r.error().find("truncated pcap"), std::string::npos) << r.error();
  EXPECT_FALSE(r.next(d));  // stays at the end
  std::remove(path.c_str());
}

TEST(Pcap, NonUdpFramesSkippedAndCounted) {
  const std::string path = temp_path("mixed.pcap");
  {
    PcapWriter w;
    std::string err;
    ASSERT_TRUE(w.open(path, err));
    const uint8_t payload[4] = {1, 2, 3, 4};
    ASSERT_TRUE(w.write_udp(1.0, 0x0A000001, 0x0A000002, 1, 2368, payload, 4));
    ASSERT_TRUE(w.close());
  }
  auto bytes = slurp(path);
  // Append an ARP frame (ethertype 0806) of 42 bytes, then the UDP frame again.
  std::vector<uint8_t> arp(16 + 42, 0);
  arp[8] = arp[12] = 42;
  arp[16 + 12] = 0x08;
  arp[16 + 13] = 0x06;
  std::vector<uint8_t> udp(bytes.begin() + 24, bytes.end());
  bytes.insert(bytes.end(), arp.begin(), arp.end());
  bytes.insert(bytes.end(), udp.begin(), udp.end());
  {
    std::ofstream f(path, std::ios::binary);
    f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  }
  PcapReader r;
  std::string err;
  ASSERT_TRUE(r.open(path, err));
  PcapDatagram d;
  int n = 0;
  while (r.next(d)) {
    ++n;
    EXPECT_EQ(d.payload.size(), 4u);
  }
  EXPECT_EQ(n, 2);
  EXPECT_EQ(r.counters().skipped_non_udp, 1u);
  EXPECT_EQ(r.counters().frames, 3u);
  std::remove(path.c_str());
}

TEST(Pcap, RejectsNonPcapWithMessage) {
  const std::string path = temp_path("not.pcap");
  {
    std::ofstream f(path);
    f << "this is not a capture, just some text of enough length";
  }
  PcapReader r;
  std::string err;
  EXPECT_FALSE(r.open(path, err));
  EXPECT_NE(err.find("not a classic pcap file"), std::string::npos) << err;
  PcapReader missing;
  EXPECT_FALSE(missing.open(temp_path("does-not-exist.pcap"), err));
  EXPECT_NE(err.find("cannot open"), std::string::npos);
  std::remove(path.c_str());
}
