#include "daemon/status_socket.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <vector>

#include "config/clock.hpp"
#include "config/schema.hpp"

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

std::string parent_of(const std::string& path) {
  const size_t slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  return slash == 0 ? "/" : path.substr(0, slash);
}

}  // namespace

StatusSocket::StatusSocket(const std::string& path, double log_interval_s)
    : path_(path),
      timeout_limit_(log_interval_s, logging::kPeerLogBurst),
      refused_limit_(log_interval_s, logging::kPeerLogBurst) {
  sockaddr_un addr;
  if (!make_address(path, addr, error_)) return;
  // A socket file left by a crashed run is replaced; anything else there (a file, a symlink) is not
  // ours to replace.
  struct stat st{};
  if (lstat(path.c_str(), &st) == 0 && !S_ISSOCK(st.st_mode)) {
    error_ = "cannot listen on status socket " + path + ": something other than a socket is there "
             "(expected nothing or a socket left by an earlier run)";
    return;
  }
  // Read-only health for any local user (a technician's `rhpos status`) needs mode 0666 whatever
  // the umask. chmod() by name after bind() follows whatever the name is by then (a symlink swapped
  // in makes it chmod another file), and umask() is process-wide while the pipeline's threads run.
  // So the socket is bound in a directory of our own (mode 0700: no one else can enter it or put a
  // name in it), made 0666 there, and renamed into place: rename() replaces the final name itself
  // and never follows a symlink.
  std::string dir = parent_of(path) + "/" + std::string(config::kStatusSocketPrivateDir);
  if (!mkdtemp(dir.data())) {
    error_ = "cannot create a private directory beside status socket " + path + ": " + std::strerror(errno);
    return;
  }
  const std::string private_path = dir + "/s";
  sockaddr_un private_addr;
  if (!make_address(private_path, private_addr, error_)) {
    error_ = "status socket path " + path + " is too long to be bound through a private directory (" + error_ + ")";
    rmdir(dir.c_str());
    return;
  }
  const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    error_ = std::string("socket: ") + std::strerror(errno);
    rmdir(dir.c_str());
    return;
  }
  if (bind(fd, reinterpret_cast<const sockaddr*>(&private_addr), sizeof(private_addr)) != 0 || listen(fd, 16) != 0 ||
      chmod(private_path.c_str(), 0666) != 0 || rename(private_path.c_str(), path.c_str()) != 0) {
    error_ = "cannot listen on status socket " + path + ": " + std::strerror(errno);
    close(fd);
    unlink(private_path.c_str());
    rmdir(dir.c_str());
    return;
  }
  rmdir(dir.c_str());
  wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0) {
    error_ = std::string("eventfd: ") + std::strerror(errno);
    close(fd);
    unlink(path.c_str());
    return;
  }
  fd_ = fd;
  thread_ = std::thread([this] { serve(); });
}

StatusSocket::~StatusSocket() {
  if (thread_.joinable()) {
    stop_.store(true, std::memory_order_relaxed);
    const uint64_t one = 1;
    [[maybe_unused]] const ssize_t n = write(wake_fd_, &one, sizeof one);
    thread_.join();
  }
  if (wake_fd_ >= 0) close(wake_fd_);
  if (fd_ >= 0) {
    close(fd_);
    unlink(path_.c_str());
  }
}

void StatusSocket::publish(std::string text, std::string json) {
  std::lock_guard<std::mutex> lock(mutex_);
  text_ = std::move(text);
  json_ = std::move(json);
}

StatusCounters StatusSocket::counters() const {
  return {served_.load(std::memory_order_relaxed), timed_out_.load(std::memory_order_relaxed),
          refused_.load(std::memory_order_relaxed)};
}

void StatusSocket::serve() {
  struct Client {
    int fd = -1;
    int64_t deadline_ns = 0;
    size_t got = 0;
    char request[64] = {};
  };
  auto log = logging::get("status");
  std::vector<Client> clients;
  clients.reserve(kMaxStatusClients);
  std::vector<pollfd> fds;
  const int64_t deadline_ns = static_cast<int64_t>(kRequestDeadlineS * 1e9);

  auto answer = [&](Client& c) {
    std::string reply;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      reply = (std::strncmp(c.request, "json", 4) == 0 ? json_ : text_) + "\n";
    }
    // Never blocks: a reply of a few kB fits the socket buffer of any client that has not already
    // filled it on purpose; such a client gets what fits.
    served_.fetch_add(1, std::memory_order_relaxed);  // before the client can see its reply
    [[maybe_unused]] const ssize_t n = send(c.fd, reply.data(), reply.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
    close(c.fd);
    c.fd = -1;
  };

  while (!stop_.load(std::memory_order_relaxed)) {
    fds.clear();
    fds.push_back({wake_fd_, POLLIN, 0});
    fds.push_back({fd_, POLLIN, 0});
    for (const auto& c : clients) fds.push_back({c.fd, POLLIN, 0});
    int64_t now = clock::monotonic_ns();
    int timeout_ms = 1000;
    for (const auto& c : clients)
      timeout_ms = std::min<int64_t>(timeout_ms, std::max<int64_t>(0, (c.deadline_ns - now) / 1'000'000 + 1));
    if (poll(fds.data(), fds.size(), timeout_ms) < 0 && errno != EINTR) break;
    if (stop_.load(std::memory_order_relaxed)) break;
    now = clock::monotonic_ns();
    for (size_t i = 0; i < clients.size(); ++i) {
      Client& c = clients[i];
      if (fds[2 + i].revents & (POLLIN | POLLHUP | POLLERR)) {
        const ssize_t n = recv(c.fd, c.request + c.got, sizeof(c.request) - 1 - c.got, MSG_DONTWAIT);
        if (n > 0) c.got += static_cast<size_t>(n);
        const bool complete = n == 0 || c.got == sizeof(c.request) - 1 || std::memchr(c.request, '\n', c.got);
        if (complete || (n < 0 && errno != EAGAIN && errno != EINTR)) {
          answer(c);
          continue;
        }
      }
      if (now >= c.deadline_ns) {
        timed_out_.fetch_add(1, std::memory_order_relaxed);
        logging::limited(*log, spdlog::level::warn, timeout_limit_, "status clients timed out",
                         "status socket: a client sent no complete request line within {} s; answered with the "
                         "text line and closed", kRequestDeadlineS);
        answer(c);
      }
    }
    std::erase_if(clients, [](const Client& c) { return c.fd < 0; });
    if (fds[1].revents & POLLIN) {
      for (;;) {
        const int client = accept4(fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
        if (client < 0) break;  // EAGAIN: no more pending; anything else: tried again next turn
        if (static_cast<int>(clients.size()) >= kMaxStatusClients) {
          close(client);
          refused_.fetch_add(1, std::memory_order_relaxed);
          logging::limited(*log, spdlog::level::warn, refused_limit_, "status clients refused",
                           "status socket: a client refused: {} are being served", kMaxStatusClients);
          continue;
        }
        Client c;
        c.fd = client;
        c.deadline_ns = now + deadline_ns;
        clients.push_back(c);
      }
    }
    logging::flush_suppressed(*log, spdlog::level::warn, timeout_limit_, "status clients timed out", now);
    logging::flush_suppressed(*log, spdlog::level::warn, refused_limit_, "status clients refused", now);
  }
  for (auto& c : clients) close(c.fd);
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
