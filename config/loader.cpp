#include "config/loader.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include "config/schema.hpp"

namespace rhpos::config {
namespace {

std::string describe(const YAML::Node& node) {
  if (!node.IsDefined() || node.IsNull()) return "nothing";
  if (node.IsScalar()) return "'" + node.Scalar() + "'";
  if (node.IsSequence()) return "a list of " + std::to_string(node.size());
  if (node.IsMap()) return "a map";
  return "an unreadable value";
}

int line_of(const YAML::Node& node) {
  const auto mark = node.Mark();
  return mark.line >= 0 ? mark.line + 1 : 0;
}

std::string range_text(double lo, double hi, const char* unit) {
  std::ostringstream s;
  s << "a number in " << lo << ".." << hi;
  if (unit && *unit) s << " " << unit;
  return s.str();
}

/// Levenshtein distance, for "did you mean" on unknown keys.
size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= b.size(); ++j)
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

/// Reads one YAML map against the schema; records every key it knows so finish() can report
/// the ones it does not.
class Reader final : public Visitor {
 public:
  Reader(YAML::Node node, std::string path, std::vector<ConfigError>& errors)
      : node_(std::move(node)), path_(std::move(path)), errors_(errors) {}

  void number(const char* key, double& value, const NumberSpec& spec) override {
    YAML::Node n;
    if (!lookup(key, spec.required, range_text(spec.min, spec.max, spec.unit), n)) return;
    double v = 0;
    if (!scalar_as(n, v) || !std::isfinite(v)) {
      error(key, n, describe(n), range_text(spec.min, spec.max, spec.unit));
      return;
    }
    if (v < spec.min || v > spec.max) {
      error(key, n, describe(n), range_text(spec.min, spec.max, spec.unit));
      return;
    }
    value = v;
  }

  void integer(const char* key, long& value, const IntegerSpec& spec) override {
    std::ostringstream want;
    want << "an integer in " << spec.min << ".." << spec.max;
    YAML::Node n;
    if (!lookup(key, spec.required, want.str(), n)) return;
    long v = 0;
    if (!scalar_as(n, v) || v < spec.min || v > spec.max) {
      error(key, n, describe(n), want.str());
      return;
    }
    value = v;
  }

  void boolean(const char* key, bool& value, const char* /*doc*/) override {
    YAML::Node n;
    if (!lookup(key, false, "true or false", n)) return;
    bool v = false;
    if (!scalar_as(n, v)) {
      error(key, n, describe(n), "true or false");
      return;
    }
    value = v;
  }

  void text(const char* key, std::string& value, const TextSpec& spec) override {
    YAML::Node n;
    if (!lookup(key, spec.required, "a string", n)) return;
    if (!n.IsScalar()) {
      error(key, n, describe(n), "a string");
      return;
    }
    if (spec.required && n.Scalar().empty()) {
      error(key, n, "an empty string", "a non-empty string");
      return;
    }
    value = n.Scalar();
  }

  void choice(const char* key, int& index, const std::vector<std::string>& names,
              const char* /*doc*/) override {
    std::string want = "one of";
    for (size_t i = 0; i < names.size(); ++i) want += (i ? ", " : " ") + names[i];
    YAML::Node n;
    if (!lookup(key, false, want, n)) return;
    if (n.IsScalar()) {
      const auto it = std::find(names.begin(), names.end(), n.Scalar());
      if (it != names.end()) {
        index = static_cast<int>(it - names.begin());
        return;
      }
    }
    error(key, n, describe(n), want);
  }

  void numbers(const char* key, std::vector<double>& values, const ListSpec& spec) override {
    std::ostringstream want;
    if (spec.min_count == spec.max_count)
      want << "a list of " << spec.min_count << " numbers";
    else
      want << "a list of " << spec.min_count << ".." << spec.max_count << " numbers";
    want << " in " << spec.min << ".." << spec.max;
    if (spec.unit && *spec.unit) want << " " << spec.unit;
    YAML::Node n;
    if (!lookup(key, spec.required, want.str(), n)) return;
    if (!n.IsSequence() || n.size() < spec.min_count || n.size() > spec.max_count) {
      error(key, n, describe(n), want.str());
      return;
    }
    std::vector<double> out;
    bool ok = true;
    for (size_t i = 0; i < n.size(); ++i) {
      double v = 0;
      if (!scalar_as(n[i], v) || !std::isfinite(v) || v < spec.min || v > spec.max) {
        errors_.push_back({child_path(key) + "[" + std::to_string(i) + "]", line_of(n[i]),
                           describe(n[i]), range_text(spec.min, spec.max, spec.unit)});
        ok = false;
      } else {
        out.push_back(v);
      }
    }
    if (ok) values = std::move(out);
  }

