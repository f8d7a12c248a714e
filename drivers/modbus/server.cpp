#include "drivers/modbus/server.hpp"

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>

#include "config/logging.hpp"
#include "config/clock.hpp"

namespace rhpos::modbus {
namespace {

constexpr int kPollPeriodMs = 50;
constexpr size_t kMaxTcpAdu = 260;  // MBAP 7 + PDU 253
constexpr size_t kMaxRtuAdu = 256;
constexpr int kExceptionGatewayTarget = 0x0B;

uint16_t be16(const uint8_t* p) { return static_cast<uint16_t>((p[0] << 8) | p[1]); }

int64_t seconds_ns(double s) { return static_cast<int64_t>(s * 1e9); }

/// Total RTU request length implied by its first bytes; 0 while not yet known, -1 for a function
/// whose length we cannot know (framed by silence instead).
int rtu_expected_length(const std::vector<uint8_t>& b) {
  if (b.size() < 2) return 0;
  switch (b[1]) {
    case 0x01: case 0x02: case 0x03: case 0x04: case 0x05: case 0x06: return 8;
    case 0x0F: case 0x10: return b.size() < 7 ? 0 : 9 + b[6];
    case 0x16: return 10;
    case 0x17: return b.size() < 11 ? 0 : 13 + b[10];
    default: return -1;
  }
}

}  // namespace

uint16_t crc16_modbus(const uint8_t* data, size_t length) {
  uint16_t crc = 0xFFFF;
  for (size_t i = 0; i < length; ++i) {
    crc ^= data[i];
    for (int k = 0; k < 8; ++k) crc = (crc & 1) ? static_cast<uint16_t>((crc >> 1) ^ 0xA001) : static_cast<uint16_t>(crc >> 1);
  }
  return crc;
}

Server::Server(const config::Modbus& cfg, std::vector<int> target_ids, PoseSource pose, CommandSink commands,
               TurnHook on_turn, double log_interval_s)
    : cfg_(cfg),
      target_ids_(std::move(target_ids)),
      pose_source_(std::move(pose)),
      command_sink_(std::move(commands)),
      on_turn_(std::move(on_turn)),
      limits_(log_interval_s) {
  wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  for (auto [list, out] : {std::pair{&cfg_.readers, &readers_}, std::pair{&cfg_.writers, &writers_}})
    for (const auto& text : *list) {
      config::Ipv4Network net;
      std::string why;
      if (config::parse_ipv4_network(text, net, why))
        out->push_back(net);
      else
        logging::get("modbus")->error("outputs.modbus: allow-list entry '{}' left out: {}; expected an IPv4 address "
                                      "or a CIDR network", text, why);
    }
}

Server::~Server() {
  for (auto& c : clients_)
    if (c.fd >= 0) ::close(c.fd);
  if (listen_fd_ >= 0) ::close(listen_fd_);
  if (tcp_) {
    modbus_set_socket(tcp_, -1);  // every socket was ours; libmodbus must not close one again
    modbus_free(tcp_);
  }
  if (rtu_) {
    modbus_close(rtu_);
    modbus_free(rtu_);
  }
  if (mapping_) modbus_mapping_free(mapping_);
  if (wake_fd_ >= 0) ::close(wake_fd_);
}

bool Server::open(std::string& error) {
  auto log = logging::get("modbus");
  if (wake_fd_ < 0) {
    error = std::string("eventfd: ") + std::strerror(errno);
    return false;
  }
  // Both tables run to the guidance block's end; handle() keeps reads to the served blocks.
  mapping_ = modbus_mapping_new_start_address(0, 0, 0, 0, 0, reg::kGuidanceEnd, 0, reg::kGuidanceEnd);
  if (!mapping_) {
    error = "cannot allocate the Modbus mapping";
    return false;
  }
  refresh_mapping();

  tcp_ = modbus_new_tcp(cfg_.address.c_str(), cfg_.port);
  if (!tcp_) {
    error = "outputs.modbus: cannot create a TCP context for " + cfg_.address + ":" + std::to_string(cfg_.port) +
            ": " + modbus_strerror(errno);
    return false;
  }
  listen_fd_ = modbus_tcp_listen(tcp_, std::min(cfg_.max_clients, 128));
  if (listen_fd_ < 0) {
    error = "outputs.modbus: cannot listen on " + cfg_.address + ":" + std::to_string(cfg_.port) + ": " +
            modbus_strerror(errno) + " (expected a free local address and port; ports below 1024 need "
            "CAP_NET_BIND_SERVICE)";
    return false;
  }
  fcntl(listen_fd_, F_SETFL, fcntl(listen_fd_, F_GETFL) | O_NONBLOCK);
  fcntl(listen_fd_, F_SETFD, FD_CLOEXEC);
  sockaddr_in addr{};
  socklen_t len = sizeof addr;
  if (getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len) == 0) tcp_port_ = ntohs(addr.sin_port);

