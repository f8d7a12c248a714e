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
/// microsecond of it. A drop of d beyond `reset_s` or a rise beyond `max_backlog_s` (device clock
/// reset, GPS week set) shown by two samples in a row re-seeds both and is counted; shown by one,
/// that sample is stamped on receipt and moves nothing (a corrupt or forged time stamp). A smaller
/// rise is a backlog (lines held up in the serial path, read at once): stamped on device time.

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace rhpos::fusion {

struct SensorClockParams {
  double max_drift = 2e-4;  ///< s/s: how fast the two clocks may drift apart (crystal + NTP slew)
  double reset_s = 0.5;     ///< a drop of the receive delay beyond this re-seeds the offset, s
  double max_backlog_s = 3;  ///< a rise beyond this re-seeds it; less is a backlog, stamped on device time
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
    double week_offset_s = week_offset_s_;
    if (seeded_ && t_device_s + week_offset_s < last_device_s_ - kGpsWeekS / 2) week_offset_s += kGpsWeekS;
    const double t_dev = t_device_s + week_offset_s;
    const double delay = t_host_s - t_dev;
    // Early beyond reset_s: the device clock stepped (or the time stamp is false). Late: a backlog
    // read at once after a stall keeps its device spacing, up to max_backlog_s.
    const bool off = seeded_ && (envelope_s_ - delay > params_.reset_s || delay - envelope_s_ > params_.max_backlog_s);
    if (!seeded_ || (off && pending_ && std::abs(delay - pending_delay_s_) <= params_.reset_s)) {
      // Two samples in a row agree on a new offset: the clock really stepped.
      if (seeded_) ++resets_;
      seeded_ = true;
      pending_ = false;
      envelope_s_ = offset_s_ = prev_delay_s_ = delay;
      last_device_s_ = t_dev;
      week_offset_s_ = week_offset_s;
      return t_host_s;
    }
    if (off) {
      // One sample's device time is not believed (a corrupt or forged sentence must not move the
      // mapping): stamped on receipt, and it seeds nothing.
      pending_ = true;
      pending_delay_s_ = delay;
      ++outliers_;
      return t_host_s;
    }
    pending_ = false;
    week_offset_s_ = week_offset_s;
    const double dt = t_dev - last_device_s_;
    const double rise = dt > 0 ? params_.max_drift * dt : 0.0;
    // A new least delay lower by more than kMaxSingleDropS counts once two samples in a row show
    // it: one sample whose device time runs ahead cannot pull every later stamp early by more.
    double low = delay;
    if (envelope_s_ - delay > kMaxSingleDropS)
      low = prev_delay_s_ < envelope_s_ - kMaxSingleDropS ? std::max(delay, prev_delay_s_)
                                                          : envelope_s_ - kMaxSingleDropS;
    envelope_s_ = std::min(low, envelope_s_ + rise);
    prev_delay_s_ = delay;
    const double gain = dt > 0 ? std::min(1.0, dt / params_.smoothing_s) : 0.0;
    offset_s_ += (envelope_s_ - offset_s_) * gain;
    if (dt > 0) last_device_s_ = t_dev;
    // Never stamped after it was read (beyond the smoothing's lag of a fraction of a millisecond).
    return std::min(t_dev + offset_s_, t_host_s + kMaxLeadS);
  }

  /// The current receive delay of the least delayed samples, s (0 before the first stamped one).
  double offset_s() const { return offset_s_; }
  /// How often the offset was re-seeded after a clock step.
  uint64_t resets() const { return resets_; }
  /// Samples whose device time disagreed with the mapping by more than reset_s, alone: stamped on
  /// receipt (a second in a row agreeing with it re-seeds instead).
  uint64_t outliers() const { return outliers_; }
  /// How far after its reading a sample may be stamped (the smoothing's lag), s.
  static constexpr double kMaxLeadS = 1e-3;
  /// How far one sample alone may lower the receive-delay envelope, s (the serial path's jitter).
  static constexpr double kMaxSingleDropS = 1e-3;

 private:
  SensorClockParams params_;
  bool seeded_ = false;
  double envelope_s_ = 0;  ///< lower envelope of the receive delay
  double offset_s_ = 0;    ///< its smoothed value, the one applied
  double last_device_s_ = 0;
  double week_offset_s_ = 0;
  double prev_delay_s_ = 0;     ///< the previous believed sample's receive delay
  bool pending_ = false;        ///< the previous sample disagreed with the mapping
  double pending_delay_s_ = 0;  ///< ... with this receive delay
  uint64_t resets_ = 0;
  uint64_t outliers_ = 0;
};

}  // namespace rhpos::fusion
