#pragma once
/// Maps a device's own sample time onto the host clock, so that integration steps come from the
/// device's sample spacing and never from when the bytes happened to be read.
///
/// A sample read at host time t_host carries the device time t_dev (seconds of the GPS week). The
/// receive delay d = t_host - t_dev is a fixed part (the serial line, the device's output latency)
/// plus a jitter that is never negative (the UART FIFO, the USB latency timer, scheduling). The
/// least delayed samples are therefore the truest: the offset is the lower envelope of d, allowed to
/// rise no faster than the two clocks can drift apart (so it follows a slow drift but not a
/// late-read burst). The envelope drops at each new least delayed sample, by tens of microseconds;
/// the offset used follows it through a first-order smoothing, so a step carries a fraction of a
/// microsecond of it. A step of d beyond `reset_s` (device clock reset, GPS week set, host clock
/// stepped) re-seeds both and is counted.

#include <algorithm>
#include <cstdint>

namespace rhpos::fusion {

struct SensorClockParams {
  double max_drift = 2e-4;  ///< s/s: how fast the two clocks may drift apart (crystal + NTP slew)
  double reset_s = 0.5;     ///< a change of the receive delay beyond this re-seeds the offset, s
  double smoothing_s = 1.0; ///< time constant of the offset's smoothing, s
};

class SensorClock {
 public:
  static constexpr double kGpsWeekS = 604800.0;

  explicit SensorClock(SensorClockParams params = {}) : params_(params) {}

  /// The host time of a sample read at `t_host_s` with device time `t_device_s` (seconds of the
  /// week; the week rollover is taken care of). A device time of 0 or less means "not stamped":
  /// the receive time is returned unchanged.
  double host_time_s(double t_host_s, double t_device_s) {
    if (!(t_device_s > 0)) return t_host_s;
    if (seeded_ && t_device_s + week_offset_s_ < last_device_s_ - kGpsWeekS / 2) week_offset_s_ += kGpsWeekS;
    const double t_dev = t_device_s + week_offset_s_;
    const double delay = t_host_s - t_dev;
    if (!seeded_ || delay - envelope_s_ > params_.reset_s || envelope_s_ - delay > params_.reset_s) {
      if (seeded_) ++resets_;
      seeded_ = true;
      envelope_s_ = offset_s_ = delay;
    } else {
      const double dt = t_dev - last_device_s_;
      const double rise = dt > 0 ? params_.max_drift * dt : 0.0;
      envelope_s_ = delay < envelope_s_ + rise ? delay : envelope_s_ + rise;
      const double gain = dt > 0 ? std::min(1.0, dt / params_.smoothing_s) : 0.0;
      offset_s_ += (envelope_s_ - offset_s_) * gain;
    }
    last_device_s_ = t_dev;
    return t_dev + offset_s_;
  }

  /// The current receive delay of the least delayed samples, s (0 before the first stamped one).
  double offset_s() const { return offset_s_; }
  /// How often the offset was re-seeded after a clock step.
  uint64_t resets() const { return resets_; }

 private:
  SensorClockParams params_;
  bool seeded_ = false;
  double envelope_s_ = 0;  ///< lower envelope of the receive delay
  double offset_s_ = 0;    ///< its smoothed value, the one applied
  double last_device_s_ = 0;
  double week_offset_s_ = 0;
  uint64_t resets_ = 0;
};

}  // namespace rhpos::fusion