  if (!cfg_.rtu.device.empty()) {
    rtu_ = modbus_new_rtu(cfg_.rtu.device.c_str(), cfg_.rtu.baud, cfg_.rtu.parity, cfg_.rtu.data_bits,
                          cfg_.rtu.stop_bits);
    if (!rtu_ || modbus_set_slave(rtu_, cfg_.unit_id) != 0 || modbus_connect(rtu_) != 0) {
      error = "outputs.modbus.rtu: cannot open " + cfg_.rtu.device + " at " + std::to_string(cfg_.rtu.baud) +
              " baud: " + modbus_strerror(errno);
      return false;
    }
    rtu_fd_ = modbus_get_socket(rtu_);
    // The frame gap (t3.5) of the Modbus serial line spec; 1.75 ms above 19200 baud.
    rtu_gap_ns_ = cfg_.rtu.baud > 19200 ? 1'750'000 : static_cast<int64_t>(3.5 * 11 * 1e9 / cfg_.rtu.baud);
    log->info("Modbus RTU on {} at {} baud, unit {}", cfg_.rtu.device, cfg_.rtu.baud, cfg_.unit_id);
  }
  log->info("Modbus TCP listening on {}:{}, unit {}, float word order {}", cfg_.address, tcp_port_, cfg_.unit_id,
            cfg_.float_word_order == config::FloatWordOrder::kAbcd ? "ABCD" : "CDAB");
  return true;
}

void Server::stop() {
  stopping_.store(true, std::memory_order_relaxed);
  if (wake_fd_ >= 0) {
    const uint64_t one = 1;
    [[maybe_unused]] ssize_t n = ::write(wake_fd_, &one, sizeof one);
  }
}

Counters Server::counters() const {
  Counters c;
  c.requests = n_.requests.load(std::memory_order_relaxed);
  c.exceptions = n_.exceptions.load(std::memory_order_relaxed);
  c.clients_accepted = n_.clients_accepted.load(std::memory_order_relaxed);
  c.clients_rejected = n_.clients_rejected.load(std::memory_order_relaxed);
  c.clients_evicted = n_.clients_evicted.load(std::memory_order_relaxed);
  c.clients_now = n_.clients_now.load(std::memory_order_relaxed);
  c.timeouts = n_.timeouts.load(std::memory_order_relaxed);
  c.idle_drops = n_.idle_drops.load(std::memory_order_relaxed);
  c.malformed = n_.malformed.load(std::memory_order_relaxed);
  c.writes_accepted = n_.writes_accepted.load(std::memory_order_relaxed);
  c.writes_rejected = n_.writes_rejected.load(std::memory_order_relaxed);
  c.send_failures = n_.send_failures.load(std::memory_order_relaxed);
  c.rtu_failures = n_.rtu_failures.load(std::memory_order_relaxed);
  return c;
}

