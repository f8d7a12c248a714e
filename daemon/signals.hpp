#pragma once
/// SIGTERM, SIGINT and SIGHUP delivered through a signalfd, so the main loop handles them in its
/// poll() like any other event and no code runs in signal context.
/// Construct it before starting any thread: the blocked mask is inherited by threads created later.

#include <csignal>

namespace rhpos::daemon {

class SignalWatcher {
 public:
  /// Blocks SIGTERM, SIGINT, SIGHUP in the calling thread and opens the signalfd.
  /// Throws std::system_error when the signalfd cannot be created.
  SignalWatcher();
  ~SignalWatcher();
  SignalWatcher(const SignalWatcher&) = delete;
  SignalWatcher& operator=(const SignalWatcher&) = delete;

  /// Pollable descriptor (readable when a signal is pending).
  int fd() const { return fd_; }
  /// The next pending signal number, or 0 when none is pending.
  int next();

 private:
  int fd_ = -1;
  sigset_t previous_{};
};

}  // namespace rhpos::daemon
