#include "s2d/platform/alloc_counter.hpp"

#include <cstdlib>
#include <new>

namespace s2d::platform {

namespace detail {
__attribute__((tls_model("initial-exec"))) thread_local std::uint64_t tl_allocations = 0;
std::atomic<std::uint64_t> g_allocations{0};
}  // namespace detail

namespace {
// Called through volatile pointers so the compiler cannot elide the probe allocations.
void* (*volatile g_probe_new)(std::size_t) = &::operator new;
void* (*volatile g_probe_malloc)(std::size_t) = &std::malloc;
}  // namespace

std::uint64_t thread_allocation_count() noexcept { return detail::tl_allocations; }
std::uint64_t process_allocation_count() noexcept { return detail::g_allocations.load(std::memory_order_relaxed); }

bool counting_active() noexcept {
  const std::uint64_t before = detail::tl_allocations;
  ::operator delete(g_probe_new(8));
  return detail::tl_allocations > before;
}

bool counting_malloc() noexcept {
  const std::uint64_t before = detail::tl_allocations;
  std::free(g_probe_malloc(8));
  return detail::tl_allocations > before;
}

}  // namespace s2d::platform
