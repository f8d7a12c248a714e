#include "daemon/notify.hpp"

#include <systemd/sd-daemon.h>

#include <cstdlib>

#include "config/clock.hpp"

namespace rhpos::daemon {

Notifier::Notifier() {
  under_systemd_ = std::getenv("NOTIFY_SOCKET") != nullptr;
  uint64_t usec = 0;
  // unset_environment = 0: child processes (none) would inherit it; keep it readable for logs.
  if (sd_watchdog_enabled(0, &usec) > 0) watchdog_usec_ = usec;
}

void Notifier::send(const std::string& message) {
  if (under_systemd_) sd_notify(0, message.c_str());
}

void Notifier::ready() { send("READY=1"); }
void Notifier::watchdog() { send("WATCHDOG=1"); }
void Notifier::status(const std::string& line) { send("STATUS=" + line); }
void Notifier::stopping() { send("STOPPING=1"); }

void Notifier::reloading() {
  // Since systemd 253 Type=notify-reload wants MONOTONIC_USEC with RELOADING=1; older ones ignore it.
  const uint64_t usec = static_cast<uint64_t>(clock::monotonic_ns()) / 1000;
  send("RELOADING=1\nMONOTONIC_USEC=" + std::to_string(usec));
}

}  // namespace rhpos::daemon
