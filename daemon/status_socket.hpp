#pragma once
/// The unix socket `rhpos status` reads (config::Status::socket_path). Protocol: the client
/// connects and sends one line, "text" or "json"; the daemon answers with the health line or the
/// JSON object, a newline, and closes.
///
/// Any local user may connect, so the socket is served by a thread of its own, never the main loop
/// (signals, watchdog) nor a data-path thread: non-blocking, every client with a deadline for its
/// whole request (kRequestDeadlineS, however its bytes trickle in), a bounded number of clients at
/// once, and the replies prepared beforehand by the main loop (publish()), so a client never waits
/// on the pipeline and the pipeline never waits on a client.

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>

#include "config/logging.hpp"

namespace rhpos::daemon {

/// A client that has not sent its whole request line by then gets the text reply and is closed.
constexpr double kRequestDeadlineS = 1.0;
/// Clients served at once; more are closed at once (counted) until one finishes.
constexpr int kMaxStatusClients = 16;

struct StatusCounters {
  uint64_t served = 0;     ///< replies sent
  uint64_t timed_out = 0;  ///< clients that did not finish their request line within the deadline
  uint64_t refused = 0;    ///< connections closed at once: kMaxStatusClients were being served
};

class StatusSocket {
 public:
  /// Binds and listens at `path` (a stale socket file from a crashed run is replaced) and starts
  /// serving. On failure `error()` says why and `fd()` is -1; the daemon runs on without it.
  explicit StatusSocket(const std::string& path, double log_interval_s = 5.0);
  /// Stops the thread (at once, whatever the clients do) and removes the socket file.
  ~StatusSocket();
  StatusSocket(const StatusSocket&) = delete;
  StatusSocket& operator=(const StatusSocket&) = delete;

  int fd() const { return fd_; }
  const std::string& error() const { return error_; }
  const std::string& path() const { return path_; }

  /// The replies from now on (without their newline). Cheap; the main loop calls it every turn.
  void publish(std::string text, std::string json);
  StatusCounters counters() const;

 private:
  void serve();

  int fd_ = -1;
  int wake_fd_ = -1;
  std::string path_;
  std::string error_;
  mutable std::mutex mutex_;
  std::string text_, json_;
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> served_{0}, timed_out_{0}, refused_{0};
  logging::RateLimit timeout_limit_, refused_limit_;
  std::thread thread_;
};

/// Client side: sends `request` ("text" or "json") to the socket at `path`; the reply without its
/// trailing newline in `reply`. False with a message in `error` when the daemon cannot be reached.
bool query_status(const std::string& path, const std::string& request, std::string& reply, std::string& error);

}  // namespace rhpos::daemon
