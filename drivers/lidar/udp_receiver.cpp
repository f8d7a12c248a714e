#include "drivers/lidar/udp_receiver.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>

#include "config/clock.hpp"

namespace rhpos::lidar {

namespace {
enum : size_t { kDatagrams, kBatches, kTruncated, kErrors, kStamps, kDrops, kForeign };

double to_s(const timespec& t) { return static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_nsec) * 1e-9; }
}  // namespace

std::string format_ipv4(uint32_t address, uint16_t port) {
  char buf[32];
  const int n = std::snprintf(buf, sizeof buf, "%u.%u.%u.%u", address >> 24, (address >> 16) & 0xFFu,
                              (address >> 8) & 0xFFu, address & 0xFFu);
  if (port) std::snprintf(buf + n, sizeof buf - static_cast<size_t>(n), ":%u", static_cast<unsigned>(port));
  return buf;
}

UdpReceiver::UdpReceiver() : log_(logging::get("lidar")), buffers_(kBatch) {}

bool UdpReceiver::set_source(const std::string& label, const std::string& address, int port, std::string& error) {
  in_addr a{};
  if (port < 0 || port > 65535 || inet_pton(AF_INET, address.c_str(), &a) != 1) {
    error = "source " + address + ":" + std::to_string(port) + ": expected the unit's IPv4 address and a port 0-65535";
    return false;
  }
  label_ = label;
  source_address_ = a.s_addr;
  source_port_ = htons(static_cast<uint16_t>(port));
  source_set_ = true;
  return true;
}

UdpReceiver::~UdpReceiver() { close(); }

void UdpReceiver::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

bool UdpReceiver::open(const std::string& bind_address, int port, int receive_buffer_bytes, std::string& error) {
  close();
  const std::string where = bind_address + ":" + std::to_string(port);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  if (port < 0 || port > 65535 || inet_pton(AF_INET, bind_address.c_str(), &addr.sin_addr) != 1) {
    error = "LiDAR socket " + where + ": expected an IPv4 address and a port 0-65535";
    return false;
  }
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) {
    error = "LiDAR socket " + where + ": socket(): " + std::strerror(errno);
    return false;
  }
  const int one = 1;
  // No SO_REUSEADDR/SO_REUSEPORT: with either, another local process could bind the same port and
  // take the unit's datagrams. The port belongs to this socket alone.
  // SO_RCVBUFFORCE passes net.core.rmem_max when privileged; otherwise the capped SO_RCVBUF.
  if (::setsockopt(fd_, SOL_SOCKET, SO_RCVBUFFORCE, &receive_buffer_bytes, sizeof receive_buffer_bytes) != 0)
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &receive_buffer_bytes, sizeof receive_buffer_bytes);
  socklen_t len = sizeof rcvbuf_bytes_;
  ::getsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf_bytes_, &len);
  timestamps_ = ::setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one) == 0;
  ::setsockopt(fd_, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    error = "LiDAR socket " + where + ": bind(): " + std::strerror(errno) +
            (errno == EADDRINUSE ? " (port " + std::to_string(port) +
                                       " is taken by another socket: another rhposd or a recorder? stop it or "
                                       "give the unit a port of its own)"
                                 : "") +
            (errno == EADDRNOTAVAIL ? " (no local interface has this address)" : "");
    close();
    return false;
  }
  sockaddr_in bound{};
  len = sizeof bound;
  ::getsockname(fd_, reinterpret_cast<sockaddr*>(&bound), &len);
  local_port_ = ntohs(bound.sin_port);
  for (int i = 0; i < kBatch; ++i) {
    iov_[i] = {buffers_[i].data(), kDatagramBytes};
    headers_[i].msg_hdr.msg_iov = &iov_[i];
    headers_[i].msg_hdr.msg_iovlen = 1;
  }
  return true;
}

