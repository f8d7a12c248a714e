#pragma once
/// Live UDP input of the LiDAR units: one non-blocking socket per unit, batch receive with
/// recvmmsg, a large SO_RCVBUF, kernel receive time stamps (SO_TIMESTAMPNS) mapped to CLOCK_MONOTONIC,
/// kernel drop counts (SO_RXQ_OVFL). The socket fd suits poll/epoll; nothing here blocks.
///
/// A unit's port is a trust boundary: the socket is bound exclusively (no SO_REUSEADDR or
/// SO_REUSEPORT, so no other local process can share or steal it) and, once set_source() is called,
/// only datagrams from the unit's own address (and port, when fixed) are handed out; the others
/// are counted and logged with their sender.

#include <sys/socket.h>
#include <sys/uio.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <netinet/in.h>

#include "config/config.hpp"
#include "config/logging.hpp"
#include "drivers/lidar/decoder.hpp"

namespace rhpos::lidar {


struct ReceiveCounters {
  uint64_t datagrams = 0;
  uint64_t batches = 0;
  uint64_t truncated = 0;       ///< datagrams larger than the receive buffer (MSG_TRUNC), dropped
  uint64_t errors = 0;          ///< recvmmsg errors other than "nothing queued"
  uint64_t kernel_stamps = 0;   ///< datagrams with a kernel receive time stamp
  uint64_t kernel_drops = 0;    ///< datagrams the kernel dropped on a full socket buffer (SO_RXQ_OVFL)
  uint64_t foreign = 0;         ///< datagrams from a sender other than the unit's source, dropped
  uint32_t last_foreign_address = 0;  ///< of the newest foreign datagram, host order (0: none yet)
  uint16_t last_foreign_port = 0;
};

/// "a.b.c.d:port" of a host-order IPv4 address and port; "a.b.c.d" when the port is 0.
std::string format_ipv4(uint32_t address, uint16_t port);

class UdpReceiver {
 public:
  static constexpr int kBatch = 32;
  static constexpr size_t kDatagramBytes = 2048;  ///< larger than any LiDAR payload

  UdpReceiver();
  ~UdpReceiver();
  UdpReceiver(const UdpReceiver&) = delete;
  UdpReceiver& operator=(const UdpReceiver&) = delete;

  /// Binds `bind_address:port` (port 0: any free port, for tests). On failure `error` names the
  /// address, port and the system's reason.
  bool open(const std::string& bind_address, int port, int receive_buffer_bytes, std::string& error);
  void close();
  /// Hands out only datagrams sent from `address` (IPv4) and, when `port` is not 0, from that port.
  /// `label` names the unit in the log. False (filter unchanged) when the address is not IPv4.
  bool set_source(const std::string& label, const std::string& address, int port, std::string& error);
  int fd() const { return fd_; }
  uint16_t local_port() const { return local_port_; }
  /// The SO_RCVBUF the kernel granted (Linux reports twice the usable size).
  int receive_buffer_bytes() const { return rcvbuf_bytes_; }
  bool kernel_timestamps() const { return timestamps_; }

  /// One recvmmsg batch without blocking: returns the datagrams received (0 when none queued).
  int receive_batch();
  std::span<const uint8_t> payload(int i) const { return {buffers_[i].data(), lengths_[i]}; }
  /// Receive time of datagram i on CLOCK_MONOTONIC, s (kernel stamp when available).
  double receive_time_s(int i) const { return times_s_[i]; }

  /// Receives everything queued (up to `max_batches` batches) into `decoder`. Returns datagrams.
  size_t drain(UnitDecoder& decoder, const RevolutionSink& sink, int max_batches = 64);

  ReceiveCounters counters() const;

 private:
  int fd_ = -1;
  uint16_t local_port_ = 0;
  int rcvbuf_bytes_ = 0;
  bool timestamps_ = false;
  uint32_t last_drops_ = 0;
  bool source_set_ = false;
  in_addr_t source_address_ = 0;  ///< network order
  in_port_t source_port_ = 0;     ///< network order; 0: any
  std::string label_ = "LiDAR";
  std::shared_ptr<spdlog::logger> log_;
  logging::RateLimit foreign_limit_{5.0};
  std::atomic<uint64_t> last_foreign_{0};  ///< address << 16 | port of the newest foreign datagram
  std::array<sockaddr_in, kBatch> senders_{};
  std::vector<std::array<uint8_t, kDatagramBytes>> buffers_;
  std::array<mmsghdr, kBatch> headers_{};
  std::array<iovec, kBatch> iov_{};
  std::array<std::array<uint8_t, 128>, kBatch> control_{};
  std::array<size_t, kBatch> lengths_{};
  std::array<double, kBatch> times_s_{};
  std::array<std::atomic<uint64_t>, 7> counters_{};
};

/// Every configured unit's receiver and decoder: what the daemon's LiDAR thread runs.
class LidarInput {
 public:
  explicit LidarInput(const config::Lidar& lidar, double log_repeat_interval_s = 5.0);
  /// Opens every unit's socket; false with every failure in `error` (one line per unit).
  bool open(std::string& error);
  /// Waits up to `timeout_ms` for packets on any unit, decodes all queued ones, checks silence.
  /// Returns the datagrams received; -1 when poll failed (EINTR included: the caller loops).
  int poll_once(int timeout_ms, const RevolutionSink& sink);

  size_t unit_count() const { return decoders_.size(); }
  UnitDecoder& decoder(size_t i) { return *decoders_[i]; }
  const UnitDecoder& decoder(size_t i) const { return *decoders_[i]; }
  const UdpReceiver& receiver(size_t i) const { return *receivers_[i]; }
  /// One status line per unit: counters, quiet state, profile finding, socket drops.
  std::vector<std::string> status_lines() const;

 private:
  config::Lidar lidar_;
  std::vector<std::unique_ptr<UnitDecoder>> decoders_;
  std::vector<std::unique_ptr<UdpReceiver>> receivers_;
};

}  // namespace rhpos::lidar
