#include "s2d/kernels/tensor.hpp"

#include <gtest/gtest.h>

#include <array>
#include <numeric>
#include <type_traits>

#include "s2d/platform/alloc_counter.hpp"

namespace s2d::kernels {
namespace {

TEST(TensorView, ContiguousHasRowMajorStrides) {
  std::array<float, 24> storage{};
  const auto view = TensorView<float, 3>::contiguous(storage.data(), {2, 3, 4});
  EXPECT_EQ(view.strides(), (std::array<std::int64_t, 3>{12, 4, 1}));
  EXPECT_EQ(view.shape(), (std::array<std::int64_t, 3>{2, 3, 4}));
  EXPECT_EQ(view.shape(1), 3);
  EXPECT_EQ(view.stride(0), 12);
  EXPECT_EQ(view.size(), 24);
  EXPECT_EQ(view.data(), storage.data());
  EXPECT_TRUE(view.is_contiguous());
  EXPECT_FALSE(view.empty());
  static_assert(TensorView<float, 3>::rank() == 3);
}

TEST(TensorView, IndexingFollowsStrides) {
  std::array<int, 24> storage{};
  std::iota(storage.begin(), storage.end(), 0);
  const auto view = TensorView<int, 3>::contiguous(storage.data(), {2, 3, 4});
  EXPECT_EQ(view(0, 0, 0), 0);
  EXPECT_EQ(view(0, 0, 3), 3);
  EXPECT_EQ(view(0, 2, 1), 9);
  EXPECT_EQ(view(1, 2, 3), 23);
  EXPECT_EQ(view(std::size_t{1}, 0u, std::int16_t{2}), 14);  // any integer type indexes
  view(1, 1, 1) = -7;
  EXPECT_EQ(storage[17], -7);
}

TEST(TensorView, TransposedViewIsNotContiguous) {
  std::array<int, 6> storage{0, 1, 2, 3, 4, 5};  // a 2x3 matrix, row-major
  const TensorView<int, 2> transposed(storage.data(), {3, 2}, {1, 3});
  EXPECT_FALSE(transposed.is_contiguous());
  EXPECT_EQ(transposed(0, 1), 3);
  EXPECT_EQ(transposed(2, 0), 2);
  EXPECT_EQ(transposed(2, 1), 5);
}

TEST(TensorView, UnitAxesAndEmptyViewsAreContiguous) {
  std::array<float, 4> storage{};
  // The stride of an axis of extent 1 is never stepped along, so it does not matter.
  const TensorView<float, 3> unit_axis(storage.data(), {1, 2, 2}, {99, 2, 1});
  EXPECT_TRUE(unit_axis.is_contiguous());
  const TensorView<float, 2> empty(storage.data(), {0, 5}, {7, 3});
  EXPECT_TRUE(empty.empty());
  EXPECT_TRUE(empty.is_contiguous());
  const TensorView<float, 2> gapped(storage.data(), {2, 1}, {2, 1});  // every other element
  EXPECT_FALSE(gapped.is_contiguous());
}

TEST(TensorView, DefaultIsEmpty) {
  const TensorView<float, 2> view;
  EXPECT_EQ(view.data(), nullptr);
  EXPECT_EQ(view.size(), 0);
  EXPECT_TRUE(view.empty());
}

TEST(TensorView, RankZeroHoldsOneElement) {
  float value = 2.5F;
  const auto scalar = TensorView<float, 0>::contiguous(&value, {});
  EXPECT_EQ(scalar.size(), 1);
  EXPECT_EQ(scalar(), 2.5F);
  EXPECT_TRUE(scalar.is_contiguous());
}

TEST(TensorView, ChannelsLastKeepsAPixelsChannelsAdjacent) {
  // A 2x3 RGB image: value = 100*row + 10*column + channel.
  std::array<float, 18> pixels{};
  for (int r = 0; r < 2; ++r) {
    for (int c = 0; c < 3; ++c) {
      for (int ch = 0; ch < 3; ++ch) {
        pixels[static_cast<std::size_t>(r * 9 + c * 3 + ch)] = static_cast<float>(100 * r + 10 * c + ch);
      }
    }
  }
  const Hwc image = channels_last(pixels.data(), 2, 3, 3);
  EXPECT_EQ(image.strides(), (std::array<std::int64_t, 3>{9, 3, 1}));
  EXPECT_EQ(image.shape(), (std::array<std::int64_t, 3>{2, 3, 3}));
  EXPECT_TRUE(image.is_contiguous());
  EXPECT_EQ(image(1, 2, 0), 120.0F);
  EXPECT_EQ(image(0, 1, 2), 12.0F);
  EXPECT_EQ(&image(0, 1, 1) - &image(0, 1, 0), 1);
}

TEST(TensorView, Slice0DropsTheFirstAxis) {
  std::array<int, 24> storage{};
  std::iota(storage.begin(), storage.end(), 0);
  const auto view = TensorView<int, 3>::contiguous(storage.data(), {2, 3, 4});
  const TensorView<int, 2> second = view.slice0(1);
  EXPECT_EQ(second.shape(), (std::array<std::int64_t, 2>{3, 4}));
  EXPECT_EQ(second.strides(), (std::array<std::int64_t, 2>{4, 1}));
  EXPECT_EQ(second.data(), storage.data() + 12);
  EXPECT_EQ(second(2, 3), 23);
  const TensorView<int, 1> row = second.slice0(1);
  EXPECT_EQ(row.size(), 4);
  EXPECT_EQ(row(0), 16);
  EXPECT_TRUE(row.is_contiguous());
}

TEST(TensorView, Slice0KeepsStridesOfAStridedView) {
  std::array<int, 6> storage{0, 1, 2, 3, 4, 5};
  const TensorView<int, 2> transposed(storage.data(), {3, 2}, {1, 3});
  const TensorView<int, 1> column = transposed.slice0(2);  // row 2 of the transpose
  EXPECT_EQ(column.stride(0), 3);
  EXPECT_EQ(column(0), 2);
  EXPECT_EQ(column(1), 5);
  EXPECT_FALSE(column.is_contiguous());
}

template <class From, class To>
constexpr bool kConverts = std::is_convertible_v<From, To>;

TEST(TensorView, MutableConvertsToConstButNotBack) {
  std::array<float, 6> storage{1, 2, 3, 4, 5, 6};
  const auto view = TensorView<float, 2>::contiguous(storage.data(), {2, 3});
  const TensorView<const float, 2> read_only = view;  // implicit
  EXPECT_EQ(read_only.data(), storage.data());
  EXPECT_EQ(read_only.strides(), view.strides());
  EXPECT_EQ(read_only(1, 2), 6.0F);
  const ConstHwc image = channels_last(storage.data(), 1, 2, 3);
  EXPECT_EQ(image(0, 1, 0), 4.0F);
  static_assert(kConverts<TensorView<float, 2>, TensorView<const float, 2>>);
  static_assert(!kConverts<TensorView<const float, 2>, TensorView<float, 2>>);
  static_assert(!kConverts<TensorView<float, 2>, TensorView<const float, 3>>);
  static_assert(!kConverts<TensorView<int, 2>, TensorView<const float, 2>>);
  static_assert(std::is_same_v<decltype(read_only(0, 0)), const float&>);
}

TEST(TensorView, IsTriviallyCopyableAndNoexcept) {
  static_assert(std::is_trivially_copyable_v<Hwc>);
  static_assert(noexcept(std::declval<Hwc>()(0, 0, 0)));
  static_assert(noexcept(std::declval<Hwc>().slice0(0)));
  static_assert(noexcept(Hwc::contiguous(nullptr, {1, 1, 1})));
  EXPECT_EQ(sizeof(Hwc), sizeof(float*) + 6 * sizeof(std::int64_t));
}

TEST(TensorView, UsesNoHeap) {
  ASSERT_TRUE(platform::counting_active());
  std::array<float, 24> storage{};
  const platform::AllocationScope scope;
  const Hwc image = channels_last(storage.data(), 2, 3, 4);
  const ConstHwc read_only = image;
  image(1, 2, 3) = 1.0F;
  const float sum = read_only.slice0(1).slice0(2)(3) + static_cast<float>(read_only.size());
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_EQ(sum, 25.0F);
}

#ifndef NDEBUG
// Release builds do not check indices (the cycle path cannot afford it); debug builds must.
TEST(TensorViewDeathTest, DebugBuildsCheckIndices) {
  std::array<int, 6> storage{};
  const auto view = TensorView<int, 2>::contiguous(storage.data(), {2, 3});
  EXPECT_DEATH((void)view(2, 0), "out of range");
  EXPECT_DEATH((void)view(0, -1), "out of range");
  EXPECT_DEATH((void)view.slice0(2), "");
}
#endif

}  // namespace
}  // namespace s2d::kernels
