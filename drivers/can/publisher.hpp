#pragma once
/// Cyclic CAN publisher of the fused pose: every 1/rate_hz it pulls the latest pose and sends the seven
/// frames of frame_codec.hpp to its sink(s), and with set_guidance the five guidance frames after them.
/// One thread calls run(); stop() returns at once and run() ends within one cycle or 50 ms, whichever
/// is shorter.

#include <atomic>
#include <climits>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <vector>

#include "config/config.hpp"
#include "drivers/can/frame_sink.hpp"
#include "fusion/guidance/guide.hpp"
#include "fusion/pose.hpp"

namespace rhpos::can {

/// Fills the pose and returns true, or false while there is none yet (nothing is sent then).
using PoseSource = std::function<bool(fusion::FusedPose&)>;
/// Fills the guidance record and returns true, or false while there is none (the cycle then sends
/// the pose frames alone).
using GuidanceSource = std::function<bool(fusion::guidance::GuidanceOutput&)>;

struct PublisherStatus {
  uint64_t cycles = 0;            ///< cycles sent (one pose each)
  uint64_t cycles_without_pose = 0;
  uint64_t guidance_cycles = 0;   ///< cycles that sent the guidance frames too
  uint64_t frames_sent = 0;
  uint64_t frames_failed = 0;     ///< a sink refused the frame (see the sink line)
  uint64_t overruns = 0;          ///< cycles started late by more than a period (skipped ahead)
  std::vector<std::string> sinks; ///< FrameSink::describe() of each sink
};

class Publisher {
 public:
  /// Sinks are not owned; they are used only from the thread that calls run() or publish().
  Publisher(const config::Can& cfg, PoseSource pose, std::vector<FrameSink*> sinks);
  ~Publisher();
  Publisher(const Publisher&) = delete;
  Publisher& operator=(const Publisher&) = delete;

  /// Adds the guidance frames to every cycle whose source has a record. Call before run() (or
  /// between publish() calls): the publishing thread calls the source without a lock.
  void set_guidance(GuidanceSource source);
  /// Sends one cycle for `pose` now, with the guidance frames when set_guidance's source has a
  /// record; returns the frames every sink accepted.
  int publish(const fusion::FusedPose& pose, int64_t t_unix_ns);
  /// Publishes at cfg.rate_hz until stop().
  void run();
  void stop();
  /// A copy, safe from any thread.
  PublisherStatus status() const;

 private:
  /// Refreshes the sink descriptions for status() about once a second, and only when no reader
  /// holds them: the cycle never waits for a lock.
  void describe_sinks(int64_t now_ns);
  /// Sends the frames to every sink; returns those every sink accepted, counting both kinds.
  int send_all(const Frame* frames, size_t count, int64_t t_unix_ns);
  static void bump(std::atomic<uint64_t>& c) { c.store(c.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed); }

  config::Can cfg_;
  PoseSource pose_source_;
  GuidanceSource guidance_source_;
  fusion::guidance::GuidanceOutput guidance_{};  ///< filled by guidance_source_ each cycle
  std::vector<FrameSink*> sinks_;
  uint8_t alive_ = 0;
  int wake_fd_ = -1;
  std::atomic<bool> stopping_{false};
  // Counters: written by the publishing thread only, read by anyone.
  std::atomic<uint64_t> cycles_{0}, cycles_without_pose_{0}, guidance_cycles_{0}, frames_sent_{0}, frames_failed_{0}, overruns_{0};
  int64_t described_ns_ = INT64_MIN;
  mutable std::mutex sinks_mutex_;  ///< guards sink_lines_ (status() copies them; the cycle only tries)
  std::vector<std::string> sink_lines_;
};

}  // namespace rhpos::can
