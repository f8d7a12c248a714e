#include "drivers/lidar/pcap_source.hpp"

namespace rhpos::lidar {

PcapSource::PcapSource(const config::Lidar& lidar, double log_repeat_interval_s) {
  for (size_t i = 0; i < lidar.units.size(); ++i) {
    units_.push_back(std::make_unique<UnitDecoder>(lidar.units[i], static_cast<int>(i), log_repeat_interval_s));
    by_port_.emplace(static_cast<uint16_t>(lidar.units[i].port), i);  // ports are unique (validated)
  }
}

bool PcapSource::open(const std::string& path, std::string& error) { return reader_.open(path, error); }

bool PcapSource::step(const RevolutionSink& sink) {
  PcapDatagram d;
  if (!reader_.next(d)) {
    if (reader_.counters().truncated && !truncation_noted_) {
      truncation_noted_ = true;
      for (auto& u : units_) u->note_truncated_capture(reader_.error());
    }
    return false;
  }
  last_t_s_ = d.t_s;
  const auto it = by_port_.find(d.dst_port);
  if (it == by_port_.end())
    ++unrouted_[d.dst_port];
  else
    units_[it->second]->push(d.payload, d.t_s, sink);
  for (auto& u : units_) u->check_quiet(d.t_s);
  return true;
}

uint64_t PcapSource::run(const RevolutionSink& sink) {
  uint64_t n = 0;
  while (step(sink)) ++n;
  return n;
}

void PcapSource::flush(const RevolutionSink& sink) {
  for (auto& u : units_) u->flush(sink);
}

uint64_t PcapSource::unrouted() const {
  uint64_t n = 0;
  for (const auto& [port, count] : unrouted_) n += count;
  return n;
}

}  // namespace rhpos::lidar