void Server::run() {
  if (listen_fd_ < 0) return;
  std::vector<pollfd> fds;
  while (!stopping_.load(std::memory_order_relaxed)) {
    if (on_turn_) on_turn_();
    fds.clear();
    const int64_t before = clock::monotonic_ns();
    if (rtu_ && rtu_fd_ < 0 && before >= rtu_reopen_ns_) reopen_rtu(before);
    fds.push_back({wake_fd_, POLLIN, 0});
    // Out of descriptors, the listener would stay readable and spin the loop: leave it out a while.
    fds.push_back({before >= accept_paused_until_ns_ ? listen_fd_ : -1, POLLIN, 0});
    const size_t rtu_index = fds.size();
    if (rtu_fd_ >= 0) fds.push_back({rtu_fd_, POLLIN, 0});
    const size_t first_client = fds.size();
    for (const auto& c : clients_) fds.push_back({c.fd, POLLIN, 0});

    int timeout_ms = kPollPeriodMs;
    if (!rtu_buffer_.empty()) timeout_ms = std::max(1, static_cast<int>(rtu_gap_ns_ / 1'000'000) + 1);
    const int ready = ::poll(fds.data(), fds.size(), timeout_ms);
    if (ready < 0 && errno != EINTR) {
      logging::get("modbus")->error("poll failed: {}; Modbus server stops", std::strerror(errno));
      return;
    }
    if (stopping_.load(std::memory_order_relaxed)) break;
    const int64_t now = clock::monotonic_ns();

    // Clients first (indexes match fds), then new connections are appended.
    std::vector<size_t> to_close;
    std::vector<const char*> reasons;
    for (size_t i = 0; i < clients_.size(); ++i) {
      auto& c = clients_[i];
      const short ev = fds[first_client + i].revents;
      bool ok = true;
      const char* why = "";
      if (ev & (POLLIN | POLLHUP | POLLERR)) {
        ok = read_client(c, now);
        if (!ok) why = "closed the connection";
        if (ok) {
          ok = process_client(c);
          if (!ok) why = "sent no Modbus frame or did not take the reply";
        }
      }
      if (ok && c.partial_since_ns != 0 && now - c.partial_since_ns > seconds_ns(cfg_.indication_timeout_s)) {
        n_.timeouts.fetch_add(1, std::memory_order_relaxed);
        ok = false;
        why = "left a frame unfinished past the indication timeout";
      }
      if (ok && now - c.last_activity_ns > seconds_ns(cfg_.idle_timeout_s)) {
        n_.idle_drops.fetch_add(1, std::memory_order_relaxed);
        ok = false;
        why = "was silent past the idle timeout";
      }
      if (!ok) {
        to_close.push_back(i);
        reasons.push_back(why);
      }
    }
    for (size_t k = to_close.size(); k-- > 0;) close_client(to_close[k], reasons[k]);

    if (fds[1].revents & POLLIN) accept_clients(now);
    if (rtu_fd_ >= 0 && rtu_index < first_client) {
      const short ev = fds[rtu_index].revents;
      if (ev & POLLIN) read_rtu(now);
      if (ev & (POLLERR | POLLHUP | POLLNVAL)) {
        rtu_lost("the line hung up or failed (adapter unplugged?)");
      } else {
        process_rtu(clock::monotonic_ns());
      }
    }
    if (now >= next_flush_ns_) {
      next_flush_ns_ = now + 1'000'000'000;
      flush_log_summaries(now);
    }
  }
  flush_log_summaries(clock::monotonic_ns(), true);  // a reload replaces this server: its counts would be lost
  // Drain the wake-up so a later run() after another open would not return at once.
  uint64_t v;
  [[maybe_unused]] ssize_t n = ::read(wake_fd_, &v, sizeof v);
}

