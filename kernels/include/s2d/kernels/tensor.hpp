#pragma once
// Non-owning, typed views of N-dimensional arrays: a pointer, a shape and strides counted in
// elements. Views are what the cycle path passes around: they never allocate and never own,
// so the memory behind them (the arena, a mapped weights file) must outlive every view of it.
// Indexing is unchecked in release builds; debug builds assert every index against the shape.

#include <array>
#include <cassert>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace s2d::kernels {

template <class T, std::size_t Rank>
class TensorView {
 public:
  using Index = std::array<std::int64_t, Rank>;

  // An empty view: null data, every extent zero.
  constexpr TensorView() noexcept = default;

  // Any layout: strides in elements, one per axis (zero broadcasts an axis).
  constexpr TensorView(T* data, const Index& shape, const Index& strides) noexcept
      : data_(data), shape_(shape), strides_(strides) {
#ifndef NDEBUG
    for (std::size_t axis = 0; axis < Rank; ++axis) assert(shape_[axis] >= 0 && "tensor extents are never negative");
#endif
  }

  // Row-major: the last axis varies fastest.
  [[nodiscard]] static constexpr TensorView contiguous(T* data, const Index& shape) noexcept {
    Index strides{};
    std::int64_t stride = 1;
    for (std::size_t axis = Rank; axis-- > 0;) {
      strides[axis] = stride;
      stride *= shape[axis];
    }
    return TensorView(data, shape, strides);
  }

  // A view of mutable elements reads as a view of const ones, never the other way round.
  template <class U>
    requires(std::is_same_v<const U, T> && !std::is_same_v<U, T>)
  constexpr TensorView(const TensorView<U, Rank>& other) noexcept  // NOLINT(google-explicit-constructor)
      : data_(other.data()), shape_(other.shape()), strides_(other.strides()) {}

  [[nodiscard]] constexpr T* data() const noexcept { return data_; }
  [[nodiscard]] constexpr const Index& shape() const noexcept { return shape_; }
  [[nodiscard]] constexpr std::int64_t shape(std::size_t axis) const noexcept {
    assert(axis < Rank);
    return shape_[axis];
  }
  [[nodiscard]] constexpr const Index& strides() const noexcept { return strides_; }
  [[nodiscard]] constexpr std::int64_t stride(std::size_t axis) const noexcept {
    assert(axis < Rank);
    return strides_[axis];
  }
  [[nodiscard]] static constexpr std::size_t rank() noexcept { return Rank; }

  // Number of elements (the product of the extents; 1 for rank 0).
  [[nodiscard]] constexpr std::int64_t size() const noexcept {
    std::int64_t count = 1;
    for (std::int64_t extent : shape_) count *= extent;
    return count;
  }
  [[nodiscard]] constexpr bool empty() const noexcept { return size() == 0; }

  // Row-major without gaps, so the elements can be read as one flat array of size(). Axes
  // of extent 1 may carry any stride (they are never stepped along), and an empty view is
  // trivially contiguous.
  [[nodiscard]] constexpr bool is_contiguous() const noexcept {
    if (empty()) return true;
    std::int64_t expected = 1;
    for (std::size_t axis = Rank; axis-- > 0;) {
      if (shape_[axis] != 1 && strides_[axis] != expected) return false;
      expected *= shape_[axis];
    }
    return true;
  }

  template <std::integral... I>
    requires(sizeof...(I) == Rank)
  [[nodiscard]] constexpr T& operator()(I... index) const noexcept {
    std::int64_t offset = 0;
    std::size_t axis = 0;
    ((offset += element_offset(axis++, static_cast<std::int64_t>(index))), ...);
    return data_[offset];
  }

  // The (Rank-1)-dimensional view at position `i` of the first axis: row i of a matrix,
  // image row i of an HWC image.
  [[nodiscard]] constexpr TensorView<T, Rank - 1> slice0(std::int64_t i) const noexcept
    requires(Rank >= 2)
  {
    assert(i >= 0 && i < shape_[0]);
    std::array<std::int64_t, Rank - 1> shape{};
    std::array<std::int64_t, Rank - 1> strides{};
    for (std::size_t axis = 1; axis < Rank; ++axis) {
      shape[axis - 1] = shape_[axis];
      strides[axis - 1] = strides_[axis];
    }
    return TensorView<T, Rank - 1>(data_ + i * strides_[0], shape, strides);
  }

 private:
  constexpr std::int64_t element_offset(std::size_t axis, std::int64_t i) const noexcept {
    assert(i >= 0 && i < shape_[axis] && "tensor index out of range");
    return i * strides_[axis];
  }

  T* data_ = nullptr;
  Index shape_{};
  Index strides_{};
};

// Height x width x channels with the channels of a pixel adjacent: the layout of camera images
// and of most convolution inputs on the CPU.
template <class T>
[[nodiscard]] constexpr TensorView<T, 3> channels_last(T* data, std::int64_t h, std::int64_t w,
                                                       std::int64_t c) noexcept {
  return TensorView<T, 3>(data, {h, w, c}, {w * c, c, 1});
}

using Hwc = TensorView<float, 3>;
using ConstHwc = TensorView<const float, 3>;

}  // namespace s2d::kernels
