#pragma once
/// The command line of rhpos and rhposd: each program or subcommand declares one table of its
/// positionals and options, and both the parser and the --help text are made from it, so the help
/// cannot describe an option the parser does not take, nor miss one it does, nor state a default the
/// code does not use (Parsed::get returns the table's default when the option is absent).

#include <string>
#include <utility>
#include <vector>

namespace rhpos::cli {

struct Option {
  std::string name{};           ///< without the dashes: "out" is --out
  std::string arg{};            ///< the value's placeholder ("DIR", "S"); empty: a flag, which takes no value
  std::string help{};           ///< what it does, with the unit of its value
  std::string default_value{};  ///< used when the option is absent; shown as the default
  std::string default_text{};   ///< when there is no literal default: what absence means ("the run's config.yaml")
  bool required = false;
  bool repeatable = false;    ///< may be given more than once (every value is kept, in order)
};

struct Positional {
  std::string name{};  ///< "RUN_DIR"
  std::string help{};
};

struct Spec {
  std::string program{};      ///< "rhpos replay", "rhposd": the prefix of every message
  std::string summary{};      ///< one line, for the list of subcommands
  std::string description{};  ///< one paragraph
  std::vector<Positional> positionals{};  ///< all required, in this order
  std::vector<Option> options{};
  std::vector<std::string> examples{};   ///< command lines
  std::string details{};      ///< further sections of the help (files written, columns), verbatim
};

struct Parsed {
  std::vector<std::string> positional;
  std::vector<std::pair<std::string, std::string>> given;  ///< name, value ("" for flags), in order
  const Spec* spec = nullptr;

  bool has(const std::string& name) const;
  /// The value given, else the table's default_value ("" when it has none).
  std::string get(const std::string& name) const;
  /// Every value of a repeatable option, in the order given.
  std::vector<std::string> all(const std::string& name) const;
};

enum class Outcome { kRun, kHelp, kUsageError };

/// Parses `args` (after the program or subcommand name) against `spec`. --help or -h anywhere asks for
/// the help. A usage error (an unknown option, a missing value, a value given to a flag, an option
/// given twice, a missing required option, the wrong number of positionals) leaves its message in
/// `error`, naming what was wrong and what was expected.
Outcome parse(const Spec& spec, const std::vector<std::string>& args, Parsed& out, std::string& error);

/// One line: "rhpos replay RUN_DIR --out DIR [--mode M] ...".
std::string usage_line(const Spec& spec);
/// Usage, description, positionals, every option with its argument, meaning and default, examples
/// and details.
std::string help_text(const Spec& spec);
/// The text of one option's default in the help: "1000", "off", "required", or its default_text.
std::string default_of(const Option& o);

/// Prints "PROGRAM: ERROR" and the pointer to --help on stderr; returns the usage exit code, 2.
int usage_error(const Spec& spec, const std::string& error);

}  // namespace rhpos::cli
