#pragma once
/// Reads CAN frames back from a pcap file of link type LINKTYPE_CAN_SOCKETCAN (227), as PcapSink,
/// Wireshark or `tcpdump -i can0 -w` write them, and regroups them into publisher cycles.

#include <cstdint>
#include <string>
#include <vector>

#include "drivers/can/frame_codec.hpp"

namespace rhpos::can {

struct StampedFrame {
  int64_t t_unix_ns = 0;
  Frame frame;
};

/// Reads every CAN frame of `path`; false with a message naming the file and what was wrong.
/// Records that are not CAN data frames (error, remote, extended ids, payload above 8 bytes) are
/// skipped and counted in `skipped`.
bool read_can_pcap(const std::string& path, std::vector<StampedFrame>& frames, uint64_t& skipped, std::string& error);

struct CycleScan {
  std::vector<DecodedCycle> cycles;
  std::vector<int64_t> t_unix_ns;  ///< stamp of each cycle's first frame
  uint64_t other_ids = 0;          ///< frames outside base_id .. base_id + 6
  uint64_t broken = 0;             ///< frames of our ids that make no complete cycle or fail the CRC
};

/// Finds the complete cycles (seven frames base_id + 0..6 in order, one alive counter, CRCs good).
CycleScan scan_cycles(const std::vector<StampedFrame>& frames, uint32_t base_id);

}  // namespace rhpos::can
