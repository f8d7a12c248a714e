#include "drivers/ins/sentence.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>

namespace rhpos::ins {
namespace {

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

std::string printable(std::string_view s, size_t max_chars = 24) {
  std::string out;
  for (size_t i = 0; i < s.size() && i < max_chars; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02X", c);
      out += buf;
    }
  }
  if (s.size() > max_chars) out += "...";
  return out;
}

long long pow10(int n) {
  long long p = 1;
  while (n-- > 0) p *= 10;
  return p;
}

std::string zero_padded(long long v, int width) {
  const std::string digits = std::to_string(v);
  std::string out;
  for (int k = static_cast<int>(digits.size()); k < width; ++k) out += '0';
  out += digits;
  return out;
}

}  // namespace

uint8_t nmea_checksum(std::string_view body) {
  uint8_t x = 0;
  for (char c : body) x ^= static_cast<uint8_t>(c);
  return x;
}

std::string finish_sentence(std::string_view body) {
  static constexpr char kHex[] = "0123456789ABCDEF";
  const uint8_t cs = nmea_checksum(body);
  std::string out;
  out.reserve(body.size() + 4);
  out += '$';
  out += body;
  out += '*';
  out += kHex[cs >> 4];
  out += kHex[cs & 0xF];
  return out;
}

EnvelopeStatus open_sentence(std::string_view s, Fields& out, std::string& error) {
  out.count = 0;
  while (!s.empty() && (s.back() == '\r' || s.back() == '\n')) s.remove_suffix(1);
  if (s.empty() || s.front() != '$') {
    error = "sentence does not start with '$': \"" + printable(s) + "\"";
    return EnvelopeStatus::kMalformed;
  }
  if (s.size() > kMaxSentenceBytes) {
    error = "sentence of " + std::to_string(s.size()) + " bytes, at most " +
            std::to_string(kMaxSentenceBytes) + " expected";
    return EnvelopeStatus::kMalformed;
  }
  const size_t star = s.rfind('*');
  if (star == std::string_view::npos || star + 3 != s.size()) {
    error = "no '*hh' checksum at the end (truncated?): \"" + printable(s, 40) + "\"";
    return EnvelopeStatus::kMalformed;
  }
  const std::string_view body = s.substr(1, star - 1);
  for (size_t i = 0; i < body.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(body[i]);
    if (c < 0x20 || c >= 0x7f || c == '$' || c == '*') {
      error = "byte " + std::to_string(i + 1) + " is not printable NMEA text: \"" + printable(s, 40) + "\"";
      return EnvelopeStatus::kMalformed;
    }
  }
  const int hi = hex_value(s[star + 1]), lo = hex_value(s[star + 2]);
  if (hi < 0 || lo < 0) {
    error = "checksum \"" + printable(s.substr(star + 1)) + "\" is not two hex digits";
    return EnvelopeStatus::kMalformed;
  }
  const uint8_t want = static_cast<uint8_t>(hi * 16 + lo), got = nmea_checksum(body);
  if (want != got) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "checksum %02X in the sentence, %02X computed over its bytes", want, got);
    error = buf;
    return EnvelopeStatus::kBadChecksum;
  }
  size_t start = 0;
  for (;;) {
    const size_t comma = body.find(',', start);
    if (out.count == kMaxFields) {
      error = "more than " + std::to_string(kMaxFields) + " fields";
      out.count = 0;
      return EnvelopeStatus::kMalformed;
    }
    out.field[out.count++] = body.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  if (out.address().empty()) {
    error = "empty sentence address";
    return EnvelopeStatus::kMalformed;
  }
  return EnvelopeStatus::kOk;
}

bool parse_number(std::string_view f, double& value) {
  if (!f.empty() && f.front() == '+') f.remove_prefix(1);
  if (f.empty()) return false;
  double x = 0;
  const auto r = std::from_chars(f.data(), f.data() + f.size(), x, std::chars_format::fixed);
  if (r.ec != std::errc() || r.ptr != f.data() + f.size() || !std::isfinite(x)) return false;
  value = x;
  return true;
}

