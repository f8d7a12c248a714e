#pragma once
/// Counts heap allocations made on the data path, to prove there are none in steady state.
///
/// The daemon's data-path threads call `count_this_thread(true)` once warmed up. The counting
/// itself needs a malloc hook: a test binary links tests/daemon/malloc_hook.cpp, which replaces
/// malloc/calloc/realloc/aligned allocation (forwarding to glibc's __libc_* functions) and calls
/// `record_allocation()` for every call made by a counting thread. Without the hook the counter
/// stays zero and costs nothing.

#include <cstdint>

namespace rhpos::daemon::alloc_probe {

/// Which data-path thread an allocation was counted for.
enum Role : int { kNone = 0, kLidar = 1, kIns = 2, kPerception = 3, kFusion = 4, kOther = 5, kRoles = 6 };

/// Marks the calling thread as a data-path thread whose allocations are counted (kNone: not).
void count_this_thread(Role role);
/// True when the calling thread is counted. Cheap (one thread-local read): the hook calls it.
bool this_thread_counted();
/// Called by the hook for every allocation of a counted thread.
void record_allocation();
/// Allocations recorded since start (or the last reset) across all counted threads, or of one role.
uint64_t allocations();
uint64_t allocations(Role role);
void reset();
/// True when a malloc hook is linked into this process (it sets this at its first call).
bool hook_installed();
void set_hook_installed();

}  // namespace rhpos::daemon::alloc_probe
