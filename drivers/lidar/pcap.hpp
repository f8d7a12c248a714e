#pragma once
/// A small reader and writer of the classic pcap format (tcpdump/Wireshark), for the recorded run's
/// lidar.pcap (formats.md) and any capture a user brings.
///
/// Format notes (https://wiki.wireshark.org/Development/LibpcapFileFormat, tcpdump.org pcap-savefile):
/// - Global header, 24 bytes: magic a1b2c3d4 (us time stamps; a1b23c4d: ns), version 2.4, thiszone,
///   sigfigs, snaplen, link type. The magic read byte-swapped means the other byte order.
/// - Per frame: ts_sec, ts_frac, incl_len (bytes stored), orig_len, then incl_len bytes.
/// - Link types read: 1 Ethernet (with 802.1Q tags), 113 Linux cooked, 101/228 raw IPv4.
///   The writer writes Ethernet / IPv4 (header checksum set) / UDP (checksum set).

#include <cstdint>
#include <cstdio>
#include <span>
#include <string>
#include <vector>

namespace rhpos::lidar {

/// "a.b.c.d" to a host-order address (192.168.1.200 -> 0xC0A801C8); false if malformed.
bool parse_ipv4(const std::string& text, uint32_t& out);

/// What a recording (rhpos record, rhposd's black box) writes as a datagram's addresses: the
/// receiver keeps no sender, so the unit is told by destination port alone (formats.md).
constexpr uint32_t kRecordedSourceIp = 0xC0A801C8;  // 192.168.1.200
constexpr uint16_t kRecordedSourcePort = 2368;
constexpr uint32_t kRecordedDestinationIp = 0x7F000001;  // 127.0.0.1
/// Bytes a UDP datagram of `payload` bytes takes in the file (record header, Ethernet, IPv4, UDP).
constexpr uint64_t pcap_record_bytes(size_t payload) { return 16 + 14 + 20 + 8 + payload; }
std::string format_ipv4(uint32_t address);

/// One UDP datagram of a capture. `payload` points into the reader's buffer: valid until next().
struct PcapDatagram {
  double t_s = 0;  ///< capture time stamp (the receive time on the capturing host)
  uint32_t src_ip = 0, dst_ip = 0;
  uint16_t src_port = 0, dst_port = 0;
  std::span<const uint8_t> payload;
};

struct PcapReadCounters {
  uint64_t frames = 0;            ///< frame records read
  uint64_t udp_datagrams = 0;     ///< UDP/IPv4 datagrams handed out
  uint64_t skipped_non_udp = 0;   ///< frames that are not UDP over IPv4 (ARP, TCP, IPv6, fragments)
  uint64_t truncated = 0;         ///< a frame cut short by the end of the file (0 or 1) or a bad header
  uint64_t short_frames = 0;      ///< incl_len shorter than the headers claim (snaplen cut): skipped
};

class PcapReader {
 public:
  PcapReader() = default;
  PcapReader(const PcapReader&) = delete;
  PcapReader& operator=(const PcapReader&) = delete;
  ~PcapReader();

  /// Opens and checks the global header; on failure `error` says what was wrong.
  bool open(const std::string& path, std::string& error);
  /// The next UDP datagram; false at the end of the file or at a truncated/corrupt frame
  /// (then counters().truncated is 1 and error() says where).
  bool next(PcapDatagram& out);

  const PcapReadCounters& counters() const { return counters_; }
  const std::string& error() const { return error_; }
  uint32_t link_type() const { return link_type_; }

 private:
  bool fail(const std::string& message);

  std::FILE* file_ = nullptr;
  bool swapped_ = false;
  bool nanoseconds_ = false;
  uint32_t link_type_ = 0;
  uint64_t offset_ = 0;  ///< file offset of the next frame record, for messages
  std::vector<uint8_t> frame_;
  PcapReadCounters counters_;
  std::string error_;
  bool done_ = false;
};

class PcapWriter {
 public:
  PcapWriter() = default;
  PcapWriter(const PcapWriter&) = delete;
  PcapWriter& operator=(const PcapWriter&) = delete;
  ~PcapWriter();

  /// Creates the file and writes the global header (microsecond time stamps, Ethernet).
  bool open(const std::string& path, std::string& error);
  /// One Ethernet/IPv4/UDP frame stamped `t_s` (seconds since the epoch of the run's clock).
  /// Addresses in host order. False when the write fails or the payload exceeds 65507 bytes.
  bool write_udp(double t_s, uint32_t src_ip, uint32_t dst_ip, uint16_t src_port, uint16_t dst_port,
                 const uint8_t* payload, size_t size);
  bool flush();
  /// Flushes and closes; false if any write failed.
  bool close();
  uint64_t frames_written() const { return frames_; }

 private:
  std::FILE* file_ = nullptr;
  std::vector<uint8_t> frame_;
  uint64_t frames_ = 0;
  uint16_t ip_id_ = 0;
  bool ok_ = true;
};

}  // namespace rhpos::lidar
