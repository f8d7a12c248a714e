#include "daemon/status_socket.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace rhpos::daemon {
namespace {

bool make_address(const std::string& path, sockaddr_un& addr, std::string& error) {
  addr = {};
  addr.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof(addr.sun_path)) {
    error = "status socket path '" + path + "' must be 1.." + std::to_string(sizeof(addr.sun_path) - 1) +
            " characters";
    return false;
  }
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  return true;
}

void write_all(int fd, const std::string& data) {
  size_t done = 0;
  while (done < data.size()) {
    const ssize_t n = send(fd, data.data() + done, data.size() - done, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;
    done += static_cast<size_t>(n);
  }
}

}  // namespace

StatusSocket::StatusSocket(const std::string& path) : path_(path) {
  sockaddr_un addr;
  if (!make_address(path, addr, error_)) return;
  const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    error_ = std::string("socket: ") + std::strerror(errno);
    return;
  }
  // A socket file left by a crashed run would make bind fail; replace it only if it is a socket.
  struct stat st{};
  if (lstat(path.c_str(), &st) == 0 && S_ISSOCK(st.st_mode)) unlink(path.c_str());
  if (bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0 || listen(fd, 8) != 0) {
    error_ = "cannot listen on status socket " + path + ": " + std::strerror(errno);
    close(fd);
    return;
  }
  // Read-only health for any local user (a technician's `rhpos status`), whatever the umask.
  chmod(path.c_str(), 0666);
  fd_ = fd;
}

StatusSocket::~StatusSocket() {
  if (fd_ >= 0) {
    close(fd_);
    unlink(path_.c_str());
  }
}

void StatusSocket::serve(const std::function<std::string()>& text, const std::function<std::string()>& json) {
  if (fd_ < 0) return;
  for (;;) {
    const int client = accept4(fd_, nullptr, nullptr, SOCK_CLOEXEC);
    if (client < 0) return;  // EAGAIN: no more pending clients
    char request[64] = {};
    size_t got = 0;
    pollfd p{client, POLLIN, 0};
    while (got < sizeof(request) - 1 && poll(&p, 1, 200) > 0) {
      const ssize_t n = recv(client, request + got, sizeof(request) - 1 - got, MSG_DONTWAIT);
      if (n <= 0) break;
      got += static_cast<size_t>(n);
      if (std::memchr(request, '\n', got)) break;
    }
    const bool want_json = std::strncmp(request, "json", 4) == 0;
    write_all(client, (want_json ? json() : text()) + "\n");
    close(client);
  }
}

bool query_status(const std::string& path, const std::string& request, std::string& reply, std::string& error) {
  sockaddr_un addr;
  if (!make_address(path, addr, error)) return false;
  const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    error = std::string("socket: ") + std::strerror(errno);
    return false;
  }
  if (connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    error = "cannot reach rhposd at " + path + ": " + std::strerror(errno) +
            (errno == ENOENT || errno == ECONNREFUSED ? " (is rhposd running? see status.socket_path)" : "");
    close(fd);
    return false;
  }
  write_all(fd, request + "\n");
  reply.clear();
  char buf[4096];
  pollfd p{fd, POLLIN, 0};
  while (poll(&p, 1, 2000) > 0) {
    const ssize_t n = recv(fd, buf, sizeof(buf), 0);
    if (n <= 0) break;
    reply.append(buf, static_cast<size_t>(n));
  }
  close(fd);
  if (reply.empty()) {
    error = "rhposd at " + path + " sent no reply within 2 s";
    return false;
  }
  while (!reply.empty() && (reply.back() == '\n' || reply.back() == '\r')) reply.pop_back();
  return true;
}

}  // namespace rhpos::daemon
