#include "drivers/can/pcap_sink.hpp"

#include <cerrno>
#include <cstring>

namespace rhpos::can {
namespace {

constexpr uint32_t kLinktypeCanSocketcan = 227;
constexpr uint8_t kCanFdFdf = 0x04;  // "this is a CAN FD frame" in the flags byte
constexpr uint8_t kCanFdBrs = 0x01;  // bit-rate switch

void le32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}

}  // namespace

PcapSink::~PcapSink() { close(); }

bool PcapSink::open(const std::string& path, std::string& error) {
  close();
  file_ = std::fopen(path.c_str(), "wb");
  if (!file_) {
    error = "cannot create pcap file " + path + ": " + std::strerror(errno);
    return false;
  }
  path_ = path;
  // Classic pcap header, little-endian, microsecond stamps.
  uint8_t h[24] = {};
  le32(h, 0xA1B2C3D4);
  h[4] = 2;  // version 2.4
  h[6] = 4;
  le32(h + 16, 72);  // snaplen: the largest CAN FD frame
  le32(h + 20, kLinktypeCanSocketcan);
  if (std::fwrite(h, 1, sizeof h, file_) != sizeof h) {
    error = "cannot write pcap file " + path + ": " + std::strerror(errno);
    close();
    return false;
  }
  return true;
}

bool PcapSink::send(const Frame& f, int64_t t_unix_ns) {
  if (!file_) {
    ++failed_;
    return false;
  }
  const uint32_t caplen = 8u + f.len;
  uint8_t rec[16 + 16] = {};
  le32(rec, static_cast<uint32_t>(t_unix_ns / 1'000'000'000));
  le32(rec + 4, static_cast<uint32_t>((t_unix_ns % 1'000'000'000) / 1000));
  le32(rec + 8, caplen);
  le32(rec + 12, caplen);
  uint8_t* p = rec + 16;
  const uint32_t id = f.id & 0x7FF;
  p[0] = static_cast<uint8_t>(id >> 24);
  p[1] = static_cast<uint8_t>(id >> 16);
  p[2] = static_cast<uint8_t>(id >> 8);
  p[3] = static_cast<uint8_t>(id);
  p[4] = f.len;
  p[5] = f.fd ? (kCanFdFdf | kCanFdBrs) : 0;
  std::memcpy(p + 8, f.data.data(), f.len);
  if (std::fwrite(rec, 1, 16 + caplen, file_) != 16 + caplen) {
    ++failed_;
    return false;
  }
  ++written_;
  return true;
}

std::string PcapSink::describe() const {
  return "pcap " + path_ + (file_ ? " open" : " closed") + ", frames " + std::to_string(written_) +
         ", failed " + std::to_string(failed_);
}

void PcapSink::close() {
  if (file_) std::fclose(file_);
  file_ = nullptr;
}

}  // namespace rhpos::can
