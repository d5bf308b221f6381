#include "s2d/platform/arena.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

namespace s2d::platform {
namespace {

Arena make_arena(std::size_t bytes) {
  auto arena = Arena::create(bytes);
  EXPECT_TRUE(arena.has_value());
  return std::move(arena).value();
}

TEST(Arena, RoundsCapacityToPages) {
  Arena arena = make_arena(1000);
  EXPECT_GE(arena.capacity(), 1000u);
  EXPECT_EQ(arena.capacity() % 4096, 0u);
  EXPECT_EQ(arena.used(), 0u);
}

TEST(Arena, LargeArenasStartOnHugePageBoundaries) {
  constexpr std::size_t kHuge = std::size_t{2} << 20;
  Arena arena = make_arena(3 * kHuge + 1);
  EXPECT_EQ(arena.capacity(), 4 * kHuge);
  auto* first = static_cast<std::byte*>(arena.allocate(1, 1));
  ASSERT_NE(first, nullptr);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(first) % kHuge, 0u);
  // The trimmed mapping still holds the whole capacity.
  auto* rest = static_cast<std::byte*>(arena.allocate(arena.remaining(), 1));
  ASSERT_NE(rest, nullptr);
  rest[0] = std::byte{1};
  rest[arena.capacity() - 2] = std::byte{2};
  EXPECT_EQ(arena.remaining(), 0u);
}

TEST(Arena, ZeroCapacityIsAnInitError) {
  const auto arena = Arena::create(0);
  ASSERT_FALSE(arena.has_value());
  EXPECT_NE(arena.error().message.find("capacity"), std::string::npos);
}

TEST(Arena, HonoursAlignment) {
  Arena arena = make_arena(1 << 16);
  for (std::size_t align : {1u, 2u, 8u, 64u, 256u, 4096u, 8192u}) {
    (void)arena.allocate(3, 1);  // misalign the offset on purpose
    void* p = arena.allocate(10, align);
    ASSERT_NE(p, nullptr) << align;
    EXPECT_EQ(reinterpret_cast<std::uintptr_t>(p) % align, 0u) << align;
  }
  EXPECT_EQ(arena.allocate(8, 3), nullptr);  // not a power of two
  EXPECT_EQ(arena.failed_allocations(), 1u);
}

TEST(Arena, ExhaustionReturnsNullAndCounts) {
  Arena arena = make_arena(4096);
  EXPECT_NE(arena.allocate(4000, 8), nullptr);
  EXPECT_EQ(arena.allocate(200, 8), nullptr);
  EXPECT_EQ(arena.failed_allocations(), 1u);
  EXPECT_NE(arena.allocate(90, 8), nullptr);  // what still fits is still served
  EXPECT_TRUE(arena.allocate_array<double>(SIZE_MAX / 4).empty());  // size overflow
  EXPECT_EQ(arena.failed_allocations(), 2u);
}

TEST(Arena, SealedArenaRefuses) {
  Arena arena = make_arena(4096);
  arena.seal();
  EXPECT_TRUE(arena.sealed());
  EXPECT_EQ(arena.allocate(8, 8), nullptr);
  EXPECT_TRUE(arena.allocate_array<int>(4).empty());
  EXPECT_EQ(arena.failed_allocations(), 2u);
}

TEST(Arena, ArraysAreValueInitialised) {
  Arena arena = make_arena(1 << 16);
  auto a = arena.allocate_array<float>(1000);
  ASSERT_EQ(a.size(), 1000u);
  a[3] = 2.0F;
  auto b = arena.allocate_array<float>(1000);
  ASSERT_EQ(b.size(), 1000u);
  for (float v : b) ASSERT_EQ(v, 0.0F);
  EXPECT_GE(reinterpret_cast<std::byte*>(b.data()), reinterpret_cast<std::byte*>(a.data() + a.size()));
}

std::size_t page_offset(const void* p) { return reinterpret_cast<std::uintptr_t>(p) % Arena::kColourPeriod; }

TEST(Arena, LargeBuffersStartAtPageOffsetsOfTheirOwn) {
  constexpr std::size_t kLarge = Arena::kColouredFrom;  // a multiple of the page, as maps often are
  constexpr std::size_t kLines = Arena::kColourPeriod / 64;
  Arena arena = make_arena((kLines + 2) * (kLarge + Arena::kColourPeriod));
  std::vector<bool> taken(kLines, false);
  for (std::size_t n = 0; n < kLines; ++n) {
    const void* p = arena.allocate(kLarge, 64);
    ASSERT_NE(p, nullptr) << n;
    EXPECT_EQ(page_offset(p), n * Arena::kColourStep % Arena::kColourPeriod) << n;
    EXPECT_FALSE(taken[page_offset(p) / 64]) << "offset " << page_offset(p) << " repeats at buffer " << n;
    taken[page_offset(p) / 64] = true;
  }
  // Every line offset of a page came once; the next large buffer starts the cycle again.
  EXPECT_EQ(page_offset(arena.allocate(kLarge, 64)), 0u);
  // Small requests are packed as before: right after the previous one.
  const auto* end = static_cast<const std::byte*>(arena.allocate(kLarge - 64, 64)) + kLarge - 64;
  EXPECT_EQ(arena.allocate(100, 64), end);
  EXPECT_EQ(arena.failed_allocations(), 0u);
}

TEST(Arena, ColouringKeepsAlignmentAndNeverCostsAnAllocation) {
  Arena arena = make_arena(std::size_t{8} << 20);
  for (int n = 0; n < 20; ++n) {
    const void* p = arena.allocate(Arena::kColouredFrom + 8, 256);
    ASSERT_NE(p, nullptr);
    EXPECT_EQ(reinterpret_cast<std::uintptr_t>(p) % 256, 0u) << n;
  }
  // Alignments above the colour step are served as asked, uncoloured.
  EXPECT_EQ(page_offset(arena.allocate(Arena::kColouredFrom, 4096)), 0u);

  // Where a buffer fits only at its uncoloured start, it is served there.
  Arena tight = make_arena(2 * Arena::kColouredFrom);
  ASSERT_NE(tight.allocate(Arena::kColouredFrom, 64), nullptr);  // colour 0
  EXPECT_NE(tight.allocate(Arena::kColouredFrom, 64), nullptr);  // colour 832 would not fit
  EXPECT_EQ(tight.remaining(), 0u);
  EXPECT_EQ(tight.failed_allocations(), 0u);
}

TEST(Arena, MoveTransfersTheBlock) {
  Arena a = make_arena(8192);
  void* p = a.allocate(100, 8);
  ASSERT_NE(p, nullptr);
  Arena b = std::move(a);
  EXPECT_EQ(b.used(), 100u);
  EXPECT_EQ(a.capacity(), 0u);  // NOLINT(bugprone-use-after-move): moved-from state is specified
  Arena c = make_arena(4096);
  c = std::move(b);
  EXPECT_EQ(c.used(), 100u);
}

TEST(FixedPool, AcquiresUntilEmptyThenRefuses) {
  Arena arena = make_arena(1 << 16);
  auto pool = FixedPool<std::uint64_t>::create(arena, 3);
  ASSERT_TRUE(pool.has_value());
  std::uint64_t* a = pool->acquire();
  std::uint64_t* b = pool->acquire();
  std::uint64_t* c = pool->acquire();
  ASSERT_NE(a, nullptr);
  ASSERT_NE(b, nullptr);
  ASSERT_NE(c, nullptr);
  EXPECT_NE(a, b);
  EXPECT_NE(b, c);
  EXPECT_EQ(pool->acquire(), nullptr);
  EXPECT_EQ(pool->exhausted(), 1u);
  EXPECT_TRUE(pool->release(b).is_ok());
  EXPECT_EQ(pool->acquire(), b);  // LIFO: the warmest object comes back first
}

TEST(FixedPool, RejectsForeignAndSurplusReleases) {
  Arena arena = make_arena(1 << 16);
  auto pool = FixedPool<int>::create(arena, 2);
  ASSERT_TRUE(pool.has_value());
  int outsider = 0;
  EXPECT_EQ(pool->release(&outsider).code(), Errc::kInvalidArgument);
  int* a = pool->acquire();
  EXPECT_TRUE(pool->release(a).is_ok());
  EXPECT_EQ(pool->release(a).code(), Errc::kInvalidArgument);  // already all free
  EXPECT_EQ(pool->available(), 2u);
}

TEST(FixedPool, TooSmallArenaIsAnInitError) {
  Arena arena = make_arena(4096);
  const auto pool = FixedPool<std::uint64_t>::create(arena, 100000);
  ASSERT_FALSE(pool.has_value());
  EXPECT_NE(pool.error().message.find("arena too small"), std::string::npos);
}

}  // namespace
}  // namespace s2d::platform
