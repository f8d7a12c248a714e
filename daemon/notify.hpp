#pragma once
/// The systemd notification protocol through libsystemd's sd_notify (sd_notify(3)): READY=1 once
/// the sensors are open, WATCHDOG=1 while every thread is alive, STATUS= the health line,
/// RELOADING=1 / STOPPING=1 around a reload and at shutdown. Outside systemd (no NOTIFY_SOCKET)
/// every call is a no-op.

#include <cstdint>
#include <string>

namespace rhpos::daemon {

class Notifier {
 public:
  Notifier();
  /// Watchdog interval systemd asked for (WatchdogSec), 0 when there is none.
  uint64_t watchdog_usec() const { return watchdog_usec_; }
  bool under_systemd() const { return under_systemd_; }

  void ready();
  void watchdog();
  void status(const std::string& line);
  void reloading();
  void stopping();

 private:
  void send(const std::string& message);
  uint64_t watchdog_usec_ = 0;
  bool under_systemd_ = false;
};

}  // namespace rhpos::daemon
