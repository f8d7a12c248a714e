#include "drivers/lidar/decoder.hpp"

#include <gtest/gtest.h>
#include <spdlog/sinks/ringbuffer_sink.h>

#include <chrono>
#include <thread>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <vector>

#include "drivers/lidar/pcap.hpp"
#include "drivers/lidar/pcap_source.hpp"
#include "tests/lidar/synthetic_stream.hpp"

using namespace rhpos;
using namespace rhpos::lidar;
using rhpos::lidar::testing::SyntheticStream;

namespace {

config::LidarUnit vlp16_unit() {
  config::LidarUnit u;
  u.name = "test";
  u.profile = config::LidarProfile::kVlp16;
  u.port = 2368;
  return u;
}

SyntheticStream vlp16_stream(double start_deg) {
  SyntheticStream s{timing_profile(config::LidarProfile::kVlp16)};
  s.azimuth_cdeg = start_deg * 100.0;
  return s;
}

struct Collected {
  std::vector<perception::Revolution> revolutions;
  RevolutionSink sink() {
    return [this](perception::Revolution& r) { revolutions.push_back(r); };
  }
};

/// Pushes the stream's next packet with its receive time.
PacketOutcome push_next(UnitDecoder& dec, SyntheticStream& stream, const RevolutionSink& sink, double* t_out = nullptr) {
  double t = 0;
  const auto wire = stream.next(t);
  if (t_out) *t_out = t;
  return dec.push(wire, t, sink);
}

std::vector<perception::LidarPoint> all_points(const Collected& c) {
  std::vector<perception::LidarPoint> out;
  for (const auto& r : c.revolutions) out.insert(out.end(), r.points.begin(), r.points.end());
  return out;
}

}  // namespace

TEST(Decoder, PointGeometryTimeAndInterpolation) {
  auto stream = vlp16_stream(10.0);
  const double t_first_firing = stream.host_s;
  UnitDecoder dec(vlp16_unit(), 2);
  Collected got;
  double t_recv = 0;
  const auto wire = stream.next(t_recv);
  ASSERT_EQ(dec.push(wire, t_recv, got.sink()), PacketOutcome::kDecoded);
  EXPECT_TRUE(got.revolutions.empty());
  ASSERT_TRUE(dec.flush(got.sink()));
  ASSERT_EQ(got.revolutions.size(), 1u);
  EXPECT_EQ(got.revolutions[0].unit, 2);
  const auto& pts = got.revolutions[0].points;
  ASSERT_EQ(pts.size(), static_cast<size_t>(kBlocksPerPacket * kRecordsPerBlock));

  RawPacket raw;
  ASSERT_EQ(parse_packet(wire.data(), wire.size(), raw), PacketError::kNone);
  const auto& prof = timing_profile(config::LidarProfile::kVlp16);
  for (int b = 0; b < kBlocksPerPacket; ++b) {
    const int az = raw.blocks[b].azimuth_cdeg;
    const int d = b + 1 < kBlocksPerPacket ? raw.blocks[b + 1].azimuth_cdeg - az : az - raw.blocks[b - 1].azimuth_cdeg;
    for (int k = 0; k < kRecordsPerBlock; ++k) {
      const auto& p = pts[b * kRecordsPerBlock + k];
      const int laser = k % kLasers;
      const double range = raw.blocks[b].records[k].distance_2mm * 0.002;
      const double az_deg = (az + d * record_azimuth_fraction(prof, k)) / 100.0;
      const auto xyz = unit_frame_point(range, kStandardElevationDeg[laser], az_deg);
      ASSERT_EQ(p.ring, laser);
      EXPECT_NEAR(p.range_m, SyntheticStream::range_m(laser, az), 0.0011);
      EXPECT_NEAR(p.azimuth_deg, az_deg, 1e-4) << "block " << b << " record " << k;
      EXPECT_NEAR(p.x_m, xyz.x_m, 2e-5);
      EXPECT_NEAR(p.y_m, xyz.y_m, 2e-5);
      EXPECT_NEAR(p.z_m, xyz.z_m, 2e-5);
      EXPECT_EQ(p.reflectivity, k);
      EXPECT_NEAR(p.t_s, t_first_firing + stream.latency_s + record_time_offset_us(prof, b, k, kReturnModeStrongest) * 1e-6,
                  1e-7);
    }
  }
  // The first packet seeds the time mapping with its own latency; later ones keep the smallest.
  EXPECT_NEAR(pts.front().t_s, t_first_firing + stream.latency_s, 1e-6);
  EXPECT_NEAR(dec.first_azimuth_deg(), 10.0, 1e-9);
  EXPECT_EQ(dec.counters()[Counter::kPackets], 1u);
  EXPECT_EQ(dec.counters()[Counter::kPoints], 384u);
  EXPECT_EQ(dec.counters()[Counter::kRevolutions], 0u);  // flush is not a revolution closed at the cut
}

