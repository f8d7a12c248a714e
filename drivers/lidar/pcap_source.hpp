#pragma once
/// Feeds a recorded capture (lidar.pcap of a run, or any capture) through the same per-unit
/// decoders as the live receivers, routing each UDP datagram to its unit by destination port
/// (formats.md: the unit is told by destination port; the capture time is the receive time).

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "config/config.hpp"
#include "drivers/lidar/decoder.hpp"
#include "drivers/lidar/pcap.hpp"

namespace rhpos::lidar {

class PcapSource {
 public:
  explicit PcapSource(const config::Lidar& lidar, double log_repeat_interval_s = 5.0);

  bool open(const std::string& path, std::string& error);
  /// Reads one datagram and hands it to its unit; completed revolutions go to `sink`.
  /// Also checks every unit for silence at the datagram's time. False at the end of the capture
  /// (a truncated capture is counted on every unit; see reader_error()).
  bool step(const RevolutionSink& sink);
  /// step() until the end; returns the datagrams read.
  uint64_t run(const RevolutionSink& sink);
  /// Emits every unit's trailing partial revolution.
  void flush(const RevolutionSink& sink);

  size_t unit_count() const { return units_.size(); }
  UnitDecoder& unit(size_t i) { return *units_[i]; }
  const UnitDecoder& unit(size_t i) const { return *units_[i]; }
  /// Datagrams to ports no unit is configured for (e.g. position packets on 8308), by port.
  const std::map<uint16_t, uint64_t>& unrouted_by_port() const { return unrouted_; }
  uint64_t unrouted() const;
  const PcapReadCounters& reader_counters() const { return reader_.counters(); }
  const std::string& reader_error() const { return reader_.error(); }
  /// Capture time of the last datagram read, s.
  double last_time_s() const { return last_t_s_; }

 private:
  PcapReader reader_;
  std::vector<std::unique_ptr<UnitDecoder>> units_;
  std::map<uint16_t, size_t> by_port_;
  std::map<uint16_t, uint64_t> unrouted_;
  double last_t_s_ = 0;
  bool truncation_noted_ = false;
};

}  // namespace rhpos::lidar
