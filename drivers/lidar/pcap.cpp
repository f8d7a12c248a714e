#include "drivers/lidar/pcap.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>

namespace rhpos::lidar {

namespace {
constexpr uint32_t kMagicMicro = 0xA1B2C3D4;
constexpr uint32_t kMagicNano = 0xA1B23C4D;
constexpr uint32_t kLinkEthernet = 1;
constexpr uint32_t kLinkRaw = 101;
constexpr uint32_t kLinkLinuxSll = 113;
constexpr uint32_t kLinkIpv4 = 228;
constexpr uint32_t kSnapLen = 65535;
constexpr uint32_t kMaxFrameBytes = 256 * 1024;  ///< larger incl_len means a corrupt record
constexpr size_t kEthernetHeader = 14, kIpv4Header = 20, kUdpHeader = 8;
constexpr uint16_t kEtherIpv4 = 0x0800, kEtherVlan = 0x8100, kEtherQinQ = 0x88A8;

inline uint32_t bswap32(uint32_t v) { return __builtin_bswap32(v); }
inline uint16_t be16(const uint8_t* p) { return static_cast<uint16_t>((p[0] << 8) | p[1]); }
inline uint32_t be32(const uint8_t* p) {
  return (static_cast<uint32_t>(p[0]) << 24) | (static_cast<uint32_t>(p[1]) << 16) |
         (static_cast<uint32_t>(p[2]) << 8) | p[3];
}
inline void put_be16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v >> 8);
  p[1] = static_cast<uint8_t>(v);
}
inline void put_be32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (24 - 8 * i));
}
inline void put_le32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
inline void put_le16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v);
  p[1] = static_cast<uint8_t>(v >> 8);
}

/// RFC 1071 one's complement sum, folded.
uint32_t ones_sum(const uint8_t* p, size_t n, uint32_t sum = 0) {
  for (size_t i = 0; i + 1 < n; i += 2) sum += be16(p + i);
  if (n & 1) sum += static_cast<uint32_t>(p[n - 1]) << 8;
  return sum;
}
uint16_t fold(uint32_t sum) {
  while (sum >> 16) sum = (sum & 0xFFFF) + (sum >> 16);
  return static_cast<uint16_t>(~sum & 0xFFFF);
}
}  // namespace

bool parse_ipv4(const std::string& text, uint32_t& out) {
  uint32_t value = 0;
  int parts = 0;
  size_t i = 0;
  while (parts < 4) {
    if (i >= text.size() || text[i] < '0' || text[i] > '9') return false;
    uint32_t octet = 0;
    size_t digits = 0;
    while (i < text.size() && text[i] >= '0' && text[i] <= '9') {
      octet = octet * 10 + static_cast<uint32_t>(text[i] - '0');
      if (++digits > 3 || octet > 255) return false;
      ++i;
    }
    value = (value << 8) | octet;
    ++parts;
    if (parts < 4) {
      if (i >= text.size() || text[i] != '.') return false;
      ++i;
    }
  }
  if (i != text.size()) return false;
  out = value;
  return true;
}

std::string format_ipv4(uint32_t a) {
  return std::to_string(a >> 24) + "." + std::to_string((a >> 16) & 0xFF) + "." +
         std::to_string((a >> 8) & 0xFF) + "." + std::to_string(a & 0xFF);
}

// ---------------------------------------------------------------------------------------------- reader

PcapReader::~PcapReader() {
  if (file_) std::fclose(file_);
}

bool PcapReader::fail(const std::string& message) {
  error_ = message;
  ++counters_.truncated;
  done_ = true;
  return false;
}

bool PcapReader::open(const std::string& path, std::string& error) {
  file_ = std::fopen(path.c_str(), "rb");
  if (!file_) {
    error = "cannot open " + path + ": " + std::strerror(errno);
    return false;
  }
  uint8_t h[24];
  if (std::fread(h, 1, sizeof h, file_) != sizeof h) {
    error = path + ": shorter than the 24-byte pcap global header";
    return false;
  }
  uint32_t magic;
  std::memcpy(&magic, h, 4);
  if (magic == kMagicMicro || magic == kMagicNano) {
    swapped_ = false;
  } else if (bswap32(magic) == kMagicMicro || bswap32(magic) == kMagicNano) {
    swapped_ = true;
    magic = bswap32(magic);
  } else {
    char hex[16];
    std::snprintf(hex, sizeof hex, "%08x", magic);
    error = path + ": not a classic pcap file (magic " + hex +
            ", expected a1b2c3d4 or a1b23c4d; pcapng files need converting with editcap -F pcap)";
    return false;
  }
  nanoseconds_ = magic == kMagicNano;
  uint32_t link;
  std::memcpy(&link, h + 20, 4);
  link_type_ = swapped_ ? bswap32(link) : link;
  link_type_ &= 0x0FFFFFFF;  // upper bits may carry FCS information
  if (link_type_ != kLinkEthernet && link_type_ != kLinkRaw && link_type_ != kLinkLinuxSll &&
      link_type_ != kLinkIpv4) {
    error = path + ": link type " + std::to_string(link_type_) +
            " not supported (expected 1 Ethernet, 113 Linux cooked, 101 or 228 raw IPv4)";
    return false;
  }
  offset_ = 24;
  frame_.reserve(kSnapLen);
  return true;
}

