#pragma once
/// rhposd's main loop: runs the pipeline, handles signals (SIGTERM/SIGINT stop, SIGHUP reloads a
/// validated configuration), talks to systemd (READY, WATCHDOG only while every thread beats,
/// STATUS), logs the health line periodically and answers `rhpos status` on the status socket.
/// Everything here runs on the main thread, none of it on the data path.

#include <cstdint>
#include <memory>
#include <string>

#include "config/config.hpp"

namespace rhpos::config {
struct LoadResult;
}  // namespace rhpos::config

namespace rhpos::daemon {

class Pipeline;

struct DaemonOptions {
  std::string config_path;       ///< re-read on SIGHUP
  std::string log_level;         ///< a --log-level override that survives reloads ("" none)
  double run_for_s = 0;          ///< > 0: stop by itself after this long (tests, demos)
};

class Daemon {
 public:
  Daemon(DaemonOptions options, config::Config config);
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  /// Opens the sensors and outputs and runs until a stop signal. Returns the process exit code:
  /// 0 after a clean stop, 1 when the sensors or outputs could not be opened.
  int run();

 private:
  /// Applies a reload's parsed file, or refuses it and keeps the running configuration.
  void apply_reload(const config::LoadResult& loaded);
  void refuse_reload(const std::string& why);

  DaemonOptions options_;
  config::Config config_;
  std::unique_ptr<Pipeline> pipeline_;
  uint64_t reloads_accepted_ = 0, reloads_refused_ = 0;
  std::string last_reload_ = "none";  ///< the last reload's outcome, for the status
};

}  // namespace rhpos::daemon