int UdpReceiver::receive_batch() {
  if (fd_ < 0) return 0;
  for (int i = 0; i < kBatch; ++i) {
    headers_[i].msg_hdr.msg_control = control_[i].data();
    headers_[i].msg_hdr.msg_controllen = control_[i].size();
    headers_[i].msg_hdr.msg_flags = 0;
    headers_[i].msg_hdr.msg_name = &senders_[i];
    headers_[i].msg_hdr.msg_namelen = sizeof senders_[i];
    headers_[i].msg_len = 0;
  }
  const int n = ::recvmmsg(fd_, headers_.data(), kBatch, MSG_DONTWAIT, nullptr);
  if (n <= 0) {
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)
      counters_[kErrors].fetch_add(1, std::memory_order_relaxed);
    return 0;
  }
  // Kernel stamps are CLOCK_REALTIME: shift them by the current realtime-monotonic difference.
  const double now_mono = clock::monotonic_s();
  const double real_to_mono = now_mono - clock::unix_s();
  int kept = 0;
  for (int i = 0; i < n; ++i) {
    msghdr& h = headers_[i].msg_hdr;
    double t = now_mono;
    bool stamped = false;
    for (cmsghdr* c = CMSG_FIRSTHDR(&h); c; c = CMSG_NXTHDR(&h, c)) {
      if (c->cmsg_level != SOL_SOCKET) continue;
      if (c->cmsg_type == SO_TIMESTAMPNS) {
        timespec ts;
        std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
        const double mapped = to_s(ts) + real_to_mono;
        // A stamp from the future or far past (clock stepped meanwhile) is not trusted.
        if (mapped <= now_mono && mapped > now_mono - 1.0) {
          t = mapped;
          stamped = true;
        }
      } else if (c->cmsg_type == SO_RXQ_OVFL) {
        uint32_t drops;
        std::memcpy(&drops, CMSG_DATA(c), sizeof drops);
        if (drops != last_drops_) {
          counters_[kDrops].fetch_add(drops - last_drops_, std::memory_order_relaxed);
          last_drops_ = drops;
        }
      }
    }
    const sockaddr_in& from = senders_[i];
    if (source_set_ && (h.msg_namelen < sizeof from || from.sin_family != AF_INET ||
                        from.sin_addr.s_addr != source_address_ || (source_port_ && from.sin_port != source_port_))) {
      counters_[kForeign].fetch_add(1, std::memory_order_relaxed);
      const uint32_t address = ntohl(from.sin_addr.s_addr);
      const uint16_t sender_port = ntohs(from.sin_port);
      last_foreign_.store(static_cast<uint64_t>(address) << 16 | sender_port, std::memory_order_relaxed);
      uint64_t held = 0;
      if (foreign_limit_.allow(held)) {
        log_->warn("lidar {}: datagram from {} on port {}, expected the unit at {}{}; dropped ({} from other "
                   "senders in all{})",
                   label_, format_ipv4(address, sender_port), local_port_,
                   format_ipv4(ntohl(source_address_), ntohs(source_port_)),
                   source_port_ ? "" : " (any port)",
                   counters_[kForeign].load(std::memory_order_relaxed),
                   held ? ", " + std::to_string(held) + " since the last message" : std::string());
      }
      continue;
    }
    if (h.msg_flags & MSG_TRUNC) {
      counters_[kTruncated].fetch_add(1, std::memory_order_relaxed);
      continue;
    }
    if (stamped) counters_[kStamps].fetch_add(1, std::memory_order_relaxed);
    // Compact in place so payload(k) for k < kept are the datagrams kept.
    if (kept != i) std::memcpy(buffers_[kept].data(), buffers_[i].data(), headers_[i].msg_len);
    lengths_[kept] = headers_[i].msg_len;
    times_s_[kept] = t;
    ++kept;
  }
  counters_[kDatagrams].fetch_add(static_cast<uint64_t>(kept), std::memory_order_relaxed);
  counters_[kBatches].fetch_add(1, std::memory_order_relaxed);
  return kept;
}

size_t UdpReceiver::drain(UnitDecoder& decoder, const RevolutionSink& sink, int max_batches) {
  size_t total = 0;
  for (int b = 0; b < max_batches; ++b) {
    const int n = receive_batch();
    for (int i = 0; i < n; ++i) decoder.push(payload(i), receive_time_s(i), sink);
    total += static_cast<size_t>(n);
    if (n == 0) break;
  }
  return total;
}