bool PcapReader::next(PcapDatagram& out) {
  while (!done_ && file_) {
    uint8_t rh[16];
    const size_t got = std::fread(rh, 1, sizeof rh, file_);
    if (got == 0) {
      done_ = true;
      return false;
    }
    if (got != sizeof rh)
      return fail("truncated pcap: frame record header at byte " + std::to_string(offset_) + " has " +
                  std::to_string(got) + " of 16 bytes");
    uint32_t f[4];
    std::memcpy(f, rh, sizeof f);
    if (swapped_)
      for (auto& v : f) v = bswap32(v);
    const uint32_t incl = f[2];
    if (incl > kMaxFrameBytes)
      return fail("corrupt pcap: frame at byte " + std::to_string(offset_) + " claims " + std::to_string(incl) +
                  " bytes (at most " + std::to_string(kMaxFrameBytes) + " expected)");
    frame_.resize(incl);
    const size_t data = incl ? std::fread(frame_.data(), 1, incl, file_) : 0;
    if (data != incl)
      return fail("truncated pcap: frame at byte " + std::to_string(offset_) + " has " + std::to_string(data) +
                  " of " + std::to_string(incl) + " bytes");
    offset_ += 16 + incl;
    ++counters_.frames;

    const uint8_t* p = frame_.data();
    size_t n = incl;
    uint16_t ether = kEtherIpv4;
    if (link_type_ == kLinkEthernet) {
      if (n < kEthernetHeader) {
        ++counters_.short_frames;
        continue;
      }
      ether = be16(p + 12);
      p += kEthernetHeader;
      n -= kEthernetHeader;
      while ((ether == kEtherVlan || ether == kEtherQinQ) && n >= 4) {
        ether = be16(p + 2);
        p += 4;
        n -= 4;
      }
    } else if (link_type_ == kLinkLinuxSll) {
      if (n < 16) {
        ++counters_.short_frames;
        continue;
      }
      ether = be16(p + 14);
      p += 16;
      n -= 16;
    }
    if (ether != kEtherIpv4 || n < kIpv4Header || (p[0] >> 4) != 4) {
      ++counters_.skipped_non_udp;
      continue;
    }
    const size_t ihl = static_cast<size_t>(p[0] & 0x0F) * 4;
    const uint16_t frag = be16(p + 6);
    const bool fragment = (frag & 0x2000) || (frag & 0x1FFF);
    if (p[9] != 17 || fragment || ihl < kIpv4Header) {
      ++counters_.skipped_non_udp;
      continue;
    }
    if (n < ihl + kUdpHeader) {
      ++counters_.short_frames;
      continue;
    }
    out.src_ip = be32(p + 12);
    out.dst_ip = be32(p + 16);
    const uint8_t* u = p + ihl;
    out.src_port = be16(u);
    out.dst_port = be16(u + 2);
    const size_t udp_len = be16(u + 4);
    if (udp_len < kUdpHeader || udp_len > n - ihl) {
      ++counters_.short_frames;  // snaplen cut the datagram, or a bad UDP length
      continue;
    }
    out.payload = std::span<const uint8_t>(u + kUdpHeader, udp_len - kUdpHeader);
    out.t_s = static_cast<double>(f[0]) + static_cast<double>(f[1]) * (nanoseconds_ ? 1e-9 : 1e-6);
    ++counters_.udp_datagrams;
    return true;
  }
  return false;
}

// ---------------------------------------------------------------------------------------------- writer

PcapWriter::~PcapWriter() { close(); }