TEST(Decoder, PointTimesIgnoreReceiveJitter) {
  auto stream = vlp16_stream(0.0);
  UnitDecoder dec(vlp16_unit(), 0);
  Collected got;
  const double t0 = stream.host_s;
  for (int i = 0; i < 40; ++i) {
    double t_recv = 0;
    const auto wire = stream.next(t_recv);
    // Network and scheduling delay of 0-3 ms on top of the 0.2 ms latency floor.
    const double jitter = (i % 7 == 3) ? 0.0 : 0.0005 * (i % 7);
    dec.push(wire, t_recv + jitter, got.sink());
  }
  dec.flush(got.sink());
  const auto pts = all_points(got);
  ASSERT_FALSE(pts.empty());
  // Packet i's first firing is at t0 + i * interval; the mapping follows the fastest packets.
  const auto& prof = timing_profile(config::LidarProfile::kVlp16);
  const double interval = prof.packet_interval_us() * 1e-6;
  const auto& last = pts.back();
  const double expected_last = t0 + 39 * interval + record_time_offset_us(prof, 11, 31, kReturnModeStrongest) * 1e-6;
  EXPECT_NEAR(last.t_s, expected_last + stream.latency_s, 2e-5);
}

TEST(Decoder, ElevationTableAndOffsetsFromConfiguration) {
  auto unit = vlp16_unit();
  for (int l = 0; l < kLasers; ++l) unit.elevation_deg.push_back(-15.0 + 2.0 * l);
  unit.azimuth_offset_deg = 1.5;
  unit.distance_offset_m = 0.1;
  UnitDecoder dec(unit, 0);
  auto stream = vlp16_stream(100.0);
  Collected got;
  double t = 0;
  const auto wire = stream.next(t);
  dec.push(wire, t, got.sink());
  dec.flush(got.sink());
  RawPacket raw;
  ASSERT_EQ(parse_packet(wire.data(), wire.size(), raw), PacketError::kNone);
  const auto& pts = got.revolutions.at(0).points;
  ASSERT_EQ(pts.size(), 384u);
  for (int k = 0; k < kRecordsPerBlock; ++k) {
    const auto& p = pts[k];  // block 0
    const double r = raw.blocks[0].records[k].distance_2mm * 0.002 + 0.1;
    const double e = (-15.0 + 2.0 * (k % kLasers)) * M_PI / 180.0;
    EXPECT_NEAR(p.range_m, r, 1e-5);
    EXPECT_NEAR(p.z_m, r * std::sin(e), 2e-5);
  }
  EXPECT_NEAR(pts[0].azimuth_deg, raw.blocks[0].azimuth_cdeg / 100.0 + 1.5, 1e-4);
  EXPECT_NEAR(std::atan2(pts[0].x_m, pts[0].y_m) * 180.0 / M_PI, raw.blocks[0].azimuth_cdeg / 100.0 + 1.5, 1e-3);
}

TEST(Decoder, DualReturnModes) {
  for (const auto keep : {config::ReturnMode::kStrongest, config::ReturnMode::kLast, config::ReturnMode::kDual}) {
    auto unit = vlp16_unit();
    unit.return_mode = keep;
    UnitDecoder dec(unit, 0);
    auto stream = vlp16_stream(50.0);
    stream.return_mode = kReturnModeDual;
    Collected got;
    for (int i = 0; i < 30; ++i) {
      double t = 0;
      const auto wire = stream.next(t);
      ASSERT_EQ(dec.push(wire, t, got.sink()), PacketOutcome::kDecoded);
    }
    dec.flush(got.sink());
    const auto pts = all_points(got);
    const size_t per_packet = keep == config::ReturnMode::kDual ? 384 : 192;
    ASSERT_EQ(pts.size(), 30 * per_packet);
    for (const auto& p : pts) {
      const double strongest = SyntheticStream::range_m(p.ring, p.azimuth_deg * 100.0);
      const bool is_last = std::fabs(p.range_m - (strongest + 1.0)) < 0.01;
      const bool is_strongest = std::fabs(p.range_m - strongest) < 0.01;
      if (keep == config::ReturnMode::kStrongest) {
        EXPECT_TRUE(is_strongest) << p.range_m;
      }
      if (keep == config::ReturnMode::kLast) {
        EXPECT_TRUE(is_last) << p.range_m;
      }
      if (keep == config::ReturnMode::kDual) {
        EXPECT_TRUE(is_strongest || is_last);
        EXPECT_EQ(p.return_index, is_last ? 1 : 0);
      }
    }
    // Dual packets come twice as often; the check knows it.
    const auto check = dec.profile_check();
    EXPECT_TRUE(check.evaluated);
    EXPECT_FALSE(check.mismatch()) << check.finding();
  }
}

