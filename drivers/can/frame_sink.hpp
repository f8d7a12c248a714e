#pragma once
/// Where the CAN publisher sends its frames: a SocketCAN interface, a pcap file, a test's vector.

#include <cstdint>
#include <string>

#include "drivers/can/frame_codec.hpp"

namespace rhpos::can {

class FrameSink {
 public:
  virtual ~FrameSink() = default;
  /// Sends one frame stamped `t_unix_ns` (CLOCK_REALTIME). False: the frame was not sent (the sink
  /// counts why and recovers on its own, e.g. by reopening later).
  virtual bool send(const Frame& frame, int64_t t_unix_ns) = 0;
  /// One line for the status report: state and counters.
  virtual std::string describe() const = 0;
};

}  // namespace rhpos::can