  void texts(const char* key, std::vector<std::string>& values, size_t max_count, const char* /*doc*/) override {
    const std::string want = "a list of at most " + std::to_string(max_count) + " strings";
    YAML::Node n;
    if (!lookup(key, false, want, n)) return;
    if (!n.IsSequence() || n.size() > max_count) {
      error(key, n, describe(n), want);
      return;
    }
    std::vector<std::string> out;
    bool ok = true;
    for (size_t i = 0; i < n.size(); ++i) {
      if (!n[i].IsScalar() || n[i].Scalar().empty()) {
        errors_.push_back({child_path(key) + "[" + std::to_string(i) + "]", line_of(n[i]), describe(n[i]),
                           "a non-empty string"});
        ok = false;
      } else {
        out.push_back(n[i].Scalar());
      }
    }
    if (ok) values = std::move(out);
  }

  void map(const char* key, const std::function<void(Visitor&)>& body, bool required,
           const char* /*doc*/) override {
    YAML::Node n;
    if (!lookup(key, required, "a map", n)) return;
    if (!n.IsMap()) {
      error(key, n, describe(n), "a map");
      return;
    }
    Reader child(n, child_path(key), errors_);
    body(child);
    child.finish();
  }

  void list(const char* key, size_t& count, const std::function<void(size_t)>& resize,
            const std::function<void(size_t, Visitor&)>& element, const ListCount& spec,
            const char* /*doc*/) override {
    std::ostringstream want;
    want << "a list of at least " << spec.min_count << " entries";
    YAML::Node n;
    if (!lookup(key, spec.min_count > 0, want.str(), n)) return;
    if (!n.IsSequence() || n.size() < spec.min_count || n.size() > spec.max_count) {
      std::ostringstream w;
      w << "a list of " << spec.min_count << ".." << spec.max_count << " entries";
      error(key, n, describe(n), w.str());
      return;
    }
    resize(n.size());
    count = n.size();
    for (size_t i = 0; i < n.size(); ++i) {
      const std::string p = child_path(key) + "[" + std::to_string(i) + "]";
      if (!n[i].IsMap()) {
        errors_.push_back({p, line_of(n[i]), describe(n[i]), "a map"});
        continue;
      }
      Reader child(n[i], p, errors_);
      element(i, child);
      child.finish();
    }
  }

  /// Reports every key of the map that the schema did not ask for.
  void finish() {
    if (!node_.IsMap()) return;
    for (const auto& kv : node_) {
      const std::string k = kv.first.IsScalar() ? kv.first.Scalar() : std::string("?");
      if (known_.count(k)) continue;
      std::string want = "one of the keys of " + (path_.empty() ? std::string("the top level") : path_);
      std::string best;
      size_t best_d = 3;
      for (const auto& cand : asked_) {
        const size_t d = edit_distance(k, cand);
        if (d < best_d) best_d = d, best = cand;
      }
      if (!best.empty()) want = "a known key (did you mean '" + best + "'?)";
      errors_.push_back({child_path(k.c_str()), line_of(kv.first), "unknown key '" + k + "'", want});
    }
  }

 private:
  template <class T>
  static bool scalar_as(const YAML::Node& n, T& out) {
    if (!n.IsScalar()) return false;
    try {
      out = n.as<T>();
      return true;
    } catch (const YAML::Exception&) {
      return false;
    }
  }

  std::string child_path(const char* key) const { return path_.empty() ? key : path_ + "." + key; }

  /// Finds `key`; false (with an error when required) if it is absent or null.
  bool lookup(const char* key, bool required, const std::string& expected, YAML::Node& out) {
    asked_.insert(key);
    if (!node_.IsMap()) return false;
    const YAML::Node n = node_[key];
    if (n.IsDefined()) known_.insert(key);
    if (!n.IsDefined() || n.IsNull()) {
      if (required)
        errors_.push_back({child_path(key), line_of(node_), "the key missing", expected});
      return false;
    }
    out = n;
    return true;
  }

  void error(const char* key, const YAML::Node& n, const std::string& found, const std::string& expected) {
    errors_.push_back({child_path(key), line_of(n), found, expected});
  }