TEST(Decoder, RevolutionsCutAtTheConfiguredAngle) {
  auto unit = vlp16_unit();
  unit.cut_angle_deg = 90.0;
  UnitDecoder dec(unit, 1);
  auto stream = vlp16_stream(200.0);
  Collected got;
  const int packets = static_cast<int>(3.2 * 1e6 / (10.0 * timing_profile(unit.profile).packet_interval_us()));
  for (int i = 0; i < packets; ++i) {
    double t = 0;
    const auto wire = stream.next(t);
    dec.push(wire, t, got.sink());
  }
  // Starting at 200 degree, 3.2 turns pass 90 degree three times.
  ASSERT_EQ(got.revolutions.size(), 3u);
  EXPECT_EQ(dec.counters()[Counter::kRevolutions], 3u);
  for (size_t i = 0; i < got.revolutions.size(); ++i) {
    const auto& r = got.revolutions[i];
    EXPECT_EQ(r.index, i);
    EXPECT_EQ(r.unit, 1);
    ASSERT_FALSE(r.points.empty());
    EXPECT_NEAR(r.points.back().azimuth_deg, 90.0, 0.5);
    EXPECT_LT(r.points.back().azimuth_deg, 90.0);
    EXPECT_DOUBLE_EQ(r.t_start_s, r.points.front().t_s);
    EXPECT_DOUBLE_EQ(r.t_end_s, r.points.back().t_s);
    if (i > 0) {  // full turns: start just past the cut, last 0.1 s, every record a point
      EXPECT_GE(r.points.front().azimuth_deg, 90.0);
      EXPECT_NEAR(r.points.front().azimuth_deg, 90.0, 0.5);
      EXPECT_NEAR(r.t_end_s - r.t_start_s, 0.1, 0.002);
      EXPECT_NEAR(static_cast<double>(r.points.size()), 0.1 / (1.327104e-3) * 384, 384);
      EXPECT_NEAR(r.t_start_s, got.revolutions[i - 1].t_end_s, 1e-4);
      for (size_t k = 1; k < r.points.size(); ++k) ASSERT_GE(r.points[k].t_s, r.points[k - 1].t_s);
    }
  }
  // The first revolution began mid-turn, at 200 degree.
  EXPECT_NEAR(got.revolutions[0].points.front().azimuth_deg, 200.0, 0.01);
  EXPECT_LE(got.revolutions[0].points.size(), dec.reserved_points());
}

TEST(Decoder, ProfileCheckFlagsTheWrongModel) {
  {  // VLP-16 timing decoded as gu16: the interval does not fit, vlp16 does.
    auto unit = vlp16_unit();
    unit.profile = config::LidarProfile::kGu16;
    UnitDecoder dec(unit, 0);
    auto stream = vlp16_stream(0);
    double t = 0;
    for (int i = 0; i < 10; ++i) push_next(dec, stream, {}, &t);
    EXPECT_FALSE(dec.profile_check().evaluated);  // too few packets for a verdict
    for (int i = 0; i < 30; ++i) push_next(dec, stream, {}, &t);
    const auto c = dec.profile_check();
    EXPECT_TRUE(c.evaluated);
    EXPECT_TRUE(c.interval_mismatch);
    EXPECT_FALSE(c.step_mismatch);
    EXPECT_NEAR(c.packet_interval_us, 1327.1, 0.5);
    EXPECT_NE(c.finding().find("fits the vlp16 profile"), std::string::npos) << c.finding();
    EXPECT_NE(dec.status_line().find("PROFILE MISMATCH"), std::string::npos);
  }
  {  // Right profile: no finding.
    UnitDecoder dec(vlp16_unit(), 0);
    auto stream = vlp16_stream(0);
    double t = 0;
    for (int i = 0; i < 40; ++i) push_next(dec, stream, {}, &t);
    EXPECT_TRUE(dec.profile_check().evaluated);
    EXPECT_FALSE(dec.profile_check().mismatch()) << dec.profile_check().finding();
    EXPECT_EQ(dec.profile_check().finding(), "");
  }
  {  // A 32-laser unit's timing (46.08 us per block): both the interval and the step are off.
    UnitDecoder dec(vlp16_unit(), 0);
    SyntheticStream s{TimingProfile{"hdl32", 23.04, 1.152}};
    double t = 0;
    for (int i = 0; i < 40; ++i) push_next(dec, s, {}, &t);
    const auto c = dec.profile_check();
    EXPECT_TRUE(c.interval_mismatch);
    EXPECT_TRUE(c.step_mismatch);
    EXPECT_NEAR(c.packet_interval_us, 553.0, 0.5);
    EXPECT_NE(c.finding().find("no 16-line profile fits"), std::string::npos) << c.finding();
  }
}