ReceiveCounters UdpReceiver::counters() const {
  ReceiveCounters c;
  c.datagrams = counters_[kDatagrams].load(std::memory_order_relaxed);
  c.batches = counters_[kBatches].load(std::memory_order_relaxed);
  c.truncated = counters_[kTruncated].load(std::memory_order_relaxed);
  c.errors = counters_[kErrors].load(std::memory_order_relaxed);
  c.kernel_stamps = counters_[kStamps].load(std::memory_order_relaxed);
  c.kernel_drops = counters_[kDrops].load(std::memory_order_relaxed);
  c.foreign = counters_[kForeign].load(std::memory_order_relaxed);
  const uint64_t last = last_foreign_.load(std::memory_order_relaxed);
  c.last_foreign_address = static_cast<uint32_t>(last >> 16);
  c.last_foreign_port = static_cast<uint16_t>(last & 0xFFFF);
  return c;
}

LidarInput::LidarInput(const config::Lidar& lidar, double log_repeat_interval_s) : lidar_(lidar) {
  for (size_t i = 0; i < lidar_.units.size(); ++i) {
    decoders_.push_back(std::make_unique<UnitDecoder>(lidar_.units[i], static_cast<int>(i), log_repeat_interval_s));
    receivers_.push_back(std::make_unique<UdpReceiver>());
  }
}

bool LidarInput::open(std::string& error) {
  bool ok = true;
  error.clear();
  auto log = logging::get("lidar");
  for (size_t i = 0; i < receivers_.size(); ++i) {
    const auto& u = lidar_.units[i];
    std::string e;
    if (!receivers_[i]->open(u.bind_address, u.port, lidar_.receive_buffer_bytes, e) ||
        !receivers_[i]->set_source(u.name, u.source_address, u.source_port, e)) {
      if (!error.empty()) error += '\n';
      error += "lidar.units[";
      error += std::to_string(i);
      error += "] ";
      error += u.name;
      error += ": ";
      error += e;
      ok = false;
      continue;
    }
    // Linux reports twice the usable size; less than asked means net.core.rmem_max capped it.
    if (receivers_[i]->receive_buffer_bytes() < lidar_.receive_buffer_bytes)
      log->warn("lidar {}: SO_RCVBUF {} bytes granted of {} asked; raise net.core.rmem_max", u.name,
                receivers_[i]->receive_buffer_bytes(), lidar_.receive_buffer_bytes);
    if (!receivers_[i]->kernel_timestamps())
      log->warn("lidar {}: no kernel receive time stamps; using the time of reading", u.name);
  }
  return ok;
}

int LidarInput::poll_once(int timeout_ms, const RevolutionSink& sink) {
  std::array<pollfd, 8> fds{};  // the schema allows at most 8 units
  const size_t n = std::min(receivers_.size(), fds.size());
  for (size_t i = 0; i < n; ++i) fds[i] = {receivers_[i]->fd(), POLLIN, 0};
  const int r = ::poll(fds.data(), n, timeout_ms);
  if (r < 0) return -1;
  int total = 0;
  for (size_t i = 0; i < n; ++i)
    if (fds[i].revents & POLLIN) total += static_cast<int>(receivers_[i]->drain(*decoders_[i], sink));
  const double now = clock::monotonic_s();
  for (auto& d : decoders_) d->check_quiet(now);
  return total;
}

std::vector<std::string> LidarInput::status_lines() const {
  std::vector<std::string> out;
  for (size_t i = 0; i < decoders_.size(); ++i) {
    std::string s = decoders_[i]->status_line();
    const ReceiveCounters c = receivers_[i]->counters();
    if (c.kernel_drops) s += ", socket drops " + std::to_string(c.kernel_drops);
    if (c.truncated) s += ", oversized datagrams " + std::to_string(c.truncated);
    if (c.errors) s += ", receive errors " + std::to_string(c.errors);
    if (c.foreign)
      s += ", foreign packets " + std::to_string(c.foreign) + " (last from " +
           format_ipv4(c.last_foreign_address, c.last_foreign_port) + ")";
    out.push_back(s);
  }
  return out;
}

}  // namespace rhpos::lidar