bool parse_integer(std::string_view f, long& value) {
  if (!f.empty() && f.front() == '+') f.remove_prefix(1);
  if (f.empty()) return false;
  long x = 0;
  const auto r = std::from_chars(f.data(), f.data() + f.size(), x);
  if (r.ec != std::errc() || r.ptr != f.data() + f.size()) return false;
  value = x;
  return true;
}

FieldRead read_ranged(const Fields& f, size_t i, const char* name, double lo, double hi, double& value,
                      std::string& error) {
  const std::string_view text = f[i];
  if (text.empty()) return FieldRead::kEmpty;
  double x = 0;
  if (!parse_number(text, x) || x < lo || x > hi) {
    char range[64];
    std::snprintf(range, sizeof range, "a number in [%g, %g]", lo, hi);
    error = std::string(f.address()) + " field " + std::to_string(i) + " (" + name + "): \"" + printable(text) +
            "\", expected " + range;
    return FieldRead::kBad;
  }
  value = x;
  return FieldRead::kOk;
}

bool parse_nmea_angle(std::string_view v, std::string_view hemi, char positive, char negative, double& degrees) {
  if (v.empty() || hemi.size() != 1 || (hemi[0] != positive && hemi[0] != negative)) return false;
  if (v.front() == '-' || v.front() == '+') return false;
  const size_t dot = v.find('.');
  const size_t int_digits = dot == std::string_view::npos ? v.size() : dot;
  if (int_digits < 3) return false;  // at least d + mm
  double raw = 0;
  if (!parse_number(v, raw)) return false;
  const double whole_deg = std::floor(raw / 100.0);
  const double minutes = raw - whole_deg * 100.0;
  if (minutes >= 60.0) return false;
  double d = whole_deg + minutes / 60.0;
  if (hemi[0] == negative) d = -d;
  degrees = d;
  return true;
}

bool parse_nmea_time(std::string_view f, double& seconds_of_day) {
  if (f.size() < 6) return false;
  for (size_t i = 0; i < 6; ++i)
    if (f[i] < '0' || f[i] > '9') return false;
  const int hh = (f[0] - '0') * 10 + (f[1] - '0');
  const int mm = (f[2] - '0') * 10 + (f[3] - '0');
  double ss = 0;
  if (!parse_number(f.substr(4), ss)) return false;
  if (hh > 23 || mm > 59 || ss >= 61.0) return false;  // 60.x: a leap second
  seconds_of_day = hh * 3600.0 + mm * 60.0 + ss;
  return true;
}

std::string format_nmea_time(double seconds_of_day, int decimals) {
  decimals = std::clamp(decimals, 0, 6);
  const long long scale = pow10(decimals);
  long long ticks = std::llround(seconds_of_day * static_cast<double>(scale));
  const long long day = 86400 * scale;
  ticks %= day;
  if (ticks < 0) ticks += day;
  const long long whole_s = ticks / scale, frac = ticks - whole_s * scale;
  std::string out = zero_padded(whole_s / 3600, 2) + zero_padded((whole_s / 60) % 60, 2) + zero_padded(whole_s % 60, 2);
  if (decimals > 0) {
    out += '.';
    out += zero_padded(frac, decimals);
  }
  return out;
}

std::string format_nmea_angle(double degrees, int degree_digits, char positive, char negative, int minute_decimals) {
  minute_decimals = std::clamp(minute_decimals, 0, 9);
  const char hemi = degrees < 0 ? negative : positive;
  // Round in integer units of the last minute digit so 59.9999999 never prints as 60.
  const long long unit = pow10(minute_decimals);
  long long units = std::llround(std::fabs(degrees) * 60.0 * static_cast<double>(unit));
  const long long per_deg = 60 * unit;
  const long long deg = units / per_deg;
  units -= deg * per_deg;
  const long long whole_min = units / unit, frac = units - whole_min * unit;
  std::string out = zero_padded(deg, degree_digits) + zero_padded(whole_min, 2);
  if (minute_decimals > 0) {
    out += '.';
    out += zero_padded(frac, minute_decimals);
  }
  out += ',';
  out += hemi;
  return out;
}

}  // namespace rhpos::ins
