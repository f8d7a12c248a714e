#include "tools/cli/options.hpp"

#include <algorithm>
#include <cctype>
#include <cstdio>

namespace rhpos::cli {

namespace {

const Option* find(const Spec& spec, const std::string& name) {
  for (const auto& o : spec.options)
    if (o.name == name) return &o;
  return nullptr;
}

std::string positional_list(const Spec& spec) {
  std::string out;
  for (const auto& p : spec.positionals) out += (out.empty() ? "" : " ") + p.name;
  return out;
}

/// Wraps `text` to `width` columns, every line after the first indented by `indent` spaces.
std::string wrap(const std::string& text, size_t indent, size_t width) {
  std::string out, line;
  size_t start = 0;
  auto flush = [&] {
    if (!out.empty()) out.append("\n").append(indent, ' ');
    out += line;
    line.clear();
  };
  while (start < text.size()) {
    size_t end = text.find(' ', start);
    if (end == std::string::npos) end = text.size();
    const std::string word = text.substr(start, end - start);
    if (!line.empty() && indent + line.size() + 1 + word.size() > width) flush();
    line += (line.empty() ? "" : " ") + word;
    start = end + 1;
  }
  if (!line.empty()) flush();
  return out;
}

}  // namespace

bool Parsed::has(const std::string& name) const {
  return std::any_of(given.begin(), given.end(), [&](const auto& g) { return g.first == name; });
}

std::string Parsed::get(const std::string& name) const {
  for (const auto& g : given)
    if (g.first == name) return g.second;
  if (spec)
    if (const Option* o = find(*spec, name)) return o->default_value;
  return {};
}

std::vector<std::string> Parsed::all(const std::string& name) const {
  std::vector<std::string> out;
  for (const auto& g : given)
    if (g.first == name) out.push_back(g.second);
  return out;
}

Outcome parse(const Spec& spec, const std::vector<std::string>& args, Parsed& out, std::string& error) {
  out = {};
  out.spec = &spec;
  if (std::find(args.begin(), args.end(), "--help") != args.end() ||
      std::find(args.begin(), args.end(), "-h") != args.end())
    return Outcome::kHelp;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a.size() < 2 || a[0] != '-' || (a[1] != '-' && !std::isalpha(static_cast<unsigned char>(a[1])))) {
      // Plain words and negative numbers are positionals.
      out.positional.push_back(a);
      continue;
    }
    if (a[1] != '-') {
      error = "unknown option '" + a + "' (options are long: --name)";
      return Outcome::kUsageError;
    }
    std::string name = a.substr(2), value;
    const auto eq = name.find('=');
    const bool inline_value = eq != std::string::npos;
    if (inline_value) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    const Option* o = find(spec, name);
    if (!o) {
      error = "unknown option --" + name;
      return Outcome::kUsageError;
    }
    if (o->arg.empty()) {
      if (inline_value) {
        error = "--" + name + " is a flag and takes no value (found '" + value + "')";
        return Outcome::kUsageError;
      }
    } else if (!inline_value) {
      if (i + 1 >= args.size() || args[i + 1].rfind("--", 0) == 0) {
        error = "--" + name + " needs a value " + o->arg +
                (i + 1 < args.size() ? " (found the option " + args[i + 1] + ")" : "");
        return Outcome::kUsageError;
      }
      value = args[++i];
    }
    if (!o->repeatable && out.has(name)) {
      error = "--" + name + " given twice (expected once)";
      return Outcome::kUsageError;
    }
    out.given.emplace_back(name, value);
  }
  for (const auto& o : spec.options) {
    if (o.required && !out.has(o.name)) {
      error = "--" + o.name + " " + o.arg + " is required";
      return Outcome::kUsageError;
    }
  }
  if (out.positional.size() != spec.positionals.size()) {
    if (spec.positionals.empty())
      error = "unexpected argument '" + out.positional.front() + "' (expected options only)";
    else
      error = "expected " + positional_list(spec) + ", got " + std::to_string(out.positional.size()) +
              (out.positional.size() == 1 ? " argument" : " arguments");
    return Outcome::kUsageError;
  }
  return Outcome::kRun;
}

std::string default_of(const Option& o) {
  if (o.required) return "required";
  if (!o.default_value.empty()) return o.default_value;
  if (!o.default_text.empty()) return o.default_text;
  return o.arg.empty() ? "off" : "none";
}

std::string usage_line(const Spec& spec) {
  std::string out = spec.program;
  if (!spec.positionals.empty()) out.append(" ").append(positional_list(spec));
  for (const auto& o : spec.options) {
    std::string form = "--" + o.name + (o.arg.empty() ? "" : " " + o.arg);
    if (!o.required) form = "[" + form + "]";
    if (o.repeatable) form += "...";
    out += " " + form;
  }
  return out;
}

std::string help_text(const Spec& spec) {
  constexpr size_t kWidth = 100;
  std::string out = "usage: " + wrap(usage_line(spec), 7, kWidth) + "\n\n" + wrap(spec.description, 0, kWidth) + "\n";
  size_t column = 0;
  for (const auto& p : spec.positionals) column = std::max(column, p.name.size());
  for (const auto& o : spec.options) column = std::max(column, o.name.size() + 2 + (o.arg.empty() ? 0 : o.arg.size() + 1));
  column += 4;
  if (!spec.positionals.empty()) {
    out += "\narguments:\n";
    for (const auto& p : spec.positionals) {
      const std::string left = "  " + p.name;
      out += left + std::string(column + 2 - left.size(), ' ') + wrap(p.help, column + 2, kWidth) + "\n";
    }
  }
  out += "\noptions:\n";
  for (const auto& o : spec.options) {
    const std::string left = "  --" + o.name + (o.arg.empty() ? "" : " " + o.arg);
    std::string text = o.help + (o.repeatable ? " (may be repeated)" : "") + " (default: " + default_of(o) + ")";
    if (o.required) text = o.help + " (required)";
    out += left + std::string(column + 2 - left.size(), ' ') + wrap(text, column + 2, kWidth) + "\n";
  }
  const std::string help_left = "  --help, -h";
  out += help_left + std::string(column + 2 - help_left.size(), ' ') + "this help\n";
  if (!spec.examples.empty()) {
    out += "\nexample" + std::string(spec.examples.size() > 1 ? "s" : "") + ":\n";
    for (const auto& e : spec.examples) out += "  " + e + "\n";
  }
  if (!spec.details.empty()) out += "\n" + spec.details + (spec.details.back() == '\n' ? "" : "\n");
  return out;
}

int usage_error(const Spec& spec, const std::string& error) {
  std::fprintf(stderr, "%s: %s\n%s: see '%s --help' for the options\n", spec.program.c_str(), error.c_str(),
               spec.program.c_str(), spec.program.c_str());
  return 2;
}

}  // namespace rhpos::cli