TEST(Decoder, BadPayloadsAreCountedAndNothingElseIsLost) {
  UnitDecoder dec(vlp16_unit(), 0);
  auto stream = vlp16_stream(0);
  Collected got;
  double t = 0;
  auto wire = stream.next(t);
  ASSERT_EQ(dec.push(wire, t, got.sink()), PacketOutcome::kDecoded);

  std::vector<uint8_t> odd(1000, 0xFF);
  EXPECT_EQ(dec.push(odd, t, got.sink()), PacketOutcome::kBad);
  std::vector<uint8_t> position(512, 0);
  EXPECT_EQ(dec.push(position, t, got.sink()), PacketOutcome::kSkipped);
  EXPECT_EQ(dec.push({}, t, got.sink()), PacketOutcome::kBad);

  wire = stream.next(t);
  wire[3 * kBlockBytes + 1] = 0xDD;
  EXPECT_EQ(dec.push(wire, t, got.sink()), PacketOutcome::kBad);
  wire = stream.next(t);
  wire[9 * kBlockBytes + 2] = 0xFF;
  wire[9 * kBlockBytes + 3] = 0xFF;  // azimuth 65535
  EXPECT_EQ(dec.push(wire, t, got.sink()), PacketOutcome::kBad);
  wire = stream.next(t);
  EXPECT_EQ(dec.push(wire, t, got.sink()), PacketOutcome::kDecoded);

  const auto c = dec.counters();
  EXPECT_EQ(c[Counter::kBadSize], 2u);
  EXPECT_EQ(c[Counter::kSkippedNonData], 1u);
  EXPECT_EQ(c[Counter::kBadFlag], 1u);
  EXPECT_EQ(c[Counter::kBadAzimuth], 1u);
  EXPECT_EQ(c.bad_packets(), 4u);
  EXPECT_EQ(c[Counter::kPackets], 2u);
  EXPECT_EQ(c[Counter::kPoints], 0u);  // counted when handed out
  dec.flush(got.sink());
  EXPECT_EQ(dec.counters()[Counter::kPoints], 768u);
  EXPECT_EQ(all_points(got).size(), 768u);
  // Two bad packets in between are lost packets to the azimuth continuity.
  EXPECT_EQ(c[Counter::kAzimuthJumps], 1u);
}

TEST(Decoder, AzimuthJumpOutOfOrderAndRepeatedPackets) {
  UnitDecoder dec(vlp16_unit(), 0);
  auto stream = vlp16_stream(0);
  Collected got;
  std::vector<std::vector<uint8_t>> p;
  std::vector<double> t;
  for (int i = 0; i < 20; ++i) {
    double tr = 0;
    p.push_back(stream.next(tr));
    t.push_back(tr);
  }
  auto push = [&](int i) { return dec.push(p[i], t[i], got.sink()); };
  EXPECT_EQ(push(0), PacketOutcome::kDecoded);
  EXPECT_EQ(push(1), PacketOutcome::kDecoded);
  EXPECT_EQ(push(3), PacketOutcome::kDecoded);  // packet 2 lost: one jump
  EXPECT_EQ(dec.push(p[2], t[3] + 1e-5, got.sink()), PacketOutcome::kDropped);  // arrives late
  EXPECT_EQ(dec.push(p[3], t[3] + 2e-5, got.sink()), PacketOutcome::kDropped);  // again
  for (int i = 4; i < 10; ++i) EXPECT_EQ(push(i), PacketOutcome::kDecoded);
  for (int i = 15; i < 20; ++i) EXPECT_EQ(push(i), PacketOutcome::kDecoded);  // five lost: one jump
  const auto c = dec.counters();
  EXPECT_EQ(c[Counter::kAzimuthJumps], 2u);
  EXPECT_EQ(c[Counter::kOutOfOrder], 1u);
  EXPECT_EQ(c[Counter::kRepeated], 1u);
  EXPECT_EQ(c[Counter::kPackets], 14u);
  dec.flush(got.sink());
  const auto pts = all_points(got);
  EXPECT_EQ(pts.size(), 14u * 384u);
  for (size_t k = 1; k < pts.size(); ++k) ASSERT_GE(pts[k].t_s, pts[k - 1].t_s);
}

