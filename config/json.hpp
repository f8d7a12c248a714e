#pragma once
/// The one JSON writer and reader of every summary and status (nlohmann-json, Debian
/// nlohmann-json3-dev): keys stay in the order written; a string holding invalid UTF-8 (a name or a
/// message carrying bytes from outside) is written with U+FFFD in their place, never thrown on.

#include <cmath>
#include <string>

#include <nlohmann/json.hpp>

namespace rhpos::json {

using Value = nlohmann::ordered_json;

/// Compact (indent < 0) or indented text.
inline std::string dump(const Value& v, int indent = -1) {
  return v.dump(indent, ' ', false, Value::error_handler_t::replace);
}

/// `v` rounded to `decimals` places for a summary meant to be read (non-finite: null).
inline Value rounded(double v, int decimals) {
  if (!std::isfinite(v)) return nullptr;
  const double scale = std::pow(10.0, decimals);
  return std::round(v * scale) / scale;
}

/// A number, or null when not finite.
inline Value number(double v) { return std::isfinite(v) ? Value(v) : Value(nullptr); }

}  // namespace rhpos::json
