#include "daemon/daemon.hpp"

#include <poll.h>

#include <algorithm>
#include <cmath>

#include "config/loader.hpp"
#include "config/logging.hpp"
#include "config/schema.hpp"
#include "daemon/alloc_probe.hpp"
#include "daemon/config_reloader.hpp"
#include "daemon/heartbeat.hpp"
#include "daemon/notify.hpp"
#include "daemon/pipeline.hpp"
#include "daemon/signals.hpp"
#include "daemon/status_socket.hpp"
#include "config/clock.hpp"

namespace rhpos::daemon {
namespace {

/// A thread whose heartbeat is older than this holds back the watchdog: pipeline loops beat every
/// <= 100 ms, the Modbus probe once a second; WatchdogSec (5 s) leaves room for two misses.
constexpr double kHeartbeatMaxAgeS = 2.0;
constexpr int kMainLoopPollMs = 100;

/// Turns counter totals into per-second rates between two samples.
class RateSampler {
 public:
  void fill(Health& h, int64_t now_ns) {
    if (last_ns_ != 0 && now_ns > last_ns_) {
      const double dt = static_cast<double>(now_ns - last_ns_) * 1e-9;
      for (size_t i = 0; i < h.units.size() && i < last_.units.size(); ++i)
        h.units[i].packets_per_s = static_cast<double>(h.units[i].packets - last_.units[i].packets) / dt;
      h.ins_rate_hz = static_cast<double>(h.ins_samples - last_.ins_samples) / dt;
      h.fix_rate_hz = static_cast<double>(h.fixes - last_.fixes) / dt;
      h.pose_rate_hz = static_cast<double>(h.poses - last_.poses) / dt;
      h.rates_measured = true;
    } else if (last_ns_ != 0) {
      carry(h);
    }
  }
  /// Keeps the rates of the last full interval for replies between samples.
  void carry(Health& h) const {
    for (size_t i = 0; i < h.units.size() && i < rates_.units.size(); ++i)
      h.units[i].packets_per_s = rates_.units[i].packets_per_s;
    h.ins_rate_hz = rates_.ins_rate_hz;
    h.fix_rate_hz = rates_.fix_rate_hz;
    h.pose_rate_hz = rates_.pose_rate_hz;
    h.rates_measured = rates_.rates_measured;
  }
  void advance(const Health& h, int64_t now_ns) {
    last_ = h;
    rates_ = h;
    last_ns_ = now_ns;
  }
  void reset() { last_ns_ = 0; }

