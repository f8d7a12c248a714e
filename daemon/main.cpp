/// rhposd: the positioning daemon. `--check` validates a configuration and exits.

#include <pthread.h>

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>

#include "config/loader.hpp"
#include "config/logging.hpp"
#include "daemon/daemon.hpp"
#include "rhpos_version.hpp"

namespace {

void usage(FILE* to) {
  std::fprintf(to,
               "usage: rhposd --config FILE [--check] [--log-level LEVEL] [--run-for SECONDS]\n"
               "       rhposd --version | --help\n"
               "  --config FILE      the daemon configuration (YAML, see config/ebz200s-paper-rig.yaml)\n"
               "  --check            validate FILE, print the resolved configuration or every error, exit 0 or 1\n"
               "  --log-level LEVEL  trace, debug, info, warn, error, critical or off (overrides logging.level)\n"
               "  --run-for SECONDS  stop by itself after this long (demos, tests)\n"
               "  --version          print the version (from git describe at build time) and exit\n"
               "signals: SIGTERM/SIGINT stop, SIGHUP reloads FILE (validated; a bad file keeps the running one)\n");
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
  std::string config_path, log_level;
  bool check = false;
  double run_for_s = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--config" && i + 1 < argc) {
      config_path = argv[++i];
    } else if (a == "--log-level" && i + 1 < argc) {
      log_level = argv[++i];
    } else if (a == "--run-for" && i + 1 < argc) {
      char* end = nullptr;
      run_for_s = std::strtod(argv[++i], &end);
      if (!end || *end != '\0' || !(run_for_s > 0)) {
        std::fprintf(stderr, "rhposd: --run-for: found '%s', expected a number of seconds > 0\n", argv[i]);
        return 2;
      }
    } else if (a == "--check") {
      check = true;
    } else if (a == "--help" || a == "-h") {
      usage(stdout);
      return 0;
    } else if (a == "--version") {
      std::printf("rhposd %s\n", RHPOS_VERSION);
      return 0;
    } else {
      std::fprintf(stderr, "rhposd: unknown or incomplete option '%s'\n", a.c_str());
      usage(stderr);
      return 2;
    }
  }
  if (config_path.empty()) {
    std::fprintf(stderr, "rhposd: --config FILE is required\n");
    usage(stderr);
    return 2;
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
