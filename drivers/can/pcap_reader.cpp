#include "drivers/can/pcap_reader.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>

namespace rhpos::can {
namespace {

uint32_t rd32(const uint8_t* p, bool swap) {
  const uint32_t le = p[0] | (p[1] << 8) | (p[2] << 16) | (static_cast<uint32_t>(p[3]) << 24);
  return swap ? __builtin_bswap32(le) : le;
}

}  // namespace

bool read_can_pcap(const std::string& path, std::vector<StampedFrame>& frames, uint64_t& skipped, std::string& error) {
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!f) {
    error = path + ": " + std::strerror(errno);
    return false;
  }
  uint8_t h[24];
  if (std::fread(h, 1, sizeof h, f.get()) != sizeof h) {
    error = path + ": shorter than a pcap header (24 bytes)";
    return false;
  }
  const uint32_t magic = rd32(h, false);
  bool swap = false, nano = false;
  if (magic == 0xA1B2C3D4 || magic == 0xA1B23C4D) nano = magic == 0xA1B23C4D;
  else if (magic == 0xD4C3B2A1 || magic == 0x4D3CB2A1) swap = true, nano = magic == 0x4D3CB2A1;
  else {
    error = path + ": not a pcap file (magic " + std::to_string(magic) + "; pcapng is not read, convert with editcap -F pcap)";
    return false;
  }
  const uint32_t linktype = rd32(h + 20, swap) & 0xFFFF;
  if (linktype != 227) {
    error = path + ": link type " + std::to_string(linktype) + ", expected 227 (LINKTYPE_CAN_SOCKETCAN)";
    return false;
  }
  skipped = 0;
  for (uint64_t index = 0;; ++index) {
    uint8_t rec[16];
    const size_t got = std::fread(rec, 1, sizeof rec, f.get());
    if (got == 0) break;
    if (got != sizeof rec) {
      error = path + ": record " + std::to_string(index) + " cut short (truncated file)";
      return false;
    }
    const uint32_t caplen = rd32(rec + 8, swap);
    if (caplen > 262144) {
      error = path + ": record " + std::to_string(index) + " claims " + std::to_string(caplen) + " bytes";
      return false;
    }
    std::vector<uint8_t> data(caplen);
    if (std::fread(data.data(), 1, caplen, f.get()) != caplen) {
      error = path + ": record " + std::to_string(index) + " cut short (truncated file)";
      return false;
    }
    // SocketCAN frame, id in network byte order: flags in the top 3 bits (EFF, RTR, ERR).
    if (caplen < 8) {
      ++skipped;
      continue;
    }
    const uint32_t id = (static_cast<uint32_t>(data[0]) << 24) | (data[1] << 16) | (data[2] << 8) | data[3];
    const uint8_t len = data[4];
    if ((id & 0xE0000000u) != 0 || len > 8 || caplen < 8u + len) {
      ++skipped;
      continue;
    }
    StampedFrame s;
    const int64_t sub = rd32(rec + 4, swap);
    s.t_unix_ns = static_cast<int64_t>(rd32(rec, swap)) * 1'000'000'000 + (nano ? sub : sub * 1000);
    s.frame.id = id & 0x7FF;
    s.frame.len = len;
    s.frame.fd = (data[5] & 0x04) != 0;
    std::memcpy(s.frame.data.data(), data.data() + 8, len);
    frames.push_back(s);
  }
  return true;
}

CycleScan scan_cycles(const std::vector<StampedFrame>& frames, uint32_t base_id) {
  CycleScan scan;
  size_t i = 0;
  while (i < frames.size()) {
    const uint32_t id = frames[i].frame.id;
    if (id < base_id || id >= base_id + kFrameCount) {
      ++scan.other_ids;
      ++i;
      continue;
    }
    Cycle c;
    size_t j = i, k = 0;
    // The next seven frames of our ids, skipping others between them.
    for (; j < frames.size() && k < kFrameCount; ++j) {
      const uint32_t fid = frames[j].frame.id;
      if (fid < base_id || fid >= base_id + kFrameCount) continue;
      if (fid != base_id + k) break;
      c[k++] = frames[j].frame;
    }
    if (k == kFrameCount) {
      if (auto d = decode_cycle(c, base_id)) {
        scan.cycles.push_back(*d);
        scan.t_unix_ns.push_back(frames[i].t_unix_ns);
        for (; i < j; ++i)
          if (frames[i].frame.id < base_id || frames[i].frame.id >= base_id + kFrameCount) ++scan.other_ids;
        continue;
      }
    }
    ++scan.broken;  // resynchronise on the next frame
    ++i;
  }
  return scan;
}

}  // namespace rhpos::can
