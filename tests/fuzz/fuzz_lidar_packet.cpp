/// The unit decoder on arbitrary UDP payloads: the first two bytes pick the unit profile and the
/// return-mode selection, the rest is a sequence of payloads, each prefixed by a 16-bit length.
#include <cstdint>
#include <cstring>
#include <memory>

#include "drivers/lidar/decoder.hpp"
#include "drivers/lidar/packet.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 2) return 0;
  rhpos::config::LidarUnit unit;
  unit.name = "fuzz";
  unit.profile = (data[0] & 1) ? rhpos::config::LidarProfile::kVlp16 : rhpos::config::LidarProfile::kGu16;
  unit.return_mode = static_cast<rhpos::config::ReturnMode>(data[1] % 3);
  unit.cut_angle_deg = (data[0] >> 1) * 3.0;
  rhpos::lidar::UnitDecoder decoder(unit, 0, 3600.0);
  size_t points = 0;
  const rhpos::lidar::RevolutionSink sink = [&](rhpos::perception::Revolution& r) { points += r.points.size(); };
  double t_s = 1.0;
  size_t at = 2;
  while (at + 2 <= size) {
    size_t n = static_cast<size_t>(data[at]) | (static_cast<size_t>(data[at + 1]) << 8);
    at += 2;
    if (n > size - at) n = size - at;
    rhpos::lidar::RawPacket raw;
    (void)rhpos::lidar::parse_packet(data + at, n, raw);
    decoder.push(std::span<const uint8_t>(data + at, n), t_s, sink);
    t_s += 0.001327;
    at += n;
    decoder.check_quiet(t_s);
  }
  decoder.flush(sink);
  (void)decoder.status_line();
  (void)decoder.profile_check().finding();
  return 0;
}