TEST(Decoder, QuietUnitIsReportedAndRecovers) {
  UnitDecoder dec(vlp16_unit(), 0);  // silence_timeout_s 0.5
  auto stream = vlp16_stream(0);
  Collected got;
  double t = 0;
  EXPECT_FALSE(dec.check_quiet(50.0));  // nothing yet: the clock starts at the first check
  EXPECT_TRUE(dec.check_quiet(50.6));   // never heard from
  EXPECT_EQ(dec.counters()[Counter::kQuiet], 1u);
  for (int i = 0; i < 10; ++i) push_next(dec, stream, got.sink(), &t);
  EXPECT_FALSE(dec.quiet());
  EXPECT_FALSE(dec.check_quiet(t + 0.4));
  EXPECT_TRUE(dec.check_quiet(t + 0.6));
  EXPECT_TRUE(dec.check_quiet(t + 5.0));
  EXPECT_EQ(dec.counters()[Counter::kQuiet], 2u);  // counted once per silence
  EXPECT_NE(dec.status_line().find("QUIET"), std::string::npos);
  // Back after 2 s: the stale partial turn is dropped, not glued to the new points.
  stream.host_s += 2.0;
  stream.device_us += 2e6;
  stream.azimuth_cdeg = 18000;
  push_next(dec, stream, got.sink(), &t);
  EXPECT_FALSE(dec.quiet());
  EXPECT_EQ(dec.counters()[Counter::kDroppedPartial], 1u);
  EXPECT_EQ(dec.counters()[Counter::kAzimuthJumps], 0u);
  dec.flush(got.sink());
  ASSERT_EQ(got.revolutions.size(), 1u);
  EXPECT_EQ(got.revolutions[0].points.size(), 384u);
}

TEST(Decoder, DeviceClockResetReseedsTheTimeMapping) {
  UnitDecoder dec(vlp16_unit(), 0);
  auto stream = vlp16_stream(0);
  Collected got;
  double t = 0;
  for (int i = 0; i < 5; ++i) push_next(dec, stream, got.sink(), &t);
  stream.device_us += 600e6;  // the device clock steps ten minutes; the host does not
  for (int i = 0; i < 5; ++i) push_next(dec, stream, got.sink(), &t);
  EXPECT_EQ(dec.counters()[Counter::kTimeResets], 1u);
  EXPECT_EQ(dec.counters()[Counter::kPackets], 10u);
  dec.flush(got.sink());
  const auto pts = all_points(got);
  // Point times stay on the host clock (the fixed network latency cannot be seen, so it stays in):
  // the last record fired 20.7 us before the packet's end.
  const double last_firing_us = 11 * 110.592 + 55.296 + 15 * 2.304;
  EXPECT_NEAR(pts.back().t_s, t - (1327.104 - last_firing_us) * 1e-6, 1e-6);
}

