#include "drivers/can/socketcan_sink.hpp"

#include <errno.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>

#include "config/logging.hpp"
#include "config/clock.hpp"

namespace rhpos::can {
namespace {

constexpr int64_t kBackoffMinNs = 100'000'000;
constexpr int64_t kBackoffMaxNs = 5'000'000'000;

}  // namespace

SocketCanSink::SocketCanSink(std::string interface, bool fd) : interface_(std::move(interface)), fd_(fd) {}

SocketCanSink::~SocketCanSink() { close_socket(); }

void SocketCanSink::close_socket() {
  if (sock_ >= 0) ::close(sock_);
  sock_ = -1;
  status_.open = false;
}

bool SocketCanSink::open(std::string& error) {
  close_socket();
  auto fail_open = [&](const std::string& what) {
    error = "CAN interface " + interface_ + ": " + what + ": " + std::strerror(errno);
    status_.last_error = error;
    ++status_.open_failures;
    close_socket();
    next_open_ns_ = clock::monotonic_ns() + backoff_ns_;
    backoff_ns_ = std::min(backoff_ns_ * 2, kBackoffMaxNs);
    return false;
  };
  if (interface_.empty() || interface_.size() >= IFNAMSIZ) {
    errno = EINVAL;
    return fail_open("expected an interface name of 1 to 15 characters");
  }
  sock_ = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (sock_ < 0) return fail_open("socket(PF_CAN, SOCK_RAW, CAN_RAW) (is the can-raw module loaded?)");
  const unsigned index = if_nametoindex(interface_.c_str());
  if (index == 0) return fail_open("no such interface");
  // We only send; receive nothing but bus-off and controller error frames.
  setsockopt(sock_, SOL_CAN_RAW, CAN_RAW_FILTER, nullptr, 0);
  const can_err_mask_t err_mask = CAN_ERR_BUSOFF | CAN_ERR_CRTL | CAN_ERR_RESTARTED;
  setsockopt(sock_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask);
  if (fd_) {
    const int on = 1;
    if (setsockopt(sock_, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) != 0)
      return fail_open("CAN FD frames not supported (outputs.can.fd: true needs an FD-capable kernel)");
  }
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(index);
  if (::bind(sock_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) return fail_open("bind");
  status_.open = true;
  ++status_.opens;
  logging::get("can")->info("CAN publisher on {}{}", interface_, fd_ ? " (CAN FD)" : "");
  return true;
}

void SocketCanSink::fail(int err, const char* what, bool count_errno) {
  static logging::RateLimit limit(5.0);
  if (count_errno) switch (err) {
    case ENETDOWN: case ENODEV: case ENXIO: ++status_.interface_down; break;
    case ENOBUFS: ++status_.no_buffers; break;
    default: ++status_.other_errors; break;
  }
  status_.last_error = std::string(what) + ": " + std::strerror(err);
  uint64_t held = 0;
  if (limit.allow(held))
    logging::get("can")->warn("CAN interface {}: {}; closing, reopening in {} ms ({} more held back)", interface_,
                              status_.last_error, backoff_ns_ / 1'000'000, held);
  close_socket();
  next_open_ns_ = clock::monotonic_ns() + backoff_ns_;
  backoff_ns_ = std::min(backoff_ns_ * 2, kBackoffMaxNs);
}

void SocketCanSink::read_error_frames() {
  for (;;) {
    canfd_frame f{};
    const ssize_t n = ::recv(sock_, &f, sizeof f, MSG_DONTWAIT);
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
      fail(errno, "interface event");  // e.g. ENETDOWN: the interface was taken down
      return;
    }
    if (n <= 0) return;
    if ((f.can_id & CAN_ERR_FLAG) && (f.can_id & CAN_ERR_BUSOFF)) {
      ++status_.bus_off;
      fail(ENETDOWN, "controller went bus-off", false);
      return;
    }
  }
}

bool SocketCanSink::send(const Frame& frame, int64_t /*t_unix_ns*/) {
  if (sock_ < 0) {
    std::string error;
    if (clock::monotonic_ns() < next_open_ns_ || !open(error)) {
      ++status_.frames_dropped;
      return false;
    }
  }
  read_error_frames();
  if (sock_ < 0) {
    ++status_.frames_dropped;
    return false;
  }
  ssize_t n;
  size_t want;
  if (fd_) {
    canfd_frame f{};
    f.can_id = frame.id & CAN_SFF_MASK;
    f.len = frame.len;
    f.flags = CANFD_BRS | CANFD_FDF;  // FDF: marks the frame as CAN FD (the kernel sets it too)
    std::memcpy(f.data, frame.data.data(), frame.len);
    want = CANFD_MTU;
    n = ::send(sock_, &f, want, 0);
  } else {
    can_frame f{};
    f.can_id = frame.id & CAN_SFF_MASK;
    f.can_dlc = frame.len;
    std::memcpy(f.data, frame.data.data(), frame.len);
    want = CAN_MTU;
    n = ::send(sock_, &f, want, 0);
  }
  if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
    ++status_.frames_dropped;  // the socket's own buffer is full for a moment: drop this frame only
    return false;
  }
  if (n != static_cast<ssize_t>(want)) {
    ++status_.frames_dropped;
    fail(n < 0 ? errno : EIO, "send");
    return false;
  }
  ++status_.frames_sent;
  backoff_ns_ = kBackoffMinNs;
  return true;
}

SocketCanStatus SocketCanSink::status() const { return status_; }

std::string SocketCanSink::describe() const {
  const auto& s = status_;
  return "socketcan " + interface_ + (s.open ? " open" : " closed") + ", sent " + std::to_string(s.frames_sent) +
         ", dropped " + std::to_string(s.frames_dropped) + ", opens " + std::to_string(s.opens) + ", down " +
         std::to_string(s.interface_down) + ", no buffers " + std::to_string(s.no_buffers) + ", bus-off " +
         std::to_string(s.bus_off) + (s.last_error.empty() ? "" : ", last error: " + s.last_error);
}

}  // namespace rhpos::can
