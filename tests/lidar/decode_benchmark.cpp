// Decode plus revolution assembly on one core: packets/s, points/s, and the multiple of three
// units' real-time rate: x_realtime_3units against 3 x 754 packets/s (the VLP-16 rate at 10 Hz),
// x_realtime_profile against what three units of the benchmarked profile send (gu16: 3 x 817/s;
// dual returns: twice as many packets).
//
//   build/tests/lidar/lidar_decode_benchmark --benchmark_min_time=2
//
// Every record of the synthetic packets has a return (384 points per packet: the worst case).

#include <benchmark/benchmark.h>

#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "drivers/lidar/decoder.hpp"
#include "drivers/lidar/pcap.hpp"
#include "tests/lidar/synthetic_stream.hpp"

using namespace rhpos;
using namespace rhpos::lidar;

namespace {

constexpr double kRealTimePacketsPerS = 3 * 754.0;

struct Feed {
  std::vector<std::vector<uint8_t>> payloads;
  std::vector<double> t_s;
  std::vector<int> unit;
  double period_s = 0;  ///< host time the whole feed spans
};

void patch_device_time(std::vector<uint8_t>& p, uint32_t base_us, uint32_t add_us) {
  const uint32_t t = (base_us + add_us) % 3600000000u;
  for (int i = 0; i < 4; ++i) p[kDeviceTimeOffset + i] = static_cast<uint8_t>(t >> (8 * i));
}

/// `profile_rate_packets_per_s`: what the three units of this feed really send (gu16 817/s per unit,
/// dual returns twice as many).
void run_feed(benchmark::State& state, const Feed& feed, std::vector<config::LidarUnit> units,
              double profile_rate_packets_per_s) {
  std::vector<std::unique_ptr<UnitDecoder>> dec;
  for (size_t i = 0; i < units.size(); ++i) dec.push_back(std::make_unique<UnitDecoder>(units[i], static_cast<int>(i)));
  std::vector<perception::LidarPoint> consumer;
  consumer.reserve(dec[0]->reserved_points());
  uint64_t revolutions = 0;
  const RevolutionSink sink = [&](perception::Revolution& r) {
    std::swap(r.points, consumer);
    ++revolutions;
  };
  auto payloads = feed.payloads;
  std::vector<uint32_t> base(payloads.size());
  for (size_t k = 0; k < payloads.size(); ++k) {
    RawPacket p;
    parse_packet(payloads[k].data(), payloads[k].size(), p);
    base[k] = p.device_time_us;
  }
  uint64_t packets = 0, iteration = 0;
  const uint64_t points_before = [&] {
    uint64_t n = 0;
    for (auto& d : dec) n += d->counters()[Counter::kPoints];
    return n;
  }();
  for (auto _ : state) {
    // Each pass continues the previous one in device and host time, as a longer recording would.
    const uint32_t add_us = static_cast<uint32_t>(iteration * feed.period_s * 1e6);
    const double add_s = static_cast<double>(add_us) * 1e-6;
    for (size_t k = 0; k < payloads.size(); ++k) {
      patch_device_time(payloads[k], base[k], add_us);
      dec[feed.unit[k]]->push(payloads[k], feed.t_s[k] + add_s, sink);
    }
    packets += payloads.size();
    ++iteration;
  }
  uint64_t points = 0, decoded = 0;
  for (auto& d : dec) {
    points += d->counters()[Counter::kPoints];
    decoded += d->counters()[Counter::kPackets];
  }
  points -= points_before;
  if (decoded != packets) state.SkipWithError("not every packet decoded: the feed is broken");
  state.SetItemsProcessed(static_cast<int64_t>(packets));
  state.counters["packets_per_s"] = benchmark::Counter(static_cast<double>(packets), benchmark::Counter::kIsRate);
  state.counters["points_per_s"] = benchmark::Counter(static_cast<double>(points), benchmark::Counter::kIsRate);
  state.counters["x_realtime_3units"] =
      benchmark::Counter(static_cast<double>(packets) / kRealTimePacketsPerS, benchmark::Counter::kIsRate);
  state.counters["x_realtime_profile"] =
      benchmark::Counter(static_cast<double>(packets) / profile_rate_packets_per_s, benchmark::Counter::kIsRate);
  state.counters["revolutions"] = static_cast<double>(revolutions);
}

/// Three units of one profile, interleaved as they arrive on the wire, 10 Hz, 2 s.
void BM_DecodeAssembleThreeUnits(benchmark::State& state) {
  const auto profile = state.range(0) == 0 ? config::LidarProfile::kGu16 : config::LidarProfile::kVlp16;
  const bool dual = state.range(1) != 0;
  std::vector<config::LidarUnit> units(3);
  std::vector<testing::SyntheticStream> streams;
  for (int u = 0; u < 3; ++u) {
    units[u].name = std::string(1, static_cast<char>('a' + u));
    units[u].profile = profile;
    units[u].port = 2368 + 1000 * u;
    units[u].return_mode = dual ? config::ReturnMode::kDual : config::ReturnMode::kStrongest;
    testing::SyntheticStream s{timing_profile(profile)};
    s.azimuth_cdeg = 12000.0 * u;
    s.host_s = 100.0 + 0.0001 * u;
    s.return_mode = dual ? kReturnModeDual : kReturnModeStrongest;
    streams.push_back(s);
  }
  Feed feed;
  const int per_unit = static_cast<int>(2.0e6 / streams[0].packet_interval_us());
  for (int i = 0; i < per_unit; ++i)
    for (int u = 0; u < 3; ++u) {
      double t = 0;
      feed.payloads.push_back(streams[u].next(t));
      feed.t_s.push_back(t);
      feed.unit.push_back(u);
    }
  feed.period_s = per_unit * streams[0].packet_interval_us() * 1e-6;
  run_feed(state, feed, units, 3 * 1e6 / streams[0].packet_interval_us());
}
BENCHMARK(BM_DecodeAssembleThreeUnits)
    ->ArgNames({"vlp16", "dual"})
    ->Args({0, 0})
    ->Args({1, 0})
    ->Args({1, 1})
    ->Unit(benchmark::kMillisecond);

/// The real VLP-16 capture (84 data packets), repeated.
void BM_DecodeRealVlp16Capture(benchmark::State& state) {
  PcapReader r;
  std::string err;
  if (!r.open(std::string(RHPOS_REAL_DATA_DIR) + "/velodyne_vlp16.pcap", err)) {
    state.SkipWithError(err.c_str());
    return;
  }
  Feed feed;
  PcapDatagram d;
  double first = -1, last = 0;
  while (r.next(d)) {
    if (d.payload.size() != kPacketBytes) continue;
    if (first < 0) first = d.t_s;
    last = d.t_s;
    feed.payloads.emplace_back(d.payload.begin(), d.payload.end());
    feed.t_s.push_back(d.t_s);
    feed.unit.push_back(0);
  }
  feed.period_s = (last - first) + 1327.104e-6;
  config::LidarUnit u;
  u.profile = config::LidarProfile::kVlp16;
  run_feed(state, feed, {u}, kRealTimePacketsPerS);
}
BENCHMARK(BM_DecodeRealVlp16Capture)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