void Server::accept_clients(int64_t now) {
  auto log = logging::get("modbus");
  for (;;) {
    sockaddr_in addr{};
    socklen_t len = sizeof addr;
    const int fd = ::accept4(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) {
      if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
        accept_paused_until_ns_ = now + 100'000'000;
        logging::limited(*log, spdlog::level::warn, limits_.accept, "Modbus accept failures",
                         "accept failed: {}; new Modbus clients wait", std::strerror(errno));
      }
      return;
    }
    char ip[INET_ADDRSTRLEN] = "?";
    inet_ntop(AF_INET, &addr.sin_addr, ip, sizeof ip);
    std::string peer = std::string(ip) + ":" + std::to_string(ntohs(addr.sin_port));
    const uint32_t host_ip = ntohl(addr.sin_addr.s_addr);
    const bool writer = config::any_contains(writers_, host_ip);
    const bool listed = writer || config::any_contains(readers_, host_ip);
    std::string why;
    if (!make_room(host_ip, listed, now, why)) {
      n_.clients_rejected.fetch_add(1, std::memory_order_relaxed);  // counted before the peer sees the close
      ::close(fd);
      logging::limited(*log, spdlog::level::warn, limits_.refused, "Modbus connection refusals",
                       "refused Modbus client {}: {}", peer, why);
      continue;
    }
    const int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    Client c;
    c.fd = fd;
    c.last_activity_ns = now;
    c.peer = std::move(peer);
    c.ip = host_ip;
    c.listed = listed;
    c.may_write = writers_.empty() || writer;
    c.buffer.reserve(kMaxTcpAdu);
    logging::limited(*log, spdlog::level::debug, limits_.connect, "Modbus connection messages",
                     "Modbus client {} connected{}", c.peer, listed ? " (listed)" : "");
    clients_.push_back(std::move(c));
    n_.clients_accepted.fetch_add(1, std::memory_order_relaxed);
    n_.clients_now.store(clients_.size(), std::memory_order_relaxed);
  }
}

bool Server::make_room(uint32_t ip, bool listed, int64_t now, std::string& why) {
  (void)now;
  auto log = logging::get("modbus");
  // The connection silent longest among those `eligible` accepts: the one to give up.
  auto oldest = [&](auto eligible) {
    size_t best = clients_.size();
    for (size_t i = 0; i < clients_.size(); ++i)
      if (eligible(clients_[i]) && (best == clients_.size() || clients_[i].last_activity_ns < clients_[best].last_activity_ns))
        best = i;
    return best;
  };
  auto evict = [&](size_t i, const char* reason) {
    n_.clients_evicted.fetch_add(1, std::memory_order_relaxed);
    logging::limited(*log, spdlog::level::warn, limits_.evicted, "Modbus evictions",
                     "Modbus client {} closed after {:.1f} s of silence: {}", clients_[i].peer,
                     static_cast<double>(now - clients_[i].last_activity_ns) * 1e-9, reason);
    close_client(i, "was closed to make room");
  };
  const int from_ip = static_cast<int>(std::count_if(clients_.begin(), clients_.end(), [&](const Client& c) { return c.ip == ip; }));
  if (from_ip >= cfg_.max_clients_per_address) {
    if (!listed) {
      why = std::to_string(from_ip) + " connections from that address already (outputs.modbus.max_clients_per_address)";
      return false;
    }
    evict(oldest([&](const Client& c) { return c.ip == ip; }), "its address reconnected at its per-address limit");
  }
  if (static_cast<int>(clients_.size()) < cfg_.max_clients) return true;
  if (!listed) {
    why = std::to_string(clients_.size()) + " clients connected (outputs.modbus.max_clients)";
    return false;
  }
  const size_t victim = oldest([](const Client& c) { return !c.listed; });
  if (victim == clients_.size()) {
    why = "every one of the " + std::to_string(clients_.size()) +
          " slots is held by a listed address (outputs.modbus.max_clients, readers, writers)";
    return false;
  }
  evict(victim, "a listed controller needed the slot (outputs.modbus.readers/writers)");
  return true;
}

void Server::flush_log_summaries(int64_t now, bool all) {
  auto log = logging::get("modbus");
  logging::flush_suppressed(*log, spdlog::level::warn, limits_.accept, "Modbus accept failures", now, all);
  logging::flush_suppressed(*log, spdlog::level::warn, limits_.refused, "Modbus connection refusals", now, all);
  logging::flush_suppressed(*log, spdlog::level::warn, limits_.evicted, "Modbus evictions", now, all);
  logging::flush_suppressed(*log, spdlog::level::warn, limits_.malformed, "Modbus malformed frames", now, all);
  logging::flush_suppressed(*log, spdlog::level::warn, limits_.exception, "Modbus exception replies", now, all);
  logging::flush_suppressed(*log, spdlog::level::info, limits_.command, "Modbus commands", now, all);
  logging::flush_suppressed(*log, spdlog::level::warn, limits_.rtu_frame, "Modbus RTU frame errors", now, all);
  if (log->should_log(spdlog::level::debug)) {
    logging::flush_suppressed(*log, spdlog::level::debug, limits_.connect, "Modbus connection messages", now, all);
    logging::flush_suppressed(*log, spdlog::level::debug, limits_.drop, "Modbus disconnection messages", now, all);
  }
}

