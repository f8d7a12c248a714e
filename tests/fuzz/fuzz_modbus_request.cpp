/// The Modbus request path, over a real TCP connection to a running server: each input is sent as
/// one client's byte stream. The server must answer or drop the client, and keep serving.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <thread>

#include "drivers/modbus/server.hpp"

namespace {

struct Running {
  std::unique_ptr<rhpos::modbus::Server> server;
  std::thread thread;
  int port = 0;
};

Running& running() {
  static Running* r = [] {
    auto* out = new Running;
    rhpos::config::Modbus cfg;
    cfg.address = "127.0.0.1";
    cfg.port = 0;
    cfg.indication_timeout_s = 0.02;
    cfg.idle_timeout_s = 0.2;
    cfg.max_clients = 8;
    out->server = std::make_unique<rhpos::modbus::Server>(
        cfg, std::vector<int>{1, 2},
        [](rhpos::fusion::FusedPose& p) {
          p.x_m = 1.25;
          p.y_m = -3.5;
          p.status = rhpos::fusion::kStatusFusedValid;
          return true;
        },
        [](const rhpos::modbus::Command&) {});
    std::string error;
    if (!out->server->open(error)) __builtin_trap();
    out->port = out->server->tcp_port();
    out->thread = std::thread([out] { out->server->run(); });
    // libFuzzer ends with exit(): stop the server before the logger it uses is destroyed.
    std::atexit([] {
      running().server->stop();
      running().thread.join();
    });
    return out;
  }();
  return *r;
}

// libFuzzer's -timeout runs on SIGALRM, which interrupts blocking calls here: an interrupted connect
// goes on in the background, so wait for it rather than call the server dead.
int connect_to(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) return fd;
  if (errno == EINTR) {
    pollfd p{fd, POLLOUT, 0};
    int ready;
    while ((ready = poll(&p, 1, 5000)) < 0 && errno == EINTR) {
    }
    int error = 0;
    socklen_t len = sizeof error;
    if (ready == 1 && getsockopt(fd, SOL_SOCKET, SO_ERROR, &error, &len) == 0 && error == 0) return fd;
    errno = error != 0 ? error : ETIMEDOUT;
  }
  std::fprintf(stderr, "fuzz_modbus_request: connect to the server: %s\n", std::strerror(errno));
  close(fd);
  return -1;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Running& r = running();
  const int fd = connect_to(r.port);
  if (fd < 0) __builtin_trap();  // the server stopped accepting
  size_t sent = 0;
  while (sent < size) {
    const ssize_t n = send(fd, data + sent, size - sent, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    sent += static_cast<size_t>(n);
  }
  shutdown(fd, SHUT_WR);
  uint8_t reply[512];
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    const int ready = poll(&p, 1, 500);
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) break;
    const ssize_t n = recv(fd, reply, sizeof reply, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
  }
  close(fd);
  return 0;
}
