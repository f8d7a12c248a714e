#include "drivers/lidar/capture_decode.hpp"

#include <cmath>
#include <cstdio>

#include "config/json.hpp"
#include "drivers/lidar/pcap_source.hpp"

namespace rhpos::lidar {

namespace {
/// Ports carrying data-sized payloads, for a capture decoded without a port given.
std::vector<int> data_ports(const std::string& path) {
  PcapReader r;
  std::string error;
  std::vector<int> ports;
  if (!r.open(path, error)) return ports;
  std::map<uint16_t, uint64_t> count;
  PcapDatagram d;
  while (r.next(d))
    if (d.payload.size() == kPacketBytes) ++count[d.dst_port];
  for (const auto& [port, n] : count) ports.push_back(port);
  return ports;
}
}  // namespace

void write_point_csv_header(std::FILE* csv) {
  std::fputs("unit,revolution,ring,azimuth_deg,range_m,x,y,z,reflectivity,t_s\n", csv);
}

void write_point_csv_row(std::FILE* csv, const perception::Revolution& rev, const perception::LidarPoint& p) {
  std::fprintf(csv, "%d,%llu,%u,%.3f,%.3f,%.4f,%.4f,%.4f,%u,%.6f\n", rev.unit,
               static_cast<unsigned long long>(rev.index), static_cast<unsigned>(p.ring), p.azimuth_deg, p.range_m,
               p.x_m, p.y_m, p.z_m, static_cast<unsigned>(p.reflectivity), p.t_s);
}

CaptureDecodeResult decode_capture(const std::string& path, const CaptureDecodeOptions& options, std::FILE* csv) {
  CaptureDecodeResult result;
  config::Lidar lidar;
  if (options.lidar) {
    lidar = *options.lidar;
  } else {
    std::vector<int> ports = options.ports.empty() ? data_ports(path) : options.ports;
    if (ports.empty()) ports.push_back(2368);  // nothing data-sized: still report what the capture holds
    for (const int port : ports) {
      config::LidarUnit u;
      u.name = "port" + std::to_string(port);
      u.port = port;
      u.profile = options.profile;
      u.cut_angle_deg = options.cut_angle_deg;
      u.return_mode = options.return_mode;
      lidar.units.push_back(u);
    }
  }
  PcapSource source(lidar);
  if (!source.open(path, result.error)) return result;
  result.opened = true;

  std::vector<uint64_t> trailing(source.unit_count(), 0);
  if (csv) write_point_csv_header(csv);
  const RevolutionSink sink = [&](perception::Revolution& rev) {
    result.points += rev.points.size();
    if (csv)
      for (const auto& p : rev.points) write_point_csv_row(csv, rev, p);
  };
  source.run(sink);
  for (size_t i = 0; i < source.unit_count(); ++i)
    source.unit(i).flush([&](perception::Revolution& rev) {
      trailing[i] = rev.points.size();
      sink(rev);
    });

  result.reader = source.reader_counters();
  result.reader_error = source.reader_error();
  result.unrouted_by_port = source.unrouted_by_port();
  result.skipped_packets = source.unrouted();
  for (size_t i = 0; i < source.unit_count(); ++i) {
    const UnitDecoder& u = source.unit(i);
    CaptureUnitSummary s;
    s.name = u.name();
    s.port = u.unit().port;
    s.counters = u.counters();
    s.profile = u.profile_check();
    s.first_azimuth_deg = u.first_azimuth_deg();
    s.first_device_time_us = u.first_device_time_us();
    s.trailing_points = trailing[i];
    s.quiet = u.quiet();
    result.data_packets += s.counters[Counter::kPackets];
    result.skipped_packets += s.counters[Counter::kSkippedNonData];
    result.bad_packets += s.counters.bad_packets();
    result.dropped_packets += s.counters[Counter::kOutOfOrder] + s.counters[Counter::kRepeated];
    result.revolutions += s.counters[Counter::kRevolutions];
    if (result.first_azimuth_deg < 0) result.first_azimuth_deg = s.first_azimuth_deg;
    if (s.profile.mismatch()) result.findings.push_back(s.name + ": " + s.profile.finding());
    if (s.counters[Counter::kPackets] == 0)
      result.findings.push_back(s.name + ": no data packet decoded on port " + std::to_string(s.port));
    result.units.push_back(s);
  }
  if (result.reader.truncated) result.findings.push_back(result.reader_error);
  return result;
}

std::string capture_summary_json(const CaptureDecodeResult& r) {
  using json::Value;
  bool mismatch = false;
  for (const auto& u : r.units) mismatch = mismatch || u.profile.mismatch();
  auto azimuth = [](double deg) { return deg < 0 ? Value() : json::rounded(deg, 2); };
  Value other_ports = Value::object();
  for (const auto& [port, n] : r.unrouted_by_port) other_ports[std::to_string(port)] = n;
  Value units = Value::array();
  for (size_t i = 0; i < r.units.size(); ++i) {
    const auto& u = r.units[i];
    Value counters = Value::object();
    for (size_t c = 0; c < u.counters.value.size(); ++c)
      counters[counter_name(static_cast<Counter>(c))] = u.counters.value[c];
    units.push_back({{"unit", i},
                     {"name", u.name},
                     {"port", u.port},
                     {"counters", counters},
                     {"first_azimuth_deg", azimuth(u.first_azimuth_deg)},
                     {"first_device_time_us", u.first_device_time_us},
                     {"trailing_points", u.trailing_points},
                     {"quiet", u.quiet},
                     {"profile",
                      {{"name", u.profile.profile},
                       {"evaluated", u.profile.evaluated},
                       {"packet_interval_us", json::rounded(u.profile.packet_interval_us, 1)},
                       {"expected_packet_interval_us", json::rounded(u.profile.expected_packet_interval_us, 1)},
                       {"block_step_deg", json::rounded(u.profile.block_step_deg, 4)},
                       {"expected_block_step_deg", json::rounded(u.profile.expected_block_step_deg, 4)},
                       {"interval_mismatch", u.profile.interval_mismatch},
                       {"step_mismatch", u.profile.step_mismatch},
                       {"finding", u.profile.finding()}}}});
  }
  const Value j = {{"data_packets", r.data_packets},
                   {"skipped_packets", r.skipped_packets},
                   {"bad_packets", r.bad_packets},
                   {"dropped_packets", r.dropped_packets},
                   {"revolutions", r.revolutions},
                   {"points", r.points},
                   {"first_azimuth_deg", azimuth(r.first_azimuth_deg)},
                   {"profile_mismatch", mismatch},
                   {"findings", r.findings},
                   {"pcap",
                    {{"frames", r.reader.frames},
                     {"udp_datagrams", r.reader.udp_datagrams},
                     {"non_udp_frames", r.reader.skipped_non_udp},
                     {"short_frames", r.reader.short_frames},
                     {"truncated", r.reader.truncated}}},
                   {"other_ports", other_ports},
                   {"units", units}};
  return json::dump(j, 2) + "\n";
}

std::string capture_summary_text(const CaptureDecodeResult& r) {
  char azimuth[32];
  std::snprintf(azimuth, sizeof azimuth, "%.2f deg", r.first_azimuth_deg);
  std::string s = std::to_string(r.data_packets) + " data packets, " + std::to_string(r.skipped_packets) +
                  " skipped, " + std::to_string(r.bad_packets) + " bad, " + std::to_string(r.dropped_packets) +
                  " dropped; " + std::to_string(r.revolutions) + " revolutions; " + std::to_string(r.points) +
                  " points; first azimuth " +
                  (r.first_azimuth_deg < 0 ? std::string("none") : std::string(azimuth)) +
                  "\n";
  for (const auto& f : r.findings) s += "finding: " + f + "\n";
  return s;
}

}  // namespace rhpos::lidar
