#pragma once
// Heap-allocation counting for tests and for the runtime's own statistics. The counters are
// always there; they move only in executables that link the `s2d_alloc_hooks` object
// library, which replaces malloc, calloc, realloc and the aligned variants (forwarding to
// glibc) or, in sanitizer builds whose runtimes own malloc, the operator new family.
//
// `counting_active()` proves the replacement is in place by allocating once through an
// opaque call; a test that asserts "zero allocations" must check it first, or it could pass
// because nothing was being counted.

#include <atomic>
#include <cstdint>

namespace s2d::platform {

namespace detail {
// initial-exec: the counter lives in the executable's static TLS block (the platform
// library is static), so touching it from inside malloc never calls __tls_get_addr, which
// may itself allocate.
extern __attribute__((tls_model("initial-exec"))) thread_local std::uint64_t tl_allocations;
extern std::atomic<std::uint64_t> g_allocations;
}  // namespace detail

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
