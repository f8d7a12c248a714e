#pragma once
/// The unix socket `rhpos status` reads (config::Status::socket_path). Protocol: the client
/// connects and sends one line, "text" or "json"; the daemon answers with the health line or the
/// JSON object, a newline, and closes. Served from the daemon's main loop, never a data-path thread.

#include <functional>
#include <string>

namespace rhpos::daemon {

class StatusSocket {
 public:
  /// Binds and listens at `path` (a stale socket file from a crashed run is replaced).
  /// On failure `error()` says why and `fd()` is -1; the daemon runs on without it.
  explicit StatusSocket(const std::string& path);
  ~StatusSocket();
  StatusSocket(const StatusSocket&) = delete;
  StatusSocket& operator=(const StatusSocket&) = delete;

  int fd() const { return fd_; }
  const std::string& error() const { return error_; }
  const std::string& path() const { return path_; }

  /// Accepts pending clients and answers each; `text()` and `json()` build the replies.
  /// A client that sends nothing within 200 ms gets the text reply.
  void serve(const std::function<std::string()>& text, const std::function<std::string()>& json);

 private:
  int fd_ = -1;
  std::string path_;
  std::string error_;
};

/// Client side: sends `request` ("text" or "json") to the socket at `path`; the reply without its
/// trailing newline in `reply`. False with a message in `error` when the daemon cannot be reached.
bool query_status(const std::string& path, const std::string& request, std::string& reply, std::string& error);

}  // namespace rhpos::daemon