bool PcapWriter::open(const std::string& path, std::string& error) {
  file_ = std::fopen(path.c_str(), "wb");
  if (!file_) {
    error = "cannot create " + path + ": " + std::strerror(errno);
    return false;
  }
  uint8_t h[24];
  put_le32(h, kMagicMicro);
  put_le16(h + 4, 2);
  put_le16(h + 6, 4);
  put_le32(h + 8, 0);   // thiszone: UTC
  put_le32(h + 12, 0);  // sigfigs
  put_le32(h + 16, kSnapLen);
  put_le32(h + 20, kLinkEthernet);
  if (std::fwrite(h, 1, sizeof h, file_) != sizeof h) {
    error = "cannot write " + path + ": " + std::strerror(errno);
    return false;
  }
  frame_.reserve(16 + kEthernetHeader + kIpv4Header + kUdpHeader + 2048);
  ok_ = true;
  return true;
}

bool PcapWriter::write_udp(double t_s, uint32_t src_ip, uint32_t dst_ip, uint16_t src_port, uint16_t dst_port,
                           const uint8_t* payload, size_t size) {
  if (!file_ || size > 65507 || !(t_s >= 0)) return false;
  const size_t frame_len = kEthernetHeader + kIpv4Header + kUdpHeader + size;
  frame_.assign(16 + frame_len, 0);
  uint8_t* rh = frame_.data();
  double whole = std::floor(t_s);
  uint64_t usec = static_cast<uint64_t>(std::llround((t_s - whole) * 1e6));
  if (usec >= 1000000) {
    whole += 1;
    usec -= 1000000;
  }
  put_le32(rh, static_cast<uint32_t>(whole));
  put_le32(rh + 4, static_cast<uint32_t>(usec));
  put_le32(rh + 8, static_cast<uint32_t>(frame_len));
  put_le32(rh + 12, static_cast<uint32_t>(frame_len));

  uint8_t* e = rh + 16;
  // Destination MAC: broadcast for a broadcast address, else a locally administered one from the IP.
  const bool broadcast = (dst_ip & 0xFF) == 0xFF || (dst_ip >> 28) == 0xE;
  const uint8_t dst_mac[6] = {0x02, 0x00, static_cast<uint8_t>(dst_ip >> 24), static_cast<uint8_t>(dst_ip >> 16),
                              static_cast<uint8_t>(dst_ip >> 8), static_cast<uint8_t>(dst_ip)};
  if (broadcast)
    std::memset(e, 0xFF, 6);
  else
    std::memcpy(e, dst_mac, 6);
  // Source MAC 60:76:88 is the Velodyne OUI; the low bytes follow the unit's address.
  const uint8_t src_mac[6] = {0x60, 0x76, 0x88, static_cast<uint8_t>(src_ip >> 16), static_cast<uint8_t>(src_ip >> 8),
                              static_cast<uint8_t>(src_ip)};
  std::memcpy(e + 6, src_mac, 6);
  put_be16(e + 12, kEtherIpv4);

  uint8_t* ip = e + kEthernetHeader;
  ip[0] = 0x45;
  ip[1] = 0;
  put_be16(ip + 2, static_cast<uint16_t>(kIpv4Header + kUdpHeader + size));
  put_be16(ip + 4, ip_id_++);
  put_be16(ip + 6, 0x4000);  // don't fragment
  ip[8] = 64;
  ip[9] = 17;
  put_be32(ip + 12, src_ip);
  put_be32(ip + 16, dst_ip);
  put_be16(ip + 10, fold(ones_sum(ip, kIpv4Header)));

  uint8_t* udp = ip + kIpv4Header;
  const uint16_t udp_len = static_cast<uint16_t>(kUdpHeader + size);
  put_be16(udp, src_port);
  put_be16(udp + 2, dst_port);
  put_be16(udp + 4, udp_len);
  if (size) std::memcpy(udp + kUdpHeader, payload, size);
  // UDP checksum over the pseudo header (RFC 768); 0 is sent as FFFF.
  uint32_t sum = ones_sum(ip + 12, 8);
  sum += 17u + udp_len;
  sum = ones_sum(udp, udp_len, sum);
  uint16_t c = fold(sum);
  put_be16(udp + 6, c == 0 ? 0xFFFF : c);

  if (std::fwrite(frame_.data(), 1, frame_.size(), file_) != frame_.size()) {
    ok_ = false;
    return false;
  }
  ++frames_;
  return true;
}

bool PcapWriter::flush() { return file_ && std::fflush(file_) == 0 && ok_; }

bool PcapWriter::close() {
  if (!file_) return ok_;
  const bool flushed = std::fflush(file_) == 0;
  const bool closed = std::fclose(file_) == 0;
  file_ = nullptr;
  ok_ = ok_ && flushed && closed;
  return ok_;
}

}  // namespace rhpos::lidar
