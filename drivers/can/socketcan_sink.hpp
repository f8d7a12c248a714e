#pragma once
/// Sends frames on a SocketCAN interface (socket(PF_CAN, SOCK_RAW, CAN_RAW) bound to it).
///
/// The bus can go away under us: the interface is taken down (ENETDOWN), removed (ENODEV, ENXIO),
/// its transmit queue stays full because no node acknowledges (ENOBUFS), or the controller goes
/// bus-off (an error frame with CAN_ERR_BUSOFF, which we subscribe to). Each closes the socket; the
/// next send() after a backoff (0.1 s doubling up to 5 s, reset by a good send) opens it again.
/// Nothing blocks: the socket is non-blocking and a frame that cannot go is dropped and counted.

#include <cstdint>
#include <string>

#include "drivers/can/frame_sink.hpp"

namespace rhpos::can {

struct SocketCanStatus {
  bool open = false;
  uint64_t frames_sent = 0;
  uint64_t frames_dropped = 0;   ///< not sent: socket closed, waiting for the backoff, or a send error
  uint64_t opens = 0;            ///< successful opens (the first plus every reopen)
  uint64_t open_failures = 0;
  uint64_t interface_down = 0;   ///< ENETDOWN, ENODEV, ENXIO
  uint64_t no_buffers = 0;       ///< ENOBUFS: the transmit queue stays full
  uint64_t bus_off = 0;          ///< bus-off error frames
  uint64_t other_errors = 0;
  std::string last_error;
};

class SocketCanSink : public FrameSink {
 public:
  /// `fd`: enable CAN FD frames on the socket (the interface must have an FD MTU).
  SocketCanSink(std::string interface, bool fd);
  ~SocketCanSink() override;
  SocketCanSink(const SocketCanSink&) = delete;
  SocketCanSink& operator=(const SocketCanSink&) = delete;

  /// Opens now; false with a message (the sink still retries on later sends).
  bool open(std::string& error);
  bool send(const Frame& frame, int64_t t_unix_ns) override;
  std::string describe() const override;
  SocketCanStatus status() const;

 private:
  /// Counts (by errno unless told not to), logs, closes, and schedules the reopen.
  void fail(int err, const char* what, bool count_errno = true);
  void close_socket();
  void read_error_frames();

  std::string interface_;
  bool fd_;
  int sock_ = -1;
  int64_t next_open_ns_ = 0;
  int64_t backoff_ns_ = 100'000'000;
  SocketCanStatus status_;
};

}  // namespace rhpos::can
