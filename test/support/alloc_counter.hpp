#pragma once
// Counts heap allocations (every malloc-family call, which includes operator new and Eigen's allocator).
// Only test executables built with pivot_add_test(... ALLOC) have the counting allocator.
#include <cstddef>

namespace pivot::test {

/// Number of heap allocations since program start, over all threads.
std::size_t allocationCount();
/// Heap allocations made by the calling thread since it started.
std::size_t threadAllocationCount();

/// False in sanitizer builds: AddressSanitizer owns malloc, so allocations cannot be counted there; the
/// allocation tests skip themselves (they run in the normal build).
constexpr bool allocationCountingAvailable() {
#if defined(__SANITIZE_ADDRESS__)
  return false;
#else
  return true;
#endif
}

/// Skips the current test where allocations cannot be counted.
#define PIVOT_REQUIRE_ALLOCATION_COUNTING()                                                                \
  if (!::pivot::test::allocationCountingAvailable())                                                      \
  GTEST_SKIP() << "heap allocations cannot be counted under AddressSanitizer; this test runs in the normal build"

/// Allocations made while the guard was alive: `AllocationGuard g; work(); EXPECT_EQ(g.count(), 0u);`
class AllocationGuard {
 public:
  AllocationGuard() : start_(allocationCount()) {}
  std::size_t count() const { return allocationCount() - start_; }

 private:
  std::size_t start_;
};

}  // namespace pivot::test
