#pragma once
/// Real-time options from config::Realtime: SCHED_FIFO priority and CPU affinity per thread,
/// mlockall for the process. Each is best effort: without the privilege (CAP_SYS_NICE or an
/// RLIMIT_RTPRIO, CAP_IPC_LOCK or RLIMIT_MEMLOCK) the daemon runs on the normal scheduler and
/// says so, once, in the log.

#include <string>

#include "config/config.hpp"

namespace rhpos::daemon {

struct RealtimeOutcome {
  bool requested = false;  ///< the configuration asked for something
  bool granted = false;    ///< everything asked for is in effect
  std::string detail;      ///< what was applied or why not, for the log
};

/// Applies priority and affinity to the calling thread and names it (`name`, at most 15 chars).
RealtimeOutcome apply_thread_realtime(const config::ThreadRt& rt, const std::string& name);

/// Locks current and future memory when `lock` is set.
RealtimeOutcome apply_memory_lock(bool lock);

/// Logs an outcome on the "realtime" logger: info when granted, warn when not granted.
void log_realtime_outcome(const RealtimeOutcome& outcome, const std::string& what);

}  // namespace rhpos::daemon
