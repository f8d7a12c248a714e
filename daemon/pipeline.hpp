#pragma once
/// The daemon's threads and what connects them (README, Architecture):
///   lidar thread      UDP receivers + decoders -> one SPSC queue of revolutions per unit
///   ins thread        serial reader + parsers  -> SPSC queue of INS samples
///   perception thread newest revolution of each unit -> target fix -> SPSC queue of fixes
///   fusion thread     INS samples and fixes in time order -> filter -> latest-pose seqlock
///   modbus thread     libmodbus server reading the seqlock per request
///   can thread        cyclic CAN frames from the seqlock
/// Each thread beats its heartbeat once per loop turn and waits at most 100 ms for input, so a stop
/// request is seen within that. Data-path threads allocate nothing once warmed up (alloc_probe).

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "config/config.hpp"
#include "daemon/health.hpp"
#include "daemon/heartbeat.hpp"
#include "daemon/latency.hpp"
#include "daemon/realtime.hpp"
#include "daemon/seqlock.hpp"
#include "fusion/pose.hpp"

namespace rhpos::daemon {

/// Revolutions a thread processes before it counts as warmed up (buffers grown, caches filled).
constexpr uint64_t kWarmupFrames = 20;

class Pipeline {
 public:
  /// `first_sequence`: the pose sequence (the Modbus heartbeat) the last pipeline reached, so a
  /// restart on reload continues it instead of starting again at 1.
  explicit Pipeline(const config::Config& config, uint64_t first_sequence = 0);
  ~Pipeline();
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  /// Opens every sensor and output, then starts the threads. False with a message naming what could
  /// not be opened (nothing is left running then).
  bool start(std::string& error);
  /// Stops and joins every thread (within ~100 ms) and closes the devices. Idempotent.
  void stop();
  bool running() const { return running_; }

  /// Counter totals; the rate fields are left 0 (the caller derives them over its interval).
  Health health() const;
  std::vector<NamedHeartbeat> heartbeats() const;
  /// Beats the CAN publisher's heartbeat when it has counted cycles since the last call (the Modbus
  /// server beats its own from its loop). Called from the main loop about once a second.
  void probe_outputs();
  /// The sequence number of the newest published pose (first_sequence before any).
  uint64_t last_sequence() const;
  /// Summary of the real-time options the threads got: "off", "granted", "partial", "not granted".
  std::string realtime_summary() const;

  const Seqlock<fusion::FusedPose>& latest_pose() const;
  const LatencyHistogram& latency() const;
  /// Empties the latency histogram (a measurement window starts).
  void reset_latency();
  /// Counts data-path allocations from now on (with a malloc hook linked; see alloc_probe).
  uint64_t data_path_frames() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
  bool running_ = false;
};

}  // namespace rhpos::daemon
