// Heap-allocation counting for allocation tests: the malloc family is interposed (glibc's __libc_* entry
// points do the work); operator new and Eigen both allocate through malloc, so both are counted. Under
// AddressSanitizer, which owns malloc, nothing is interposed and the tests skip themselves.
#include "alloc_counter.hpp"

#include <atomic>
#include <cerrno>
#include <cstdlib>

namespace {
std::atomic<std::size_t> g_allocations{0};
// initial-exec: reaching the variable never calls into the allocator (a dynamic TLS model may malloc).
__attribute__((tls_model("initial-exec"))) thread_local std::size_t t_allocations = 0;
inline void countAllocation() {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  ++t_allocations;
}
}  // namespace

namespace pivot::test {
std::size_t allocationCount() { return g_allocations.load(std::memory_order_relaxed); }
std::size_t threadAllocationCount() { return t_allocations; }
}  // namespace pivot::test

#if !defined(__SANITIZE_ADDRESS__)

extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* ptr, std::size_t size);
void* __libc_memalign(std::size_t alignment, std::size_t size);

void* malloc(std::size_t size) {
  countAllocation();
  return __libc_malloc(size);
}
void* calloc(std::size_t count, std::size_t size) {
  countAllocation();
  return __libc_calloc(count, size);
}
void* realloc(void* ptr, std::size_t size) {
  countAllocation();
  return __libc_realloc(ptr, size);
}
void* aligned_alloc(std::size_t alignment, std::size_t size) {
  countAllocation();
  return __libc_memalign(alignment, size);
}
void* memalign(std::size_t alignment, std::size_t size) {
  countAllocation();
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t size) {
  countAllocation();
  void* p = __libc_memalign(alignment, size);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
}

#endif
