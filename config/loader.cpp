#include "config/loader.hpp"

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <new>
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
    if (spec.why && *spec.why) want << " (" << spec.why << ")";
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
    if (!n.IsDefined()) {
      if (required)
        errors_.push_back({child_path(key), line_of(node_), "the key missing", expected});
      return false;
    }
    if (n.IsNull()) {
      // `writes_enabled:` left empty must not quietly become the default: the writer meant something.
      errors_.push_back({child_path(key), key_line(key), "the key without a value", expected});
      return false;
    }
    out = n;
    return true;
  }

  /// The line of `key` itself: an empty value has no position of its own worth showing.
  int key_line(const char* key) const {
    for (const auto& kv : node_)
      if (kv.first.IsScalar() && kv.first.Scalar() == key) return line_of(kv.first);
    return line_of(node_);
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
    line(key, number_text(value), spec.doc, range_label(spec.min, spec.max, spec.unit).c_str());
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
    std::string v = "[";
    for (size_t i = 0; i < values.size(); ++i) v += (i ? ", " : "") + number_text(values[i]);
    v += "]";
    std::string count = std::to_string(spec.min_count);
    if (spec.max_count != spec.min_count) count += ".." + std::to_string(spec.max_count);
    const std::string range = range_label(spec.min, spec.max, spec.unit);
    line(key, v, spec.doc, (count + " values" + (range.empty() ? "" : ", each " + range)).c_str());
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


/// A limit of InputLimits passed while the file is being read, thrown out of the YAML event parser
/// so that no tree of the oversized input is ever built.
struct InputRefused {
  ConfigError error;
};

/// Walks the YAML events before yaml-cpp builds its node tree (which holds every node of a file at
/// a few hundred bytes each): lists, maps, nesting and the number of values are bounded while
/// parsing, and aliases are refused, since one alias can stand for an exponential number of nodes.
class InputScanner final : public YAML::EventHandler {
 public:
  void OnDocumentStart(const YAML::Mark& mark) override {
    if (++documents_ > 1)
      refuse("", mark, "a second YAML document (after '---')", "one document: a configuration is one file of sections");
  }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark& mark, YAML::anchor_t) override { leaf(mark, ""); }
  void OnAlias(const YAML::Mark& mark, YAML::anchor_t) override {
    entry(mark, nullptr);
    refuse(path_of(stack_.size()), mark, "an alias (*name)",
           "plain values (anchors and aliases are not accepted in a configuration)");
  }
  void OnScalar(const YAML::Mark& mark, const std::string&, YAML::anchor_t, const std::string& value) override {
    leaf(mark, value);
  }
  void OnSequenceStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {
    open(mark, false);
  }
  void OnSequenceEnd() override { stack_.pop_back(); }
  void OnMapStart(const YAML::Mark& mark, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {
    open(mark, true);
  }
  void OnMapEnd() override { stack_.pop_back(); }

 private:
  struct Frame {
    bool map;
    int line;
    size_t entries = 0;
    bool at_key = true;
    std::string key;  ///< the key (or [index]) of the entry being read, naming the frame above
  };

  [[noreturn]] static void refuse(const std::string& path, const YAML::Mark& mark, const std::string& found,
                                  const std::string& expected) {
    throw InputRefused{{path, mark.line >= 0 ? mark.line + 1 : 0, found, expected}};
  }

  /// The YAML path of the first `depth` frames' current entries: "lidar.units[1]".
  std::string path_of(size_t depth) const {
    std::string p;
    for (size_t i = 0; i < depth && i < stack_.size(); ++i) {
      const std::string& k = stack_[i].key;
      if (!p.empty() && !k.empty() && k[0] != '[') p += '.';
      p += k;
    }
    return p;
  }

  void count(const YAML::Mark& mark) {
    if (++nodes_ > InputLimits::kMaxNodes)
      refuse(path_of(stack_.size()), mark, "more than " + std::to_string(InputLimits::kMaxNodes) + " values",
             "at most " + std::to_string(InputLimits::kMaxNodes) + " values in a file (a configuration has a few hundred)");
  }

  /// A new node is an entry of the container on top: a key or value of a map, an element of a list.
  void entry(const YAML::Mark& mark, const std::string* scalar) {
    count(mark);
    if (stack_.empty()) return;
    Frame& f = stack_.back();
    if (f.map) {
      if (f.at_key) {
        if (++f.entries > InputLimits::kMaxMapKeys)
          refuse(path_of(stack_.size() - 1), mark,
                 "a map of more than " + std::to_string(InputLimits::kMaxMapKeys) + " keys (from line " +
                     std::to_string(f.line) + ")",
                 "at most " + std::to_string(InputLimits::kMaxMapKeys) + " keys in a map");
        f.key = scalar ? *scalar : "?";
      }
      f.at_key = !f.at_key;
    } else {
      if (++f.entries > InputLimits::kMaxListEntries)
        refuse(path_of(stack_.size() - 1), mark,
               "a list of more than " + std::to_string(InputLimits::kMaxListEntries) + " entries (from line " +
                   std::to_string(f.line) + ")",
               "at most " + std::to_string(InputLimits::kMaxListEntries) +
                   " entries in a list (the longest lists of the schema, the design's, take 256)");
      f.key = "[" + std::to_string(f.entries - 1) + "]";
    }
  }

  void leaf(const YAML::Mark& mark, const std::string& value) { entry(mark, &value); }

  void open(const YAML::Mark& mark, bool map) {
    entry(mark, nullptr);
    if (stack_.size() >= InputLimits::kMaxDepth)
      refuse(path_of(stack_.size()), mark,
             "maps and lists nested more than " + std::to_string(InputLimits::kMaxDepth) + " deep",
             "at most " + std::to_string(InputLimits::kMaxDepth) + " levels (the schema's deepest key has 5)");
    stack_.push_back({map, mark.line + 1, 0, true, {}});
  }

  std::vector<Frame> stack_;
  size_t nodes_ = 0;
  int documents_ = 0;
};

/// The top-level sections of the schema, in its order.
class SectionLister final : public Visitor {
 public:
  std::vector<std::string> sections;
  void number(const char*, double&, const NumberSpec&) override {}
  void integer(const char*, long&, const IntegerSpec&) override {}
  void boolean(const char*, bool&, const char*) override {}
  void text(const char*, std::string&, const TextSpec&) override {}
  void choice(const char*, int&, const std::vector<std::string>&, const char*) override {}
  void numbers(const char*, std::vector<double>&, const ListSpec&) override {}
  void texts(const char*, std::vector<std::string>&, size_t, const char*) override {}
  void map(const char* key, const std::function<void(Visitor&)>&, bool required, const char*) override {
    if (required) sections.emplace_back(key);  // an optional section (recording) may be left out
  }
  void list(const char*, size_t&, const std::function<void(size_t)>&, const std::function<void(size_t, Visitor&)>&,
            const ListCount&, const char*) override {}
};

std::string size_text(uintmax_t bytes) {
  std::ostringstream s;
  s << bytes << " bytes";
  if (bytes >= (1u << 20)) s << " (" << (bytes >> 20) << " MiB)";
  return s.str();
}

ConfigError too_large(const std::string& found) {
  return {"", 0, found,
          "at most " + size_text(InputLimits::kMaxBytes) + " (a configuration is about 10 kB; is this the right file?)"};
}

ConfigError out_of_memory() {
  return {"", 0, "memory running out while loading the configuration",
          "a configuration of at most " + size_text(InputLimits::kMaxBytes) + " that fits the memory left"};
}

LoadResult load_checked_text(const std::string& text) {
  LoadResult result;
  if (text.size() > InputLimits::kMaxBytes) {
    result.errors.push_back(too_large("a configuration of " + size_text(text.size())));
    return result;
  }
  try {
    std::istringstream in(text);
    YAML::Parser parser(in);
    InputScanner scanner;
    while (parser.HandleNextDocument(scanner)) {
    }
  } catch (const InputRefused& refused) {
    result.errors.push_back(refused.error);
    return result;
  } catch (const YAML::ParserException& e) {
    result.errors.push_back({"", e.mark.line + 1, "a YAML syntax error: " + e.msg,
                             "well-formed YAML (check indentation, colons and brackets)"});
    return result;
  }
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    result.errors.push_back({"", e.mark.line + 1, "a YAML syntax error: " + e.msg,
                             "well-formed YAML (check indentation, colons and brackets)"});
    return result;
  }
  if (!root.IsMap()) {
    result.errors.push_back({"", root.IsDefined() ? line_of(root) : 1, describe(root),
                             "a map of sections (survey, lidar, ins, ...)"});
    return result;
  }
  find_duplicate_keys(root, "", result.errors);
  Reader reader(root, "", result.errors);
  describe_config(reader, result.config);
  reader.finish();
  // One error naming every section left out (a file cut short while it was written loses the last
  // ones), instead of one per section.
  SectionLister lister;
  Config scratch;
  describe_config(lister, scratch);
  std::string missing, all;
  for (const auto& section : lister.sections) {
    all += (all.empty() ? "" : ", ") + section;
    if (!root[section].IsDefined()) missing += (missing.empty() ? "" : ", ") + section;
  }
  if (!missing.empty()) {
    std::erase_if(result.errors, [&](const ConfigError& e) {
      return e.found == "the key missing" && std::find(lister.sections.begin(), lister.sections.end(), e.path) !=
                                                 lister.sections.end();
    });
    const int last_line = static_cast<int>(std::count(text.begin(), text.end(), '\n')) +
                          (text.empty() || text.back() == '\n' ? 0 : 1);
    result.errors.push_back({"", std::max(1, last_line), "the section(s) " + missing + " missing",
                             "every section: " + all + " (an empty one as 'name: {}')"});
  }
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

}  // namespace

