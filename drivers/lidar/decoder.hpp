#pragma once
/// One LiDAR unit's decoder: data packets (packet.hpp) to points of the unit frame, assembled into
/// revolutions at the unit's cut angle, with the unit's counters and the timing-profile check.
///
/// Notes for a maintainer:
/// - Time: the device time stamp is the first firing of the packet (VLP-16 manual). Device time is
///   mapped to the host clock of the receive stamps by the smallest observed latency
///   (receive - end of packet): a late packet raises the offset by at most 100 ppm (clock drift),
///   an early one lowers it by at most 1 ms/s, so point times neither inherit the network jitter
///   nor ever go back. A device-time jump that the host clock does not see re-seeds the mapping.
/// - Dual return (0x39): blocks come in pairs with one azimuth; the even block holds the last
///   return, the odd block the strongest (VLP-16 manual). `return_mode` of the unit selects what is
///   kept; in dual, a last return equal to the strongest is dropped as a duplicate.
/// - Ordering: packets whose device time does not advance are dropped (repeated if equal to the
///   previous stamp, out-of-order if older), since inserting them would break the azimuth order.
/// - Profile check: the device-time interval between packets and the azimuth step between blocks
///   are compared with the configured profile at the nominal 10 Hz rotation (formats.md); a unit of
///   another model (e.g. a 32-laser unit on a 16-line profile) is reported, never decoded silently.
///   The verdict is of the recent packets (a window of kProfileWindowPackets, restarted when the
///   return mode changes), so a mismatch clears once the packets fit the profile again.
/// - Sender conflict: one unit's device clock only goes forward, bar a rare reset. Device time that
///   keeps stepping back (kConflictBackwardSteps backward steps within kConflictWindowS) is two
///   senders with different clocks on one port: raised as a sender conflict, during which the
///   unit's revolutions are dropped (a mix of two streams) and the daemon withdraws fused validity,
///   until kConflictHoldOffS after the last backward step.
/// - Steady state allocates nothing: revolution buffers are reserved at construction and swapped.

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>

#include "config/config.hpp"
#include "config/logging.hpp"
#include "drivers/lidar/packet.hpp"
#include "perception/scan.hpp"

