#include "s2d/platform/spsc_ring.hpp"

#include <gtest/gtest.h>

#include <array>

namespace s2d::platform {
namespace {

TEST(SpscRing, FifoOrder) {
  SpscRing<int, 8> ring;
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(ring.try_push(i));
  EXPECT_EQ(ring.size_approx(), 5u);
  for (int i = 0; i < 5; ++i) {
    int out = -1;
    ASSERT_TRUE(ring.try_pop(out));
    EXPECT_EQ(out, i);
  }
  int out = -1;
  EXPECT_FALSE(ring.try_pop(out));
  EXPECT_EQ(out, -1);
}

TEST(SpscRing, FullRingRejectsNewestAndCounts) {
  SpscRing<int, 4> ring;
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(ring.try_push(i));
  EXPECT_FALSE(ring.try_push(99));
  EXPECT_FALSE(ring.try_push(100));
  EXPECT_EQ(ring.overflows(), 2u);
  int out = -1;
  ASSERT_TRUE(ring.try_pop(out));
  EXPECT_EQ(out, 0);  // the oldest is kept; the newest were refused
  EXPECT_TRUE(ring.try_push(4));
  for (int expected : {1, 2, 3, 4}) {
    ASSERT_TRUE(ring.try_pop(out));
    EXPECT_EQ(out, expected);
  }
}

TEST(SpscRing, WrapsAroundManyTimes) {
  SpscRing<std::uint32_t, 4> ring;
  std::uint32_t next_out = 0;
  for (std::uint32_t i = 0; i < 1000; ++i) {
    ASSERT_TRUE(ring.try_push(i));
    if (i % 3 == 2) {
      std::uint32_t out = 0;
      while (ring.try_pop(out)) ASSERT_EQ(out, next_out++);
    }
  }
  EXPECT_EQ(ring.pushed(), 1000u);
  EXPECT_EQ(ring.overflows(), 0u);
}

TEST(SpscRing, FillsAndReadsInPlace) {
  struct Big {
    std::array<int, 64> values{};
  };
  SpscRing<Big, 2> ring;
  ASSERT_TRUE(ring.emplace_with([](Big& slot) noexcept { slot.values.fill(7); }));
  int sum = 0;
  ASSERT_TRUE(ring.consume_with([&](Big& slot) noexcept {
    for (int v : slot.values) sum += v;
  }));
  EXPECT_EQ(sum, 7 * 64);
}

TEST(SpscRing, IndicesLiveOnSeparateCacheLines) {
  // The layout promise of the header: producer and consumer state never share a line.
  EXPECT_GE(sizeof(SpscRing<char, 2>), 3 * kCacheLine);
  EXPECT_EQ(alignof(SpscRing<char, 2>), kCacheLine);
}

}  // namespace
}  // namespace s2d::platform
