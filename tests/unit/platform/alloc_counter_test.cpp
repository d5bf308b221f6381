#include "s2d/platform/alloc_counter.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <memory>
#include <string>
#include <thread>
#include <vector>

namespace s2d::platform {
namespace {

TEST(AllocationCounter, IsActiveInTestBinaries) { EXPECT_TRUE(counting_active()); }

TEST(AllocationCounter, CountsNewAndLibraryAllocations) {
  AllocationScope scope;
  auto p = std::make_unique<std::array<char, 100>>();
  EXPECT_EQ(scope.count(), 1u);
  std::vector<int> v(1000);
  std::string s(500, 'x');
  EXPECT_EQ(scope.count(), 3u);
}

TEST(AllocationCounter, CountsMallocOutsideSanitizerBuilds) {
#ifdef S2D_SANITIZER_BUILD
  EXPECT_FALSE(counting_malloc());
#else
  ASSERT_TRUE(counting_malloc());
  AllocationScope scope;
  void* volatile p = std::malloc(64);
  std::free(p);
  void* q = nullptr;
  ASSERT_EQ(posix_memalign(&q, 64, 128), 0);
  std::free(q);
  EXPECT_EQ(scope.count(), 2u);
#endif
}

TEST(AllocationCounter, ScopeCountsOnlyTheCallingThread) {
  AllocationScope scope;
  const std::uint64_t process_before = process_allocation_count();
  std::uint64_t other_thread = 0;
  std::thread worker([&] {
    AllocationScope worker_scope;
    std::vector<std::unique_ptr<int>> many;
    for (int i = 0; i < 10; ++i) many.push_back(std::make_unique<int>(i));
    other_thread = worker_scope.count();
  });
  worker.join();
  EXPECT_GE(other_thread, 10u);
  EXPECT_GE(process_allocation_count() - process_before, 10u);
  // std::thread's start-up allocates on this thread; the worker's allocations do not count.
  EXPECT_LT(scope.count(), 10u);
}

TEST(AllocationCounter, ScopeStartsAtZero) {
  AllocationScope scope;
  EXPECT_EQ(scope.count(), 0u);
}

}  // namespace
}  // namespace s2d::platform
