#include "alloc/alloc_counter.hpp"

#include <cerrno>
#include <cstddef>

// The malloc family of this executable is replaced by counting wrappers over
// glibc's own implementation (glibc supports replacing malloc this way).
// Counting at malloc, not at operator new, also catches Eigen (which calls
// malloc directly) and C code; operator new reaches malloc in libstdc++.
extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* pointer, std::size_t size);
void* __libc_memalign(std::size_t alignment, std::size_t size);
void __libc_free(void* pointer);
}

namespace {
// thread_local: other threads (gtest internals) do not disturb the count.
thread_local std::size_t g_allocations = 0;
}  // namespace

extern "C" {
void* malloc(std::size_t size) {
  ++g_allocations;
  return __libc_malloc(size);
}
void* calloc(std::size_t count, std::size_t size) {
  ++g_allocations;
  return __libc_calloc(count, size);
}
void* realloc(void* pointer, std::size_t size) {
  ++g_allocations;
  return __libc_realloc(pointer, size);
}
void* memalign(std::size_t alignment, std::size_t size) {
  ++g_allocations;
  return __libc_memalign(alignment, size);
}
void* aligned_alloc(std::size_t alignment, std::size_t size) {
  ++g_allocations;
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t size) {
  ++g_allocations;
  void* p = __libc_memalign(alignment, size);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
void free(void* pointer) { __libc_free(pointer); }
}

namespace freewrist {
namespace testing {

AllocationCounter::AllocationCounter() : start_(g_allocations) {}
AllocationCounter::~AllocationCounter() = default;
std::size_t AllocationCounter::allocations() const { return g_allocations - start_; }

}  // namespace testing
}  // namespace freewrist
