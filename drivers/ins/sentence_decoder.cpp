#include "drivers/ins/sentence_decoder.hpp"

#include <cstdio>

#include "drivers/ins/gpfpd.hpp"

namespace rhpos::ins {
namespace {

bool address_char(char c) { return (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9'); }

/// GGA and HDT come from any talker: "GPGGA", "GNGGA", "INHDT" ...
bool is_talker_sentence(std::string_view address, std::string_view id) {
  return address.size() == 5 && address.substr(2) == id && address[0] != 'P';
}

}  // namespace

const char* outcome_name(Outcome o) {
  switch (o) {
    case Outcome::kUsed: return "used";
    case Outcome::kNoFix: return "no_fix";
    case Outcome::kSkipped: return "skipped";
    case Outcome::kBadChecksum: return "bad_checksum";
    case Outcome::kMalformed: return "malformed";
  }
  return "?";
}

void SentenceCounts::add(Outcome o) {
  ++sentences;
  switch (o) {
    case Outcome::kUsed: ++used; break;
    case Outcome::kNoFix: ++no_fix; break;
    case Outcome::kSkipped: ++skipped; break;
    case Outcome::kBadChecksum: ++bad_checksum; break;
    case Outcome::kMalformed: ++malformed; break;
  }
}

const SentenceCounts* DecoderCounters::find(std::string_view type) const {
  for (const auto& [name, counts] : by_type)
    if (name == type) return &counts;
  return nullptr;
}

DecoderOptions DecoderOptions::from_config(const config::Ins& ins) {
  DecoderOptions o;
  o.gpfpd = ins.protocol == config::InsProtocol::kGpfpd;
  o.gtimu = o.gpfpd && ins.use_imu;
  o.nmea = ins.protocol == config::InsProtocol::kNmea;
  o.signs = {ins.flip_pitch, ins.flip_roll};
  return o;
}

void SentenceDecoder::set_type_from_line(std::string_view line) {
  size_t n = 0;
  if (!line.empty() && line[0] == '$')
    while (1 + n < line.size() && n <= 10 && address_char(line[1 + n])) ++n;
  const bool ends_well = 1 + n == line.size() || line[1 + n] == ',' || line[1 + n] == '*';
  d_.type.clear();
  if (n >= 2 && n <= 10 && ends_well) {
    for (size_t i = 0; i < n; ++i) d_.type.push_back(line[1 + i]);  // (assign() trips GCC 12 -Wrestrict)
  } else {
    d_.type.push_back('?');
  }
}

const Decoded& SentenceDecoder::finish(Outcome o) {
  d_.outcome = o;
  counters_.total.add(o);
  for (auto& [name, counts] : counters_.by_type) {
    if (name == d_.type) {
      counts.add(o);
      return d_;
    }
  }
  if (counters_.by_type.size() < DecoderCounters::kMaxTypes) {
    counters_.by_type.emplace_back(d_.type, SentenceCounts{});
    counters_.by_type.back().second.add(o);
    return d_;
  }
  for (auto& [name, counts] : counters_.by_type) {
    if (name == "other") {
      counts.add(o);
      return d_;
    }
  }
  counters_.by_type.back().first = "other";  // the last slot becomes the catch-all
  counters_.by_type.back().second.add(o);
  return d_;
}

const Decoded& SentenceDecoder::reject(std::string_view line, double t_s, std::string error) {
  d_.has_nav = d_.has_imu = false;
  d_.true_heading_deg.reset();
  d_.gps_week = -1;
  d_.mode = fusion::InsMode::kUnknown;
  d_.t_s = t_s;
  const size_t dollar = line.find('$');
  set_type_from_line(dollar == std::string_view::npos ? std::string_view{} : line.substr(dollar));
  d_.error = std::move(error);
  return finish(Outcome::kMalformed);
}

const Decoded& SentenceDecoder::decode(std::string_view line, double t_s, LineFlaw flaw) {
  d_.has_nav = d_.has_imu = false;
  d_.true_heading_deg.reset();
  d_.gps_week = -1;
  d_.nmea = NmeaExtras{};
  d_.mode = fusion::InsMode::kUnknown;
  d_.t_s = t_s;
  d_.error.clear();
  set_type_from_line(line);

  if (flaw != LineFlaw::kNone) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "%s line (%zu bytes): %s", line_flaw_name(flaw), line.size(),
                  flaw == LineFlaw::kOverlong  ? "longer than any sentence"
                  : flaw == LineFlaw::kBadByte ? "a byte that is not printable ASCII (NUL or control)"
                                               : "cut short before its checksum");
    d_.error.assign(buf);
    return finish(Outcome::kMalformed);
  }
  switch (open_sentence(line, fields_, d_.error)) {
    case EnvelopeStatus::kOk: break;
    case EnvelopeStatus::kBadChecksum: return finish(Outcome::kBadChecksum);
    case EnvelopeStatus::kMalformed: return finish(Outcome::kMalformed);
  }
  const std::string_view address = fields_.address();
  ParseStatus status;
  if (options_.gpfpd && address == "GPFPD") {
    status = parse_gpfpd(fields_, options_.signs, d_.nav, d_.gps_week, d_.error);
    d_.mode = d_.nav.mode;
    d_.has_nav = status == ParseStatus::kOk;
  } else if (options_.gtimu && address == "GTIMU") {
    status = parse_gtimu(fields_, d_.imu, d_.gps_week, d_.error);
    d_.has_imu = status == ParseStatus::kOk;
  } else if (options_.nmea && is_talker_sentence(address, "GGA")) {
    status = parse_gga(fields_, d_.nav, d_.nmea, d_.error);
    d_.mode = d_.nav.mode;
    d_.has_nav = status == ParseStatus::kOk;
  } else if (options_.nmea && address == "PASHR") {
    status = parse_pashr(fields_, options_.signs, d_.nav, d_.nmea, d_.error);
    d_.mode = d_.nav.mode;
    d_.has_nav = status == ParseStatus::kOk;
  } else if (options_.nmea && is_talker_sentence(address, "HDT")) {
    double h = 0;
    status = parse_hdt(fields_, h, d_.error);
    if (status == ParseStatus::kOk) d_.true_heading_deg = h;
  } else {
    return finish(Outcome::kSkipped);
  }
  d_.nav.t_s = t_s;
  d_.imu.t_s = t_s;
  switch (status) {
    case ParseStatus::kOk: return finish(Outcome::kUsed);
    case ParseStatus::kNoFix: return finish(Outcome::kNoFix);
    case ParseStatus::kMalformed: break;
  }
  return finish(Outcome::kMalformed);
}

}  // namespace rhpos::ins
