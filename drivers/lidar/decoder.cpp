#include "drivers/lidar/decoder.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

namespace rhpos::lidar {

namespace {
constexpr double kCdegToRad = std::numbers::pi / 18000.0;
constexpr size_t kPositionPacketBytes = 512;
constexpr int64_t kHourUs = 3600LL * 1000000LL;
/// Drift allowed to the device-to-host offset between two packets (crystal tolerance).
constexpr double kClockDriftAllowance = 1e-4;
/// The offset falls towards a smaller latency at most this fast (1 ms per second): slow enough that
/// point times never go back between packets (gu16 leaves 6 us after its last record).
constexpr double kOffsetSlew = 1e-3;
/// A device-time step this far from the host-time step is a device clock reset, not jitter.
constexpr double kTimeResetS = 0.5;
/// This many packets in a row older than the last accepted one mean the device clock stepped back.
constexpr int kOutOfOrderRunIsReset = 8;
/// A step of more than this many running steps (plus a margin) is a jump: lost packets.
constexpr double kJumpFactor = 3.0;
constexpr double kJumpMarginCdeg = 20.0;
/// The revolution buffer holds this many nominal revolutions before points are dropped.
constexpr double kReserveFactor = 1.5;

std::string fixed(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}
}  // namespace

const char* counter_name(Counter c) {
  switch (c) {
    case Counter::kPackets: return "packets";
    case Counter::kPoints: return "points";
    case Counter::kRevolutions: return "revolutions";
    case Counter::kBadSize: return "bad_size";
    case Counter::kBadFlag: return "bad_flag";
    case Counter::kBadAzimuth: return "bad_azimuth";
    case Counter::kAzimuthJumps: return "azimuth_jumps";
    case Counter::kOutOfOrder: return "out_of_order";
    case Counter::kRepeated: return "repeated";
    case Counter::kSkippedNonData: return "skipped_non_data";
    case Counter::kTruncatedPcap: return "truncated_pcap";
    case Counter::kQuiet: return "quiet";
    case Counter::kTimeResets: return "time_resets";
    case Counter::kDroppedPartial: return "dropped_partial";
    case Counter::kOverflowPoints: return "overflow_points";
    case Counter::kSenderConflicts: return "sender_conflicts";
    case Counter::kConflictRevolutions: return "conflict_revolutions";
    case Counter::kCount: break;
  }
  return "unknown";
}

uint64_t UnitCounters::bad_packets() const {
  return (*this)[Counter::kBadSize] + (*this)[Counter::kBadFlag] + (*this)[Counter::kBadAzimuth];
}

std::string ProfileCheck::finding() const {
  if (!evaluated || !mismatch()) return "";
  std::string s = std::string("timing does not match the configured ") + profile + " profile:";
  if (interval_mismatch)
    s += " packet interval " + fixed(packet_interval_us, 0) + " us where " + profile + " sends every " +
         fixed(expected_packet_interval_us, 0) + " us;";
  if (step_mismatch)
    s += " azimuth step " + fixed(block_step_deg, 3) + " deg per block where " + profile + " at 10 Hz steps " +
         fixed(expected_block_step_deg, 3) + " deg;";
  // Which known profile would fit the measured interval (the rotation rate does not change it).
  const char* fits = nullptr;
  const double single_us = packet_interval_us * (dual ? 2.0 : 1.0);
  for (const auto p : {config::LidarProfile::kGu16, config::LidarProfile::kVlp16}) {
    const auto& tp = timing_profile(p);
    if (std::fabs(single_us / tp.packet_interval_us() - 1.0) <= kIntervalTolerance) fits = tp.name;
  }
  if (fits && interval_mismatch)
    s += std::string(" the timing fits the ") + fits + " profile: set lidar.units[].profile to " + fits;
  else if (interval_mismatch)
    s += " no 16-line profile fits: the unit is probably another model (a 32-laser unit sends every ~553 us);"
         " check the unit and lidar.units[].profile";
  else
    s += " the unit turns at another rate than 10 Hz, or is another model; check its rotation setting";
  return s;
}

UnitDecoder::UnitDecoder(const config::LidarUnit& unit, int unit_index, double log_repeat_interval_s)
    : unit_(unit),
      unit_index_(unit_index),
      profile_(timing_profile(unit.profile)),
      log_(logging::get("lidar")),
      cut_cdeg_(std::fmod(unit.cut_angle_deg * 100.0, 36000.0)),
      azimuth_offset_cdeg_(unit.azimuth_offset_deg * 100.0),
      distance_offset_m_(unit.distance_offset_m) {
  for (auto& l : limits_) l = std::make_unique<logging::RateLimit>(log_repeat_interval_s);
  profile_limit_ = std::make_unique<logging::RateLimit>(log_repeat_interval_s, logging::kPeerLogBurst);
  if (!unit_.elevation_deg.empty() && unit_.elevation_deg.size() != kLasers)
    log_->error("lidar {}: elevation_deg has {} values, expected 16 (one per laser id) or none; using the "
                "standard table",
                unit_.name, unit_.elevation_deg.size());
  const bool custom = unit_.elevation_deg.size() == kLasers;
  for (int l = 0; l < kLasers; ++l) {
    const double e = (custom ? unit_.elevation_deg[l] : kStandardElevationDeg[l]) * std::numbers::pi / 180.0;
    cos_elevation_[l] = std::cos(e);
    sin_elevation_[l] = std::sin(e);
  }
  for (int k = 0; k < kRecordsPerBlock; ++k) azimuth_fraction_[k] = record_azimuth_fraction(profile_, k);
  for (int b = 0; b < kBlocksPerPacket; ++b)
    for (int k = 0; k < kRecordsPerBlock; ++k) {
      time_offset_single_s_[b][k] = record_time_offset_us(profile_, b, k, kReturnModeStrongest) * 1e-6;
      time_offset_dual_s_[b][k] = record_time_offset_us(profile_, b, k, kReturnModeDual) * 1e-6;
    }
  if (cut_cdeg_ < 0) cut_cdeg_ += 36000.0;
  running_step_cdeg_ = profile_.block_step_deg(kNominalRotationHz) * 100.0;
  // A nominal revolution of points (every record a return), twice in dual with both returns kept.
  const double packets_per_rev = 1e6 / (kNominalRotationHz * profile_.packet_interval_us());
  const double keep = unit_.return_mode == config::ReturnMode::kDual ? 2.0 : 1.0;
  reserved_points_ = static_cast<size_t>(std::ceil(packets_per_rev * kReserveFactor * keep)) *
                     kBlocksPerPacket * kRecordsPerBlock;
  current_.points.reserve(reserved_points_);
  current_.unit = unit_index_;
  geometry_ = std::make_unique<PacketGeometry>();
}

UnitDecoder::~UnitDecoder() = default;

template <class Describe>
void UnitDecoder::warn(Counter c, Describe&& describe) {
  uint64_t suppressed = 0;
  if (!limits_[static_cast<size_t>(c)]->allow(suppressed)) return;
  if (suppressed)
    log_->warn("lidar {}: {} ({} more of this kind since the last message; {} {} in all)", unit_.name, describe(),
               suppressed, counters_[static_cast<size_t>(c)].load(), counter_name(c));
  else
    log_->warn("lidar {}: {}", unit_.name, describe());
}

UnitCounters UnitDecoder::counters() const {
  UnitCounters out;
  for (size_t i = 0; i < out.value.size(); ++i) out.value[i] = counters_[i].load(std::memory_order_relaxed);
  return out;
}

ProfileCheck UnitDecoder::profile_check() const {
  ProfileCheck c;
  c.profile = profile_.name;
  const bool dual = dual_.load(std::memory_order_relaxed);
  c.dual = dual;
  c.expected_packet_interval_us = profile_.packet_interval_us() * (dual ? 0.5 : 1.0);
  c.expected_block_step_deg = profile_.block_step_deg(kNominalRotationHz);
  // The window being filled once it has enough for a verdict, else the last full one.
  const bool current = interval_n_.load(std::memory_order_relaxed) >= kProfileCheckMinPackets ||
                       prev_interval_n_.load(std::memory_order_relaxed) == 0;
  const auto& n_interval = current ? interval_n_ : prev_interval_n_;
  const auto& sum_interval = current ? interval_sum_us_ : prev_interval_sum_us_;
  const auto& n_step = current ? step_n_ : prev_step_n_;
  const auto& sum_step = current ? step_sum_cdeg_ : prev_step_sum_cdeg_;
  c.interval_samples = n_interval.load(std::memory_order_relaxed);
  c.step_samples = n_step.load(std::memory_order_relaxed);
  if (c.interval_samples) c.packet_interval_us = sum_interval.load(std::memory_order_relaxed) / c.interval_samples;
  if (c.step_samples) c.block_step_deg = sum_step.load(std::memory_order_relaxed) / c.step_samples / 100.0;
  c.evaluated = c.interval_samples >= kProfileCheckMinPackets;
  if (c.evaluated) {
    c.interval_mismatch =
        std::fabs(c.packet_interval_us / c.expected_packet_interval_us - 1.0) > kIntervalTolerance;
    c.step_mismatch = c.step_samples > 0 &&
                      std::fabs(c.block_step_deg / c.expected_block_step_deg - 1.0) > kBlockStepTolerance;
  }
  return c;
}

void UnitDecoder::update_profile_check() {
  // A verdict once enough packets are in, then every 64 packets: logged when it changes.
  const uint64_t n = interval_n_.load(std::memory_order_relaxed);
  if (n < kProfileCheckMinPackets || (n != kProfileCheckMinPackets && n % 64 != 0)) return;
  const ProfileCheck c = profile_check();
  if (c.mismatch() == reported_mismatch_.load(std::memory_order_relaxed)) return;
  reported_mismatch_.store(c.mismatch(), std::memory_order_relaxed);
  if (c.mismatch())
    logging::limited(*log_, spdlog::level::err, *profile_limit_, "LiDAR profile verdicts", "lidar {}: {}", unit_.name,
                     c.finding());
  else
    logging::limited(*log_, spdlog::level::info, *profile_limit_, "LiDAR profile verdicts",
                     "lidar {}: timing matches the {} profile again", unit_.name, profile_.name);
}

void UnitDecoder::add_interval(double interval_us) {
  const uint64_t n = interval_n_.fetch_add(1, std::memory_order_relaxed) + 1;
  interval_sum_us_.store(interval_sum_us_.load(std::memory_order_relaxed) + interval_us, std::memory_order_relaxed);
  if (n < kProfileWindowPackets) return;
  prev_interval_n_.store(n, std::memory_order_relaxed);
  prev_interval_sum_us_.store(interval_sum_us_.load(std::memory_order_relaxed), std::memory_order_relaxed);
  prev_step_n_.store(step_n_.load(std::memory_order_relaxed), std::memory_order_relaxed);
  prev_step_sum_cdeg_.store(step_sum_cdeg_.load(std::memory_order_relaxed), std::memory_order_relaxed);
  interval_n_.store(0, std::memory_order_relaxed);
  interval_sum_us_.store(0, std::memory_order_relaxed);
  step_n_.store(0, std::memory_order_relaxed);
  step_sum_cdeg_.store(0, std::memory_order_relaxed);
}

void UnitDecoder::restart_profile_window() {
  // Measurements of another return mode say nothing about this one's timing.
  for (auto* a : {&interval_n_, &step_n_, &prev_interval_n_, &prev_step_n_}) a->store(0, std::memory_order_relaxed);
  for (auto* a : {&interval_sum_us_, &step_sum_cdeg_, &prev_interval_sum_us_, &prev_step_sum_cdeg_})
    a->store(0, std::memory_order_relaxed);
}

void UnitDecoder::note_backward_step(double t_recv_s, int64_t step_us) {
  backward_t_s_[backward_next_] = t_recv_s;
  backward_next_ = (backward_next_ + 1) % backward_t_s_.size();
  if (backward_count_ < backward_t_s_.size()) ++backward_count_;
  const bool in_conflict = sender_conflict(t_recv_s);
  // The ring is full: its oldest entry is the one to be overwritten next.
  if (!in_conflict && !(backward_count_ == backward_t_s_.size() &&
                        t_recv_s - backward_t_s_[backward_next_] <= kConflictWindowS))
    return;
  conflict_until_s_.store(t_recv_s + kConflictHoldOffS, std::memory_order_relaxed);
  if (in_conflict) return;
  count(Counter::kSenderConflicts);
  conflict_reported_ = true;
  log_->error("lidar {}: SENDER CONFLICT: device time stepped back {} times within {} s (last step {} s): "
              "two senders with different clocks on port {}; the unit's revolutions are dropped and the pose "
              "is not valid until {} s after the last step back; check for a second device or a spoofer on "
              "the unit's network",
              unit_.name, kConflictBackwardSteps, fixed(t_recv_s - backward_t_s_[backward_next_], 2),
              fixed(step_us * 1e-6, 3), unit_.port, fixed(kConflictHoldOffS, 0));
}

void UnitDecoder::note_truncated_capture(const std::string& message) {
  count(Counter::kTruncatedPcap);
  warn(Counter::kTruncatedPcap, [&] { return message; });
}

bool UnitDecoder::check_quiet(double now_s) {
  if (conflict_reported_ && !sender_conflict(now_s)) {
    conflict_reported_ = false;
    log_->warn("lidar {}: sender conflict over ({} s without a step back)", unit_.name, fixed(kConflictHoldOffS, 0));
  }
  if (quiet_reference_s_ < 0) quiet_reference_s_ = now_s;
  if (!quiet_.load(std::memory_order_relaxed) && now_s - quiet_reference_s_ > unit_.silence_timeout_s) {
    quiet_.store(true, std::memory_order_relaxed);
    count(Counter::kQuiet);
    warn(Counter::kQuiet, [&] {
      return "no packet for " + fixed(now_s - quiet_reference_s_, 2) + " s (silence_timeout_s " +
             fixed(unit_.silence_timeout_s, 2) + "): unit quiet; check power, cable and port " +
             std::to_string(unit_.port);
    });
  }
  return quiet_.load(std::memory_order_relaxed);
}

void UnitDecoder::drop_partial() {
  if (prev_rel_cdeg_ >= 0 || !current_.points.empty()) count(Counter::kDroppedPartial);
  current_.points.clear();
  prev_rel_cdeg_ = -1;
  last_block_azimuth_ = -1;
}

void UnitDecoder::close_revolution(const RevolutionSink& sink, bool at_cut) {
  if (sender_conflict(last_recv_s_)) {  // points of two streams: no revolution of the unit
    count(Counter::kConflictRevolutions);
    current_.points.clear();
    return;
  }
  if (at_cut) count(Counter::kRevolutions);
  count(Counter::kPoints, current_.points.size());
  current_.unit = unit_index_;
  current_.index = next_revolution_index_++;
  if (!current_.points.empty()) {
    current_.t_start_s = current_.points.front().t_s;
    current_.t_end_s = current_.points.back().t_s;
  } else {
    current_.t_start_s = current_.t_end_s = 0;
  }
  if (sink) sink(current_);
  current_.points.clear();
  if (current_.points.capacity() < reserved_points_) current_.points.reserve(reserved_points_);
}

bool UnitDecoder::flush(const RevolutionSink& sink) {
  if (prev_rel_cdeg_ < 0 && current_.points.empty()) return false;
  close_revolution(sink, false);
  prev_rel_cdeg_ = -1;
  return true;
}

PacketOutcome UnitDecoder::push(std::span<const uint8_t> payload, double t_recv_s, const RevolutionSink& sink) {
  if (payload.size() != kPacketBytes) {
    if (payload.size() == kPositionPacketBytes) {
      count(Counter::kSkippedNonData);
      return PacketOutcome::kSkipped;
    }
    count(Counter::kBadSize);
    warn(Counter::kBadSize, [&] {
      return "payload of " + std::to_string(payload.size()) + " bytes on port " + std::to_string(unit_.port) +
             ", expected 1206 (data) or 512 (position); dropped";
    });
    return PacketOutcome::kBad;
  }
  int bad_block = -1;
  const PacketError err = check_packet(payload.data(), payload.size(), &bad_block);
  if (err != PacketError::kNone) {
    const Counter c = err == PacketError::kBadFlag ? Counter::kBadFlag : Counter::kBadAzimuth;
    count(c);
    warn(c, [&] {
      const uint8_t* b = payload.data() + bad_block * kBlockBytes;
      char detail[96];
      if (err == PacketError::kBadFlag)
        std::snprintf(detail, sizeof detail, "block %d flag bytes %02X %02X, expected FF EE", bad_block, b[0], b[1]);
      else
        std::snprintf(detail, sizeof detail, "block %d azimuth %u, expected 0-35999 (0.01 degree)", bad_block,
                      static_cast<unsigned>(b[2] | (b[3] << 8)));
      return std::string(to_string(err)) + ": " + detail + "; packet dropped";
    });
    return PacketOutcome::kBad;
  }

  const PacketView packet{payload.data()};
  const uint32_t device_time_us = packet.device_time_us();
  // Ordering by device time, unwrapped across the hour.
  const bool dual = packet.return_mode() == kReturnModeDual;
  const double span_s = profile_.packet_interval_us() * (dual ? 0.5 : 1.0) * 1e-6;
  uint64_t device_us = device_time_us;
  bool reseed = !have_last_;
  if (have_last_) {
    int64_t d = static_cast<int64_t>(device_time_us) - static_cast<int64_t>(last_device_raw_us_);
    if (d < -kHourUs / 2) d += kHourUs;
    if (d > kHourUs / 2) d -= kHourUs;
    const double host_d = t_recv_s - last_recv_s_;
    if (d == 0) {
      count(Counter::kRepeated);
      warn(Counter::kRepeated, [&] {
        return "packet with the previous packet's time stamp " + std::to_string(device_time_us) +
               " us repeated; dropped";
      });
      return PacketOutcome::kDropped;
    }
    // A few late packets are out of order; a run of them is a device clock that stepped back.
    if (d < 0) note_backward_step(t_recv_s, d);
    if (d < 0 && d > -1000000 && consecutive_out_of_order_ < kOutOfOrderRunIsReset) {
      ++consecutive_out_of_order_;
      count(Counter::kOutOfOrder);
      warn(Counter::kOutOfOrder, [&] {
        return "packet stamped " + std::to_string(device_time_us) + " us arrived after one stamped " +
               std::to_string(last_device_raw_us_) + " us; dropped";
      });
      return PacketOutcome::kDropped;
    }
    consecutive_out_of_order_ = 0;
    if (d < 0 || std::fabs(d * 1e-6 - host_d) > kTimeResetS) {
      count(Counter::kTimeResets);
      warn(Counter::kTimeResets, [&] {
        return "device time stepped " + fixed(d * 1e-6, 3) + " s while the host clock stepped " + fixed(host_d, 3) +
               " s; time mapping re-seeded";
      });
      reseed = true;
      device_us = last_device_us_ + static_cast<uint64_t>(std::max(0.0, host_d) * 1e6);
    } else {
      device_us = last_device_us_ + static_cast<uint64_t>(d);
      const double interval_us = static_cast<double>(d);
      const double expected_us = profile_.packet_interval_us() * (dual ? 0.5 : 1.0);
      if (dual == dual_.load(std::memory_order_relaxed) && interval_us > 0 && interval_us < 5 * expected_us)
        add_interval(interval_us);
    }
    if (host_d > unit_.silence_timeout_s) drop_partial();  // stale points of before the silence
  }
  if (quiet_.load(std::memory_order_relaxed)) {
    quiet_.store(false, std::memory_order_relaxed);
    log_->info("lidar {}: packets again after a quiet period", unit_.name);
  }
  quiet_reference_s_ = t_recv_s;
  if (have_return_mode_ && dual != dual_.load(std::memory_order_relaxed)) restart_profile_window();
  have_return_mode_ = true;
  dual_.store(dual, std::memory_order_relaxed);

  const double device_s = static_cast<double>(device_us) * 1e-6;
  const double sample = t_recv_s - device_s - span_s;
  if (reseed) {
    offset_s_ = sample;
  } else {
    const double dt = std::max(0.0, t_recv_s - last_recv_s_);
    offset_s_ = std::clamp(sample, offset_s_ - kOffsetSlew * dt, offset_s_ + kClockDriftAllowance * dt);
  }
  have_last_ = true;
  last_device_raw_us_ = device_time_us;
  last_device_us_ = device_us;
  last_recv_s_ = t_recv_s;

  if (first_azimuth_deg_ < 0) {
    first_azimuth_deg_ = packet.azimuth_cdeg(0) / 100.0;
    first_device_time_us_ = device_time_us;
  }
  count(Counter::kPackets);
  decode_points(packet, device_s + offset_s_, sink);
  update_profile_check();
  return PacketOutcome::kDecoded;
}

namespace {
/// Which returns a packet's records give (a template argument so the inner loop has no branch).
enum class Emit : uint8_t { kSingle, kDualStrongest, kDualLast, kDualBoth };

/// Azimuth (degree), sine and cosine of the 32 records of a block, `from_base_cdeg` past the
/// packet's base azimuth whose sine and cosine are known: a rotation by a small angle (< 10
/// degree) with sin and cos from their Taylor series to x^5 and x^6 (error below 5e-9 there).
/// Plain arrays and no branches so the compiler vectorises it.
void record_geometry(double base_cdeg, double base_sin, double base_cos, double from_base_cdeg, double d_cdeg,
                     const double* __restrict fraction, double* __restrict azimuth_deg, double* __restrict sin_w,
                     double* __restrict cos_w) {
  for (int k = 0; k < kRecordsPerBlock; ++k) {
    const double off_cdeg = from_base_cdeg + d_cdeg * fraction[k];
    const double x = off_cdeg * kCdegToRad;
    const double x2 = x * x;
    const double sd = x * (1.0 - x2 * (1.0 / 6.0) * (1.0 - x2 * (1.0 / 20.0)));
    const double cd = 1.0 - x2 * 0.5 * (1.0 - x2 * (1.0 / 12.0) * (1.0 - x2 * (1.0 / 30.0)));
    sin_w[k] = base_sin * cd + base_cos * sd;
    cos_w[k] = base_cos * cd - base_sin * sd;
    const double a = base_cdeg + off_cdeg;
    azimuth_deg[k] = a * 0.01;  // may pass 360 here: wrapped when the point is written
  }
}
}  // namespace

/// Per-record geometry of one packet, computed before the points are written.
struct UnitDecoder::PacketGeometry {
  int firings = 0;
  std::array<int, kBlocksPerPacket> cut_at{};  ///< record where a new revolution starts, -1: none
  alignas(32) std::array<std::array<double, kRecordsPerBlock>, kBlocksPerPacket> azimuth_deg{};
  alignas(32) std::array<std::array<double, kRecordsPerBlock>, kBlocksPerPacket> sin_w{};
  alignas(32) std::array<std::array<double, kRecordsPerBlock>, kBlocksPerPacket> cos_w{};
};

void UnitDecoder::packet_geometry(const PacketView& p, PacketGeometry& g) {
  const bool dual = p.return_mode() == kReturnModeDual;
  const int firings = dual ? kBlocksPerPacket / 2 : kBlocksPerPacket;
  const int stride = dual ? 2 : 1;
  g.firings = firings;
  double step_sum = 0;
  uint64_t step_n = 0;
  double base_cdeg = -1, base_sin = 0, base_cos = 1;

  for (int f = 0; f < firings; ++f) {
    const int b = f * stride;
    const int az = p.azimuth_cdeg(b);
    // Continuity with the previous firing block (of this or the previous packet).
    if (last_block_azimuth_ >= 0) {
      const int step = azimuth_step_cdeg(last_block_azimuth_, az);
      if (step > kJumpFactor * running_step_cdeg_ + kJumpMarginCdeg) {
        count(Counter::kAzimuthJumps);
        warn(Counter::kAzimuthJumps, [&] {
          const bool back = step > 18000;
          return std::string("azimuth ") + (back ? "went back" : "jumped") + " from " +
                 fixed(last_block_azimuth_ / 100.0, 2) + " to " + fixed(az / 100.0, 2) + " deg (block " +
                 std::to_string(b) + "; running step " + fixed(running_step_cdeg_ / 100.0, 2) +
                 " deg): packets lost or out of order";
        });
      } else if (step > 0) {
        running_step_cdeg_ += 0.1 * (step - running_step_cdeg_);
        step_sum += step;
        ++step_n;
      }
    }
    last_block_azimuth_ = az;

    // Azimuth step used to interpolate this block's records: to the next firing block, or from the
    // previous one for the last block; a jump is replaced by the running step.
    double d_cdeg;
    if (f + 1 < firings)
      d_cdeg = azimuth_step_cdeg(az, p.azimuth_cdeg(b + stride));
    else if (f > 0)
      d_cdeg = azimuth_step_cdeg(p.azimuth_cdeg(b - stride), az);
    else
      d_cdeg = running_step_cdeg_;
    if (d_cdeg > kJumpFactor * running_step_cdeg_ + kJumpMarginCdeg) d_cdeg = running_step_cdeg_;

    double az0 = az + azimuth_offset_cdeg_;
    if (az0 < 0) az0 += 36000.0;
    if (az0 >= 36000.0) az0 -= 36000.0;

    // One sincos per packet: later blocks rotate from the first by a small angle (a few degrees).
    double from_base = base_cdeg < 0 ? 0 : az0 - base_cdeg;
    if (from_base < 0) from_base += 36000.0;
    if (base_cdeg < 0 || from_base + d_cdeg > 1000.0) {
      base_cdeg = az0;
      from_base = 0;
      const double w = az0 * kCdegToRad;
      base_sin = std::sin(w);
      base_cos = std::cos(w);
    }
    record_geometry(base_cdeg, base_sin, base_cos, from_base, d_cdeg, azimuth_fraction_.data(),
                    g.azimuth_deg[f].data(), g.sin_w[f].data(), g.cos_w[f].data());

    // The cut: between the previous record and this block, or inside this block.
    double rel0 = az0 - cut_cdeg_;
    if (rel0 < 0) rel0 += 36000.0;
    int cut_at = -1;
    if (prev_rel_cdeg_ >= 0 && rel0 + 18000.0 < prev_rel_cdeg_) {
      cut_at = 0;
    } else if (rel0 + d_cdeg * azimuth_fraction_[kRecordsPerBlock - 1] >= 36000.0) {
      for (int k = 1; k < kRecordsPerBlock && cut_at < 0; ++k)
        if (rel0 + d_cdeg * azimuth_fraction_[k] >= 36000.0) cut_at = k;
    }
    g.cut_at[f] = cut_at;
    prev_rel_cdeg_ = std::fmod(rel0 + d_cdeg * azimuth_fraction_[kRecordsPerBlock - 1], 36000.0);
  }
  if (step_n) {
    step_n_.fetch_add(step_n, std::memory_order_relaxed);
    step_sum_cdeg_.store(step_sum_cdeg_.load(std::memory_order_relaxed) + step_sum, std::memory_order_relaxed);
  }
}

void UnitDecoder::append_points(size_t n) {
  auto& pts = current_.points;
  const size_t room = reserved_points_ > pts.size() ? reserved_points_ - pts.size() : 0;
  const size_t take = std::min(room, n);
  pts.insert(pts.end(), scratch_.data(), scratch_.data() + take);
  if (take < n) count(Counter::kOverflowPoints, n - take);
}

template <int kMode>
void UnitDecoder::emit_points(const PacketView& p, const PacketGeometry& g, double t0_s, const RevolutionSink& sink) {
  constexpr Emit mode = static_cast<Emit>(kMode);
  constexpr bool dual = mode != Emit::kSingle;
  constexpr int stride = dual ? 2 : 1;
  const auto& time_offset = dual ? time_offset_dual_s_ : time_offset_single_s_;
  // Points go to a scratch array (no capacity check or reload of the vector's end per point) and
  // are appended to the revolution in one copy per packet, or at the cut.
  perception::LidarPoint* const out = scratch_.data();
  const double distance_offset_m = distance_offset_m_;
  const std::array<double, kLasers> cos_e = cos_elevation_, sin_e = sin_elevation_;
  size_t n = 0;
  for (int f = 0; f < g.firings; ++f) {
    const int b = f * stride;
    const uint8_t* primary = p.record(dual ? b + 1 : b, 0);  // dual: odd block = strongest
    const uint8_t* second = p.record(b, 0);                  // dual: even block = last
    const auto& times = time_offset[b];
    const auto& azd = g.azimuth_deg[f];
    const auto& sw = g.sin_w[f];
    const auto& cw = g.cos_w[f];
    const int cut_at = g.cut_at[f];
    for (int k = 0; k < kRecordsPerBlock; ++k) {
      if (k == cut_at) {
        append_points(n);
        n = 0;
        close_revolution(sink, true);
      }
      const int laser = k & (kLasers - 1);
      auto emit = [&](const uint8_t* rec, uint8_t return_index) {
        const uint16_t distance_2mm = PacketView::distance_2mm(rec);
        if (distance_2mm == 0) return;
        const double r = distance_2mm * kDistanceUnitM + distance_offset_m;
        if (r <= 0) return;
        const double h = r * cos_e[laser];
        perception::LidarPoint& pt = out[n++];
        pt.x_m = static_cast<float>(h * sw[k]);
        pt.y_m = static_cast<float>(h * cw[k]);
        pt.z_m = static_cast<float>(r * sin_e[laser]);
        pt.range_m = static_cast<float>(r);
        pt.azimuth_deg = static_cast<float>(azd[k] >= 360.0 ? azd[k] - 360.0 : azd[k]);
        pt.ring = static_cast<uint8_t>(laser);
        pt.reflectivity = PacketView::reflectivity(rec);
        pt.return_index = return_index;
        pt.t_s = t0_s + times[k];
      };
      const uint8_t* first_rec = primary + 3 * k;
      const uint8_t* second_rec = second + 3 * k;
      if constexpr (mode == Emit::kSingle || mode == Emit::kDualStrongest) {
        emit(first_rec, 0);
      } else if constexpr (mode == Emit::kDualLast) {
        emit(second_rec, 0);
      } else {
        emit(first_rec, 0);
        if (PacketView::distance_2mm(second_rec) != PacketView::distance_2mm(first_rec)) emit(second_rec, 1);
      }
    }
  }
  append_points(n);
}

void UnitDecoder::decode_points(const PacketView& p, double t0_s, const RevolutionSink& sink) {
  packet_geometry(p, *geometry_);
  if (p.return_mode() != kReturnModeDual)
    emit_points<static_cast<int>(Emit::kSingle)>(p, *geometry_, t0_s, sink);
  else if (unit_.return_mode == config::ReturnMode::kStrongest)
    emit_points<static_cast<int>(Emit::kDualStrongest)>(p, *geometry_, t0_s, sink);
  else if (unit_.return_mode == config::ReturnMode::kLast)
    emit_points<static_cast<int>(Emit::kDualLast)>(p, *geometry_, t0_s, sink);
  else
    emit_points<static_cast<int>(Emit::kDualBoth)>(p, *geometry_, t0_s, sink);
}

std::string UnitDecoder::status_line() const {
  const UnitCounters c = counters();
  std::string s = unit_.name + " (port " + std::to_string(unit_.port) + ", " + profile_.name + "): ";
  s += quiet() ? "QUIET; " : "";
  s += std::to_string(c[Counter::kPackets]) + " packets, " + std::to_string(c[Counter::kRevolutions]) +
       " revolutions, " + std::to_string(c[Counter::kPoints]) + " points";
  for (size_t i = static_cast<size_t>(Counter::kBadSize); i < c.value.size(); ++i)
    if (c.value[i]) s += ", " + std::string(counter_name(static_cast<Counter>(i))) + " " + std::to_string(c.value[i]);
  const ProfileCheck pc = profile_check();
  if (pc.mismatch()) s += "; PROFILE MISMATCH: " + pc.finding();
  return s;
}

}  // namespace rhpos::lidar
