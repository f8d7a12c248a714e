#pragma once
/// The one clock helper. Every receive time, recording, timer and rate limit is on CLOCK_MONOTONIC
/// (the clock the kernel stamps datagrams with, and the one recorded runs carry); CLOCK_REALTIME
/// labels things for people (file names, manifests) and is never used to measure time.

#include <time.h>

#include <cstdint>

namespace rhpos::clock {

inline int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

inline double monotonic_s() { return static_cast<double>(monotonic_ns()) * 1e-9; }

inline int64_t unix_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

inline double unix_s() { return static_cast<double>(unix_ns()) * 1e-9; }

}  // namespace rhpos::clock