namespace rhpos::lidar {

/// Nominal rotation of a unit (formats.md: 10 Hz, about 75 packets per revolution).
constexpr double kNominalRotationHz = 10.0;
/// Relative deviation of the mean packet interval from the profile that counts as a mismatch.
constexpr double kIntervalTolerance = 0.03;
/// Relative deviation of the mean block azimuth step from the profile at 10 Hz that counts as a mismatch.
constexpr double kBlockStepTolerance = 0.30;
/// Packets measured before the profile check gives a verdict.
constexpr uint64_t kProfileCheckMinPackets = 20;
/// The profile verdict is of at most this many recent packet intervals (a third of a second).
constexpr uint64_t kProfileWindowPackets = 256;
/// This many backward device-time steps within kConflictWindowS are two senders on one port; a
/// genuine clock step back gives kOutOfOrderRunIsReset + 1 (decoder.cpp), far fewer.
constexpr int kConflictBackwardSteps = 16;
constexpr double kConflictWindowS = 1.0;
/// A sender conflict lasts this long past its last backward step (fused validity stays withdrawn).
constexpr double kConflictHoldOffS = 5.0;

/// What the decoder counts per unit (the daemon's status shows them).
enum class Counter : uint8_t {
  kPackets,          ///< data packets decoded
  kPoints,           ///< points handed out in revolutions (flushed partial ones included)
  kRevolutions,      ///< revolutions closed at the cut angle
  kBadSize,          ///< payloads neither 1206 (data) nor 512 (position) bytes
  kBadFlag,          ///< data packets with a block not starting FF EE
  kBadAzimuth,       ///< data packets with a block azimuth >= 36000
  kAzimuthJumps,     ///< azimuth steps far larger than the running step (lost packets) or backwards
  kOutOfOrder,       ///< packets older than the previous one, dropped
  kRepeated,         ///< packets with the previous packet's time stamp, dropped
  kSkippedNonData,   ///< position/status packets (512 bytes), skipped
  kTruncatedPcap,    ///< recorded captures that ended inside a frame
  kQuiet,            ///< times the unit went quiet (no packet for silence_timeout_s)
  kTimeResets,       ///< device clock jumps that re-seeded the device-to-host time mapping
  kDroppedPartial,   ///< partial revolutions dropped because the unit went quiet in between
  kOverflowPoints,   ///< points beyond the reserved revolution buffer, dropped (unit not turning?)
  kSenderConflicts,  ///< times device time kept stepping back: two senders on the unit's port
  kConflictRevolutions,  ///< revolutions dropped during a sender conflict
  kCount
};
const char* counter_name(Counter c);

/// A snapshot of the counters, readable from any thread.
struct UnitCounters {
  std::array<uint64_t, static_cast<size_t>(Counter::kCount)> value{};
  uint64_t operator[](Counter c) const { return value[static_cast<size_t>(c)]; }
  /// bad_size + bad_flag + bad_azimuth: packets that could not be decoded.
  uint64_t bad_packets() const;
};

/// The timing-profile check: measured against expected.
struct ProfileCheck {
  const char* profile = "";
  uint64_t interval_samples = 0;
  uint64_t step_samples = 0;
  double packet_interval_us = 0;           ///< mean device-time step between consecutive packets
  double expected_packet_interval_us = 0;  ///< of the profile (single return; half in dual)
  double block_step_deg = 0;               ///< mean azimuth step between blocks of consecutive firings
  double expected_block_step_deg = 0;      ///< of the profile at 10 Hz
  bool dual = false;                       ///< the unit sends dual returns (half the interval)
  bool evaluated = false;                  ///< enough packets for a verdict
  bool interval_mismatch = false;
  bool step_mismatch = false;
  bool mismatch() const { return interval_mismatch || step_mismatch; }
  /// One line for the log, the status and the summary; "" while not evaluated or matching.
  std::string finding() const;
};

/// Called when a revolution is complete. The callee may std::swap the points vector with one of its
/// own (of similar capacity) to keep it without allocating; whatever it leaves is cleared and reused.
using RevolutionSink = std::function<void(perception::Revolution&)>;

enum class PacketOutcome : uint8_t { kDecoded, kSkipped, kBad, kDropped };

class UnitDecoder {
 public:
  /// `unit_index` is the unit's place in the configuration (Revolution::unit).
  UnitDecoder(const config::LidarUnit& unit, int unit_index, double log_repeat_interval_s = 5.0);
  ~UnitDecoder();
  UnitDecoder(const UnitDecoder&) = delete;
  UnitDecoder& operator=(const UnitDecoder&) = delete;

  /// One UDP payload received at `t_recv_s` (host clock). Completed revolutions go to `sink`.
  PacketOutcome push(std::span<const uint8_t> payload, double t_recv_s, const RevolutionSink& sink);
  /// Emits the points gathered since the last cut as a partial revolution (end of a capture).
  /// Returns false when there were none. Not counted in kRevolutions.
  bool flush(const RevolutionSink& sink);
  /// Reports the unit quiet when nothing arrived for silence_timeout_s before `now_s`.
  /// Returns the quiet state.
  bool check_quiet(double now_s);
  /// The recorded capture feeding this unit ended inside a frame.
  void note_truncated_capture(const std::string& message);

  UnitCounters counters() const;
  ProfileCheck profile_check() const;
  bool quiet() const { return quiet_.load(std::memory_order_relaxed); }
  /// A sender conflict (two device clocks on the port) raised and not yet past its hold-off at
  /// `now_s` (host clock of the receive times). Readable from any thread.
  bool sender_conflict(double now_s) const { return now_s < conflict_until_s_.load(std::memory_order_relaxed); }
  const std::string& name() const { return unit_.name; }
  const config::LidarUnit& unit() const { return unit_; }
  int unit_index() const { return unit_index_; }
  /// Azimuth of the first block of the first decoded packet, degree (-1 before any).
  double first_azimuth_deg() const { return first_azimuth_deg_; }
  uint32_t first_device_time_us() const { return first_device_time_us_; }
  /// Points the revolution buffers were reserved for.
  size_t reserved_points() const { return reserved_points_; }
  /// One status line: counters, quiet state and the profile finding.
  std::string status_line() const;