TEST(Decoder, TruncatedCaptureAndRoutingByPort) {
  const std::string path = std::string(RHPOS_BINARY_DIR) + "/lidar_decoder_test_two_units.pcap";
  {
    PcapWriter w;
    std::string err;
    ASSERT_TRUE(w.open(path, err)) << err;
    auto a = vlp16_stream(0), b = vlp16_stream(180);
    b.host_s += 0.0003;
    for (int i = 0; i < 100; ++i) {
      double ta = 0, tb = 0;
      const auto pa = a.next(ta), pb = b.next(tb);
      ASSERT_TRUE(w.write_udp(ta, 0xC0A80101, 0xC0A801FF, 2368, 2368, pa.data(), pa.size()));
      ASSERT_TRUE(w.write_udp(tb, 0xC0A80102, 0xC0A801FF, 2368, 3368, pb.data(), pb.size()));
      if (i % 10 == 0) {
        const std::vector<uint8_t> pos(512, 0);
        ASSERT_TRUE(w.write_udp(ta, 0xC0A80101, 0xC0A801FF, 8308, 8308, pos.data(), pos.size()));
      }
    }
    ASSERT_TRUE(w.close());
  }
  std::vector<uint8_t> bytes;
  {
    std::ifstream f(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  }
  config::Lidar lidar;
  lidar.units = {vlp16_unit(), vlp16_unit()};
  lidar.units[1].name = "second";
  lidar.units[1].port = 3368;
  {
    PcapSource src(lidar);
    std::string err;
    ASSERT_TRUE(src.open(path, err)) << err;
    std::vector<int> revs(2, 0);
    src.run([&](perception::Revolution& r) { ++revs.at(r.unit); });
    EXPECT_EQ(src.unit(0).counters()[Counter::kPackets], 100u);
    EXPECT_EQ(src.unit(1).counters()[Counter::kPackets], 100u);
    EXPECT_EQ(src.unrouted(), 10u);
    EXPECT_EQ(src.unrouted_by_port().at(8308), 10u);
    EXPECT_EQ(revs[0], 1);  // 0 -> 360 degree crossed once in 100 packets (1.3 turns)
    EXPECT_EQ(revs[1], 1);
    EXPECT_NEAR(src.unit(1).first_azimuth_deg(), 180.0, 1e-9);
    EXPECT_EQ(src.unit(0).counters()[Counter::kTruncatedPcap], 0u);
  }
  // Cut inside the 51st data frame of the first unit.
  const size_t frame = 16 + 42 + kPacketBytes;
  bytes.resize(24 + 50 * 2 * frame + 5 * (16 + 42 + 512) + 700);
  {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  }
  PcapSource src(lidar);
  std::string err;
  ASSERT_TRUE(src.open(path, err)) << err;
  src.run({});
  EXPECT_EQ(src.unit(0).counters()[Counter::kPackets], 50u);
  EXPECT_EQ(src.unit(1).counters()[Counter::kPackets], 50u);
  EXPECT_EQ(src.unit(0).counters()[Counter::kTruncatedPcap], 1u);
  EXPECT_EQ(src.unit(1).counters()[Counter::kTruncatedPcap], 1u);
  EXPECT_NE(src.reader_error().find("truncated pcap"), std::string::npos);
  std::remove(path.c_str());
}

TEST(Decoder, MutatedAndRandomPayloadsNeverCrashAndAreAllAccountedFor) {
  auto unit = vlp16_unit();
  unit.return_mode = config::ReturnMode::kDual;
  unit.distance_offset_m = -0.5;  // some ranges become negative: dropped, not emitted
  UnitDecoder dec(unit, 0);
  auto stream = vlp16_stream(0);
  uint64_t state = 0x9E3779B97F4A7C15ull;
  auto rnd = [&] {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    return state;
  };
  uint64_t pushed = 0, points_out = 0;
  const RevolutionSink sink = [&](perception::Revolution& r) {
    for (const auto& p : r.points) {
      ASSERT_GT(p.range_m, 0.0f);
      ASSERT_GE(p.azimuth_deg, 0.0f);
      ASSERT_LT(p.azimuth_deg, 360.0f);
      ASSERT_LT(p.ring, kLasers);
    }
    points_out += r.points.size();
  };
  for (int i = 0; i < 3000; ++i) {
    double t = 0;
    auto wire = stream.next(t);
    switch (rnd() % 6) {
      case 0:  // a few random bytes anywhere, return mode and time stamp included
        for (int k = 0; k < 4; ++k) wire[rnd() % wire.size()] = static_cast<uint8_t>(rnd());
        break;
      case 1:  // random size
        wire.resize(rnd() % 2000);
        break;
      case 2:  // random valid azimuths
        for (int b = 0; b < kBlocksPerPacket; ++b) {
          const uint16_t az = static_cast<uint16_t>(rnd() % 36000);
          wire[b * kBlockBytes + 2] = static_cast<uint8_t>(az);
          wire[b * kBlockBytes + 3] = static_cast<uint8_t>(az >> 8);
        }
        break;
      case 3:  // dual mode byte on a single-return layout
        wire[kReturnModeOffset] = kReturnModeDual;
        break;
      default:
        break;
    }
    const double t_recv = (rnd() % 10 == 0) ? t + static_cast<double>(rnd() % 1000) * 1e-3 : t;
    dec.push(wire, t_recv, sink);
    ++pushed;
    if (i % 500 == 0) dec.check_quiet(t_recv);
  }
  dec.flush(sink);
  const auto c = dec.counters();
  EXPECT_EQ(c[Counter::kPackets] + c.bad_packets() + c[Counter::kSkippedNonData] + c[Counter::kOutOfOrder] +
                c[Counter::kRepeated],
            pushed);
  EXPECT_EQ(c[Counter::kPoints], points_out);
  EXPECT_GT(c[Counter::kPackets], 1000u);
  EXPECT_GT(c.bad_packets(), 100u);
  EXPECT_GT(c[Counter::kAzimuthJumps], 100u);
}

TEST(Decoder, RepeatedBadInputIsLoggedWithRateLimiting) {
  auto ring = std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(1000);
  auto log = logging::get("lidar");
  log->sinks().push_back(ring);
  UnitDecoder dec(vlp16_unit(), 0, /*log_repeat_interval_s=*/1.0);
  const std::vector<uint8_t> odd(700, 0);
  for (int i = 0; i < 500; ++i) dec.push(odd, 1.0 + i * 1e-3, {});
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));
  dec.push(odd, 2.0, {});
  log->sinks().pop_back();
  int lines = 0;
  bool summary = false;
  for (const auto& line : ring->last_formatted()) {
    if (line.find("payload of 700 bytes") == std::string::npos) continue;
    ++lines;
    summary = summary || line.find("499 more of this kind") != std::string::npos;
  }
  EXPECT_EQ(dec.counters()[Counter::kBadSize], 501u);
  EXPECT_EQ(lines, 2);  // the first, then one line summarising the 499 held back
  EXPECT_TRUE(summary);
}