  YAML::Node node_;
  std::string path_;
  std::vector<ConfigError>& errors_;
  std::set<std::string> known_, asked_;
};

/// Writes the schema's current values as YAML with each field's description as a comment.
class Writer final : public Visitor {
 public:
  explicit Writer(std::ostringstream& out, int indent = 0, bool in_list = false)
      : out_(out), indent_(indent), first_in_list_(in_list) {}

  void number(const char* key, double& value, const NumberSpec& spec) override {
    std::ostringstream v;
    v.precision(12);
    v << value;
    line(key, v.str(), spec.doc, range_label(spec.min, spec.max, spec.unit).c_str());
  }
  void integer(const char* key, long& value, const IntegerSpec& spec) override {
    std::string range;
    if (spec.min != std::numeric_limits<long>::min() && spec.max != std::numeric_limits<long>::max())
      range = std::to_string(spec.min) + ".." + std::to_string(spec.max);
    line(key, std::to_string(value), spec.doc, range.c_str());
  }
  void boolean(const char* key, bool& value, const char* doc) override {
    line(key, value ? "true" : "false", doc, "true|false");
  }
  void text(const char* key, std::string& value, const TextSpec& spec) override {
    line(key, quote(value), spec.doc, nullptr);
  }
  void choice(const char* key, int& index, const std::vector<std::string>& names, const char* doc) override {
    std::string alts;
    for (size_t i = 0; i < names.size(); ++i) alts += (i ? "|" : "") + names[i];
    line(key, names.at(static_cast<size_t>(index)), doc, alts.c_str());
  }
  void numbers(const char* key, std::vector<double>& values, const ListSpec& spec) override {
    std::ostringstream v;
    v.precision(12);
    v << "[";
    for (size_t i = 0; i < values.size(); ++i) v << (i ? ", " : "") << values[i];
    v << "]";
    std::string count = std::to_string(spec.min_count);
    if (spec.max_count != spec.min_count) count += ".." + std::to_string(spec.max_count);
    const std::string range = range_label(spec.min, spec.max, spec.unit);
    line(key, v.str(), spec.doc, (count + " values" + (range.empty() ? "" : ", each " + range)).c_str());
  }
  void texts(const char* key, std::vector<std::string>& values, size_t max_count, const char* doc) override {
    std::string v = "[";
    for (size_t i = 0; i < values.size(); ++i) v += (i ? ", " : "") + quote(values[i]);
    v += "]";
    line(key, v, doc, ("0.." + std::to_string(max_count) + " strings").c_str());
  }
  void map(const char* key, const std::function<void(Visitor&)>& body, bool /*required*/,
           const char* doc) override {
    line(key, "", doc, nullptr);
    Writer child(out_, indent_ + 2);
    body(child);
  }
  void list(const char* key, size_t& count, const std::function<void(size_t)>& /*resize*/,
            const std::function<void(size_t, Visitor&)>& element, const ListCount& /*spec*/,
            const char* doc) override {
    if (count == 0) {
      line(key, "[]", doc, nullptr);
      return;
    }
    line(key, "", doc, nullptr);
    for (size_t i = 0; i < count; ++i) {
      Writer child(out_, indent_ + 4, true);
      element(i, child);
    }
  }

 private:
  /// "0..360 deg", "deg" for an unbounded number with a unit, "" for neither.
  static std::string range_label(double lo, double hi, const char* unit) {
    const double big = std::numeric_limits<double>::max();
    std::ostringstream r;
    r.precision(12);
    if (lo != -big && hi != big) r << lo << ".." << hi;
    if (unit && *unit) r << (r.tellp() > 0 ? " " : "") << unit;
    return r.str();
  }
  static std::string quote(const std::string& s) {
    std::string q = "\"";
    for (char c : s) {
      if (c == '"' || c == '\\') q += '\\';
      q += c;
    }
    return q + "\"";
  }
  void line(const char* key, const std::string& value, const char* doc, const char* unit) {
    std::string pad(static_cast<size_t>(indent_), ' ');
    if (first_in_list_) {
      pad[pad.size() - 2] = '-';
      first_in_list_ = false;
    }
    std::string l = pad + key + ":" + (value.empty() ? "" : " " + value);
    std::string comment;
    if (doc && *doc) comment = doc;
    if (unit && *unit) comment += std::string(comment.empty() ? "" : " ") + "[" + unit + "]";
    if (!comment.empty()) {
      if (l.size() < 44) l.resize(44, ' ');
      l += "  # " + comment;
    }
    out_ << l << "\n";
  }