void Server::close_client(size_t index, const char* why) {
  auto& c = clients_[index];
  logging::limited(*logging::get("modbus"), spdlog::level::debug, limits_.drop, "Modbus disconnection messages",
                   "Modbus client {} dropped: it {}", c.peer, why);
  ::close(c.fd);
  clients_.erase(clients_.begin() + static_cast<std::ptrdiff_t>(index));
  n_.clients_now.store(clients_.size(), std::memory_order_relaxed);
}

bool Server::read_client(Client& c, int64_t now) {
  uint8_t chunk[512];
  for (;;) {
    const ssize_t n = ::recv(c.fd, chunk, sizeof chunk, 0);
    if (n > 0) {
      c.buffer.insert(c.buffer.end(), chunk, chunk + n);
      c.last_activity_ns = now;
      if (c.partial_since_ns == 0) c.partial_since_ns = now;
      // A well-behaved client waits for each reply; more than a few frames queued is a flood.
      if (c.buffer.size() > 8 * kMaxTcpAdu) return process_client(c) && c.buffer.size() <= 8 * kMaxTcpAdu;
      continue;
    }
    if (n == 0) return false;
    if (errno == EAGAIN || errno == EWOULDBLOCK) return true;
    if (errno == EINTR) continue;
    return false;
  }
}

bool Server::process_client(Client& c) {
  size_t at = 0;
  bool ok = true;
  while (c.buffer.size() - at >= 7) {
    const uint8_t* adu = c.buffer.data() + at;
    const uint16_t protocol = be16(adu + 2), length = be16(adu + 4);
    if (protocol != 0 || length < 2 || length > 254) {
      n_.malformed.fetch_add(1, std::memory_order_relaxed);
      logging::limited(*logging::get("modbus"), spdlog::level::warn, limits_.malformed, "Modbus malformed frames",
                       "Modbus client {} sent bytes that are no Modbus TCP frame (protocol id {}, length {}; expected "
                       "protocol id 0 and length 2..254); dropping it",
                       c.peer, protocol, length);
      return false;
    }
    const size_t total = 6u + length;
    if (c.buffer.size() - at < total) break;
    const uint8_t unit = adu[6];
    // Over TCP the IP address selects the server: 255 ("not used", per the TCP spec) and 0 (what many
    // clients send by default) reach us too; any other id is meant for a device behind a gateway.
    if (unit != cfg_.unit_id && unit != 0xFF && unit != 0) {
      modbus_set_socket(tcp_, c.fd);
      n_.requests.fetch_add(1, std::memory_order_relaxed);
      ok = reply_exception(tcp_, adu, kExceptionGatewayTarget,
                           "unit id " + std::to_string(unit) + " from " + c.peer + " (this server is unit " +
                               std::to_string(cfg_.unit_id) + ", 0 or 255)");
    } else {
      modbus_set_socket(tcp_, c.fd);
      ok = handle(tcp_, adu, static_cast<int>(total), 7, static_cast<int>(length) - 1, c.may_write, c.peer);
    }
    at += total;
    if (!ok) break;
  }
  c.buffer.erase(c.buffer.begin(), c.buffer.begin() + static_cast<std::ptrdiff_t>(at));
  c.partial_since_ns = c.buffer.empty() ? 0 : (at > 0 ? c.last_activity_ns : c.partial_since_ns);
  return ok;
}

void Server::rtu_lost(const char* why) {
  n_.rtu_failures.fetch_add(1, std::memory_order_relaxed);
  logging::get("modbus")->error("Modbus RTU on {}: {}; closed, reopening every second", cfg_.rtu.device, why);
  modbus_close(rtu_);
  rtu_fd_ = -1;
  rtu_buffer_.clear();
  rtu_reopen_ns_ = clock::monotonic_ns() + 1'000'000'000;
}

