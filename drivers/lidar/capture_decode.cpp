#include "drivers/lidar/capture_decode.hpp"

#include <cmath>

#include "drivers/lidar/pcap_source.hpp"

namespace rhpos::lidar {

namespace {
std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += ch;
    } else if (c < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      out += buf;
    } else {
      out += ch;
    }
  }
  return out + "\"";
}
std::string json_number(double v, int decimals) {
  if (!std::isfinite(v)) return "null";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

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
  bool mismatch = false;
  for (const auto& u : r.units) mismatch = mismatch || u.profile.mismatch();
  std::string j = "{\n";
  j += "  \"data_packets\": " + std::to_string(r.data_packets) + ",\n";
  j += "  \"skipped_packets\": " + std::to_string(r.skipped_packets) + ",\n";
  j += "  \"bad_packets\": " + std::to_string(r.bad_packets) + ",\n";
  j += "  \"dropped_packets\": " + std::to_string(r.dropped_packets) + ",\n";
  j += "  \"revolutions\": " + std::to_string(r.revolutions) + ",\n";
  j += "  \"points\": " + std::to_string(r.points) + ",\n";
  j += "  \"first_azimuth_deg\": " + (r.first_azimuth_deg < 0 ? std::string("null") : json_number(r.first_azimuth_deg, 2)) + ",\n";
  j += "  \"profile_mismatch\": " + std::string(mismatch ? "true" : "false") + ",\n";
  j += "  \"findings\": [";
  for (size_t i = 0; i < r.findings.size(); ++i) j += (i ? ", " : "") + json_string(r.findings[i]);
  j += "],\n";
  j += "  \"pcap\": {\"frames\": " + std::to_string(r.reader.frames) +
       ", \"udp_datagrams\": " + std::to_string(r.reader.udp_datagrams) +
       ", \"non_udp_frames\": " + std::to_string(r.reader.skipped_non_udp) +
       ", \"short_frames\": " + std::to_string(r.reader.short_frames) +
       ", \"truncated\": " + std::to_string(r.reader.truncated) + "},\n";
  j += "  \"other_ports\": {";
  bool first = true;
  for (const auto& [port, n] : r.unrouted_by_port) {
    j += (first ? "" : ", ") + json_string(std::to_string(port)) + ": " + std::to_string(n);
    first = false;
  }
  j += "},\n  \"units\": [";
  for (size_t i = 0; i < r.units.size(); ++i) {
    const auto& u = r.units[i];
    j += std::string(i ? "," : "") + "\n    {\"unit\": " + std::to_string(i) + ", \"name\": " + json_string(u.name) +
         ", \"port\": " + std::to_string(u.port) + ",\n     \"counters\": {";
    for (size_t c = 0; c < u.counters.value.size(); ++c)
      j += std::string(c ? ", " : "") + json_string(counter_name(static_cast<Counter>(c))) + ": " +
           std::to_string(u.counters.value[c]);
    j += "},\n     \"first_azimuth_deg\": " +
         (u.first_azimuth_deg < 0 ? std::string("null") : json_number(u.first_azimuth_deg, 2)) +
         ", \"first_device_time_us\": " + std::to_string(u.first_device_time_us) +
         ", \"trailing_points\": " + std::to_string(u.trailing_points) +
         ", \"quiet\": " + (u.quiet ? "true" : "false") + ",\n     \"profile\": {\"name\": " +
         json_string(u.profile.profile) + ", \"evaluated\": " + (u.profile.evaluated ? "true" : "false") +
         ", \"packet_interval_us\": " + json_number(u.profile.packet_interval_us, 1) +
         ", \"expected_packet_interval_us\": " + json_number(u.profile.expected_packet_interval_us, 1) +
         ", \"block_step_deg\": " + json_number(u.profile.block_step_deg, 4) +
         ", \"expected_block_step_deg\": " + json_number(u.profile.expected_block_step_deg, 4) +
         ", \"interval_mismatch\": " + (u.profile.interval_mismatch ? "true" : "false") +
         ", \"step_mismatch\": " + (u.profile.step_mismatch ? "true" : "false") +
         ", \"finding\": " + json_string(u.profile.finding()) + "}}";
  }
  j += "\n  ]\n}\n";
  return j;
}

std::string capture_summary_text(const CaptureDecodeResult& r) {
  std::string s = std::to_string(r.data_packets) + " data packets, " + std::to_string(r.skipped_packets) +
                  " skipped, " + std::to_string(r.bad_packets) + " bad, " + std::to_string(r.dropped_packets) +
                  " dropped; " + std::to_string(r.revolutions) + " revolutions; " + std::to_string(r.points) +
                  " points; first azimuth " +
                  (r.first_azimuth_deg < 0 ? std::string("none") : json_number(r.first_azimuth_deg, 2) + " deg") +
                  "\n";
  for (const auto& f : r.findings) s += "finding: " + f + "\n";
  return s;
}

}  // namespace rhpos::lidar