LoadResult load_config_text(const std::string& text, const std::string& /*source*/) {
  // The loading boundary: nothing a file holds may end the process.
  try {
    return load_checked_text(text);
  } catch (const std::bad_alloc&) {
    LoadResult result;
    result.errors.push_back(out_of_memory());
    return result;
  } catch (const YAML::Exception& e) {
    LoadResult result;
    result.errors.push_back({"", e.mark.line >= 0 ? e.mark.line + 1 : 0, "a YAML error: " + e.msg, "well-formed YAML"});
    return result;
  } catch (const std::exception& e) {
    LoadResult result;
    result.errors.push_back({"", 0, std::string("an error while reading it: ") + e.what(), "a readable configuration"});
    return result;
  }
}

LoadResult load_config_file(const std::string& path) {
  LoadResult result;
  try {
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec)) {
      result.errors.push_back({"", 0, "a directory at '" + path + "'", "a YAML configuration file"});
      return result;
    }
    std::ifstream in(path, std::ios::binary);
    if (!in) {
      result.errors.push_back({"", 0, "no readable file at '" + path + "'", "a YAML configuration file"});
      return result;
    }
    // Read one byte past the limit and no more: the size a file claims can change while it is
    // read, and a device or pipe claims none.
    std::string text(InputLimits::kMaxBytes + 1, '\0');
    in.read(text.data(), static_cast<std::streamsize>(text.size()));
    text.resize(static_cast<size_t>(in.gcount()));
    if (text.size() > InputLimits::kMaxBytes) {
      const auto bytes = std::filesystem::is_regular_file(path, ec) ? std::filesystem::file_size(path, ec) : 0;
      result.errors.push_back(too_large(bytes > InputLimits::kMaxBytes && !ec
                                            ? "a file of " + size_text(bytes)
                                            : "more than " + size_text(InputLimits::kMaxBytes)));
      return result;
    }
    return load_config_text(text, path);
  } catch (const std::bad_alloc&) {
    result.errors.push_back(out_of_memory());
    return result;
  } catch (const std::exception& e) {
    result.errors.push_back({"", 0, "an error reading '" + path + "': " + e.what(), "a readable YAML configuration file"});
    return result;
  }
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
