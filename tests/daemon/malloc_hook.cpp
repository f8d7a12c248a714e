/// A malloc hook for tests: replaces the C allocation functions of the test binary (glibc lets a
/// program interpose them; operator new calls malloc), forwards to glibc's __libc_* entry points,
/// and counts the calls made by threads that marked themselves with alloc_probe::count_this_thread.
/// glibc removed __malloc_hook in 2.34, hence the interposition.

#include <cerrno>
#include <cstddef>
#include <cstdlib>

#include "daemon/alloc_probe.hpp"

extern "C" {
void* __libc_malloc(size_t size);
void* __libc_calloc(size_t n, size_t size);
void* __libc_realloc(void* p, size_t size);
void* __libc_memalign(size_t alignment, size_t size);
void __libc_free(void* p);
}

namespace {
// RHPOS_ALLOC_ABORT=1 aborts at the first counted allocation, so a debugger shows who made it.
inline void note() {
  rhpos::daemon::alloc_probe::set_hook_installed();
  if (rhpos::daemon::alloc_probe::this_thread_counted()) {
    rhpos::daemon::alloc_probe::record_allocation();
    if (std::getenv("RHPOS_ALLOC_ABORT")) std::abort();
  }
}
}  // namespace

extern "C" {
void* malloc(size_t size) {
  note();
  return __libc_malloc(size);
}
void* calloc(size_t n, size_t size) {
  note();
  return __libc_calloc(n, size);
}
void* realloc(void* p, size_t size) {
  note();
  return __libc_realloc(p, size);
}
void* memalign(size_t alignment, size_t size) {
  note();
  return __libc_memalign(alignment, size);
}
void* aligned_alloc(size_t alignment, size_t size) {
  note();
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, size_t alignment, size_t size) {
  note();
  if (alignment % sizeof(void*) != 0 || (alignment & (alignment - 1)) != 0) return EINVAL;
  void* p = __libc_memalign(alignment, size);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
void free(void* p) { __libc_free(p); }
}