void Server::reopen_rtu(int64_t now) {
  if (modbus_connect(rtu_) == 0) {
    rtu_fd_ = modbus_get_socket(rtu_);
    logging::get("modbus")->info("Modbus RTU on {} reopened", cfg_.rtu.device);
    return;
  }
  rtu_reopen_ns_ = now + 1'000'000'000;
  uint64_t held = 0;
  if (limits_.rtu_reopen.allow(held))
    logging::get("modbus")->warn("Modbus RTU: cannot reopen {}: {} ({} more held back)", cfg_.rtu.device,
                                 modbus_strerror(errno), held);
}

void Server::read_rtu(int64_t now) {
  uint8_t chunk[256];
  for (;;) {
    const ssize_t n = ::read(rtu_fd_, chunk, sizeof chunk);
    if (n <= 0) return;
    if (rtu_buffer_.empty()) rtu_partial_since_ns_ = now;
    rtu_buffer_.insert(rtu_buffer_.end(), chunk, chunk + n);
    rtu_last_byte_ns_ = now;
  }
}

void Server::process_rtu(int64_t now) {
  auto log = logging::get("modbus");
  while (!rtu_buffer_.empty()) {
    const int expected = rtu_expected_length(rtu_buffer_);
    const bool silent = now - rtu_last_byte_ns_ >= rtu_gap_ns_;
    size_t frame = 0;
    if (expected > 0 && rtu_buffer_.size() >= static_cast<size_t>(expected)) frame = static_cast<size_t>(expected);
    else if (expected < 0 && silent) frame = rtu_buffer_.size();
    if (frame == 0) {
      if (rtu_buffer_.size() > kMaxRtuAdu ||
          now - rtu_partial_since_ns_ > seconds_ns(cfg_.indication_timeout_s)) {
        n_.timeouts.fetch_add(1, std::memory_order_relaxed);
        logging::limited(*log, spdlog::level::warn, limits_.rtu_frame, "Modbus RTU frame errors",
                         "Modbus RTU: {} bytes of an unfinished frame abandoned after the indication timeout",
                         rtu_buffer_.size());
        rtu_buffer_.clear();
      }
      return;
    }
    const uint8_t* f = rtu_buffer_.data();
    const bool crc_ok = frame >= 4 && crc16_modbus(f, frame - 2) == (f[frame - 2] | (f[frame - 1] << 8));
    if (!crc_ok || frame > kMaxRtuAdu) {
      n_.malformed.fetch_add(1, std::memory_order_relaxed);
      logging::limited(*log, spdlog::level::warn, limits_.rtu_frame, "Modbus RTU frame errors",
                       "Modbus RTU: dropped a {}-byte frame with a bad CRC or length", frame);
      rtu_buffer_.clear();  // resynchronise on the next frame
      return;
    }
    // Other units on the bus are not ours to answer; broadcasts (0) are not served.
    if (f[0] == cfg_.unit_id) handle(rtu_, f, static_cast<int>(frame), 1, static_cast<int>(frame) - 3);
    rtu_buffer_.erase(rtu_buffer_.begin(), rtu_buffer_.begin() + static_cast<std::ptrdiff_t>(frame));
    rtu_partial_since_ns_ = now;
  }
}

void Server::set_guidance(GuidanceSource source, const fusion::guidance::BoomParams& boom) {
  guidance_source_ = std::move(source);
  boom_ = boom;
}

void Server::refresh_mapping() {
  const bool have = pose_source_ && pose_source_(pose_);
  const ReadBlock block = encode_pose(pose_, have, cfg_.float_word_order);
  std::copy(block.begin(), block.end(), mapping_->tab_registers);
  std::copy(block.begin(), block.end(), mapping_->tab_input_registers);
  const bool have_guidance = guidance_source_ && guidance_source_(guidance_);
  const GuidanceBlock g = encode_guidance(guidance_, have_guidance, cfg_.float_word_order);
  std::copy(g.begin(), g.end(), mapping_->tab_registers + reg::kGuidanceFirst);
  std::copy(g.begin(), g.end(), mapping_->tab_input_registers + reg::kGuidanceFirst);
  mapping_->tab_registers[reg::kReinitialise] = 0;
  mapping_->tab_registers[reg::kAcknowledgeTargets] = 0;
  mapping_->tab_registers[reg::kCommandCount] = command_count_;
}