 private:
  Health last_, rates_;
  int64_t last_ns_ = 0;
};

std::string reloadable_view(config::Config c, const config::Config& running) {
  // What needs a pipeline restart: everything but logging, the status section and the reload permission.
  c.logging = running.logging;
  c.status = running.status;
  c.allow_reload_of_endpoints = running.allow_reload_of_endpoints;  // permission for a reload, no setting
  return config::dump_config(c);
}

}  // namespace

Daemon::Daemon(DaemonOptions options, config::Config config)
    : options_(std::move(options)), config_(std::move(config)) {}

Daemon::~Daemon() = default;

int Daemon::run() {
  auto log = logging::get("daemon");
  // Before any thread exists, so every thread inherits the blocked signals.
  SignalWatcher signals;
  ConfigReloader reloader;
  bool read_again = false;  // a SIGHUP came while a parse ran: its file may be newer than what was read
  Notifier notifier;
  log_realtime_outcome(apply_memory_lock(config_.realtime.mlockall), "memory");

  pipeline_ = std::make_unique<Pipeline>(config_);
  std::string error;
  if (!pipeline_->start(error)) {
    log->critical("cannot start: {}", error);
    notifier.status("cannot start: " + error);
    return 1;
  }
  auto status_socket = std::make_unique<StatusSocket>(config_.status.socket_path, config_.logging.repeat_interval_s);
  if (status_socket->fd() < 0) log->warn("{}; `rhpos status` will not reach this daemon", status_socket->error());
  notifier.ready();
  log->info("running: {} LiDAR unit(s), INS on {}, Modbus {}, CAN {}; real-time: {}; status socket {}",
            config_.lidar.units.size(),
            config_.ins.transport == config::InsTransport::kModbusTcp
                ? "Modbus TCP " + config_.ins.modbus_tcp.address + ":" + std::to_string(config_.ins.modbus_tcp.port)
                : config_.ins.device,
            config_.outputs.modbus.enabled ? config_.outputs.modbus.address + ":" +
                                                 std::to_string(config_.outputs.modbus.port)
                                           : std::string("off"),
            config_.outputs.can.enabled ? config_.outputs.can.interface : std::string("off"),
            pipeline_->realtime_summary(), config_.status.socket_path);

  RateSampler rates;
  const int64_t start_ns = clock::monotonic_ns();
  int64_t next_sample_ns = start_ns + 1'000'000'000;
  int64_t next_log_ns = start_ns + static_cast<int64_t>(config_.status.log_period_s * 1e9);
  const int64_t watchdog_period_ns =
      notifier.watchdog_usec() ? static_cast<int64_t>(notifier.watchdog_usec()) * 1000 / 4 : 0;
  int64_t next_watchdog_ns = start_ns;
  logging::RateLimit stale_limit(config_.logging.repeat_interval_s);
  Health last_health;

  auto snapshot = [&](int64_t now_ns) {
    Health h = pipeline_->health();
    h.uptime_s = static_cast<double>(now_ns - start_ns) * 1e-9;
    h.realtime = pipeline_->realtime_summary();
    h.data_path_allocations = alloc_probe::allocations();
    h.reloads_accepted = reloads_accepted_;
    h.reloads_refused = reloads_refused_;
    h.last_reload = last_reload_;
    return h;
  };

  // The status socket's thread answers from what this loop last published, so no client ever makes
  // this loop (signals, watchdog) wait.
  auto publish_status = [&](int64_t now_ns) {
    Health h = snapshot(now_ns);
    rates.carry(h);
    status_socket->publish(format_health_line(h), format_health_json(h));
  };
  publish_status(start_ns);

  auto start_reload = [&] {
    log->info("SIGHUP: reading {} (the daemon runs on meanwhile)", options_.config_path);
    notifier.reloading();
    std::string why;
    if (!reloader.start(options_.config_path, why)) {
      refuse_reload(why);
      notifier.ready();
    }
  };

  bool stop = false;
  while (!stop) {
    pollfd fds[2] = {{signals.fd(), POLLIN, 0}, {reloader.fd(), POLLIN, 0}};
    const int64_t now0 = clock::monotonic_ns();
    int64_t wait_ns = std::min<int64_t>(next_sample_ns - now0, kMainLoopPollMs * 1'000'000);
    if (watchdog_period_ns) wait_ns = std::min(wait_ns, next_watchdog_ns - now0);
    poll(fds, 2, static_cast<int>(std::max<int64_t>(0, wait_ns / 1'000'000)));
    const int64_t now = clock::monotonic_ns();

    if (fds[1].revents & POLLIN) {
      if (auto loaded = reloader.take()) {
        if (read_again) {
          read_again = false;
          log->info("SIGHUP during that read: reading {} again", options_.config_path);
          start_reload();
        } else {
          apply_reload(*loaded);
          if (status_socket->path() != config_.status.socket_path) {
            status_socket = std::make_unique<StatusSocket>(config_.status.socket_path, config_.logging.repeat_interval_s);
            if (status_socket->fd() < 0) log->warn("{}", status_socket->error());
          }
          rates.reset();
          notifier.ready();
        }
      }
    }
    if (fds[0].revents & POLLIN) {
      for (int sig; (sig = signals.next()) != 0;) {
        if (sig == SIGHUP) {
          if (reloader.busy()) {
            if (!read_again) log->info("SIGHUP while {} is being read: it is read again once that read ends",
                                       options_.config_path);
            read_again = true;
          } else {
            start_reload();
          }
        } else {
          log->info("{} received: stopping", sig == SIGTERM ? "SIGTERM" : "SIGINT");
          stop = true;
        }
      }
    }
    if (options_.run_for_s > 0 && static_cast<double>(now - start_ns) * 1e-9 >= options_.run_for_s) {
      log->info("run time of {} s reached: stopping", options_.run_for_s);
      stop = true;
    }
    if (stop) break;
    if (watchdog_period_ns && now >= next_watchdog_ns) {
      next_watchdog_ns = now + watchdog_period_ns;
      const std::string stale = stale_heartbeats(pipeline_->heartbeats(), kHeartbeatMaxAgeS, now);
      uint64_t suppressed = 0;
      if (stale.empty())
        notifier.watchdog();
      else if (stale_limit.allow(now, suppressed))
        log->error("watchdog withheld: no heartbeat within {} s from thread(s) {}", kHeartbeatMaxAgeS, stale);
    }
    if (now >= next_sample_ns) {
      next_sample_ns = now + 1'000'000'000;
      pipeline_->probe_outputs();
      Health h = snapshot(now);
      rates.fill(h, now);
      rates.advance(h, now);
      notifier.status(format_health_line(h));
      status_socket->publish(format_health_line(h), format_health_json(h));
      if (now >= next_log_ns) {
        next_log_ns = now + static_cast<int64_t>(config_.status.log_period_s * 1e9);
        log->info("{}", format_health_line(h));
      }
    } else {
      publish_status(now);
    }
  }
  notifier.stopping();
  const int64_t stop_begin = clock::monotonic_ns();
  Health final_health = snapshot(stop_begin);
  rates.carry(final_health);
  pipeline_->stop();
  log->info("stopped cleanly in {:.0f} ms; {}", static_cast<double>(clock::monotonic_ns() - stop_begin) * 1e-6,
            format_health_line(final_health));
  pipeline_.reset();
  return 0;
}

void Daemon::refuse_reload(const std::string& why) {
  ++reloads_refused_;
  last_reload_ = "refused: " + why;
  logging::get("daemon")->error("reload refused, keeping the running configuration: {}", why);
}

void Daemon::apply_reload(const config::LoadResult& loaded) {
  auto log = logging::get("daemon");
  if (!loaded.ok()) {
    std::string text = config::format_errors(loaded.errors, options_.config_path);
    while (!text.empty() && text.back() == '\n') text.pop_back();
    const std::string count = std::to_string(loaded.errors.size()) + " error(s) in " + options_.config_path;
    ++reloads_refused_;
    last_reload_ = "refused: " + count + "; first: " + config::format_error(loaded.errors.front(), options_.config_path);
    log->error("reload refused, keeping the running configuration: {}:\n{}", count, text);
    return;
  }
  const config::Config& next = loaded.config;
  // The endpoints decide who reaches the daemon and whom it trusts: a file edited in passing (or
  // a file written by whoever can write it) must not move them unless it says so in so many words.
  const auto moved = config::endpoint_changes(config_, next);
  std::string list;
  for (const auto& m : moved) list += (list.empty() ? "" : "; ") + m;
  if (!moved.empty() && !next.allow_reload_of_endpoints) {
    refuse_reload("the new file changes endpoint(s) (" + list +
                  ") without allow_reload_of_endpoints: true; restart the daemon, or add that key to the file");
    return;
  }
  const bool restart = reloadable_view(next, config_) != config::dump_config(config_);
  if (options_.log_level.empty() && next.logging.level != config_.logging.level) {
    logging::set_level(next.logging.level);
    log->info("log level now {}", next.logging.level);
  }
  if (!moved.empty()) log->warn("reload moves endpoint(s) (allow_reload_of_endpoints: true): {}", list);
  if (!restart) {
    const bool same = config::dump_config(next) == config::dump_config(config_);
    config_ = next;
    ++reloads_accepted_;
    last_reload_ = same ? "accepted: unchanged" : "accepted: logging/status only";
    log->info(same ? "configuration unchanged" : "configuration reloaded (logging/status only, no restart)");
    return;
  }
  log->info("configuration changed: restarting the pipeline");
  pipeline_->stop();
  // The controller watches the heartbeat (the pose sequence) for a stand-still or a restart; a
  // reload is neither, so the sequence goes on.
  const uint64_t sequence = pipeline_->last_sequence();
  pipeline_ = std::make_unique<Pipeline>(next, sequence);
  std::string error;
  if (pipeline_->start(error)) {
    config_ = next;
    ++reloads_accepted_;
    last_reload_ = "accepted: pipeline restarted";
    log->info("pipeline restarted with the new configuration; real-time: {}", pipeline_->realtime_summary());
    return;
  }
  refuse_reload("the new configuration cannot start (" + error + "); going back to the running one");
  pipeline_ = std::make_unique<Pipeline>(config_, sequence);
  if (!pipeline_->start(error)) log->critical("the previous configuration does not start again either: {}", error);
}

}  // namespace rhpos::daemon
