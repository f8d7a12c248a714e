#include "daemon/alloc_probe.hpp"

#include <atomic>

namespace rhpos::daemon::alloc_probe {
namespace {
// constinit: no dynamic initialisation, so the hook can read these before main().
constinit thread_local int tl_role = kNone;
constinit std::atomic<uint64_t> g_allocations[kRoles] = {};
constinit std::atomic<bool> g_hook{false};
}  // namespace

void count_this_thread(Role role) { tl_role = role; }
bool this_thread_counted() { return tl_role != kNone; }
void record_allocation() { g_allocations[tl_role].fetch_add(1, std::memory_order_relaxed); }
uint64_t allocations(Role role) { return g_allocations[role].load(std::memory_order_relaxed); }
uint64_t allocations() {
  uint64_t n = 0;
  for (int r = 1; r < kRoles; ++r) n += allocations(static_cast<Role>(r));
  return n;
}
void reset() {
  for (auto& a : g_allocations) a.store(0, std::memory_order_relaxed);
}
bool hook_installed() { return g_hook.load(std::memory_order_relaxed); }
void set_hook_installed() { g_hook.store(true, std::memory_order_relaxed); }

}  // namespace rhpos::daemon::alloc_probe
