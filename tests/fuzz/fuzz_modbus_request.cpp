/// The Modbus request path, over a real TCP connection to a running server: each input is sent as
/// one client's byte stream. The server must answer or drop the client, and keep serving.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdint>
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
    return out;
  }();
  return *r;
}

int connect_to(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Running& r = running();
  const int fd = connect_to(r.port);
  if (fd < 0) __builtin_trap();  // the server stopped accepting
  size_t sent = 0;
  while (sent < size) {
    const ssize_t n = send(fd, data + sent, size - sent, MSG_NOSIGNAL);
    if (n <= 0) break;
    sent += static_cast<size_t>(n);
  }
  shutdown(fd, SHUT_WR);
  uint8_t reply[512];
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 500) <= 0) break;
    if (recv(fd, reply, sizeof reply, 0) <= 0) break;
  }
  close(fd);
  return 0;
}
