// Counts heap allocations made by the current thread while a guard is alive.
// The malloc family of this test executable is replaced (alloc_counter.cpp),
// so every allocation, from our code, Eigen, KDL, the standard library's
// operator new or C code, goes through the counter.
#pragma once

#include <cstddef>

namespace freewrist {
namespace testing {

class AllocationCounter {
 public:
  AllocationCounter();
  ~AllocationCounter();
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;

  /// Allocations (malloc, calloc, realloc, aligned forms; operator new) since construction.
  std::size_t allocations() const;

 private:
  std::size_t start_;
};

}  // namespace testing
}  // namespace freewrist
