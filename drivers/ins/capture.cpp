#include "config/json.hpp"
#include "drivers/ins/capture.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "drivers/ins/ins_log.hpp"

namespace rhpos::ins {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void note_error(CaptureSummary& s, uint64_t line_no, const Decoded& d) {
  if (d.outcome != Outcome::kBadChecksum && d.outcome != Outcome::kMalformed) return;
  if (s.first_errors.size() >= CaptureSummary::kMaxErrors) return;
  s.first_errors.push_back("line " + std::to_string(line_no) + ": " + d.error);
}

std::string_view trim_cr(std::string_view line) {
  while (!line.empty() && (line.back() == '\r' || line.back() == '\n')) line.remove_suffix(1);
  return line;
}

void cell(std::string& out, bool present, double v, int decimals) {
  out += ',';
  if (!present || !std::isfinite(v)) return;
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  out += buf;
}

json::Value counts(const SentenceCounts& c) {
  return {{"sentences", c.sentences}, {"used", c.used},           {"no_fix", c.no_fix},
          {"skipped", c.skipped},     {"bad_checksum", c.bad_checksum}, {"malformed", c.malformed}};
}

}  // namespace

CaptureSummary decode_capture(std::string_view bytes, const DecoderOptions& options,
                              const CaptureRecordHandler& on_record) {
  CaptureSummary summary;
  SentenceDecoder decoder(options);

  // Tell the format by the first meaningful line.
  for (size_t pos = 0; pos < bytes.size();) {
    const size_t nl = bytes.find('\n', pos);
    const std::string_view line = trim_cr(bytes.substr(pos, nl == std::string_view::npos ? nl : nl - pos));
    pos = nl == std::string_view::npos ? bytes.size() : nl + 1;
    if (line.empty() || line.front() == '#') continue;
    summary.format = has_ins_log_prefix(line) ? CaptureFormat::kInsLog : CaptureFormat::kRaw;
    break;
  }

  uint64_t line_no = 0;
  if (summary.format == CaptureFormat::kInsLog) {
    for (size_t pos = 0; pos < bytes.size();) {
      const size_t nl = bytes.find('\n', pos);
      const std::string_view line = trim_cr(bytes.substr(pos, nl == std::string_view::npos ? nl : nl - pos));
      pos = nl == std::string_view::npos ? bytes.size() : nl + 1;
      ++line_no;
      if (line.empty()) continue;
      if (line.front() == '#') {
        ++summary.comment_lines;
        continue;
      }
      std::string error;
      const auto parsed = parse_ins_log_line(line, &error);
      const Decoded& d = parsed ? decoder.decode(parsed->sentence, parsed->t_s)
                                : decoder.reject(line, kNaN, "not an ins.log line: " + error);
      note_error(summary, line_no, d);
      if (on_record) on_record(d, true);
    }
  } else {
    LineFramer framer;
    framer.set_skip_comment_lines(true);
    auto on_line = [&](std::string_view line, LineFlaw flaw) {
      const Decoded& d = decoder.decode(line, kNaN, flaw);
      note_error(summary, line_no, d);
      if (on_record) on_record(d, false);
    };
    // Fed line by line only to name line numbers in messages; the framer keeps its state across.
    for (size_t pos = 0; pos < bytes.size();) {
      const size_t nl = bytes.find('\n', pos);
      const size_t end = nl == std::string_view::npos ? bytes.size() : nl + 1;
      ++line_no;
      framer.feed(bytes.substr(pos, end - pos), on_line);
      pos = end;
    }
    framer.finish(on_line);
    summary.comment_lines = framer.comment_lines();
    summary.garbage_bytes = framer.garbage_bytes();
  }
  summary.counters = decoder.counters();
  return summary;
}

std::optional<CaptureSummary> decode_capture_file(const std::string& path, const DecoderOptions& options,
                                                  const CaptureRecordHandler& on_record, std::string& error) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    error = path + " is a directory, expected a capture file (raw serial bytes or ins.log)";
    return std::nullopt;
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    error = "cannot open " + path + " for reading";
    return std::nullopt;
  }
  std::ostringstream buf;
  buf << in.rdbuf();
  if (in.bad()) {
    error = "cannot read " + path;
    return std::nullopt;
  }
  return decode_capture(buf.str(), options, on_record);
}

std::string capture_csv_header() {
  return "t_s,type,outcome,mode,gps_week,gps_time_s,utc_time_s,latitude_deg,longitude_deg,altitude_m,heading_deg,"
         "pitch_deg,roll_deg,ve_mps,vn_mps,vu_mps,gyro_x_dps,gyro_y_dps,gyro_z_dps,accel_x_g,accel_y_g,accel_z_g,"
         "temperature_c";
}

std::string capture_csv_row(const Decoded& d, bool timed) {
  std::string out;
  if (timed && std::isfinite(d.t_s)) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6f", d.t_s);
    out += buf;
  }
  out += ',';
  out += d.type;
  out += ',';
  out += outcome_name(d.outcome);
  out += ',';
  if (d.mode != fusion::InsMode::kUnknown) {
    char buf[8];
    std::snprintf(buf, sizeof buf, "%X", static_cast<unsigned>(d.mode));
    out += buf;
  }
  const bool used = d.outcome == Outcome::kUsed;
  const fusion::InsSample& n = d.nav;
  const bool pos = used && d.has_nav && n.has_position, att = used && d.has_nav && n.has_attitude;
  const bool vel = used && d.has_nav && n.has_velocity, imu = used && d.has_imu;
  cell(out, d.gps_week >= 0, d.gps_week, 0);
  cell(out, (d.has_nav && n.gps_time_s > 0) || (imu && d.imu.gps_time_s > 0), d.has_imu ? d.imu.gps_time_s : n.gps_time_s, 3);
  cell(out, d.nmea.utc_time_of_day_s.has_value(), d.nmea.utc_time_of_day_s.value_or(0), 3);
  cell(out, pos, n.latitude_deg, 9);
  cell(out, pos, n.longitude_deg, 9);
  cell(out, pos, n.altitude_m, 3);
  const bool heading = att || (used && d.true_heading_deg);
  cell(out, heading, d.true_heading_deg ? *d.true_heading_deg : n.heading_deg, 3);
  cell(out, att, n.pitch_deg, 3);
  cell(out, att, n.roll_deg, 3);
  cell(out, vel, n.ve_mps, 3);
  cell(out, vel, n.vn_mps, 3);
  cell(out, vel, n.vu_mps, 3);
  for (int k = 0; k < 3; ++k) cell(out, imu, d.imu.gyro_dps[k], 6);
  for (int k = 0; k < 3; ++k) cell(out, imu, d.imu.accel_g[k], 6);
  cell(out, imu, d.imu.temperature_c, 1);
  return out;
}

std::string capture_summary_json(const CaptureSummary& s) {
  json::Value j = {{"format", s.format == CaptureFormat::kInsLog ? "ins.log" : "raw"}};
  j.update(counts(s.counters.total));
  j["comment_lines"] = s.comment_lines;
  j["garbage_bytes"] = s.garbage_bytes;
  json::Value types = json::Value::object();
  for (const auto& [name, c] : s.counters.by_type) types[name] = counts(c);
  j["types"] = types;
  return json::dump(j, 2) + "\n";
}

}  // namespace rhpos::ins
