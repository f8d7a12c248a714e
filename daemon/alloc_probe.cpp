#include "daemon/alloc_probe.hpp"

#include <atomic>

namespace rhpos::daemon::alloc_probe {
namespace {
// constinit: no dynamic initialisation, so the hook can read these before main().
constinit thread_local bool tl_counted = false;
constinit std::atomic<uint64_t> g_allocations{0};
constinit std::atomic<bool> g_hook{false};
}  // namespace

void count_this_thread(bool on) { tl_counted = on; }
bool this_thread_counted() { return tl_counted; }
void record_allocation() { g_allocations.fetch_add(1, std::memory_order_relaxed); }
uint64_t allocations() { return g_allocations.load(std::memory_order_relaxed); }
void reset() { g_allocations.store(0, std::memory_order_relaxed); }
bool hook_installed() { return g_hook.load(std::memory_order_relaxed); }
void set_hook_installed() { g_hook.store(true, std::memory_order_relaxed); }

}  // namespace rhpos::daemon::alloc_probe