 private:
  void count(Counter c, uint64_t n = 1) { counters_[static_cast<size_t>(c)].fetch_add(n, std::memory_order_relaxed); }
  void update_profile_check();
  void add_interval(double interval_us);
  void restart_profile_window();
  void note_backward_step(double t_recv_s, int64_t step_us);
  template <class Describe>
  void warn(Counter c, Describe&& describe);
  void close_revolution(const RevolutionSink& sink, bool at_cut);
  void drop_partial();
  struct PacketGeometry;
  void decode_points(const PacketView& p, double t0_s, const RevolutionSink& sink);
  void packet_geometry(const PacketView& p, PacketGeometry& g);
  template <int kMode>
  void emit_points(const PacketView& p, const PacketGeometry& g, double t0_s, const RevolutionSink& sink);
  void append_points(size_t n);

  config::LidarUnit unit_;
  int unit_index_;
  const TimingProfile& profile_;
  std::shared_ptr<spdlog::logger> log_;
  std::array<std::unique_ptr<logging::RateLimit>, static_cast<size_t>(Counter::kCount)> limits_;
  std::unique_ptr<logging::RateLimit> profile_limit_;  ///< a sender can flip the verdict every 64 packets
  std::array<std::atomic<uint64_t>, static_cast<size_t>(Counter::kCount)> counters_{};

  // Per-laser geometry and per-record timing, fixed at construction.
  std::array<double, kLasers> cos_elevation_{}, sin_elevation_{};
  std::array<double, kRecordsPerBlock> azimuth_fraction_{};
  std::array<std::array<double, kRecordsPerBlock>, kBlocksPerPacket> time_offset_single_s_{}, time_offset_dual_s_{};
  double cut_cdeg_;
  double azimuth_offset_cdeg_;
  double distance_offset_m_;
  size_t reserved_points_;

  /// One packet's points at most: 6 firings x 32 records x 2 returns, or 12 x 32.
  std::array<perception::LidarPoint, kBlocksPerPacket * kRecordsPerBlock> scratch_{};
  std::unique_ptr<PacketGeometry> geometry_;
  perception::Revolution current_;
  uint64_t next_revolution_index_ = 0;
  double prev_rel_cdeg_ = -1;  ///< azimuth past the cut angle of the last record, -1 before any

  // Ordering and time mapping.
  bool have_last_ = false;
  uint64_t last_device_us_ = 0;  ///< unwrapped across the hour
  uint32_t last_device_raw_us_ = 0;
  int consecutive_out_of_order_ = 0;
  double last_recv_s_ = 0;
  double offset_s_ = 0;  ///< host = device + offset
  int last_block_azimuth_ = -1;
  double running_step_cdeg_ = 0;

  // Quiet detection.
  std::atomic<bool> quiet_{false};
  double quiet_reference_s_ = -1;  ///< last packet, or the first check when none came yet

  // Profile check (written by the decoding thread, read by status): the window being filled and the
  // last full one.
  std::atomic<uint64_t> interval_n_{0}, step_n_{0};
  std::atomic<double> interval_sum_us_{0}, step_sum_cdeg_{0};
  std::atomic<uint64_t> prev_interval_n_{0}, prev_step_n_{0};
  std::atomic<double> prev_interval_sum_us_{0}, prev_step_sum_cdeg_{0};
  bool have_return_mode_ = false;
  std::atomic<bool> reported_mismatch_{false};
  std::atomic<bool> dual_{false};

  // Sender conflict: receive times of the newest backward steps (a ring).
  std::array<double, kConflictBackwardSteps> backward_t_s_{};
  size_t backward_next_ = 0, backward_count_ = 0;
  std::atomic<double> conflict_until_s_{-1e300};
  bool conflict_reported_ = false;

  double first_azimuth_deg_ = -1;
  uint32_t first_device_time_us_ = 0;
};

}  // namespace rhpos::lidar