  std::ostringstream& out_;
  int indent_;
  bool first_in_list_;
};

/// Every key that appears twice in one map, anywhere in the file: yaml-cpp keeps both and a lookup
/// silently takes the first, so the second would be ignored.
void find_duplicate_keys(const YAML::Node& node, const std::string& path, std::vector<ConfigError>& errors) {
  if (node.IsMap()) {
    std::map<std::string, int> first_line;
    for (const auto& kv : node) {
      if (!kv.first.IsScalar()) continue;
      const std::string k = kv.first.Scalar();
      const std::string p = path.empty() ? k : path + "." + k;
      const auto [it, fresh] = first_line.emplace(k, line_of(kv.first));
      if (!fresh)
        errors.push_back({p, line_of(kv.first), "key '" + k + "' a second time (first on line " +
                                                    std::to_string(it->second) + ")",
                          "each key once in a map"});
      find_duplicate_keys(kv.second, p, errors);
    }
  } else if (node.IsSequence()) {
    for (size_t i = 0; i < node.size(); ++i)
      find_duplicate_keys(node[i], path + "[" + std::to_string(i) + "]", errors);
  }
}

/// The line of a YAML path ("lidar.units[1].port") in the file, 0 when it is not there.
int line_of_path(const YAML::Node& root, const std::string& path) {
  YAML::Node n = root;
  size_t at = 0;
  while (at < path.size()) {
    if (path[at] == '.') ++at;
    if (path[at] == '[') {
      const size_t end = path.find(']', at);
      if (end == std::string::npos || !n.IsSequence()) return 0;
      const size_t i = std::stoul(path.substr(at + 1, end - at - 1));
      if (i >= n.size()) return 0;
      n = n[i];
      at = end + 1;
      continue;
    }
    const size_t end = path.find_first_of(".[", at);
    const std::string key = path.substr(at, end == std::string::npos ? std::string::npos : end - at);
    if (!n.IsMap()) return 0;
    const YAML::Node child = n[key];
    if (!child.IsDefined()) return 0;
    n = child;
    at = end == std::string::npos ? path.size() : end;
  }
  return line_of(n);
}

}  // namespace

LoadResult load_config_text(const std::string& text, const std::string& source) {
  LoadResult result;
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    result.errors.push_back({"", e.mark.line + 1, "a YAML syntax error: " + e.msg,
                             "well-formed YAML (check indentation, colons and brackets)"});
    return result;
  }
  (void)source;
  if (!root.IsMap()) {
    result.errors.push_back({"", root.IsDefined() ? line_of(root) : 1, describe(root),
                             "a map of sections (survey, lidar, ins, ...)"});
    return result;
  }
  find_duplicate_keys(root, "", result.errors);
  Reader reader(root, "", result.errors);
  describe_config(reader, result.config);
  reader.finish();
  if (result.errors.empty()) {
    validate_config(result.config, result.errors);
    for (auto& e : result.errors)
      if (e.line == 0) e.line = line_of_path(root, e.path);
  }
  // In the order of the file; an error without a line (a key left out of a map) after the others.
  std::stable_sort(result.errors.begin(), result.errors.end(), [](const ConfigError& a, const ConfigError& b) {
    const int la = a.line > 0 ? a.line : std::numeric_limits<int>::max();
    const int lb = b.line > 0 ? b.line : std::numeric_limits<int>::max();
    return la < lb;
  });
  return result;
}

LoadResult load_config_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    LoadResult result;
    result.errors.push_back({"", 0, "no readable file at '" + path + "'", "a YAML configuration file"});
    return result;
  }
  std::stringstream buffer;
  buffer << in.rdbuf();
  return load_config_text(buffer.str(), path);
}

std::string format_error(const ConfigError& e, const std::string& source) {
  std::ostringstream s;
  s << source;
  if (e.line > 0) s << ":" << e.line;
  s << ": ";
  if (!e.path.empty()) s << e.path << ": ";
  s << "found " << e.found << ", expected " << e.expected;
  return s.str();
}

std::string format_errors(const std::vector<ConfigError>& errors, const std::string& source) {
  std::string out;
  for (const auto& e : errors) out += format_error(e, source) + "\n";
  return out;
}

std::string dump_config(const Config& config) {
  Config copy = config;  // the schema visits mutable references
  std::ostringstream out;
  Writer writer(out);
  describe_config(writer, copy);
  return out.str();
}

}  // namespace rhpos::config