bool Server::reply_exception(_modbus* ctx, const uint8_t* req, int code, const std::string& why) {
  n_.exceptions.fetch_add(1, std::memory_order_relaxed);
  logging::limited(*logging::get("modbus"), spdlog::level::warn, limits_.exception, "Modbus exception replies",
                   "Modbus request answered with exception {}: {}", code, why);
  if (modbus_reply_exception(ctx, req, static_cast<unsigned>(code)) < 0) {
    n_.send_failures.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  return true;
}

bool Server::handle(_modbus* ctx, const uint8_t* req, int length, int header, int pdu_length, bool may_write,
                    const std::string& peer) {
  n_.requests.fetch_add(1, std::memory_order_relaxed);
  const uint8_t* pdu = req + header;
  const int function = pdu[0];
  auto bad_value = [&](const std::string& why) { return reply_exception(ctx, req, MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE, why); };
  auto bad_address = [&](const std::string& why) {
    return reply_exception(ctx, req, MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS, why);
  };
  auto range = [](int a, int n) { return std::to_string(a) + ".." + std::to_string(a + n - 1); };

  if (function & 0x80) {
    // 128-255 are exception codes, never requests. libmodbus would answer function + 0x80, which wraps
    // to a normal-looking reply; answer "illegal function" with the byte as it came.
    n_.exceptions.fetch_add(1, std::memory_order_relaxed);
    logging::limited(*logging::get("modbus"), spdlog::level::warn, limits_.exception, "Modbus exception replies",
                     "Modbus request with function {} (an exception code, not a request) answered with exception 1",
                     function);
    uint8_t rsp[9];
    size_t n = 0;
    if (header == 7) {
      const uint8_t tcp[9] = {req[0], req[1], 0, 0, 0, 3, req[6], static_cast<uint8_t>(function), 0x01};
      std::copy(tcp, tcp + 9, rsp);
      n = 9;
    } else {
      rsp[0] = req[0];
      rsp[1] = static_cast<uint8_t>(function);
      rsp[2] = 0x01;
      const uint16_t crc = crc16_modbus(rsp, 3);
      rsp[3] = static_cast<uint8_t>(crc & 0xFF);
      rsp[4] = static_cast<uint8_t>(crc >> 8);
      n = 5;
    }
    const ssize_t sent = header == 7 ? ::send(modbus_get_socket(ctx), rsp, n, MSG_NOSIGNAL)
                                     : ::write(modbus_get_socket(ctx), rsp, n);
    if (sent != static_cast<ssize_t>(n)) {
      n_.send_failures.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    return true;
  }

  std::vector<uint16_t> write_values;
  int write_address = -1;
  switch (function) {
    case 0x03:
    case 0x04: {
      if (pdu_length != 5) return bad_value("read request of " + std::to_string(pdu_length) + " bytes; expected 5");
      const int address = be16(pdu + 1), count = be16(pdu + 3);
      const int limit = function == 0x03 ? reg::kHoldingCount : reg::kReadCount;
      if (count < 1 || count > 125) return bad_value("read of " + std::to_string(count) + " registers; expected 1..125");
      const bool in_guidance = address >= reg::kGuidanceFirst && address + count <= reg::kGuidanceEnd;
      if (address + count > limit && !in_guidance)
        return bad_address("read of registers " + range(address, count) + "; the map has 0.." + std::to_string(limit - 1) +
                           " and the guidance block " + std::to_string(reg::kGuidanceFirst) + ".." +
                           std::to_string(reg::kGuidanceEnd - 1));
      break;
    }
    case 0x06:
      if (pdu_length != 5) return bad_value("write request of " + std::to_string(pdu_length) + " bytes; expected 5");
      write_address = be16(pdu + 1);
      write_values = {be16(pdu + 3)};
      break;
    case 0x10: {
      if (pdu_length < 6) return bad_value("write-multiple request too short");
      const int count = be16(pdu + 3), bytes = pdu[5];
      if (count < 1 || count > 123 || bytes != 2 * count || pdu_length != 6 + bytes)
        return bad_value("write-multiple of " + std::to_string(count) + " registers with " + std::to_string(bytes) +
                         " data bytes in a " + std::to_string(pdu_length) + "-byte request; expected 2 bytes a register");
      write_address = be16(pdu + 1);
      for (int i = 0; i < count; ++i) write_values.push_back(be16(pdu + 6 + 2 * i));
      break;
    }
    case 0x17: {
      if (pdu_length < 10) return bad_value("read/write request too short");
      const int raddr = be16(pdu + 1), rcount = be16(pdu + 3), wcount = be16(pdu + 7), bytes = pdu[9];
      if (rcount < 1 || rcount > 125 || wcount < 1 || wcount > 121 || bytes != 2 * wcount || pdu_length != 10 + bytes)
        return bad_value("read/write request with inconsistent counts");
      if (raddr + rcount > reg::kHoldingCount && !(raddr >= reg::kGuidanceFirst && raddr + rcount <= reg::kGuidanceEnd))
        return bad_address("read of registers " + range(raddr, rcount) + "; the map has 0.." +
                           std::to_string(reg::kHoldingCount - 1) + " and the guidance block " +
                           std::to_string(reg::kGuidanceFirst) + ".." + std::to_string(reg::kGuidanceEnd - 1));
      write_address = be16(pdu + 5);
      for (int i = 0; i < wcount; ++i) write_values.push_back(be16(pdu + 10 + 2 * i));
      break;
    }
    default:
      return reply_exception(ctx, req, MODBUS_EXCEPTION_ILLEGAL_FUNCTION,
                             "function " + std::to_string(function) + "; served are 3, 4, 6, 16 and 23");
  }

  std::vector<Command> commands;
  if (write_address >= 0 && !may_write) {
    n_.writes_rejected.fetch_add(1, std::memory_order_relaxed);
    return bad_address("write from " + peer + ", which is not in outputs.modbus.writers");
  }
  if (write_address >= 0) {
    WriteCheck check = check_write(write_address, write_values, target_ids_, cfg_.writes_enabled, &boom_);
    if (check.result != WriteCheck::Result::kOk) {
      n_.writes_rejected.fetch_add(1, std::memory_order_relaxed);
      if (check.boom_out_of_range && command_sink_) command_sink_({Command::Kind::kBoomOutOfRange, 0, {}});
      return reply_exception(ctx, req,
                             check.result == WriteCheck::Result::kIllegalAddress
                                 ? MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS
                                 : MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE,
                             check.reason);
    }
    n_.writes_accepted.fetch_add(1, std::memory_order_relaxed);
    commands = std::move(check.commands);
  }

  // Commands are handed on before the reply, so a controller that saw the acknowledgement knows the
  // daemon has them.
  auto log = logging::get("modbus");
  for (const auto& c : commands) {
    if (c.kind == Command::Kind::kBoom) {
      // A reading, many a second: handed on, neither logged nor counted as a command.
      if (command_sink_) command_sink_(c);
      continue;
    }
    ++command_count_;
    if (c.kind == Command::Kind::kSelectTarget)
      logging::limited(*log, spdlog::level::info, limits_.command, "Modbus commands", "controller{}{} selected target {}",
                       peer.empty() ? "" : " ", peer,
                       c.target_id == 0 ? std::string("automatic") : std::to_string(c.target_id));
    else if (c.kind == Command::Kind::kReinitialise)
      logging::limited(*log, spdlog::level::info, limits_.command, "Modbus commands",
                       "controller{}{} requested re-initialisation", peer.empty() ? "" : " ", peer);
    else
      logging::limited(*log, spdlog::level::info, limits_.command, "Modbus commands",
                       "controller{}{} acknowledged the disturbed target(s)", peer.empty() ? "" : " ", peer);
    if (command_sink_) command_sink_(c);
  }
  refresh_mapping();  // one pose for the whole reply
  const int sent = modbus_reply(ctx, req, length, mapping_);
  mapping_->tab_registers[reg::kReinitialise] = 0;
  mapping_->tab_registers[reg::kAcknowledgeTargets] = 0;
  if (sent < 0) {
    n_.send_failures.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  return true;
}

}  // namespace rhpos::modbus
