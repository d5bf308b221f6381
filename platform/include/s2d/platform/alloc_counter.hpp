#pragma once
// Heap-allocation counting for tests and for the runtime's own statistics. The counts exist
// only in executables that link the `s2d_alloc_counter` object library, which replaces the
// global operator new family and, outside sanitizer builds (whose runtimes own malloc),
// malloc, calloc, realloc and the aligned variants, forwarding to glibc.
//
// `counting_active()` proves the replacement is in place by allocating once through an
// opaque call; a test that asserts "zero allocations" must check it first, or it could pass
// because nothing was being counted.

#include <cstdint>

namespace s2d::platform {

// Allocations made by the calling thread since it started.
[[nodiscard]] std::uint64_t thread_allocation_count() noexcept;
// Allocations made by all threads since the process started.
[[nodiscard]] std::uint64_t process_allocation_count() noexcept;
// True when operator new (and malloc, outside sanitizer builds) is being counted.
[[nodiscard]] bool counting_active() noexcept;
// True when malloc itself is counted, not only operator new.
[[nodiscard]] bool counting_malloc() noexcept;

// Counts the calling thread's allocations from construction on.
class AllocationScope {
 public:
  AllocationScope() noexcept : start_(thread_allocation_count()) {}
  [[nodiscard]] std::uint64_t count() const noexcept { return thread_allocation_count() - start_; }

 private:
  std::uint64_t start_;
};

}  // namespace s2d::platform
