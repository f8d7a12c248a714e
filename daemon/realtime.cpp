#include "daemon/realtime.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "config/logging.hpp"

namespace rhpos::daemon {

RealtimeOutcome apply_thread_realtime(const config::ThreadRt& rt, const std::string& name) {
  RealtimeOutcome out;
  pthread_setname_np(pthread_self(), name.substr(0, 15).c_str());
  out.requested = rt.priority > 0 || rt.cpu >= 0;
  out.granted = true;
  if (rt.priority > 0) {
    sched_param param{};
    param.sched_priority = rt.priority;
    const int err = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
    if (err == 0) {
      out.detail += "SCHED_FIFO priority " + std::to_string(rt.priority);
    } else {
      out.granted = false;
      out.detail += "SCHED_FIFO priority " + std::to_string(rt.priority) + " not granted (" + std::strerror(err) +
                    (err == EPERM ? ": needs CAP_SYS_NICE or LimitRTPRIO); normal scheduler" : "); normal scheduler");
    }
  }
  if (rt.cpu >= 0) {
    if (!out.detail.empty()) out.detail += ", ";
    const long cpus = sysconf(_SC_NPROCESSORS_CONF);
    if (rt.cpu >= cpus || rt.cpu >= CPU_SETSIZE) {
      out.granted = false;
      out.detail += "CPU " + std::to_string(rt.cpu) + " does not exist (this machine has " + std::to_string(cpus) +
                    ", 0.." + std::to_string(cpus - 1) + "); no affinity";
    } else {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(rt.cpu, &set);
      const int err = pthread_setaffinity_np(pthread_self(), sizeof(set), &set);
      if (err == 0) {
        out.detail += "pinned to CPU " + std::to_string(rt.cpu);
      } else {
        out.granted = false;
        out.detail += "affinity to CPU " + std::to_string(rt.cpu) + " not granted (" + std::strerror(err) + ")";
      }
    }
  }
  if (!out.requested) {
    out.granted = false;
    out.detail = "normal scheduler, any CPU";
  }
  return out;
}

RealtimeOutcome apply_memory_lock(bool lock) {
  RealtimeOutcome out;
  out.requested = lock;
  if (!lock) {
    out.detail = "memory not locked";
    return out;
  }
  if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
    out.granted = true;
    out.detail = "all memory locked (mlockall)";
  } else {
    const int err = errno;
    out.detail = std::string("mlockall not granted (") + std::strerror(err) +
                 (err == EPERM || err == ENOMEM ? ": needs CAP_IPC_LOCK or a larger LimitMEMLOCK); pages may be swapped"
                                                : "); pages may be swapped");
  }
  return out;
}

void log_realtime_outcome(const RealtimeOutcome& outcome, const std::string& what) {
  auto log = logging::get("realtime");
  if (!outcome.requested)
    log->debug("{}: {}", what, outcome.detail);
  else if (outcome.granted)
    log->info("{}: {}", what, outcome.detail);
  else
    log->warn("{}: real-time not granted: {}", what, outcome.detail);
}

}  // namespace rhpos::daemon
