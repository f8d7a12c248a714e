/// rhposd: the positioning daemon. `--check` validates a configuration and exits.

#include <pthread.h>

#include <algorithm>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include "config/loader.hpp"
#include "config/logging.hpp"
#include "daemon/daemon.hpp"
#include "rhpos_version.hpp"
#include "tools/cli/options.hpp"

namespace {

rhpos::cli::Spec spec() {
  rhpos::cli::Spec s;
  s.program = "rhposd";
  s.summary = "the positioning daemon";
  s.description =
      "Reads the LiDAR units' UDP packets and the INS, finds the sphere target, fuses the fixes with the INS and "
      "publishes the pose over Modbus TCP and CAN, with health to the log, systemd and the status socket "
      "(rhpos status). Signals: SIGTERM and SIGINT stop it; SIGHUP re-reads the configuration and applies it only "
      "if it is valid (a bad file keeps the running one, every error logged).";
  s.options = {
      {.name = "config", .arg = "FILE", .help = "the daemon configuration (YAML, see config/ebz200s-paper-rig.yaml)",
       .required = true},
      {.name = "check", .help = "validate FILE, print the resolved configuration or every error, exit 0 or 1"},
      {.name = "log-level", .arg = "LEVEL", .help = "trace, debug, info, warn, error, critical or off",
       .default_text = "the configuration's logging.level"},
      {.name = "run-for", .arg = "SECONDS", .help = "stop by itself after this long (demos, tests)",
       .default_text = "run until stopped"},
      {.name = "version", .help = "print the version (from git describe at build time) and exit"}};
  s.examples = {"rhposd --config /etc/rhpos/rhposd.yaml --check", "rhposd --config /etc/rhpos/rhposd.yaml"};
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  // SIGHUP's default action ends the process: one sent while the configuration is still being read
  // (before the daemon's signalfd exists) would kill it. Blocked here, it waits in the kernel and
  // is read as a reload once the daemon runs; threads inherit the mask.
  sigset_t hup;
  sigemptyset(&hup);
  sigaddset(&hup, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &hup, nullptr);
  const rhpos::cli::Spec cli_spec = spec();
  rhpos::cli::Parsed args;
  std::string error;
  const std::vector<std::string> words(argv + 1, argv + argc);
  // --version needs no --config: answered before the required options are checked.
  if (std::find(words.begin(), words.end(), "--version") != words.end() &&
      std::find(words.begin(), words.end(), "--help") == words.end()) {
    std::printf("rhposd %s\n", RHPOS_VERSION);
    return 0;
  }
  switch (rhpos::cli::parse(cli_spec, words, args, error)) {
    case rhpos::cli::Outcome::kHelp:
      std::fputs(rhpos::cli::help_text(cli_spec).c_str(), stdout);
      return 0;
    case rhpos::cli::Outcome::kUsageError:
      return rhpos::cli::usage_error(cli_spec, error);
    case rhpos::cli::Outcome::kRun:
      break;
  }
  const std::string config_path = args.get("config"), log_level = args.get("log-level");
  const bool check = args.has("check");
  double run_for_s = 0;
  if (args.has("run-for")) {
    const std::string text = args.get("run-for");
    char* end = nullptr;
    run_for_s = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0' || !(run_for_s > 0)) {
      std::fprintf(stderr, "rhposd: --run-for: found '%s', expected a number of seconds > 0\n", text.c_str());
      return 2;
    }
  }
  if (!log_level.empty() && !rhpos::logging::set_level(log_level)) {
    std::fprintf(stderr, "rhposd: --log-level: found '%s', expected one of trace, debug, info, warn, error, critical, off\n",
                 log_level.c_str());
    return 2;
  }

  const auto loaded = rhpos::config::load_config_file(config_path);
  if (!loaded.ok()) {
    std::fprintf(stderr, "rhposd: %zu error%s in %s:\n%s", loaded.errors.size(), loaded.errors.size() == 1 ? "" : "s",
                 config_path.c_str(), rhpos::config::format_errors(loaded.errors, config_path).c_str());
    return 1;
  }
  if (check) {
    std::printf("# %s: valid; resolved configuration:\n%s", config_path.c_str(),
                rhpos::config::dump_config(loaded.config).c_str());
    return 0;
  }
  if (log_level.empty()) rhpos::logging::set_level(loaded.config.logging.level);
  try {
    rhpos::daemon::Daemon daemon({config_path, log_level, run_for_s}, loaded.config);
    return daemon.run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rhposd: %s\n", e.what());
    return 1;
  }
}
