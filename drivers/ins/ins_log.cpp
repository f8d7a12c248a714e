#include "drivers/ins/ins_log.hpp"

#include <cmath>
#include <cstdio>

namespace rhpos::ins {
namespace {

bool all_digits(std::string_view s) {
  if (s.empty()) return false;
  for (char c : s)
    if (c < '0' || c > '9') return false;
  return true;
}

}  // namespace

std::optional<InsLogLine> parse_ins_log_line(std::string_view line, std::string* error) {
  auto fail = [&](const std::string& what) -> std::optional<InsLogLine> {
    if (error) *error = what;
    return std::nullopt;
  };
  while (!line.empty() && (line.back() == '\r' || line.back() == '\n')) line.remove_suffix(1);
  const size_t space = line.find(' ');
  if (space == std::string_view::npos) return fail("no space after the time prefix, expected '<seconds>.<microseconds> <sentence>'");
  const std::string_view stamp = line.substr(0, space);
  const size_t dot = stamp.find('.');
  if (dot == std::string_view::npos) return fail("time prefix \"" + std::string(stamp.substr(0, 32)) + "\" has no '.'");
  const std::string_view sec = stamp.substr(0, dot), usec = stamp.substr(dot + 1);
  if (!all_digits(sec) || sec.size() > 12)
    return fail("seconds \"" + std::string(sec.substr(0, 32)) + "\" are not 1-12 digits");
  if (!all_digits(usec) || usec.size() != 6)
    return fail("microseconds \"" + std::string(usec.substr(0, 32)) + "\" are not exactly 6 digits");
  int64_t s = 0, us = 0;
  for (char c : sec) s = s * 10 + (c - '0');
  for (char c : usec) us = us * 10 + (c - '0');
  std::string_view sentence = line.substr(space + 1);
  if (sentence.empty()) return fail("empty sentence after the time prefix");
  InsLogLine out;
  out.t_us = s * 1000000 + us;
  out.t_s = static_cast<double>(s) + static_cast<double>(us) * 1e-6;
  out.sentence = sentence;
  return out;
}

bool has_ins_log_prefix(std::string_view line) {
  const size_t space = line.find(' ');
  if (space == std::string_view::npos) return false;
  const std::string_view stamp = line.substr(0, space);
  const size_t dot = stamp.find('.');
  return dot != std::string_view::npos && all_digits(stamp.substr(0, dot)) && dot <= 12 &&
         all_digits(stamp.substr(dot + 1)) && stamp.size() - dot - 1 == 6;
}

std::string format_ins_log_line(int64_t t_us, std::string_view sentence) {
  if (t_us < 0) t_us = 0;  // the log's clock never runs before its epoch
  char buf[40];
  std::snprintf(buf, sizeof buf, "%lld.%06lld ", static_cast<long long>(t_us / 1000000),
                static_cast<long long>(t_us % 1000000));
  std::string out(buf);
  out += sentence;
  return out;
}

std::string format_ins_log_line(double t_s, std::string_view sentence) {
  return format_ins_log_line(static_cast<int64_t>(std::llround(t_s * 1e6)), sentence);
}

InsLogReader::InsLogReader(const std::string& path) : in_(path, std::ios::binary) {
  if (!in_) error_ = "cannot open " + path + " for reading";
}

std::optional<InsLogLine> InsLogReader::next() {
  if (!ok()) return std::nullopt;
  while (std::getline(in_, line_)) {
    ++line_no_;
    std::string_view l(line_);
    while (!l.empty() && (l.back() == '\r' || l.back() == '\n')) l.remove_suffix(1);
    if (l.empty() || l.front() == '#') continue;
    std::string why;
    if (auto parsed = parse_ins_log_line(l, &why)) return parsed;
    ++bad_lines_;
    last_error_ = "line " + std::to_string(line_no_) + ": " + why;
  }
  return std::nullopt;
}

}  // namespace rhpos::ins
