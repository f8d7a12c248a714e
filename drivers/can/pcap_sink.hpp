#pragma once
/// Writes frames to a pcap file of link type LINKTYPE_CAN_SOCKETCAN (227), which Wireshark/tshark
/// decode. Used by tests and the demo to capture what would go on the bus without a bus.
///
/// Format (tcpdump.org/linktypes/LINKTYPE_CAN_SOCKETCAN.html): each packet is the SocketCAN frame
/// with its 32-bit id in network byte order, then the payload length, an FD flags byte, two
/// reserved bytes and the data.

#include <cstdio>
#include <string>

#include "drivers/can/frame_sink.hpp"

namespace rhpos::can {

class PcapSink : public FrameSink {
 public:
  PcapSink() = default;
  ~PcapSink() override;
  PcapSink(const PcapSink&) = delete;
  PcapSink& operator=(const PcapSink&) = delete;

  /// Creates (truncates) `path` and writes the pcap header; false with a message on failure.
  bool open(const std::string& path, std::string& error);
  bool send(const Frame& frame, int64_t t_unix_ns) override;
  std::string describe() const override;
  /// Flushes and closes; further sends fail.
  void close();
  uint64_t frames_written() const { return written_; }

 private:
  std::FILE* file_ = nullptr;
  std::string path_;
  uint64_t written_ = 0;
  uint64_t failed_ = 0;
};

}  // namespace rhpos::can