TEST(Decoder, DeviceClockSteppingBackIsAResetNotEndlessDrops) {
  UnitDecoder dec(vlp16_unit(), 0);
  auto stream = vlp16_stream(0);
  Collected got;
  double t = 0;
  for (int i = 0; i < 20; ++i) push_next(dec, stream, got.sink(), &t);
  stream.device_us -= 300000;  // 0.3 s back, e.g. a PTP correction
  int dropped = 0;
  for (int i = 0; i < 40; ++i)
    if (push_next(dec, stream, got.sink(), &t) == PacketOutcome::kDropped) ++dropped;
  const auto c = dec.counters();
  EXPECT_EQ(dropped, 8);  // a short run is taken for late packets, then the clock is re-seeded
  EXPECT_EQ(c[Counter::kOutOfOrder], 8u);
  EXPECT_EQ(c[Counter::kTimeResets], 1u);
  EXPECT_EQ(c[Counter::kPackets], 52u);
  dec.flush(got.sink());
  const auto pts = all_points(got);
  for (size_t k = 1; k < pts.size(); ++k) ASSERT_GE(pts[k].t_s, pts[k - 1].t_s - 1e-9);
}

TEST(Decoder, TwoDeviceClocksOnOnePortAreASenderConflict) {
  UnitDecoder dec(vlp16_unit(), 0);
  auto real = vlp16_stream(0);
  Collected got;
  double t = 0;
  for (int i = 0; i < 800; ++i) push_next(dec, real, got.sink(), &t);
  const size_t clean_revolutions = got.revolutions.size();
  ASSERT_GE(clean_revolutions, 9u);
  EXPECT_FALSE(dec.sender_conflict(t));

  // A second sender on the port, its clock 0.2 s ahead, interleaved packet by packet.
  auto spoof = vlp16_stream(90);
  spoof.device_us = real.device_us + 200000;
  spoof.host_s = real.host_s + 0.0003;
  bool raised_at_some_point = false;
  for (int i = 0; i < 400; ++i) {
    push_next(dec, real, got.sink(), &t);
    double ts = 0;
    const auto wire = spoof.next(ts);
    dec.push(wire, ts, got.sink());
    raised_at_some_point = raised_at_some_point || dec.sender_conflict(ts);
  }
  EXPECT_TRUE(raised_at_some_point);
  EXPECT_TRUE(dec.sender_conflict(t));
  EXPECT_EQ(dec.counters()[Counter::kSenderConflicts], 1u);  // one conflict, however long
  EXPECT_GT(dec.counters()[Counter::kConflictRevolutions], 0u);
  // The mixed stream gave no revolution once the conflict was raised (at most the one in progress).
  EXPECT_LE(got.revolutions.size(), clean_revolutions + 1);

  // The spoofer stops: the conflict lasts its hold-off, then revolutions come again.
  const double last_step_s = t;
  while (t < last_step_s + kConflictHoldOffS - 0.1) push_next(dec, real, got.sink(), &t);
  EXPECT_TRUE(dec.sender_conflict(t));
  const size_t before_end = got.revolutions.size();
  while (t < last_step_s + kConflictHoldOffS + 0.5) push_next(dec, real, got.sink(), &t);
  EXPECT_FALSE(dec.sender_conflict(t));
  dec.check_quiet(t);
  EXPECT_GT(got.revolutions.size(), before_end);
  EXPECT_EQ(dec.counters()[Counter::kSenderConflicts], 1u);
}

TEST(Decoder, OneClockStepBackIsNoSenderConflict) {
  UnitDecoder dec(vlp16_unit(), 0);
  auto stream = vlp16_stream(0);
  double t = 0;
  for (int i = 0; i < 20; ++i) push_next(dec, stream, {}, &t);
  for (int k = 0; k < 3; ++k) {  // three genuine steps back, a few seconds apart
    stream.device_us -= 300000;
    for (int i = 0; i < 3000; ++i) push_next(dec, stream, {}, &t);
  }
  EXPECT_EQ(dec.counters()[Counter::kTimeResets], 3u);
  EXPECT_EQ(dec.counters()[Counter::kSenderConflicts], 0u);
  EXPECT_FALSE(dec.sender_conflict(t));
}

TEST(Decoder, AFlippingProfileVerdictIsLoggedAtMostABurstPerInterval) {
  // A sender alternating two units' timing flips the verdict every window: the log must not follow.
  auto ring = std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(1000);
  auto log = logging::get("lidar");
  log->sinks().push_back(ring);
  UnitDecoder dec(vlp16_unit(), 0, /*log_repeat_interval_s=*/60.0);
  SyntheticStream wrong{TimingProfile{"hdl32", 23.04, 1.152}};
  auto right = vlp16_stream(0);
  double t = 0;
  int flips = 0;
  bool was_mismatch = false;
  for (int round = 0; round < 20; ++round) {
    SyntheticStream& s = round % 2 == 0 ? wrong : right;
    SyntheticStream& other = round % 2 == 0 ? right : wrong;
    s.device_us = other.device_us;
    s.host_s = other.host_s;
    for (int i = 0; i < 2 * static_cast<int>(kProfileWindowPackets); ++i) push_next(dec, s, {}, &t);
    if (dec.profile_check().mismatch() != was_mismatch) ++flips;
    was_mismatch = dec.profile_check().mismatch();
  }
  log->sinks().pop_back();
  int lines = 0;
  for (const auto& line : ring->last_formatted())
    if (line.find("lidar test: timing") != std::string::npos) ++lines;
  EXPECT_GE(flips, 10) << "the verdict followed the packets";
  EXPECT_LE(lines, static_cast<int>(logging::kPeerLogBurst)) << "at most a burst of verdict lines per interval";
  EXPECT_GE(lines, 2) << "the first changes are logged";
}

TEST(Decoder, ProfileMismatchClearsWhenThePacketsFitAgain) {
  UnitDecoder dec(vlp16_unit(), 0);
  // A 32-laser unit's timing on the port: a mismatch.
  SyntheticStream wrong{TimingProfile{"hdl32", 23.04, 1.152}};
  double t = 0;
  for (int i = 0; i < 100; ++i) push_next(dec, wrong, {}, &t);
  ASSERT_TRUE(dec.profile_check().mismatch());
  EXPECT_NE(dec.status_line().find("PROFILE MISMATCH"), std::string::npos);

  // The right unit again (its clock continues from the other's): the verdict follows the recent packets.
  auto right = vlp16_stream(0);
  right.device_us = wrong.device_us;
  right.host_s = wrong.host_s;
  for (int i = 0; i < 2 * static_cast<int>(kProfileWindowPackets); ++i) push_next(dec, right, {}, &t);
  EXPECT_TRUE(dec.profile_check().evaluated);
  EXPECT_FALSE(dec.profile_check().mismatch()) << dec.profile_check().finding();
  EXPECT_EQ(dec.status_line().find("PROFILE MISMATCH"), std::string::npos) << dec.status_line();

  // One dual-return packet slipped in among single-return ones leaves no lasting finding.
  right.return_mode = kReturnModeDual;
  push_next(dec, right, {}, &t);
  right.return_mode = kReturnModeStrongest;
  for (int i = 0; i < 100; ++i) push_next(dec, right, {}, &t);
  EXPECT_TRUE(dec.profile_check().evaluated);
  EXPECT_FALSE(dec.profile_check().mismatch()) << dec.profile_check().finding();
  EXPECT_FALSE(dec.profile_check().dual);
}
